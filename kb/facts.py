"""Event chain -> ASP facts for the decision at one event.

A decision sees two states: the decided event k (state 0) and k-1 (state -1), and a summary of
the events before them (past/5: each relation value observed at events 0..k-2, with its highest
confidence), what a learned library's history conditions read (kb/rules/state.lp, held_earlier/5).
The summary holds each pair's values once, so the solver's cost of an event does not grow with the
chain's length. Confidences become integer permille weights, the unit of every weak constraint in
the rules.
"""

from __future__ import annotations

from kb.schema import EventChain, SymbolTable, category_constant
from kb.vocabulary import value_to_asp

#: a summary of events: (type, subject, object, value) -> the highest confidence observed (permille)
Past = dict[tuple[str, str, str, str], int]


def permille(p: float) -> int:
    return round(p * 1000)


def past_of(chain: EventChain, k: int, confidence: bool = True, upto: Past | None = None,
            start: int = 0) -> Past:
    """The summary of the events before k-1 (0..k-2): every observed relation value (UNK and
    confidence 0 left out) with its highest confidence, permille, in the order first observed.
    ``upto``: the summary of events 0..start-1 already made, extended here (a chain's events decided
    in order share one running summary: Reasoner.decide_tail)."""
    weight = permille if confidence else (lambda p: 1000 if p > 0 else 0)
    out = dict(upto or {})
    for event in chain.events[start:max(0, k - 1)]:
        for rel in event.relations:
            w = weight(rel.confidence)
            if rel.value != "UNK" and w > 0:
                key = (rel.type, rel.subject, rel.object, rel.value)
                out[key] = max(out.get(key, 0), w)
    return out


def decision_facts(chain: EventChain, k: int, table: SymbolTable | None = None, confidence: bool = True,
                   past: Past | None = None, with_past: bool = True) -> str:
    """The facts (one per line) that the rules need to decide event ``k`` of ``chain``; without
    ``confidence`` (an ablation) every observed relation and object weighs 1000. ``past``: the
    summary of events 0..k-2 (past_of) where the caller has it; without ``with_past`` none (the
    reasoner leaves it out where no rule reads it: the answer is the same)."""
    weight = permille if confidence else (lambda p: 1000 if p > 0 else 0)
    if not 0 <= k < len(chain.events):
        raise IndexError(f"event k={k} is not in the chain (0..{len(chain.events) - 1})")
    table = table or SymbolTable.of(chain)
    asp = table.to_asp
    lines = [f"% objects ({len(chain.objects)})"]
    for obj in chain.objects:
        o = asp[obj.id]
        lines.append(f"object({o}). category({o}, {category_constant(obj.category)}). "
                     f"score({o}, {weight(obj.score)}).  % {obj.id!r}")
        for name, p in sorted((obj.affordances or {}).items()):
            lines.append(f"affordance_given({o}, {name}, {permille(p)}).")
    for state, index in ((-1, k - 1), (0, k)):
        if index < 0:
            continue
        event = chain.events[index]
        frame = f", frame {event.frame}" if event.frame is not None else ""
        lines.append(f"% state {state}: event k={index}{frame}")
        lines.append(f"event({state}, {index}).")
        for rel in event.relations:
            lines.append(f"rel({state}, {rel.type}, {asp[rel.subject]}, {asp[rel.object]}, "
                         f"{value_to_asp(rel.value)}, {weight(rel.confidence)}).")
    if k >= 2 and with_past:
        summary = past_of(chain, k, confidence) if past is None else past
        lines.append(f"% before state -1: events k=0..{k - 2}, each value observed with its highest confidence")
        lines += [f"past({ty}, {asp[a]}, {asp[b]}, {value_to_asp(v)}, {w})." for (ty, a, b, v), w in summary.items()]
    return "\n".join(lines) + "\n"
