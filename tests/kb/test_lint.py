"""The rule checker: located findings in rule files, the limits of the primitive library."""

from __future__ import annotations

import pytest

from kb.knowledge import Library
from kb.lint import MAX_CONDITIONS, check_files, library_problems

CHECKS = [
    ("syntax error", "pre(grasp, contact, 1, 2, n\n", "error", 2, "syntax error"),
    ("script", "#script (python)\nimport os\n#end.\n", "error", 1, "#script blocks are refused"),
    ("unknown value", "pre(grasp, ssr, 1, 2, ontop).\n", "warning", 1, "unknown ssr value 'ontop'"),
    ("unknown value in a pool", "x :- holds(0, dsr, A, B, (getting_close; nearing), W).\n", "warning", 1,
     "unknown dsr value 'nearing'"),
    ("other program part", "#program other.\nq.\n", "warning", 1, "only the parts base, step"),
    ("look-ahead atom without its step", "#program step(i, h).\nlater(P) :- choose(i, P, _).\n", "error", 2,
     "must take the step, one of the parameters i, h, as its first argument"),
]


@pytest.mark.parametrize(("text", "severity", "line", "message"),
                         [pytest.param(t, s, li, m, id=n) for n, t, s, li, m in CHECKS])
def test_checker_findings_are_located(tmp_path, text, severity, line, message):
    path = tmp_path / "rules.lp"
    path.write_text(text)
    findings = [f for f in check_files([path]) if message in f.message]
    assert findings, check_files([path])
    assert findings[0].severity == severity
    assert (findings[0].file, findings[0].line) == (str(path), line)
    assert findings[0].column >= 1
    assert str(findings[0]).startswith(f"{path}:{line}:")


def _library(signatures: dict[str, tuple[str, ...]], pre: dict, post: dict | None = None) -> Library:
    return Library(signatures, pre, post or {}, {}, {}, {}, {})


@pytest.mark.parametrize(("library", "message"), [
    (_library({"grasp": ("manipulator", "patient")}, {}), "has 0 pre- and 0 post-conditions"),
    (_library({"grasp": ("manipulator", "patient")},
              {"grasp": tuple(("contact", 1, 2, f"v{i}") for i in range(MAX_CONDITIONS + 1))}),
     f"has {MAX_CONDITIONS + 1} pre-"),
    (_library({"float": ("manipulator", "patient", "patient")}, {"float": (("contact", 1, 2, "t"),)}),
     "at least two pairs"),
])
def test_library_problems(library, message):
    problems = library_problems(library)
    assert len(problems) == 1 and message in problems[0], problems


def test_a_well_formed_library_has_no_problems():
    library = _library({"lift": ("manipulator", "patient", "support")},
                       {"lift": (("contact", 1, 2, "t"), ("contact", 2, 3, "t"))})
    assert library_problems(library) == []
