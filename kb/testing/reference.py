"""A numpy reference implementation of the decision, independent of the solver.

It recomputes what kb/rules/decide.lp and lookahead.lp decide, with the same integer
arithmetic, but by brute force: every binding of every primitive to objects that fit
its slots (no relevance filtering), sigma as one vectorised gather over a state
table, argmax by sorting, and the greedy rollout by applying post-conditions to a
copy of the state. Roles come from the knowledge base's answer (they are rules, not
arithmetic); affordances from the library's category priors and the chain.

Tests compare it with the reasoner on every scenario; it is also the baseline of
``benchmarks/kb_latency.py``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from kb.facts import permille
from kb.knowledge import Condition, Library
from kb.schema import EventChain, SymbolTable, category_constant
from kb.scoring import DEFAULT_SCORING, credit
from kb.vocabulary import ASP_VALUES, IDLE, RELATION_TYPES, SSR_CONVERSE, value_to_asp

_CONVERSE = {"ssr": SSR_CONVERSE}


@dataclass(frozen=True)
class Choice:
    primitive: str
    args: tuple[str, ...]  # solver constants
    units: int             # the objective, in units of sigma_unit * 1000
    specificity: int       # |Pre| + |Post|, which breaks exact ties


class State:
    """Relation values of one state as parallel arrays, indexed by (type, a, b)."""

    def __init__(self, index: dict[tuple[str, str, str], int], value: np.ndarray, weight: np.ndarray):
        self.index, self.value, self.weight = index, value, weight

    @classmethod
    def observed(cls, chain: EventChain, k: int, table: SymbolTable, codes: dict[str, int],
                 index: dict[tuple[str, str, str], int], scoring: str = DEFAULT_SCORING) -> State:
        """The observed state of event ``k``, its confidences as ``scoring`` scores them (kb.scoring)."""
        value = np.full(len(index), -1, dtype=np.int64)
        weight = np.zeros(len(index), dtype=np.int64)
        given = {(r.type, r.subject, r.object) for r in chain.events[k].relations}
        seen = [r for r in chain.events[k].relations if permille(r.confidence) > 0 and r.value != "UNK"]
        for r, w in zip(seen, credit([permille(r.confidence) for r in seen], scoring)):
            v = value_to_asp(r.value)
            a, b = table.to_asp[r.subject], table.to_asp[r.object]
            value[index[(r.type, a, b)]], weight[index[(r.type, a, b)]] = codes[v], w
            if r.type != "ssr" or (r.type, r.object, r.subject) not in given:
                converse = _CONVERSE.get(r.type, {}).get(v, v)
                value[index[(r.type, b, a)]], weight[index[(r.type, b, a)]] = codes[converse], w
        return cls(index, value, weight)

    def copy(self) -> State:
        return State(self.index, self.value.copy(), self.weight.copy())


class ReferenceDecision:
    """The decision of one event, by brute force over all bindings."""

    def __init__(self, library: Library, chain: EventChain, roles: dict[str, set[str]],
                 scoring: str = DEFAULT_SCORING):
        self.lib, self.scoring = library, scoring
        self.table = SymbolTable.of(chain)
        self.chain = chain
        c = library.constants
        self.scale, self.tau, self.gamma, self.alpha, self.effect = (
            int(c["sigma_unit"]), int(c["tau_feas"]), int(c["gamma"]), int(c["alpha"]), int(c["effect_conf"]))
        objects = [self.table.to_asp[o.id] for o in chain.objects]
        # one integer code per relation value: the vocabulary's and any a domain's rules name
        named = {v for conds in (*library.pre.values(), *library.post.values()) for *_, v in conds}
        self.codes = {v: i for i, v in enumerate(sorted(ASP_VALUES | named))}
        self.index = {(ty, a, b): i for i, (ty, a, b) in enumerate(
            (ty, a, b) for ty in RELATION_TYPES for a in objects for b in objects if a != b)}

        category = {self.table.to_asp[o.id]: category_constant(o.category) for o in chain.objects}

        def fits(o: str, slot: str) -> bool:  # the slot kinds of kb/rules/roles.lp
            patient = "manipulator" not in roles.get(o, set()) and category[o] not in library.fixtures
            if slot == "target":
                return patient and "support" not in library.category_roles.get(category[o], frozenset())
            return patient if slot == "patient" else slot in roles.get(o, set())

        self.instances: list[tuple[str, tuple[str, ...]]] = [
            (p, args) for p, slots in sorted(library.signatures.items())
            for args in itertools.permutations(objects, len(slots))
            if all(fits(o, s) for o, s in zip(args, slots))]
        self.pre = self._conditions(library.pre)
        self.post = self._conditions(library.post)
        self.affordance = np.array([self._affordance_units(p, args) for p, args in self.instances], dtype=np.int64)

    def _conditions(self, table: dict[str, tuple[Condition, ...]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(state index, required value code, unit) per instance and condition; index -1 pads."""
        width = max(len(c) for c in table.values())
        idx = np.full((len(self.instances), width), -1, dtype=np.int64)
        req = np.full((len(self.instances), width), -2, dtype=np.int64)
        unit = np.zeros(len(self.instances), dtype=np.int64)
        for i, (p, args) in enumerate(self.instances):
            conds = table.get(p, ())
            unit[i] = self.scale // len(conds) if conds else 0
            for c, (ty, a, b, v) in enumerate(conds):
                idx[i, c] = self.index[(ty, args[a - 1], args[b - 1])]
                req[i, c] = self.codes[v]
        return idx, req, unit

    def _affordance_units(self, p: str, args: tuple[str, ...]) -> int:
        cues = self.lib.cues.get(p, ())
        total = 0
        for slot, feature in cues:
            obj = self.chain.object(self.table.to_id[args[slot - 1]])
            given = obj.affordances or {}
            if feature in given:
                w = permille(given[feature])
            else:
                w = self.lib.category_affordances.get(category_constant(obj.category), {}).get(feature, 0)
            total += self.alpha * w // 1000 * self.scale // len(cues)
        return total

    @staticmethod
    def _satisfied(conds: tuple[np.ndarray, np.ndarray, np.ndarray], state: State) -> np.ndarray:
        idx, req, unit = conds
        held = (idx >= 0) & (state.value[idx] == req)
        satisfied: np.ndarray = np.where(held, state.weight[idx], 0).sum(axis=1) * unit
        return satisfied

    def _effective(self, state: State) -> np.ndarray:
        idx, req, _ = self.post
        differs = (idx >= 0) & (state.value[idx] != req)
        effective: np.ndarray = differs.any(axis=1)
        return effective

    # ---- the decision ------------------------------------------------------------------

    def current(self, before: State, now: State) -> list[Choice]:
        """Feasible current instances, best first."""
        x = self._satisfied(self.pre, before) + self._satisfied(self.post, now)
        ok = x >= 2 * self.tau * self.scale
        total = x + 2 * self.affordance
        return self._ranked(total, ok)

    def step(self, state: State, previous: str, among: np.ndarray | None = None) -> list[Choice]:
        """Feasible instances for a step from ``state`` after ``previous``, best first
        (``among``: a mask restricting the instances considered)."""
        sigma = self._satisfied(self.pre, state)
        ok = (sigma >= self.tau * self.scale) & self._effective(state)
        if among is not None:
            ok &= among
        prior = np.array([self.lib.priors.get((previous, p), 0) * self.gamma // 1000 * self.scale
                          for p, _ in self.instances], dtype=np.int64)
        total = sigma + prior + self.affordance
        return self._ranked(total, ok)

    def _ranked(self, total: np.ndarray, ok: np.ndarray) -> list[Choice]:
        choices = [Choice(p, args, int(total[i]), len(self.lib.pre.get(p, ())) + len(self.lib.post.get(p, ())))
                   for i in np.flatnonzero(ok) for p, args in [self.instances[i]]]
        return sorted(choices, key=lambda c: (-c.units, -c.specificity))

    def apply(self, state: State, choice: Choice) -> State:
        out = state.copy()
        for ty, a, b, v in self.lib.post.get(choice.primitive, ()):
            x, y = choice.args[a - 1], choice.args[b - 1]
            out.value[self.index[(ty, x, y)]] = self.codes[v]
            out.weight[self.index[(ty, x, y)]] = self.effect
            converse = _CONVERSE.get(ty, {}).get(v, v)
            out.value[self.index[(ty, y, x)]] = self.codes[converse]
            out.weight[self.index[(ty, y, x)]] = self.effect
        return out

    def observed(self, k: int) -> State:
        return State.observed(self.chain, k, self.table, self.codes, self.index, self.scoring)


def best(choices: list[Choice]) -> list[Choice]:
    """The choices that tie for the best objective (empty: idle)."""
    top = choices[:1]
    return [c for c in choices if (c.units, c.specificity) == (top[0].units, top[0].specificity)] if top else []


def greedy(ref: ReferenceDecision, k: int, steps: int, follow: list[tuple[str, tuple[str, ...]]] | None = None,
           lookahead: set[tuple[str, tuple[str, ...]]] | None = None) -> tuple[list[Choice], list[list[Choice]]]:
    """current's tied best choices and, per step, the tied best choices.

    Among exact ties the rollout continues with the instance ``follow`` names for that
    step (so that another implementation's tie-breaking can be followed), else the first.
    Steps after the first consider only the instances in ``lookahead`` where given (the
    knowledge base follows effects among engaged objects only; current and next are
    brute force, so the relevance filter is checked where it must lose nothing).
    """
    among = None if lookahead is None else np.array([i in lookahead for i in ref.instances], dtype=bool)
    now = ref.observed(k)
    before = ref.observed(k - 1) if k > 0 else now
    current = best(ref.current(before, now))
    previous = current[0].primitive if current else IDLE
    state, plan = now, []
    for t in range(steps):
        options = best(ref.step(state, previous, among if t > 0 else None))
        plan.append(options)
        wanted = follow[t] if follow and t < len(follow) else None
        pick = next((c for c in options if (c.primitive, c.args) == wanted), options[0] if options else None)
        if pick is None:
            previous = IDLE
            continue
        state, previous = ref.apply(state, pick), pick.primitive
    return current, plan
