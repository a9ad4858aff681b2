"""Supports and proof trees: what the rewritten rules of kb.explain.proof reported, cut into trees.

Each atom is given the level of its well-founded support (inputs and facts 0; a rule
instance one more than its highest positive child), and each atom is expanded by a support
of least level, so no atom supports itself and the tree is finite. It is bounded further:
nodes below ``MAX_DEPTH`` and beyond ``MAX_NODES`` are marked ``"cut": true``, and an atom
met a second time is marked ``"shared": true`` (its support is where it was first met).
"""

from __future__ import annotations

import heapq
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import clingo

from kb.asp.syntax import Signature
from kb.compile import displayed
from kb.explain.proof import COUNTED, FIRED, WEAK, ProofProgram, Source

_EMPTY = clingo.Tuple_([])
MAX_DEPTH = 12
MAX_NODES = 250


class Support(NamedTuple):  # (a tuple: hundreds are made per explanation)
    rule: Source
    children: tuple[clingo.Symbol, ...]
    absent: tuple[clingo.Symbol, ...]


@dataclass
class Supports:
    """Every rule instance that fired for an atom on the way down from the goals."""

    of: dict[clingo.Symbol, list[Support]]
    weak: list[tuple[Source, int, int, tuple[clingo.Symbol, ...]]]
    model: list[clingo.Symbol]  # the answer set, as reproduced

    @classmethod
    def read(cls, atoms: Sequence[clingo.Symbol], sources: list[Source], keep: set[Signature]) -> Supports:
        # each attribute of a Symbol is a C call: compare interned handles where that will do
        none = key(_EMPTY)
        counted: dict[tuple[int, int, int], list[clingo.Symbol]] = defaultdict(list)
        fired, weak, kept = [], [], []
        names = {name for name, _ in keep}
        for a in atoms:
            name = a.name
            if name == FIRED:
                fired.append(a.arguments)
            elif name == COUNTED:  # the atoms of one aggregate element, as a list (A, (B, ()))
                rid, head, bound, cells = a.arguments
                found = counted[(rid.number, key(head), key(bound))]
                while key(cells) != none:
                    child, cells = cells.arguments
                    found.append(child)
            elif name == WEAK:
                rid, w, p, terms = a.arguments
                weak.append((sources[rid.number], w.number, p.number, tuple(terms.arguments)))
            elif name in names:
                kept.append(a)
        aggregating = {key[0] for key in counted}  # only their instances have counted children
        of: dict[clingo.Symbol, list[Support]] = defaultdict(list)
        for rid, head, bound, _, positive, negative in fired:
            r = rid.number
            children = tuple(positive.arguments) if key(positive) != none else ()
            if r in aggregating:
                extra = counted.get((r, key(head), key(bound)), ())
                children = tuple({key(c): c for c in children + tuple(extra)}.values())
            neg = tuple(negative.arguments) if key(negative) != none else ()
            of[head].append(Support(sources[r], children, neg))
        return cls(dict(of), weak, kept)

    def levels(self, known: Mapping[int, int]) -> dict[int, int]:
        """The well-founded level of every supported atom: the least fixpoint, as in the reduct.

        Knuth's generalisation of Dijkstra's algorithm: a rule instance is worth one more than
        its highest positive child, an atom the least of its instances. ``known`` gives the
        levels of the atoms these supports do not derive (inputs 0, static atoms theirs).
        Keyed by ``key(atom)``: clingo interns symbols, so equal atoms share one 64-bit handle,
        and an int hashes without the two C calls a Symbol's hash and equality make.
        """
        flat = [(key(head), tuple(key(c) for c in s.children)) for head, supports in self.of.items()
                for s in supports]
        derives = {head for head, _ in flat}
        level: dict[int, int] = {}
        waiting: dict[int, list[int]] = defaultdict(list)
        missing: list[int] = []
        highest: list[int] = []
        heap: list[tuple[int, int]] = []
        for j, (_, children) in enumerate(flat):
            derived = {c for c in children if c in derives}
            missing.append(len(derived))
            highest.append(max((known.get(c, 0) for c in children if c not in derives), default=0))
            for c in derived:
                waiting[c].append(j)
            if not derived:
                heapq.heappush(heap, (1 + highest[j], j))
        while heap:
            value, j = heapq.heappop(heap)
            head = flat[j][0]
            if head in level:
                continue
            level[head] = value
            for i in waiting.get(head, ()):
                highest[i] = max(highest[i], value)
                missing[i] -= 1
                if missing[i] == 0 and flat[i][0] not in level:
                    heapq.heappush(heap, (1 + highest[i], i))
        return level


def key(atom: clingo.Symbol) -> int:
    """The interned handle of a symbol: equal for equal symbols (see Supports.levels)."""
    handle: int = atom._rep
    return handle


def collect(program: ProofProgram, ctl: clingo.Control, chosen: Iterable[clingo.Symbol],
            goals: Iterable[clingo.Symbol], keep: Iterable[Signature] = ()) -> Supports:
    """The rule instances that fire below ``goals`` in the answer that ``chosen`` fixes.

    ``ctl`` holds the decided program, ``chosen`` the true atoms of its choice rules in the
    optimal answer. With them fixed by assumptions, the one answer of the program with part
    ``explain`` (the rewriting) added is the decided answer plus the instances it satisfies.
    """
    program.add_to(ctl, goals, keep)
    return Supports.read(reproduce(program, ctl, chosen), program.sources, set(keep))


def reproduce(program: ProofProgram, ctl: clingo.Control, chosen: Iterable[clingo.Symbol]) -> Sequence[clingo.Symbol]:
    """The shown atoms of the decided answer of ``ctl``, solved again with ``chosen`` assumed."""
    true = set(chosen)
    assumptions = [(a.symbol, a.symbol in true) for sig in program.choices
                   for a in ctl.symbolic_atoms.by_signature(*sig)]
    solve = ctl.configuration.solve
    assert isinstance(solve, clingo.Configuration)
    solve.opt_mode = "ignore"
    found: list[Sequence[clingo.Symbol]] = []
    result = ctl.solve(assumptions=assumptions, on_model=lambda m: found.append(m.symbols(shown=True)))
    if not result.satisfiable or not found:
        raise RuntimeError("the decided answer set could not be reproduced to explain it")
    return found[-1]


@dataclass
class TreeBuilder:
    """Cuts a bounded, well-founded tree out of the supports."""

    supports: Mapping[clingo.Symbol, list[Support]]
    level: Mapping[int, int]  # by key(atom)
    leaf: Callable[[clingo.Symbol], dict[str, Any] | None]  # an input atom -> what the request said
    #: supports of the atoms no request changes (kb.explain.explainer.Proofs.static): looked up second,
    #: not merged into ``supports``, since merging two Symbol-keyed dicts compares keys in Python
    static: Mapping[clingo.Symbol, list[Support]] = field(default_factory=dict)
    max_depth: int = MAX_DEPTH
    max_nodes: int = MAX_NODES
    seen: set[clingo.Symbol] = field(default_factory=set)
    nodes: int = 0

    def best(self, atom: clingo.Symbol) -> Support | None:
        # inputs (in no support) are level 0; a child of lower level than its parent is well-founded
        level = self.level.get
        mine = level(key(atom), 0)
        known: Iterable[Support] = self.supports.get(atom) or self.static.get(atom) or ()
        options = [s for s in known if all(level(key(c), 0) < mine for c in s.children)]
        return min(options, key=lambda s: (max((level(key(c), 0) for c in s.children), default=0),
                                           s.rule.file, s.rule.line), default=None)

    def node(self, atom: clingo.Symbol, depth: int = 0) -> dict[str, Any]:
        self.nodes += 1
        out: dict[str, Any] = {"atom": displayed(str(atom))}
        given = self.leaf(atom)
        if given is not None:
            out["input"] = given
            return out
        support = self.best(atom)
        if support is None:
            out["rule"] = None  # no rule derived it: a fact of the answer the tree cannot see into
            return out
        out["rule"], out["text"] = support.rule.where, support.rule.text
        if atom in self.seen and (support.children or support.absent):
            out["shared"] = True
            return out
        self.seen.add(atom)
        if depth >= self.max_depth or self.nodes >= self.max_nodes:
            if support.children or support.absent:
                out["cut"] = True
            return out
        kids = [self.node(c, depth + 1) for c in support.children]  # in the order of the rule's body
        kids += [{"atom": "not " + displayed(str(a)).replace('"_"', "_"), "negative": True} for a in support.absent]
        self.nodes += len(support.absent)
        if kids:
            out["children"] = kids
        return out


def tree_size(node: dict[str, Any]) -> int:
    return 1 + sum(tree_size(c) for c in node.get("children", ()))


def tree_depth(node: dict[str, Any]) -> int:
    return 1 + max((tree_depth(c) for c in node.get("children", ())), default=0)
