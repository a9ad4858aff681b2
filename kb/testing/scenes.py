"""Synthetic ``esec/1`` chains of a table-top pick-and-place, for benchmarks and tests.

A hand picks a cup off a table and puts it back while ``n - 3`` distractors rest on
the table. Every pair of objects carries all three relations, as a perception
front-end that reports every pair would emit them (the dense case the relevance
filter has to cope with).
"""

from __future__ import annotations

import itertools
from typing import Any

from kb.vocabulary import DEFAULT_DOMAIN

DISTRACTORS = ("bowl", "plate", "knife", "bottle", "jar", "spoon", "pan", "box", "apple", "sponge")

# hand-cup and cup-table relations per phase: (contact, dsr) and (contact, ssr, dsr)
_PHASES = [
    (("N", "getting_close"), ("T", "on", "halting_together")),     # approach
    (("T", "halting_together"), ("T", "on", "halting_together")),  # grasp
    (("T", "moving_together"), ("N", "above", "moving_apart")),    # lift
    (("T", "moving_together"), ("N", "above", "getting_close")),   # move towards the table
    (("T", "halting_together"), ("T", "on", "halting_together")),  # place
    (("N", "halting_together"), ("T", "on", "halting_together")),  # release
    (("N", "moving_apart"), ("T", "on", "halting_together")),      # retreat
]


def pick_and_place(n: int = 10, events: int = len(_PHASES), confidence: float = 0.9) -> dict[str, Any]:
    """An ``esec/1`` document with ``n >= 3`` objects and ``events`` events (phases repeat)."""
    if n < 3:
        raise ValueError("a pick-and-place needs at least 3 objects (hand, cup, table)")
    objects = [{"id": "hand", "category": "hand", "score": 0.97},
               {"id": "cup", "category": "cup", "score": 0.92},
               {"id": "table", "category": "table", "score": 0.99}]
    objects += [{"id": f"{DISTRACTORS[i % len(DISTRACTORS)]}_{i}", "category": DISTRACTORS[i % len(DISTRACTORS)],
                 "score": 0.8} for i in range(n - 3)]
    distractors = [o["id"] for o in objects[3:]]
    resting = [(d, "table", ("T", "on", "halting_together"), (0.85, 0.85, 0.8)) for d in distractors]
    far = [(o, d) for d in distractors for o in ("hand", "cup")] + list(itertools.combinations(distractors, 2))
    apart = [(a, b, ("N", "none", "stable"), (0.8, 0.7, 0.7)) for a, b in far]
    out = []
    for k in range(events):
        (hc, hd), (cc, cs, cd) = _PHASES[k % len(_PHASES)]
        c = (confidence,) * 3
        pairs = [("hand", "cup", (hc, "above" if hc == "T" else "none", hd), c), ("cup", "table", (cc, cs, cd), c),
                 ("hand", "table", ("N", "above", "stable"), c), *resting, *apart]
        relations = [{"type": ty, "subject": a, "object": b, "value": v, "confidence": p}
                     for a, b, values, conf in pairs
                     for ty, v, p in zip(("contact", "ssr", "dsr"), values, conf)]
        out.append({"k": k, "frame": 10 * k, "relations": relations})
    return {"format": "esec/1", "domain": DEFAULT_DOMAIN, "objects": objects, "events": out}
