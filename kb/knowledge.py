"""Loading and checking the rule files of a domain: the core rules plus the domain's overlay.

A knowledge base is ``<root>/rules/*.lp`` followed by ``<root>/domains/<domain>/*.lp``,
each folder in name order. Files are checked once, when loaded:

* parse errors are reported as ``file:line:column``;
* ``#script`` blocks are refused (they would run arbitrary code inside the service), and so is
  ``#include`` (clingo would open any file the server can read, before any check of ours);
* what grounding rejects (unsafe variables) is reported as ``file:line:column`` too;
* a relation value a rule names that the vocabulary does not know is a warning;
* each primitive needs 1..10 pre-conditions and at most 10 post-conditions (the
  integer unit of decide.lp is exact for up to 10), and a three-argument
  primitive's conditions must connect its arguments.
"""

from __future__ import annotations

import re
from collections import defaultdict
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import clingo
from clingo import ast

from kb.compile import Compiled, compile_program, split_parts
from kb.errors import Diagnostic, RuleError, UnknownDomain
from kb.explain.explainer import Proofs
from kb.vocabulary import RELATION_VALUES, value_to_asp

DEFAULT_ROOT = Path(__file__).resolve().parent
MAX_CONDITIONS = 10

_MESSAGE = re.compile(r"^(?P<file>.*?):(?P<line>\d+):(?P<col>\d+)(?:-[\d:]+)?: (?P<sev>\w+): (?P<msg>.*)$", re.S)
_VALUE_SLOTS = {("pre", 5): (1, 4), ("post", 5): (1, 4), ("rel", 6): (1, 4),
                ("obs", 6): (1, 4), ("holds", 6): (1, 4), ("val", 6): (1, 4)}
_ASP_VALUES = {ty: {value_to_asp(v) for v in values} for ty, values in RELATION_VALUES.items()}


def available_domains(root: Path = DEFAULT_ROOT) -> list[str]:
    domains = root / "domains"
    return sorted(p.name for p in domains.iterdir() if p.is_dir() and any(p.glob("*.lp"))) if domains.is_dir() else []


def domain_files(domain: str, root: Path = DEFAULT_ROOT) -> list[Path]:
    """The rule files of ``domain`` in load order; raises :class:`UnknownDomain`."""
    available = available_domains(root)
    if domain not in available:
        raise UnknownDomain(domain, available)
    return sorted((root / "rules").glob("*.lp")) + sorted((root / "domains" / domain).glob("*.lp"))


# ---- the rule checker ---------------------------------------------------------------


def _children(node: ast.AST):
    for key in node.child_keys:
        child = getattr(node, key)
        if isinstance(child, ast.AST):
            yield child
        elif child is not None and not isinstance(child, str):
            yield from (c for c in child if isinstance(c, ast.AST))


def _walk(node: ast.AST):
    yield node
    for child in _children(node):
        yield from _walk(child)


def _constants(node: ast.AST) -> list[tuple[str, ast.AST]]:
    """The plain constants a term may stand for (pools expanded)."""
    if node.ast_type == ast.ASTType.Pool:
        return [c for arg in node.arguments for c in _constants(arg)]
    if node.ast_type == ast.ASTType.SymbolicTerm and node.symbol.type == clingo.SymbolType.Function \
            and not node.symbol.arguments:
        return [(node.symbol.name, node)]
    if node.ast_type == ast.ASTType.Function and not node.arguments and not node.external:
        return [(node.name, node)]
    return []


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
    for node in _walk(stm):
        if node.ast_type != ast.ASTType.Function or (node.name, len(node.arguments)) not in _VALUE_SLOTS:
            continue
        type_slot, value_slot = _VALUE_SLOTS[(node.name, len(node.arguments))]
        for rel_type, _ in _constants(node.arguments[type_slot]):
            known = _ASP_VALUES.get(rel_type)
            if known is None:
                continue
            for value, where in _constants(node.arguments[value_slot]):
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


def _located(messages: list[str], fallback: str) -> list[Diagnostic]:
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
            for node in _walk(stm):
                if node.ast_type != ast.ASTType.SymbolicAtom or node.symbol.ast_type != ast.ASTType.Function:
                    continue
                term = node.symbol
                if (term.name, len(term.arguments)) not in defined:
                    continue
                first = [name for name, _ in _constants(term.arguments[0])] if term.arguments else []
                if len(first) != 1 or first[0] not in params:
                    findings.append(_at(term, f"{term.name}/{len(term.arguments)} is defined in the look-ahead's "
                                              f"parts, so each of its atoms there must take the step, one of the "
                                              f"parameters {', '.join(params)}, as its first argument"))
    return findings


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
        messages: list[str] = []
        try:
            ast.parse_files([str(path)], check,
                            logger=lambda _code, msg, out=messages: out.append(msg), message_limit=50)
        except RuntimeError:
            if not messages:
                raise
        findings.extend(_located(messages, str(path)))
    if not any(d.severity == "error" for d in findings):
        findings.extend(_step_findings(statements))
    return findings


# ---- the library a domain defines ------------------------------------------------------

Condition = tuple[str, int, int, str]  # (type, slot i, slot j, value)


@dataclass(frozen=True)
class Library:
    """What the rule files of a domain define, read back from clingo (no instance facts)."""

    signatures: dict[str, tuple[str, ...]]
    pre: dict[str, tuple[Condition, ...]]
    post: dict[str, tuple[Condition, ...]]
    cues: dict[str, tuple[tuple[int, str], ...]]
    priors: dict[tuple[str, str], int]
    category_affordances: dict[str, dict[str, int]]
    category_roles: dict[str, frozenset[str]]
    constants: dict[str, int | str] = field(default_factory=dict)
    templates: dict[str, str] = field(default_factory=dict)  # primitive (or `default`) -> text

    def problems(self) -> list[str]:
        out = []
        for name, slots in self.signatures.items():
            pre, post = self.pre.get(name, ()), self.post.get(name, ())
            if not pre or len(pre) > MAX_CONDITIONS or len(post) > MAX_CONDITIONS:
                out.append(f"primitive {name} has {len(pre)} pre- and {len(post)} post-conditions; "
                           f"1..{MAX_CONDITIONS} pre- and at most {MAX_CONDITIONS} post-conditions are supported")
            pairs = {frozenset((i, j)) for _, i, j, _ in pre + post}
            if len(slots) == 3 and sum(p <= {1, 2, 3} and len(p) == 2 for p in pairs) < 2:
                out.append(f"primitive {name}: its conditions must relate at least two pairs of its three "
                           f"arguments, or it is never instantiated")
        return out


_CONSTANTS = ("tau_feas", "gamma", "alpha", "effect_conf", "sigma_unit")
#: what the library's atoms hold, argument by argument (names are constants or strings)
_SHAPES = {("signature", 3): (str, str, str), ("signature", 4): (str, str, str, str),
           ("pre", 5): (str, str, int, int, str), ("post", 5): (str, str, int, int, str), ("cue", 3): (str, int, str),
           ("affords_category", 3): (str, str, int), ("role_category", 2): (str, str), ("prior", 3): (str, str, int),
           ("template", 2): (str, str)}


def read_library(paths: list[Path]) -> Library:
    """Ground the base program once and read what it defines; what grounding rejects (an unsafe
    variable, say) raises RuleError located in the file."""
    messages: list[str] = []
    ctl = clingo.Control(["--warn=none"], logger=lambda _code, msg: messages.append(msg), message_limit=50)
    probe = " ".join(f"const_value(\"{c}\", {c})." for c in _CONSTANTS)
    try:
        for path in paths:
            ctl.load(str(path))
        ctl.add("base", [], probe)
        ctl.ground([("base", [])])
    except RuntimeError as exc:
        raise RuleError(_located(messages, str(paths[-1])) or [Diagnostic(str(paths[-1]), 0, 0, str(exc))]) from exc

    wrong: list[str] = []

    def atoms(name: str, arity: int):
        shape = _SHAPES.get((name, arity))
        for atom in ctl.symbolic_atoms.by_signature(name, arity):
            if atom.is_fact:
                values = [_py(a) for a in atom.symbol.arguments]
                if shape is None or all(isinstance(v, t) for v, t in zip(values, shape)):
                    yield values
                else:  # e.g. a #const that turned a relation type into a number
                    wrong.append(f"{atom.symbol}: {name}/{arity} takes "
                                 f"({', '.join('a number' if t is int else 'a name' for t in shape)})")

    signatures = {a[0]: tuple(a[1:]) for arity in (3, 4) for a in atoms("signature", arity)}
    conditions: dict[str, dict[str, list[Condition]]] = {"pre": defaultdict(list), "post": defaultdict(list)}
    for kind in conditions:
        for p, ty, i, j, v in atoms(kind, 5):
            conditions[kind][p].append((ty, i, j, v))
    cues: dict[str, list[tuple[int, str]]] = defaultdict(list)
    for p, i, f in atoms("cue", 3):
        cues[p].append((i, f))
    affordances: dict[str, dict[str, int]] = defaultdict(dict)
    for c, f, w in atoms("affords_category", 3):
        affordances[c][f] = max(w, affordances[c].get(f, 0))
    roles: dict[str, set[str]] = defaultdict(set)
    for c, r in atoms("role_category", 2):
        roles[c].add(r)
    library = Library(
        signatures=signatures,
        pre={p: tuple(sorted(c)) for p, c in conditions["pre"].items()},
        post={p: tuple(sorted(c)) for p, c in conditions["post"].items()},
        cues={p: tuple(sorted(c)) for p, c in cues.items()},
        priors={(a, b): w for a, b, w in atoms("prior", 3)},
        category_affordances=dict(affordances),
        category_roles={c: frozenset(r) for c, r in roles.items()},
        constants={name: value for name, value in atoms("const_value", 2)},
        templates={p: text for p, text in atoms("template", 2)},
    )
    if wrong:
        raise RuleError([Diagnostic(str(paths[-1]), 0, 0, w) for w in wrong[:20]])
    return library


def _py(symbol: clingo.Symbol):
    if symbol.type == clingo.SymbolType.Number:
        return symbol.number
    if symbol.type == clingo.SymbolType.String:
        return symbol.string
    return str(symbol)


# ---- a loaded knowledge base ----------------------------------------------------------


@dataclass(frozen=True)
class KnowledgeBase:
    """The checked rule files of one domain, read and partially evaluated once for every decision."""

    domain: str
    files: tuple[Path, ...]
    warnings: tuple[Diagnostic, ...]

    @classmethod
    def load(cls, domain: str, root: Path = DEFAULT_ROOT) -> KnowledgeBase:
        return cls.from_files(domain, domain_files(domain, root))

    @classmethod
    def from_files(cls, domain: str, files: list[Path]) -> KnowledgeBase:
        """Check ``files`` (core rules first, the domain's last) and load them; raises RuleError."""
        findings = check_files(files)
        if any(d.severity == "error" for d in findings):
            raise RuleError(findings)
        kb = cls(domain, tuple(files), tuple(findings))
        problems = kb.library.problems()
        if problems:
            raise RuleError([Diagnostic(str(files[-1].parent), 0, 0, p) for p in problems] + findings)
        return kb

    @cached_property
    def library(self) -> Library:
        return read_library(list(self.files))

    @cached_property
    def proofs(self) -> Proofs:
        """The rewriting that explanations ground (made on the first explained decision)."""
        return Proofs.of(self.compiled)

    @cached_property
    def compiled(self) -> Compiled:
        statements: list[ast.AST] = []
        ast.parse_files([str(p) for p in self.files], statements.append)
        return compile_program(statements)
