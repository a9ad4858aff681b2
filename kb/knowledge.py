"""Loading the rule files of a domain: the core rules plus the domain's overlay.

A knowledge base is ``<root>/rules/*.lp`` followed by ``<root>/domains/<domain>/*.lp``,
each folder in name order. They are checked once, when loaded (kb.lint), then read back
(``Library``) and partially evaluated (kb.compile).

A domain may also ship learned libraries, ``<root>/domains/<domain>/learned/*.lp`` (written by
`esec-lam kb learn`), each saying with ``learned_for/1`` the manipulator categories of the
demonstrations it was learned from. A chain with such a manipulator is decided by the domain's
files plus that file (``KnowledgeBase.for_chain``); every other chain by the domain's files: a
library learned from a robot gripper's demonstrations is no account of a human hand. Plain clingo
gives the same answer with the same files: ``python -m clingo kb/rules/*.lp kb/domains/D/*.lp
kb/domains/D/learned/F.lp facts.lp`` for a chain of F's manipulators.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import clingo

from kb.asp.syntax import parse_files
from kb.compile import Compiled, compile_program
from kb.contents import ByContents
from kb.errors import Diagnostic, RuleError, UnknownDomain
from kb.explain.explainer import Proofs
from kb.lint import check_files, library_problems, located
from kb.schema import EventChain, category_constant

DEFAULT_ROOT = Path(__file__).resolve().parent


def available_domains(root: Path = DEFAULT_ROOT) -> list[str]:
    domains = root / "domains"
    # dotted folders are a service's staging and backup copies, never domains
    return sorted(p.name for p in domains.iterdir()
                  if p.is_dir() and not p.name.startswith(".") and any(p.glob("*.lp"))) if domains.is_dir() else []


def domain_files(domain: str, root: Path = DEFAULT_ROOT) -> list[Path]:
    """The rule files of ``domain`` in load order; raises :class:`UnknownDomain`."""
    available = available_domains(root)
    if domain not in available:
        raise UnknownDomain(domain, available)
    return sorted((root / "rules").glob("*.lp")) + sorted((root / "domains" / domain).glob("*.lp"))


def learned_files(domain: str, root: Path = DEFAULT_ROOT) -> list[Path]:
    """The learned libraries ``domain`` ships (module doc), in name order; raises :class:`UnknownDomain`."""
    domain_files(domain, root)
    return sorted((root / "domains" / domain / "learned").glob("*.lp"))


# ---- the library a domain defines ------------------------------------------------------

Condition = tuple[str, int, int, str]  # (type, slot i, slot j, value)


@dataclass(frozen=True)
class Library:
    """What the rule files of a domain define, read back from clingo (no instance facts)."""

    signatures: dict[str, tuple[str, ...]]
    pre: dict[str, tuple[Condition, ...]]
    post: dict[str, tuple[Condition, ...]]
    cues: dict[str, tuple[tuple[int, str], ...]]
    priors: dict[tuple[str, str], int]           # psi/3: permille, or 1000 ln psi where log_priors
    category_affordances: dict[str, dict[str, int]]
    category_roles: dict[str, frozenset[str]]
    fixtures: frozenset[str] = frozenset()  # categories of surfaces that are context, never patients
    constants: dict[str, int | str] = field(default_factory=dict)
    templates: dict[str, str] = field(default_factory=dict)  # primitive (or `default`) -> text
    #: (primitive, phase, condition) -> weight, permille (1000 for every hand-written condition)
    weights: dict[tuple[str, str, Condition], int] = field(default_factory=dict)
    thresholds: dict[str, int] = field(default_factory=dict)  # primitive -> tau, permille
    learned: frozenset[str] = frozenset()                     # primitives a learned file defines
    scales: dict[str, int] = field(default_factory=dict)      # primitive -> its margin's divisor (library.lp)
    log_priors: bool = False                                  # a learned file's priors: 1000 ln psi
    #: the manipulator categories a learned file was learned for (learned_for/1)
    learned_for: frozenset[str] = frozenset()
    #: whether a learned primitive weighs history conditions (recalling/0): the decisions read past/5
    recalls_history: bool = False

    def threshold(self, primitive: str) -> int:
        return self.thresholds.get(primitive, int(self.constants.get("tau_feas", 600)))


_CONSTANTS = ("tau_feas", "gamma", "alpha", "effect_conf", "sigma_unit")
#: what the library's atoms hold, argument by argument (names are constants or strings)
_SHAPES = {("signature", 3): (str, str, str), ("signature", 4): (str, str, str, str),
           ("pre", 5): (str, str, int, int, str), ("post", 5): (str, str, int, int, str), ("cue", 3): (str, int, str),
           ("affords_category", 3): (str, str, int), ("role_category", 2): (str, str), ("prior", 3): (str, str, int),
           ("template", 2): (str, str),
           # the library in effect (kb/rules/library.lp), read in place of the hand-written facts
           ("slot", 3): (str, int, str), ("cond", 6): (str, str, str, int, int, str), ("psi", 3): (str, str, int),
           ("weight", 7): (str, str, str, int, int, str, int), ("threshold", 2): (str, int), ("scale", 2): (str, int),
           ("learned", 1): (str,), ("fixture_category", 1): (str,), ("learned_for", 1): (str,)}


def read_library(paths: list[Path]) -> Library:
    """Ground the base program once and read what it defines. What grounding rejects (an unsafe
    variable) and atoms of another shape than the reader expects (a ``#const`` that turned a
    relation type into a number) raise RuleError."""
    messages: list[str] = []
    ctl = clingo.Control(["--warn=none"], logger=lambda _code, msg: messages.append(msg), message_limit=50)
    probe = " ".join(f"const_value(\"{c}\", {c})." for c in _CONSTANTS)
    try:
        for path in paths:
            ctl.load(str(path))
        ctl.add("base", [], probe)
        ctl.ground([("base", [])])
    except RuntimeError as exc:
        raise RuleError(located(messages, str(paths[-1])) or [Diagnostic(str(paths[-1]), 0, 0, str(exc))]) from exc
    wrong: list[str] = []

    def atoms(name: str, arity: int) -> Iterator[list[Any]]:  # the values of the facts name/arity
        shape = _SHAPES.get((name, arity))
        for atom in ctl.symbolic_atoms.by_signature(name, arity):
            if atom.is_fact:
                values = [_py(a) for a in atom.symbol.arguments]
                if shape is None or all(isinstance(v, t) for v, t in zip(values, shape)):
                    yield values
                else:
                    wrong.append(f"{atom.symbol}: {name}/{arity} takes "
                                 f"({', '.join('a number' if t is int else 'a name' for t in shape)})")

    for name in ("pre", "post"):  # what an expert wrote, checked as written (cond/6 follows from it)
        for _ in atoms(name, 5):
            pass
    # the library in effect (kb/rules/library.lp): hand-written unless a learned file redefines it
    slots: dict[str, dict[int, str]] = defaultdict(dict)
    for p, i, r in atoms("slot", 3):
        slots[p][i] = r
    signatures = {p: tuple(s[i] for i in sorted(s)) for p, s in slots.items()}
    conditions: dict[str, dict[str, list[Condition]]] = {"pre": defaultdict(list), "post": defaultdict(list)}
    for p, ph, ty, i, j, v in atoms("cond", 6):
        conditions[ph][p].append((ty, i, j, v))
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
        priors={(a, b): w for a, b, w in atoms("psi", 3)},
        log_priors=any(a.is_fact for a in ctl.symbolic_atoms.by_signature("learned_priors", 0)),
        category_affordances=dict(affordances),
        category_roles={c: frozenset(r) for c, r in roles.items()},
        fixtures=frozenset(c for (c,) in atoms("fixture_category", 1)),
        constants={name: value for name, value in atoms("const_value", 2)},
        templates={p: text for p, text in atoms("template", 2)},
        weights={(p, ph, (ty, i, j, v)): w for p, ph, ty, i, j, v, w in atoms("weight", 7)},
        thresholds={p: t for p, t in atoms("threshold", 2)},
        learned=frozenset(p for (p,) in atoms("learned", 1)),
        scales={p: d for p, d in atoms("scale", 2)},
        learned_for=frozenset(c for (c,) in atoms("learned_for", 1)),
        recalls_history=any(a.is_fact for a in ctl.symbolic_atoms.by_signature("recalling", 0)),
    )
    if wrong:
        raise RuleError([Diagnostic(str(paths[-1]), 0, 0, w) for w in wrong[:20]])
    return library


def _py(symbol: clingo.Symbol) -> int | str:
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
    #: the knowledge bases of the domain's learned libraries: ``files`` plus one learned file each
    learned_libraries: tuple[KnowledgeBase, ...] = ()

    @classmethod
    def load(cls, domain: str, root: Path = DEFAULT_ROOT) -> KnowledgeBase:
        """The domain as installed: its files, and the learned libraries it ships (module doc)."""
        return cls.from_files(domain, domain_files(domain, root), learned_files(domain, root))

    @classmethod
    def from_files(cls, domain: str, files: list[Path], learned: list[Path] | tuple[Path, ...] = ()) -> KnowledgeBase:
        """Check ``files`` (core rules first, the domain's last) and load them, with each of ``learned``
        on top of them as a learned library for the chains of its manipulators (module doc); raises
        RuleError."""
        findings = list(_checked(files))
        if any(d.severity == "error" for d in findings):
            raise RuleError(findings)
        variants = tuple(cls.from_files(domain, [*files, path]) for path in learned)
        for path, variant in zip(learned, variants):
            if not variant.library.learned_for:
                raise RuleError([Diagnostic(str(path), 0, 0, "a learned library a domain ships must say which "
                                            "manipulator categories it was learned for (learned_for/1)")])
        kb = cls(domain, tuple(files), tuple(findings), variants)
        problems = library_problems(kb.library)
        if problems:
            raise RuleError([Diagnostic(str(files[-1].parent), 0, 0, p) for p in problems] + findings)
        return kb

    def for_chain(self, chain: EventChain) -> KnowledgeBase:
        """The knowledge base that decides ``chain``: the first learned library learned for a category
        of its objects, else this one."""
        categories = {category_constant(o.category) for o in chain.objects}
        return next((kb for kb in self.learned_libraries if kb.library.learned_for & categories), self)

    @cached_property
    def library(self) -> Library:
        return _library(self.files)

    @cached_property
    def proofs(self) -> Proofs:
        """The rewriting that explanations ground (made on the first explained decision)."""
        return _proofs(self.files)

    @cached_property
    def compiled(self) -> Compiled:
        return _compiled(self.files)


# what the files alone decide, once per process for the same contents (kb.contents)
_checked: ByContents[tuple[Diagnostic, ...]] = ByContents(lambda files: tuple(check_files(files)))
_library: ByContents[Library] = ByContents(read_library)
_compiled: ByContents[Compiled] = ByContents(lambda files: compile_program(parse_files(files)))
_proofs: ByContents[Proofs] = ByContents(lambda files: Proofs.of(_compiled(files)))
