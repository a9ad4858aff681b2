"""The explanation of a decision (CONTRACT section 3 `explanation`; paper, section 3.6).

    explanation = {
      "proof":      tree of `current` (its atom, the rule that derived it, the body atoms
                    that made that rule instance fire, down to the request's facts),
      "proof_next": the same for `next` (step 1 of the look-ahead),
      "weak_constraints": the weak-constraint instances that hold in the answer, weights,
      "margin":     score of the decided instance minus the runner-up's (current, next),
      "trace":      the saliency-guided trace T(u*) (kb.explain.trace), "events": w_k,
      "primitive_saliency": omega_u of the chosen instance and its alternatives,
      "idle":       for an idle `current`: the closest instance and what it lacked,
      "text":       the template verbalisation (kb.explain.verbalise),
    }

Trees are cut from the rule instances that fired (kb.explain.proof); their leaves are the
input facts, which carry the event index and the confidences exactly as the request
gave them. Explaining does not change the decision: it adds a part to the decided
Control and reproduces the same answer with its choices fixed.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import clingo

from kb.asp import atoms
from kb.asp.atoms import read
from kb.asp.syntax import add
from kb.compile import Compiled, step_name
from kb.decision import EventDecision, EventWeight, Explanation, Limits, Margin, WeakConstraint
from kb.explain.proof import ProofProgram
from kb.explain.supports import MAX_DEPTH, MAX_NODES, Support, Supports, TreeBuilder, collect
from kb.explain.trace import TAU_SAL, Relations, entries, event_saliency, primitive_saliency
from kb.explain.verbalise import decision_text, idle_text
from kb.schema import EventChain, SymbolTable
from kb.vocabulary import IDLE, SSR_CONVERSE, SYMMETRIC_TYPES, value_from_asp, value_to_asp

#: what the proofs explain: `current`, and `next` (step 1's choice, named apart: kb.compile)
ROOTS = frozenset({("current", 2), (step_name("choose", 1), 3)})


@dataclass(frozen=True)
class Proofs:
    """What explaining needs of one knowledge base, prepared once: the rewriting of its
    dynamic rules (per number of look-ahead steps, made on first use), and the supports of the
    atoms its static part derived at load time."""

    compiled: Compiled
    static: Mapping[clingo.Symbol, list[Support]]
    static_levels: Mapping[int, int]  # by kb.explain.supports.key
    programs: dict[int, ProofProgram] = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, compiled: Compiled) -> Proofs:
        if not compiled.static:
            return cls(compiled, {}, {})
        ctl = clingo.Control(["--warn=none"])
        add(ctl, compiled.static)
        ctl.ground([("base", [])])
        goals = [*compiled.facts, *(s for group in compiled.by_category.values() for s in group)]
        supports = collect(ProofProgram.of(compiled.static), ctl, (), goals)
        return cls(compiled, supports.of, supports.levels({}))

    def program(self, steps: int) -> ProofProgram:
        """The rewriting of a decision with ``steps`` look-ahead steps: the rules a proof of the
        roots can reach, and every weak constraint (steps after the first weigh in joint mode)."""
        if steps not in self.programs:
            statements = [*self.compiled.statements, *self.compiled.unrolled(steps)]
            self.programs[steps] = ProofProgram.of(statements, roots=ROOTS)
        return self.programs[steps]

    def supports(self, ctl: clingo.Control, program: ProofProgram, chosen: Iterable[clingo.Symbol],
                 goals: dict[str, clingo.Symbol]) -> Supports:
        """The rule instances behind ``goals`` in the decided answer of ``ctl`` (kb.explain.proof)."""
        keep = KEEP if len(goals) == 2 else KEEP + KEEP_IDLE
        return collect(program, ctl, chosen, goals.values(), keep)


#: atoms of the answer the explanation reads besides the proofs: the scores of step 1 (for the
#: margin of `next`), and where `current` or `next` is idle, the units and the matched and
#: unmatched conditions (of `current`, and of step 1)
KEEP = tuple((r.NAME, r.ARITY) for r in (atoms.NextScore,))
KEEP_IDLE = tuple((r.NAME, r.ARITY) for r in (atoms.Unit, atoms.Transition, atoms.NextSat, atoms.PreOf, atoms.PostOf))


class InputFacts:
    """Reads the request's facts back from the atoms the solver saw: a proof's leaves carry
    the event index and the confidences exactly as the request gave them (not permille)."""

    def __init__(self, relations: Relations, table: SymbolTable, k: int):
        self.relations, self.table, self.k = relations, table, k
        self.objects = {o.id: o for o in relations.chain.objects}

    def __call__(self, atom: clingo.Symbol) -> dict[str, Any] | None:
        name = atom.name
        if name not in _INPUTS:
            return None
        args = atom.arguments
        if name == "event":
            return {"k": args[1].number}
        if name != "rel":
            return self._object(name, args)
        state, ty, a, b, v, _ = args
        at = self.k + state.number
        subject, other = self.table.to_id[str(a)], self.table.to_id[str(b)]
        rel = self.relations.given(at, ty.name, subject, other)
        if rel is not None and value_to_asp(rel.value) == v.name:
            return {"k": at, "type": rel.type, "subject": subject, "object": other, "value": rel.value,
                    "confidence": rel.confidence}
        return {"k": at, "type": ty.name, "subject": subject, "object": other,
                "value": value_from_asp(v.name, ty.name), "confidence": None}

    def _object(self, name: str, args: Sequence[clingo.Symbol]) -> dict[str, Any]:
        obj = self.objects[self.table.to_id[str(args[0])]]
        if name == "object":
            return {"object": obj.id}
        if name == "category":
            return {"object": obj.id, "category": obj.category}
        if name == "score":
            return {"object": obj.id, "score": obj.score}
        given = obj.affordances or {}  # affordance_given
        return {"object": obj.id, "affordance": args[1].name, "confidence": given.get(args[1].name)}


_INPUTS = frozenset({"rel", "object", "category", "score", "event", "affordance_given"})


def _observed(relations: Relations, at: int, ty: str, a: str, b: str) -> tuple[str, float | None]:
    """What event ``at`` says of ty(a, b): as given, else from the other order (an SSR's converse)."""
    if (rel := relations.given(at, ty, a, b)) is not None:
        return rel.value, rel.confidence
    if (rel := relations.given(at, ty, b, a)) is not None:
        return (rel.value if ty in SYMMETRIC_TYPES else SSR_CONVERSE.get(rel.value, rel.value)), rel.confidence
    return "UNK", None


class _Explainer:
    def __init__(self, proofs: Proofs, supports: Supports, relations: Relations, table: SymbolTable, k: int,
                 unit: int):
        self.relations, self.table, self.k, self.unit = relations, table, k, unit
        self.leaves = InputFacts(relations, table, k)
        self.supports, self.static = supports.of, proofs.static
        self.level = {**proofs.static_levels, **supports.levels(proofs.static_levels)}  # int keys: cheap
        self.model = supports.model

    def tree(self, goal: clingo.Symbol | None) -> dict[str, Any] | None:
        if goal is None:
            return None
        return TreeBuilder(self.supports, self.level, self.leaves, static=self.static).node(goal)

    def ids(self, args: clingo.Symbol) -> list[str]:
        return [self.table.to_id[str(a)] for a in args.arguments]

    def closest(self, step: int, tau: Callable[[str], float]) -> dict[str, Any] | None:
        """The instance nearest to feasibility, and its unmet conditions (for an idle decision).

        step 0 is `current` (pre-conditions at k-1, post-conditions at k, sigma their mean);
        step 1 is `next` (pre-conditions at k).
        """
        # unit(P, Ph, Ty, I, J, V, U): a condition's worth, found for a met relation by its slots
        units = {(u.primitive, u.phase, u.type, u.i, u.j, u.value): u.units for u in read(atoms.Unit, self.model)}

        def unit(m: atoms.Met) -> int:
            slot = {str(o): n for n, o in enumerate(m.args.arguments, start=1)}
            r = m.relation
            return units.get((m.primitive, m.phase, r.type, slot.get(str(r.subject), 0), slot.get(str(r.object), 0),
                              r.value), 0)

        wanted: dict[tuple[clingo.Symbol, clingo.Symbol], list[atoms.Condition]] = {}
        for c in [*read(atoms.PreOf, self.model), *(read(atoms.PostOf, self.model) if step == 0 else [])]:
            wanted.setdefault((c.primitive, c.args), []).append(c)
        met: dict[tuple[clingo.Symbol, clingo.Symbol], set[tuple[str, atoms.Relation]]] = {}
        total: dict[tuple[clingo.Symbol, clingo.Symbol], int] = {}
        if step not in (0, 1):
            raise ValueError(f"the closest instance is found for current (0) and next (1), not step {step}")
        for m in read(atoms.Transition if step == 0 else atoms.NextSat, self.model):
            met.setdefault(m.instance, set()).add((m.phase, m.relation))
            total[m.instance] = total.get(m.instance, 0) + m.weight * unit(m)
        if not wanted:
            return None
        halves = 2 if step == 0 else 1
        key = min(wanted, key=lambda key: (-total.get(key, 0), str(key)))  # ties: the first by name
        p, args = key
        conditions = []
        for c in sorted(wanted[key], key=lambda c: str(c.atom)):
            r = c.relation
            at = self.k - 1 if c.phase == "pre" and step == 0 and self.k > 0 else self.k
            subject, obj = self.table.to_id[str(r.subject)], self.table.to_id[str(r.object)]
            observed, confidence = _observed(self.relations, at, r.type.name, subject, obj)
            conditions.append({"phase": c.phase, "k": at, "type": r.type.name, "subject": subject, "object": obj,
                               "value": value_from_asp(r.value.name, r.type.name), "observed": observed,
                               "confidence": confidence, "met": (c.phase, r) in met.get(key, set())})
        sigma = round(total.get(key, 0) / halves / self.unit, 4)
        # unmet conditions first, then the met ones from the least confident up
        conditions.sort(key=lambda c: (c["met"], c["confidence"] or 0.0))
        return {"primitive": p.name, "args": self.ids(args), "sigma": sigma, "tau": tau(p.name),
                "short": round(max(0.0, tau(p.name) - sigma), 4),
                "conditions": conditions}


def explain(proofs: Proofs, supports: Supports, decision: EventDecision, goals: Mapping[str, clingo.Symbol | None],
            chain: EventChain, table: SymbolTable, k: int, library: Any) -> Explanation:
    """The explanation of one decided event (see the module doc)."""
    unit = int(library.constants["sigma_unit"]) * 1000

    def tau(primitive: str) -> float:  # the primitive's own threshold where the library gives one
        return int(library.threshold(primitive)) / 1000

    relations = Relations(chain)
    ex = _Explainer(proofs, supports, relations, table, k, unit)
    cur, nxt = decision.current, decision.next
    trace = entries(relations, k, cur.evidence or [], "current") + entries(relations, k, nxt.evidence or [], "next")
    idle = ex.closest(0, tau) if cur.primitive == IDLE else None
    margin: dict[str, float | None] = {"current": None, "next": None}
    if cur.primitive != IDLE:
        runner = max((a.score for a in decision.alternatives), default=None)
        margin["current"] = None if runner is None else round(cur.score - runner, 4)
    next_scores = sorted((s.units for s in read(atoms.NextScore, supports.model)), reverse=True)
    if nxt.primitive != IDLE and len(next_scores) > 1:
        margin["next"] = round((next_scores[0] - next_scores[1]) / unit, 4)
    signatures = library.signatures
    text = decision_text(decision, trace, library.templates, signatures,
                         idle_text(k, idle["tau"] if idle else tau(IDLE), idle, library.templates, signatures)
                         if cur.primitive == IDLE else None)
    return Explanation(
        text=text,
        proof=ex.tree(goals.get("current")),
        proof_next=ex.tree(goals.get("next")),
        weak_constraints=[WeakConstraint(rule=source.where, text=source.text, weight=w, priority=p,
                                         terms=[str(t) for t in terms])
                          for source, w, p, terms in sorted(supports.weak, key=lambda x: (-x[2], x[0].line))],
        margin=Margin(**margin),
        trace=trace,
        events=[EventWeight(**e) for e in event_saliency(trace)],
        primitive_saliency=primitive_saliency(cur, decision.alternatives) if cur.primitive != IDLE else [],
        idle=idle,
        limits=Limits(tau_sal=TAU_SAL, max_depth=MAX_DEPTH, max_nodes=MAX_NODES),
    )
