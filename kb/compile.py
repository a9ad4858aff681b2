"""Partial evaluation of a knowledge base: what does not depend on a request is computed once.

Most of a domain's rules are knowledge that no request changes: the primitive
library, the affordance priors of 300 categories, the learned priors. Parsing and
grounding them again for every event would dominate the cost of a decision. At
load time the rules are split by a dependency analysis over the clingo AST:

* *dynamic* predicates are the inputs (``interface.lp``), the heads of choice rules,
  of program parts other than ``base`` (the look-ahead's ``step(i, h)`` and ``carry(i)``) and of
  rules naming a per-request constant (``REQUEST_CONSTANTS``: ``rollout`` and the constants the
  ablations set), and everything that depends on them;
* every other rule is *static*: the static part is grounded once (it must be
  stratified, so all its atoms are facts) and the facts that dynamic rules use are
  kept as clingo symbols.

The look-ahead's parts ``step(i, h)`` and ``carry(i)`` are unrolled: for each step i their
statements with the parameters replaced by numbers, and every predicate the parts define renamed
per step (``sat(1, ...)`` becomes ``__s1_sat(1, ...)``; step 0 keeps the base name), so that no
step reads a predicate it writes. gringo's dependency analysis goes by predicate name: shared
names across steps make one recursive component whose aggregates it cannot evaluate, so the
steps would be ground one call each; unrolled, the base program and every step are one
stratified program and one ground call (10-15 % less per decision at N=10, H=3). The parts take the
step as the first argument of every atom they define (kb.lint checks it); ``displayed``
gives the written name back. A step is unrolled the first time a decision needs it (``LookAhead``).

A decision then adds the dynamic statements and its steps (as parsed ASTs, never re-parsed), the
static facts through the backend and its own facts as text. Static facts that
dynamic rules only ever join with ``category(O, C)`` on C are added for the chain's
categories alone. The answer is the same as grounding the files as written, which
``python -m clingo`` does (tests check this on every scenario).
"""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import cached_property

import clingo
from clingo import ast

from kb.asp.syntax import Signature, add, constant, names, parse, positive, predicates, show, signature, walk

INPUTS: frozenset[Signature] = frozenset({
    ("event", 2), ("object", 1), ("category", 2), ("score", 2), ("rel", 6),
    ("affordance_given", 3), ("past", 5),
})
#: constants a request may set with -c; rules naming them are dynamic
REQUEST_CONSTANTS: frozenset[str] = frozenset({"rollout", "alpha", "roles", "reasoning"})
_KEY: Signature = ("category", 2)  # static facts joined on category(_, C) are filtered by C
#: the look-ahead's parts as the reasoner grounds them: name -> its parameters' values at step i
PARTS: dict[tuple[str, int], Callable[[int], tuple[int, ...]]] = {
    ("carry", 1): lambda i: (i - 1,),
    ("step", 2): lambda i: (i, i - 1),
}
MAX_STEPS = 10  # the largest horizon (kb.reasoner.Options)
_MANGLED = re.compile(r"^__s[0-9]+_")


def step_name(name: str, step: int) -> str:
    """The predicate ``name`` of the look-ahead's step ``step`` as the unrolled program spells it."""
    return f"__s{step}_{name}" if step > 0 else name


def displayed(text: str) -> str:
    """An atom of the unrolled program as the rule files write it."""
    return _MANGLED.sub("", text)


@dataclass
class _Rule:
    stm: ast.AST
    part: str
    heads: set[Signature]
    body: set[Signature]
    choice: bool

    @cached_property
    def requested(self) -> bool:
        """Whether the rule names a constant each request sets (it is dynamic whatever its body)."""
        text = str(self.stm)  # printed in C++: most rules name none, and walking the tree is slow
        return any(c in text for c in REQUEST_CONSTANTS) and bool(names(self.stm) & REQUEST_CONSTANTS)


def _rules(statements: list[ast.AST]) -> list[_Rule]:
    part, out = "base", []
    for stm in statements:
        if stm.ast_type == ast.ASTType.Program:
            part = stm.name
        elif stm.ast_type == ast.ASTType.Minimize:  # a weak constraint: a body, no head
            out.append(_Rule(stm, part, set(), predicates(stm.body), False))
        elif stm.ast_type == ast.ASTType.Rule:
            body = predicates(stm.body)
            head = stm.head
            choice = head.ast_type in (ast.ASTType.Aggregate, ast.ASTType.HeadAggregate, ast.ASTType.Disjunction)
            if choice:
                body |= predicates(c for n in walk(head) if n.ast_type == ast.ASTType.ConditionalLiteral
                                   for c in n.condition)
            out.append(_Rule(stm, part, predicates(head) if head.ast_type != ast.ASTType.Literal or
                             head.atom.ast_type == ast.ASTType.SymbolicAtom else set(), body, choice))
    return out


def _keyed_position(rules: Iterable[_Rule], predicate: Signature) -> int | None:
    """The argument of ``predicate`` that every dynamic use joins with category(_, C) on C."""
    candidates: set[int] | None = None
    for rule in rules:
        if predicate not in rule.body:
            continue
        top = [b.atom for b in rule.stm.body if positive(b)]
        keys = {str(a.symbol.arguments[1]) for a in top if signature(a.symbol) == _KEY
                and a.symbol.arguments[1].ast_type == ast.ASTType.Variable}
        uses = [a for a in top if signature(a.symbol) == predicate]
        nested = sum(1 for n in walk(rule.stm) if n.ast_type == ast.ASTType.SymbolicAtom
                     and signature(n.symbol) == predicate) - len(uses)
        if nested or not uses:
            return None
        found = {j for a in uses for j, arg in enumerate(a.symbol.arguments)
                 if arg.ast_type == ast.ASTType.Variable and str(arg) in keys}
        candidates = found if candidates is None else candidates & found
    return min(candidates) if candidates else None


@dataclass(frozen=True)
class Compiled:
    """A knowledge base split into what each decision grounds and what was grounded once."""

    statements: tuple[ast.AST, ...]                # dynamic base statements and all directives
    facts: tuple[clingo.Symbol, ...]               # static facts used by dynamic rules
    by_category: dict[str, tuple[clingo.Symbol, ...]]  # category-keyed static facts
    static: tuple[ast.AST, ...] = ()               # the static rules and all directives (for proofs)
    lookahead: LookAhead | None = None             # step(i, h) and carry(i), unrolled on demand

    def unrolled(self, steps: int) -> list[ast.AST]:
        """The statements of the look-ahead's steps 1..``steps``."""
        return [stm for i in range(1, steps + 1) for stm in self.lookahead.step(i)] if self.lookahead else []

    def load_into(self, ctl: clingo.Control, categories: Iterable[str], steps: int = 0) -> None:
        """Add the dynamic rules, the first ``steps`` steps of the look-ahead and the static facts."""
        add(ctl, [*self.statements, *self.unrolled(steps)])
        with ctl.backend() as backend:
            for symbol in self.facts:
                backend.add_rule([backend.add_atom(symbol)])
            for category in set(categories):
                for symbol in self.by_category.get(category, ()):
                    backend.add_rule([backend.add_atom(symbol)])


def compile_program(statements: list[ast.AST]) -> Compiled:
    rules = _rules(statements)
    dynamic = set(INPUTS)
    changed = True
    while changed:
        changed = False
        for r in rules:
            if (r.part != "base" or r.choice or r.body & dynamic or r.requested) \
                    and not r.heads <= dynamic:
                dynamic |= r.heads
                changed = True
    static_ids = {id(r.stm) for r in rules if r.part == "base" and r.heads and not r.heads & dynamic}
    kept = [s for s in statements if id(s) not in static_ids and s.ast_type != ast.ASTType.Comment]
    directives = [s for s in statements if s.ast_type == ast.ASTType.Definition]

    ctl = clingo.Control(["--warn=none"])
    add(ctl, directives + [s for s in statements if id(s) in static_ids])
    ctl.ground([("base", [])])
    dynamic_rules = [r for r in rules if id(r.stm) not in static_ids]
    used = set().union(*(r.body for r in dynamic_rules)) - dynamic
    keyed = {p: j for p in used if (j := _keyed_position(dynamic_rules, p)) is not None}
    facts: list[clingo.Symbol] = []
    by_category: dict[str, list[clingo.Symbol]] = defaultdict(list)
    for atom in ctl.symbolic_atoms:
        sig = (atom.symbol.name, len(atom.symbol.arguments))
        if sig not in used:
            continue
        if not atom.is_fact:
            # not stratified: fall back to grounding everything per decision
            base, lookahead = LookAhead.of(statements)
            return Compiled(tuple(base), (), {}, (), lookahead)
        if sig in keyed:
            by_category[str(atom.symbol.arguments[keyed[sig]])].append(atom.symbol)
        else:
            facts.append(atom.symbol)
    static = tuple(directives + [s for s in statements if id(s) in static_ids])
    base, lookahead = LookAhead.of(kept)
    return Compiled(tuple(base), tuple(facts), {c: tuple(s) for c, s in by_category.items()}, static, lookahead)


# ---- the look-ahead, unrolled ------------------------------------------------------------------


Part = list[tuple[tuple[str, ...], ast.AST]]  # a part's statements, each with its #program's parameters
_PART_STATEMENTS = frozenset({ast.ASTType.Rule, ast.ASTType.Minimize, ast.ASTType.ShowTerm, ast.ASTType.External})


def split_parts(statements: Iterable[ast.AST]) -> tuple[list[ast.AST], dict[tuple[str, int], Part], set[Signature]]:
    """The base statements, the look-ahead's parts by name and arity, and the predicates those
    parts define. Parts the reasoner does not ground (kb check warns of them) are dropped."""
    base: list[ast.AST] = []
    parts: dict[tuple[str, int], Part] = defaultdict(list)
    key: tuple[str, int] | None = None
    params: tuple[str, ...] = ()
    for stm in statements:
        if stm.ast_type == ast.ASTType.Program:
            key = None if stm.name == "base" else (stm.name, len(stm.parameters))
            params = tuple(p.name for p in stm.parameters)
        elif key is None or stm.ast_type not in _PART_STATEMENTS:  # directives hold everywhere
            base.append(stm)
        elif key in PARTS:
            parts[key].append((params, stm))
    defined = {sig for r in _rules([stm for part in parts.values() for _, stm in part]) for sig in r.heads}
    return base, dict(parts), defined


class _Substitute(ast.Transformer):
    """A part's parameters (constants in its text) replaced by their values, as clingo does."""

    def __init__(self, values: dict[str, int]):
        self.values = values

    def _number(self, node: ast.AST) -> ast.AST | None:
        name = constant(node)
        return ast.SymbolicTerm(node.location, clingo.Number(self.values[name])) if name in self.values else None

    def visit_SymbolicTerm(self, node: ast.AST) -> ast.AST:
        number = self._number(node)
        return node if number is None else number

    def visit_Function(self, node: ast.AST) -> ast.AST:
        number = self._number(node)
        return node.update(**self.visit_children(node)) if number is None else number


class _StepNames(ast.Transformer):
    """Atoms of the predicates the parts define get the name of the step their first argument is."""

    def __init__(self, defined: set[Signature]):
        self.defined = defined

    def visit_SymbolicAtom(self, node: ast.AST) -> ast.AST:
        term = node.symbol
        if term.ast_type != ast.ASTType.Function or (term.name, len(term.arguments)) not in self.defined:
            return node
        step = _step_of(term)
        if step is None:
            raise ValueError(f"{term}: an atom the look-ahead defines must take its step first")
        return node.update(symbol=term.update(name=step_name(term.name, step)))


def _step_of(term: ast.AST) -> int | None:
    """The step an atom of the parts stands for: its first argument, a number once substituted."""
    first = term.arguments[0] if term.arguments else None
    if first is None or first.ast_type != ast.ASTType.SymbolicTerm:
        return None
    return first.symbol.number if first.symbol.type == clingo.SymbolType.Number else None


@dataclass(frozen=True)
class LookAhead:
    """The look-ahead's parts, unrolled one step at a time on first use: rewriting a step's
    statements costs about 27 ms, so steps no request has asked for are never made."""

    parts: dict[tuple[str, int], Part]
    defined: set[Signature]
    shown: list[Signature]  # what the base program shows of the parts' predicates
    built: dict[int, tuple[ast.AST, ...]] = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, statements: Iterable[ast.AST]) -> tuple[list[ast.AST], LookAhead | None]:
        """The base statements, and the look-ahead of the parts among ``statements`` (None without)."""
        base, parts, defined = split_parts(statements)
        if not parts:
            return base, None
        shown = sorted({(s.name, s.arity) for s in base if s.ast_type == ast.ASTType.ShowSignature} & defined)
        return base, cls(parts, defined, shown)

    def step(self, i: int) -> tuple[ast.AST, ...]:
        """Step i (1..MAX_STEPS): carry(i - 1) and step(i, i - 1) with their parameters as numbers
        and the parts' predicates named for their step, and ``#show`` terms for the shown ones."""
        if not 1 <= i <= MAX_STEPS:
            raise ValueError(f"look-ahead step {i} is not in 1..{MAX_STEPS}")
        if i not in self.built:
            rename = _StepNames(self.defined)
            out: list[ast.AST] = []
            for key, part in sorted(self.parts.items()):
                for params, stm in part:
                    out.append(rename.visit(_Substitute(dict(zip(params, PARTS[key](i), strict=True))).visit(stm)))
            out.extend(parse(" ".join(show(name, arity, step_name(name, i)) for name, arity in self.shown)))
            self.built[i] = tuple(out)
        return self.built[i]
