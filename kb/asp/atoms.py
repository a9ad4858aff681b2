"""The atoms of a decision's answer, read into typed records in one place.

Every predicate the reasoner and the explanation read off a solved answer is a record
below, registered in ``TABLE`` with the arity the rules give it (kb/rules/interface.lp).
``read`` checks each atom's arity against the table, so a predicate whose arity changes in
the rules fails here, naming it, instead of as an index error deep in the decoding.
Records keep clingo symbols where the reader compares or orders them as the solver does
(an instance's argument tuple, the atom itself for tie-breaks), and numbers and names
where it computes with them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar, Literal, Self, TypeVar

import clingo

from kb.compile import step_name
from kb.errors import SolveError

Symbol = clingo.Symbol

#: predicate name -> (arity, the record an atom of it becomes)
TABLE: dict[str, tuple[int, Callable[[Symbol], Atom]]] = {}


class Atom:
    """A record read from the atoms of one predicate: ``NAME/ARITY``, set by ``_atom``."""

    NAME: ClassVar[str]
    ARITY: ClassVar[int]

    @classmethod
    def of(cls, s: Symbol) -> Self:
        raise NotImplementedError


A = TypeVar("A", bound=Atom)


def _atom(name: str, arity: int) -> Callable[[type[A]], type[A]]:
    """Register a record as the reading of ``name/arity``."""
    def register(cls: type[A]) -> type[A]:
        cls.NAME, cls.ARITY = name, arity
        TABLE[name] = (arity, cls.of)
        return cls
    return register


@dataclass(frozen=True)
class Relation:
    """type(subject, object) = value, as the solver spells them."""

    type: Symbol
    subject: Symbol
    object: Symbol
    value: Symbol


@_atom("candidate", 4)
@dataclass(frozen=True)
class Candidate(Atom):
    """candidate(P, Args, X, Y): X = 2 sigma, Y = alpha A_u, both in units."""

    atom: Symbol
    primitive: Symbol
    args: Symbol
    sigma2: int
    cue: int

    @classmethod
    def of(cls, s: Symbol) -> Candidate:
        p, args, x, y = s.arguments
        return cls(s, p, args, x.number, y.number)

    @property
    def objective(self) -> int:
        """What decide.lp maximises for `current`: 2 sigma + 2 alpha A_u (twice the score)."""
        return self.sigma2 + 2 * self.cue

    @property
    def instance(self) -> tuple[Symbol, Symbol]:
        return self.primitive, self.args


@_atom("rank", 3)
@dataclass(frozen=True)
class Rank(Atom):
    """rank(P, Args, M): the margin `current` ranks candidate P(Args) by (decide.lp), in units."""

    primitive: Symbol
    args: Symbol
    margin: int

    @classmethod
    def of(cls, s: Symbol) -> Rank:
        p, args, m = s.arguments
        return cls(p, args, m.number)

    @property
    def instance(self) -> tuple[Symbol, Symbol]:
        return self.primitive, self.args


@_atom("current", 2)
@dataclass(frozen=True)
class Current(Atom):
    primitive: Symbol
    args: Symbol

    @classmethod
    def of(cls, s: Symbol) -> Current:
        return cls(*s.arguments)

    @property
    def instance(self) -> tuple[Symbol, Symbol]:
        return self.primitive, self.args


@_atom("choose", 3)
@dataclass(frozen=True)
class Choose(Atom):
    """choose(T, P, Args): the instance chosen at look-ahead step T (step 1 is `next`)."""

    atom: Symbol
    step: int
    primitive: Symbol
    args: Symbol

    @classmethod
    def of(cls, s: Symbol) -> Choose:
        t, p, args = s.arguments
        return cls(s, t.number, p, args)


@_atom("evidence", 7)
@dataclass(frozen=True)
class Evidence(Atom):
    """evidence(T, Ph, Ty, A, B, V, W): a satisfied condition behind the decision of step T
    (0: `current`), of phase Ph (pre/post), with confidence W in permille."""

    step: int
    phase: Literal["pre", "post"]
    relation: Relation
    permille: int

    @classmethod
    def of(cls, s: Symbol) -> Evidence:
        t, ph, ty, a, b, v, w = s.arguments
        phase: Literal["pre", "post"] = "pre" if ph.name == "pre" else "post"
        return cls(t.number, phase, Relation(ty, a, b, v), w.number)


@_atom("gain", 3)
@dataclass(frozen=True)
class Gain(Atom):
    """gain(T, Part, X): step T's score, part by part (sigma, prior, affordance; next: a learned next
    model's score), in units."""

    step: int
    part: str
    units: int

    @classmethod
    def of(cls, s: Symbol) -> Gain:
        t, part, x = s.arguments
        return cls(t.number, part.name, x.number)


@_atom("next_ranked", 5)
@dataclass(frozen=True)
class NextRanked(Atom):
    """next_ranked(T, P, Args, X, N): a candidate of `next` (step T = 1, greedy look-ahead) scoring X
    units, with N conditions (lookahead.lp ranks by X, then N, then the instance's term order)."""

    step: int
    primitive: Symbol
    args: Symbol
    units: int
    conditions: int

    @classmethod
    def of(cls, s: Symbol) -> NextRanked:
        t, p, args, x, n = s.arguments
        return cls(t.number, p, args, x.number, n.number)

    @property
    def instance(self) -> tuple[Symbol, Symbol]:
        return self.primitive, self.args

    @property
    def order(self) -> tuple[int, int, Symbol]:
        """The sort key of the look-ahead's ranking (best first): score, specificity, term order.
        (The term of a tuple compares as clingo compares it, so #min's choice among exact ties sorts first.)"""
        return -self.units, -self.conditions, clingo.Function("", [self.primitive, self.args])


@_atom("effect", 5)
@dataclass(frozen=True)
class Effect(Atom):
    """effect(T, Ty, A, B, V): a relation the instance of step T sets."""

    step: int
    relation: Relation

    @classmethod
    def of(cls, s: Symbol) -> Effect:
        t, *relation = s.arguments
        return cls(t.number, Relation(*relation))


@_atom("role", 2)
@dataclass(frozen=True)
class Role(Atom):
    object: Symbol
    role: str

    @classmethod
    def of(cls, s: Symbol) -> Role:
        o, r = s.arguments
        return cls(o, r.name)


@_atom(step_name("score", 1), 4)
@dataclass(frozen=True)
class NextScore(Atom):
    """score(P, Args, T, X) of step 1, as the unrolled program names it: X in units."""

    units: int

    @classmethod
    def of(cls, s: Symbol) -> NextScore:
        return cls(s.arguments[3].number)


@_atom("unit", 7)
@dataclass(frozen=True)
class Unit(Atom):
    """unit(P, Ph, Ty, I, J, V, U): the units condition Ty(slot I, slot J) = V of phase Ph of
    primitive P is worth per permille of confidence (its share of the phase's weight)."""

    primitive: Symbol
    phase: str
    type: Symbol
    i: int
    j: int
    value: Symbol
    units: int

    @classmethod
    def of(cls, s: Symbol) -> Unit:
        p, ph, ty, i, j, v, u = s.arguments
        return cls(p, ph.name, ty, i.number, j.number, v, u.number)


@dataclass(frozen=True)
class Condition(Atom):
    """pre_of / post_of(P, Args, Ty, A, B, V): a condition of a phase of an instance."""

    atom: Symbol
    primitive: Symbol
    args: Symbol
    relation: Relation
    phase: ClassVar[str]

    @classmethod
    def of(cls, s: Symbol) -> Condition:
        p, args, *relation = s.arguments
        return cls(s, p, args, Relation(*relation))


@_atom("pre_of", 6)
class PreOf(Condition):
    phase: ClassVar[str] = "pre"


@_atom("post_of", 6)
class PostOf(Condition):
    phase: ClassVar[str] = "post"


@dataclass(frozen=True)
class Met(Atom):
    """A condition an instance met, weighted (w in permille): transition/8 for `current`
    (pre-conditions at k-1, post-conditions at k), sat/8 of step 1 for `next`."""

    primitive: Symbol
    args: Symbol
    phase: str
    relation: Relation
    weight: int

    @property
    def instance(self) -> tuple[Symbol, Symbol]:
        return self.primitive, self.args


@_atom("transition", 8)
class Transition(Met):
    @classmethod
    def of(cls, s: Symbol) -> Transition:
        p, args, ph, ty, a, b, v, w = s.arguments
        return cls(p, args, ph.name, Relation(ty, a, b, v), w.number)


@_atom(step_name("sat", 1), 8)
class NextSat(Met):
    @classmethod
    def of(cls, s: Symbol) -> NextSat:
        _, p, args, ty, a, b, v, w = s.arguments
        return cls(p, args, "pre", Relation(ty, a, b, v), w.number)


def read(record: type[A], symbols: Mapping[str, Sequence[Symbol]] | Sequence[Symbol]) -> list[A]:
    """The atoms of ``record``'s predicate among ``symbols`` (grouped by name, or a flat list),
    as records, in the solver's order; an atom of another arity fails loudly."""
    name = record.NAME
    arity = record.ARITY
    atoms = symbols.get(name, ()) if isinstance(symbols, Mapping) else [s for s in symbols if s.name == name]
    out: list[A] = []
    for s in atoms:
        if len(s.arguments) != arity:
            raise SolveError(f"the answer has {name}/{len(s.arguments)} where the reader expects {name}/{arity} "
                             "(kb/asp/atoms.py): a rule changed the predicate's arity")
        out.append(record.of(s))
    return out
