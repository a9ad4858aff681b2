"""The rule checker: what ``esec-lam kb check`` reports and a knowledge base refuses to load with.

Files are checked once, when loaded:

* parse errors are reported as ``file:line:column``;
* ``#script`` blocks are refused (they would run arbitrary code inside the service), and so is
  ``#include`` (clingo would open any file the server can read while it parses, before any check);
* what grounding rejects (an unsafe variable) is reported as ``file:line:column`` too
  (kb.knowledge.read_library, with :func:`located`);
* a relation value a rule names that the vocabulary does not know is a warning;
* the look-ahead's parts take the step as the first argument of every atom they define;
* each primitive needs 1..10 pre-conditions and at most 10 post-conditions (the
  integer unit of decide.lp is exact for up to 10), and a three-argument
  primitive's conditions must connect its arguments (:func:`library_problems`).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import clingo
from clingo import ast

from kb.asp.syntax import constants, walk
from kb.compile import split_parts
from kb.errors import Diagnostic
from kb.vocabulary import RELATION_VALUES, value_to_asp

if TYPE_CHECKING:
    from kb.knowledge import Library

MAX_CONDITIONS = 10

_MESSAGE = re.compile(r"^(?P<file>.*?):(?P<line>\d+):(?P<col>\d+)(?:-[\d:]+)?: (?P<sev>\w+): (?P<msg>.*)$", re.S)
#: the predicates whose arguments name a relation's type and value: (name, arity) -> their positions
_VALUE_SLOTS = {("pre", 5): (1, 4), ("post", 5): (1, 4), ("pre", 6): (1, 4), ("post", 6): (1, 4), ("rel", 6): (1, 4),
                ("holds", 6): (1, 4)}
_ASP_VALUES = {ty: {value_to_asp(v) for v in values} for ty, values in RELATION_VALUES.items()}


def _at(node: ast.AST, message: str, severity: str = "error") -> Diagnostic:
    begin = node.location.begin
    return Diagnostic(begin.filename, begin.line, begin.column, message, severity)


def _statement_findings(stm: ast.AST) -> list[Diagnostic]:
    if stm.ast_type == ast.ASTType.Script:
        return [_at(stm, "#script blocks are refused: they would run arbitrary code in the service")]
    if stm.ast_type == ast.ASTType.Program and stm.name not in ("base", "step", "carry"):
        return [_at(stm, f"only the parts base, step(i, h) and carry(i) are grounded; statements under "
                         f"#program {stm.name} are ignored", "warning")]
    findings = []
    for node in walk(stm):
        if node.ast_type != ast.ASTType.Function or (node.name, len(node.arguments)) not in _VALUE_SLOTS:
            continue
        type_slot, value_slot = _VALUE_SLOTS[(node.name, len(node.arguments))]
        for rel_type, _ in constants(node.arguments[type_slot]):
            known = _ASP_VALUES.get(rel_type)
            if known is None:
                continue
            for value, where in constants(node.arguments[value_slot]):
                if value not in known:
                    findings.append(_at(where, f"unknown {rel_type} value {value!r} in {node.name}/"
                                               f"{len(node.arguments)}; known: {', '.join(sorted(known))}",
                                        "warning"))
    return findings


def _characters(path: Path) -> list[Diagnostic]:
    """Rule files are UTF-8 text whose code is ASCII (non-ASCII only in % comments): clingo
    quotes offending text in its messages byte by byte, and a message that cuts a multi-byte
    character in two aborts the whole process in clingo's Python logger."""
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        return [Diagnostic(str(path), 0, 0, f"not UTF-8 text ({exc.reason} at byte {exc.start})")]
    except OSError as exc:
        return [Diagnostic(str(path), 0, 0, f"cannot read: {exc.strerror}")]
    for number, line in enumerate(text.splitlines(), start=1):
        code = line.split("%", 1)[0]
        for column, char in enumerate(code, start=1):
            if not (char.isascii() and (char.isprintable() or char == "\t")):
                return [Diagnostic(str(path), number, column,
                                   f"character {char!r} outside a comment (rule code is ASCII)")]
    return _includes(str(path), text)


_INCLUDE_TOKENS = re.compile(r'%\*.*?\*%|%[^\n]*|"(?:\\.|[^"\\])*"|#include\b', re.S)


def _includes(name: str, text: str) -> list[Diagnostic]:
    """``#include`` directives outside comments and strings. clingo resolves them while it
    parses, so they are found in the text, before clingo sees it."""
    found = []
    for m in _INCLUDE_TOKENS.finditer(text):
        if m.group() == "#include":
            line = text.count("\n", 0, m.start()) + 1
            column = m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1
            found.append(Diagnostic(name, line, column, "#include is refused: it would read other files of the "
                                                        "server; send every rule file itself"))
    return found


def located(messages: list[str], fallback: str) -> list[Diagnostic]:
    """clingo's messages as diagnostics (``file:line:column[-end]: severity: message``)."""
    findings = []
    for msg in messages:
        m = _MESSAGE.match(msg.strip())
        if m:
            findings.append(Diagnostic(m["file"], int(m["line"]), int(m["col"]), " ".join(m["msg"].split()),
                                       "error" if m["sev"] == "error" else "warning"))
        else:
            findings.append(Diagnostic(fallback, 0, 0, " ".join(msg.split())))
    return findings


def _step_findings(statements: list[ast.AST]) -> list[Diagnostic]:
    """The look-ahead is unrolled step by step (kb.compile): in its parts, every atom of a predicate
    the parts define must take the step, a parameter of the part, as its first argument."""
    _, parts, defined = split_parts(statements)
    findings = []
    for part in parts.values():
        for params, stm in part:
            for node in walk(stm):
                if node.ast_type != ast.ASTType.SymbolicAtom or node.symbol.ast_type != ast.ASTType.Function:
                    continue
                term = node.symbol
                if (term.name, len(term.arguments)) not in defined:
                    continue
                first = [name for name, _ in constants(term.arguments[0])] if term.arguments else []
                if len(first) != 1 or first[0] not in params:
                    findings.append(_at(term, f"{term.name}/{len(term.arguments)} is defined in the look-ahead's "
                                              f"parts, so each of its atoms there must take the step, one of the "
                                              f"parameters {', '.join(params)}, as its first argument"))
    return findings


def _parse_messages(path: Path, check: Callable[[ast.AST], None]) -> list[str]:
    """Parse one file statement by statement into ``check``; clingo's messages on it."""
    messages: list[str] = []

    def log(_code: clingo.MessageCode, message: str) -> None:
        messages.append(message)

    try:
        ast.parse_files([str(path)], check, logger=log, message_limit=50)
    except RuntimeError:
        if not messages:
            raise
    return messages


def check_files(paths: list[Path]) -> list[Diagnostic]:
    """Parse and check rule files; returns every finding (errors and warnings)."""
    findings: list[Diagnostic] = []
    statements: list[ast.AST] = []

    def check(stm: ast.AST) -> None:
        statements.append(stm)
        findings.extend(_statement_findings(stm))

    for path in paths:
        bad = _characters(path)
        if bad:
            findings.extend(bad)
            continue
        findings.extend(located(_parse_messages(path, check), str(path)))
    if not any(d.severity == "error" for d in findings):
        findings.extend(_step_findings(statements))
    return findings


def library_problems(library: Library) -> list[str]:
    """What the reasoner cannot decide with in the primitives a domain defines."""
    out = []
    for name, slots in library.signatures.items():
        pre, post = library.pre.get(name, ()), library.post.get(name, ())
        if name in library.learned:  # a linear score (decide.lp): any number of conditions, one pair binds
            if not pre + post:
                out.append(f"learned primitive {name} has no condition of positive weight; it is never instantiated")
            continue
        if not pre or len(pre) > MAX_CONDITIONS or len(post) > MAX_CONDITIONS:
            out.append(f"primitive {name} has {len(pre)} pre- and {len(post)} post-conditions; "
                       f"1..{MAX_CONDITIONS} pre- and at most {MAX_CONDITIONS} post-conditions are supported")
        pairs = {frozenset((i, j)) for _, i, j, _ in pre + post}
        if len(slots) == 3 and sum(p <= {1, 2, 3} and len(p) == 2 for p in pairs) < 2:
            out.append(f"primitive {name}: its conditions must relate at least two pairs of its three "
                       f"arguments, or it is never instantiated")
    return out
