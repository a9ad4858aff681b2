"""Event chain -> ASP facts for the decision at one event.

A decision sees two states only: the decided event k (state 0) and k-1 (state -1).
That keeps the cost of an event independent of the chain's length. Confidences
become integer permille weights, the unit of every weak constraint in the rules.
"""

from __future__ import annotations

from kb.schema import EventChain, SymbolTable, category_constant
from kb.vocabulary import value_to_asp


def permille(p: float) -> int:
    return round(p * 1000)


def decision_facts(chain: EventChain, k: int, table: SymbolTable | None = None, confidence: bool = True) -> str:
    """The facts (one per line) that the rules need to decide event ``k`` of ``chain``; without
    ``confidence`` (an ablation) every observed relation and object weighs 1000."""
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
    return "\n".join(lines) + "\n"
