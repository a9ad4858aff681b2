"""The paper's saliency-guided trace T(u*) (section 3.6) and its temporal consistency.

A trace entry is a relation tuple of the request that a decided primitive's conditions
matched: (k, type, subject, object, value, confidence), with saliency

    w = p * lambda,   lambda = 1 if the pair's relation of that type changed value between
                      events k-1 and k (the transition the decision rests on), 1/2 if not.

High-confidence relations that changed are the most salient (the paper: "relations with
high confidence values and strong alignment with Pre(u*) are assigned higher saliency";
approach -> grasp raises the saliency of contact). At the first event nothing has changed
yet: lambda = 1/2. The trace keeps the entries with w >= TAU_SAL; an event column's
saliency w_k is the highest of its entries. The per-primitive saliency omega_u of an
alternative is its score relative to the chosen instance's (1 for the chosen).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from kb.decision import EventDecision, Evidence, Instance
from kb.schema import EventChain, Relation

#: saliency threshold tau_sal: a relation that held throughout is kept from confidence 0.5 on
TAU_SAL = 0.25
UNCHANGED = 0.5

Pair = tuple[str, str, str]  # (type, subject, object), subject/object in request order


def changed_pairs(chain: EventChain, k: int) -> set[tuple[str, frozenset[str]]]:
    """The relations (type, {a, b}) whose value differs between events k-1 and k."""
    if k <= 0:
        return set()
    before = {(r.type, frozenset((r.subject, r.object))): r.value for r in chain.events[k - 1].relations}
    now = {(r.type, frozenset((r.subject, r.object))): r.value for r in chain.events[k].relations}
    return {key for key in before.keys() | now.keys() if before.get(key, "UNK") != now.get(key, "UNK")}


class Relations:
    """A chain's relations by pair, indexed per event on first use.

    An explanation looks a relation up for every proof leaf and trace entry; scanning the
    event's 3 N(N-1)/2 relations for each made explaining an N=40 decision cost 10 ms more.
    """

    def __init__(self, chain: EventChain):
        self.chain = chain
        self._given: dict[int, dict[Pair, tuple[int, Relation]]] = {}

    def _at(self, k: int) -> dict[Pair, tuple[int, Relation]]:
        if k not in self._given:
            relations = self.chain.events[k].relations
            self._given[k] = {(r.type, r.subject, r.object): (i, r) for i, r in enumerate(relations)}
        return self._given[k]

    def given(self, k: int, ty: str, a: str, b: str) -> Relation | None:
        """Event k's relation ty(a, b), in the order the request gave it."""
        found = self._at(k).get((ty, a, b))
        return None if found is None else found[1]

    def either(self, k: int, ty: str, a: str, b: str) -> Relation | None:
        """Event k's relation of type ``ty`` between a and b: in that order, else the other."""
        found = self.given(k, ty, a, b)
        return found if found is not None else self.given(k, ty, b, a)

    def changed(self, k: int, ty: str, a: str, b: str) -> bool:
        """Whether the pair's relation of type ``ty`` is in ``changed_pairs(chain, k)``."""
        return k > 0 and self._value(k - 1, ty, a, b) != self._value(k, ty, a, b)

    def _value(self, k: int, ty: str, a: str, b: str) -> str:
        # as changed_pairs reads an unordered pair: the later of its two orders in the event
        at = self._at(k)
        both = [found for found in (at.get((ty, a, b)), at.get((ty, b, a))) if found is not None]
        return max(both, key=lambda found: found[0])[1].value if both else "UNK"


def entries(relations: Relations, k: int, evidence: Iterable[Evidence], decided: str) -> list[dict[str, Any]]:
    """Trace entries for the evidence of one decision (``decided``: "current" or "next").

    ``evidence`` are the satisfied conditions the reasoner reported (phase, type, subject,
    object, value): a pre-condition of `current` was matched at event k-1, everything
    else at k.
    """
    out: list[dict[str, Any]] = []
    for e in evidence:
        at = k - 1 if decided == "current" and e.phase == "pre" and k > 0 else k
        rel = relations.either(at, e.type, e.subject, e.object)
        if rel is None:  # the value was predicted by the look-ahead, not observed
            continue
        moved = relations.changed(k, e.type, e.subject, e.object)
        out.append({"k": at, "for": decided, "phase": e.phase, "type": e.type, "subject": e.subject,
                    "object": e.object, "value": e.value, "confidence": rel.confidence, "changed": moved,
                    "saliency": round(rel.confidence * (1.0 if moved else UNCHANGED), 4)})
    out.sort(key=lambda e: (-e["saliency"], e["k"], e["type"], e["subject"], e["object"]))
    return [e for e in out if e["saliency"] >= TAU_SAL]


def event_saliency(trace: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """w_k: the saliency of each event column of the trace."""
    best: dict[int, float] = {}
    for e in trace:
        best[e["k"]] = max(best.get(e["k"], 0.0), e["saliency"])
    return [{"k": k, "saliency": w} for k, w in sorted(best.items())]


def primitive_saliency(chosen: Instance, alternatives: Iterable[Instance]) -> list[dict[str, Any]]:
    """omega_u: each alternative's score relative to the chosen instance's."""
    top = chosen.score
    out = [{"primitive": chosen.primitive, "args": chosen.args, "omega": 1.0 if top > 0 else 0.0}]
    for alt in alternatives:
        out.append({"primitive": alt.primitive, "args": alt.args,
                    "omega": round(min(1.0, alt.score / top), 4) if top > 0 else 0.0})
    return out


# ---- temporal consistency ---------------------------------------------------------------


def _identity(e: dict[str, Any]) -> tuple[str, str, str, frozenset[str]]:
    return e["for"], e["phase"], e["type"], frozenset((e["subject"], e["object"]))


def _instance(decision: EventDecision, decided: str) -> tuple[str, list[str]]:
    instance = decision.current if decided == "current" else decision.next
    return instance.primitive, instance.args


def _trace(decision: EventDecision) -> list[dict[str, Any]]:
    if decision.explanation is None:
        raise ValueError(f"the decision of event {decision.current.k} has no explanation (decide with explain=True)")
    return decision.explanation.trace


def consistency(chain: EventChain, decisions: Sequence[EventDecision]) -> dict[str, Any]:
    """How far consecutive traces change only where the relations changed.

    ``decisions`` are per-event decisions k = 0..K with an ``explanation.trace``. For each
    pair (k, k+1), and for `current` and `next` apart, the trace entries are compared by
    relation (phase, type, pair): an entry that is in both traces, or in either when the
    same instance is decided at both events, and whose relation changed neither at k nor
    at k+1, must be identical (value, confidence, saliency).
    consistency = 1 - unstable / compared: 1.0 is perfectly stable.
    """
    compared = unstable = 0
    for k in range(len(decisions) - 1):
        a, b = decisions[k], decisions[k + 1]
        changed = changed_pairs(chain, k) | changed_pairs(chain, k + 1)
        ta = {_identity(e): e for e in _trace(a)}
        tb = {_identity(e): e for e in _trace(b)}
        for decided in ("current", "next"):
            same = _instance(a, decided) == _instance(b, decided)
            mine_a = {key for key in ta if key[0] == decided}
            mine_b = {key for key in tb if key[0] == decided}
            for key in (mine_a | mine_b) if same else (mine_a & mine_b):
                if (key[2], key[3]) in changed:
                    continue
                compared += 1
                ea, eb = ta.get(key), tb.get(key)
                if ea is None or eb is None or any(ea[f] != eb[f] for f in ("value", "confidence", "saliency")):
                    unstable += 1
    return {"compared": compared, "unstable": unstable,
            "consistency": 1.0 if compared == 0 else round(1 - unstable / compared, 4)}
