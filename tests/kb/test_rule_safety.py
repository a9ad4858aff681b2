"""Rule text from strangers: what grounding rejects is a located RuleError, and `#include` is
refused before clingo opens anything."""

from __future__ import annotations

import pytest

from kb import KnowledgeBase, RuleError
from kb.knowledge import DEFAULT_ROOT
from kb.lint import check_files

CORE = sorted((DEFAULT_ROOT / "rules").glob("*.lp"))

GROUNDING = [
    ("unsafe variable", "p(X) :- not q(X).\n", 1, 1, "unsafe variables"),
    ("unsafe variable on line 2", "% a rule\nlater(X, Y) :- object(X).\n", 2, 1, "unsafe variables"),
]


@pytest.mark.parametrize(("text", "line", "column", "message"),
                         [pytest.param(t, li, c, m, id=n) for n, t, li, c, m in GROUNDING])
def test_what_grounding_rejects_is_a_located_rule_error(tmp_path, text, line, column, message):
    path = tmp_path / "x.lp"
    path.write_text(text)
    with pytest.raises(RuleError) as caught:
        KnowledgeBase.from_files("custom", CORE + [path])
    errors = [d for d in caught.value.diagnostics if d.severity == "error"]
    assert errors and (errors[0].file, errors[0].line, errors[0].column) == (str(path), line, column), errors
    assert message in errors[0].message


INCLUDES = [
    ("a server file", '#include "/etc/hostname".\n', 1, 1),
    ("a missing file", 'p.\n#include "/nonexistent.lp".\n', 2, 1),
    ("a built-in", "q.\n  #include <incmode>.\n", 2, 3),
    ("after a block comment", '%* a\ncomment *% #include "x.lp".\n', 2, 12),
]


@pytest.mark.parametrize(("text", "line", "column"), [pytest.param(t, li, c, id=n) for n, t, li, c in INCLUDES])
def test_include_is_refused_without_opening_anything(tmp_path, monkeypatch, text, line, column):
    path = tmp_path / "x.lp"
    path.write_text(text)
    findings = check_files([path])
    refused = [d for d in findings if "#include" in d.message]
    assert refused and refused[0].severity == "error", findings
    assert (refused[0].line, refused[0].column) == (line, column)
    assert not [d for d in findings if "hostname" in d.file or "could not be opened" in d.message], findings


NOT_INCLUDES = ['% #include "/etc/hostname".\n', 'text("#include \\"/etc/hostname\\".").\n',
                '%* #include "/etc/hostname". *%\np.\n']


@pytest.mark.parametrize("text", NOT_INCLUDES)
def test_include_in_a_comment_or_string_is_text(tmp_path, text):
    path = tmp_path / "x.lp"
    path.write_text(text)
    assert not [d for d in check_files([path]) if d.severity == "error"]


def test_library_atoms_of_the_wrong_shape_are_a_rule_error(tmp_path):
    """A #const can turn a name the library reads into a number (here the relation type dsr)."""
    path = tmp_path / "x.lp"
    path.write_text("#const dsr = 12.\n")
    with pytest.raises(RuleError, match=r"pre/5 takes \(a name, a name, a number, a number, a name\)"):
        KnowledgeBase.from_files("custom", CORE + [path])
