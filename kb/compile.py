"""Partial evaluation of a knowledge base: what does not depend on a request is computed once.

Most of a domain's rules are knowledge that no request changes: the primitive
library, the affordance priors of 300 categories, the learned priors. Parsing and
grounding them again for every event would dominate the cost of a decision. At
load time the rules are split by a dependency analysis over the clingo AST:

* *dynamic* predicates are the inputs (``interface.lp``), the heads of choice rules,
  of program parts other than ``base`` (``step(i)``) and of rules naming a per-request
  constant (``rollout`` and the ablation switches), and everything that depends on them;
* every other rule is *static*: the static part is grounded once (it must be
  stratified, so all its atoms are facts) and the facts that dynamic rules use are
  kept as clingo symbols.

A decision then adds the dynamic statements (as parsed ASTs, never re-parsed), the
static facts through the backend and its own facts as text. Static facts that
dynamic rules only ever join with ``category(O, C)`` on C are added for the chain's
categories alone. The answer is the same as grounding the files as written, which
``python -m clingo`` does (tests check this on every scenario).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass

import clingo
from clingo import ast

Signature = tuple[str, int]

INPUTS: frozenset[Signature] = frozenset({
    ("event", 2), ("object", 1), ("category", 2), ("score", 2), ("rel", 6),
    ("affordance_given", 3),
})
#: constants a request may set with -c; rules naming them are dynamic
REQUEST_CONSTANTS: frozenset[str] = frozenset({"rollout", "alpha", "roles", "reasoning"})
_KEY: Signature = ("category", 2)  # static facts joined on category(_, C) are filtered by C


def _walk(node: ast.AST):
    yield node
    for key in node.child_keys:
        child = getattr(node, key)
        children = [child] if isinstance(child, ast.AST) else (
            [] if child is None or isinstance(child, str) else [c for c in child if isinstance(c, ast.AST)])
        for c in children:
            yield from _walk(c)


def _signature(atom: ast.AST) -> Signature | None:
    term = atom.symbol
    if term.ast_type == ast.ASTType.Function:
        return term.name, len(term.arguments)
    if term.ast_type == ast.ASTType.SymbolicTerm and term.symbol.type == clingo.SymbolType.Function:
        return term.symbol.name, len(term.symbol.arguments)
    return None


def _atoms(node: ast.AST | None) -> set[Signature]:
    if node is None:
        return set()
    return {s for n in _walk(node) if n.ast_type == ast.ASTType.SymbolicAtom and (s := _signature(n))}


def _names(node: ast.AST) -> set[str]:
    """The plain constants a statement names (where a #const may stand)."""
    out = set()
    for n in _walk(node):
        if n.ast_type == ast.ASTType.Function and not n.arguments:
            out.add(n.name)
        elif n.ast_type == ast.ASTType.SymbolicTerm and n.symbol.type == clingo.SymbolType.Function:
            out.add(n.symbol.name)
    return out


@dataclass
class _Rule:
    stm: ast.AST
    part: str
    heads: set[Signature]
    body: set[Signature]
    choice: bool


def _rules(statements: list[ast.AST]) -> list[_Rule]:
    part, out = "base", []
    for stm in statements:
        if stm.ast_type == ast.ASTType.Program:
            part = stm.name
        elif stm.ast_type == ast.ASTType.Minimize:  # a weak constraint: a body, no head
            out.append(_Rule(stm, part, set(), set().union(*(_atoms(b) for b in stm.body)), False))
        elif stm.ast_type == ast.ASTType.Rule:
            body = set().union(*(_atoms(b) for b in stm.body)) if stm.body else set()
            head = stm.head
            choice = head.ast_type in (ast.ASTType.Aggregate, ast.ASTType.HeadAggregate, ast.ASTType.Disjunction)
            if choice:
                body |= {s for n in _walk(head) if n.ast_type == ast.ASTType.ConditionalLiteral
                         for c in n.condition for s in _atoms(c)}
            out.append(_Rule(stm, part, _atoms(head) if head.ast_type != ast.ASTType.Literal or
                             head.atom.ast_type == ast.ASTType.SymbolicAtom else set(), body, choice))
    return out


def _keyed_position(rules: Iterable[_Rule], predicate: Signature) -> int | None:
    """The argument of ``predicate`` that every dynamic use joins with category(_, C) on C."""
    candidates: set[int] | None = None
    for rule in rules:
        if predicate not in rule.body:
            continue
        top = [b.atom for b in rule.stm.body if b.ast_type == ast.ASTType.Literal
               and b.sign == ast.Sign.NoSign and b.atom.ast_type == ast.ASTType.SymbolicAtom]
        keys = {str(a.symbol.arguments[1]) for a in top if _signature(a) == _KEY
                and a.symbol.arguments[1].ast_type == ast.ASTType.Variable}
        uses = [a for a in top if _signature(a) == predicate]
        nested = sum(1 for n in _walk(rule.stm) if n.ast_type == ast.ASTType.SymbolicAtom
                     and _signature(n) == predicate) - len(uses)
        if nested or not uses:
            return None
        found = {j for a in uses for j, arg in enumerate(a.symbol.arguments)
                 if arg.ast_type == ast.ASTType.Variable and str(arg) in keys}
        candidates = found if candidates is None else candidates & found
    return min(candidates) if candidates else None


@dataclass(frozen=True)
class Compiled:
    """A knowledge base split into what each decision grounds and what was grounded once."""

    statements: tuple[ast.AST, ...]                # dynamic statements and all directives
    facts: tuple[clingo.Symbol, ...]               # static facts used by dynamic rules
    by_category: dict[str, tuple[clingo.Symbol, ...]]  # category-keyed static facts
    static: tuple[ast.AST, ...] = ()               # the static rules and all directives (for proofs)

    def load_into(self, ctl: clingo.Control, categories: Iterable[str]) -> None:
        with ast.ProgramBuilder(ctl) as builder:
            for stm in self.statements:
                builder.add(stm)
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
            if (r.part != "base" or r.choice or r.body & dynamic or _names(r.stm) & REQUEST_CONSTANTS) \
                    and not r.heads <= dynamic:
                dynamic |= r.heads
                changed = True
    static_ids = {id(r.stm) for r in rules if r.part == "base" and r.heads and not r.heads & dynamic}
    kept = [s for s in statements if id(s) not in static_ids and s.ast_type != ast.ASTType.Comment]
    directives = [s for s in statements if s.ast_type == ast.ASTType.Definition]

    ctl = clingo.Control(["--warn=none"])
    with ast.ProgramBuilder(ctl) as builder:
        for stm in directives + [s for s in statements if id(s) in static_ids]:
            builder.add(stm)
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
            return Compiled(tuple(statements), (), {}, ())
        if sig in keyed:
            by_category[str(atom.symbol.arguments[keyed[sig]])].append(atom.symbol)
        else:
            facts.append(atom.symbol)
    static = tuple(directives + [s for s in statements if id(s) in static_ids])
    return Compiled(tuple(kept), tuple(facts), {c: tuple(s) for c, s in by_category.items()}, static)
