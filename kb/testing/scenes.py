"""Synthetic ``esec/1`` chains of a table-top pick-and-place, for benchmarks and tests.

A hand picks a cup off a table and puts it back while ``n - 3`` distractors rest on
the table. Every pair of objects carries all three relations, as a perception
front-end that reports every pair would emit them (the dense case the relevance
filter has to cope with).
"""

from __future__ import annotations

import itertools
import random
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


# ---- scene families that look like perception's output ----------------------------------------
# Perception reports every pair it sees, and a hand at work on a table usually touches the table
# too: the friendly scene above is the easiest case for the relevance filter. The families below
# are what the reasoner meets in practice (benchmarks/kb_latency.py reports each at several N).

_APART = ("N", "none", "stable")
_RESTING = ("T", "on", "halting_together")
_HAND_ON_TABLE = ("T", "on", "stable")
#: what a changing pair of distractors may show at an event (contact, ssr, dsr)
_CHANGES = (("N", "none", "getting_close"), ("N", "none", "moving_apart"), ("T", "none", "halting_together"),
            ("N", "above", "stable"), ("T", "on", "halting_together"))


def _hand_cup(k: int) -> tuple[tuple[str, str, str], tuple[str, str, str]]:
    """hand-cup (contact, ssr, dsr) and cup-table (contact, ssr, dsr) at phase k of a pick-and-place"""
    (hc, hd), (cc, cs, cd) = _PHASES[k % len(_PHASES)]
    return (hc, "above" if hc == "T" else "none", hd), (cc, cs, cd)


def _document(objects: list[dict[str, Any]], states: list[dict[tuple[str, str], tuple[str, str, str]]],
              confidence: float, rng: random.Random) -> dict[str, Any]:
    """Every pair of ``objects`` with all three relations at every event: a pair a state names gets
    those values, every other pair the relations of objects apart; confidences in [confidence - 0.15,
    confidence], drawn once per pair so that they do not change where the relation does not."""
    ids = [o["id"] for o in objects]
    pairs = list(itertools.combinations(ids, 2))
    conf = {pair: tuple(round(confidence - 0.15 * rng.random(), 3) for _ in range(3)) for pair in pairs}
    events = []
    for k, state in enumerate(states):
        relations = [{"type": ty, "subject": a, "object": b, "value": v, "confidence": p}
                     for a, b in pairs
                     for ty, v, p in zip(("contact", "ssr", "dsr"), state.get((a, b), _APART), conf[(a, b)])]
        events.append({"k": k, "frame": 10 * k, "relations": relations})
    return {"format": "esec/1", "domain": DEFAULT_DOMAIN, "objects": objects, "events": events}


def _distractors(count: int, start: int = 0) -> list[dict[str, Any]]:
    return [{"id": f"{DISTRACTORS[i % len(DISTRACTORS)]}_{i}", "category": DISTRACTORS[i % len(DISTRACTORS)],
             "score": 0.8} for i in range(start, start + count)]


def scene(family: str, n: int = 10, events: int = len(_PHASES), seed: int = 0,
          confidence: float = 0.9) -> dict[str, Any]:
    """An ``esec/1`` document of ``n`` objects of one of FAMILIES (dense: every pair, every relation):

    * ``friendly``: pick_and_place(n), the hand touching nothing but the cup;
    * ``resting``: the same with the hand resting on the table throughout (contact t, ssr on);
    * ``busy``: ``resting`` with a few relations changing among the distractors at every event
      (about one pair in ten of them, drawn with ``seed``), as noisy perception reports them;
    * ``hands``: three hands on the table, each picking and placing its own cup, a phase apart.
    """
    if family == "friendly":
        return pick_and_place(n, events, confidence)
    if family not in FAMILIES:
        raise ValueError(f"unknown scene family {family!r}; families: {', '.join(FAMILIES)}")
    rng = random.Random(seed)
    hands = 3 if family == "hands" else 1
    if n < 2 * hands + 1:
        raise ValueError(f"a {family} scene needs at least {2 * hands + 1} objects")
    names = ["hand"] if hands == 1 else [f"hand_{i}" for i in range(hands)]
    cups = ["cup"] if hands == 1 else [f"cup_{i}" for i in range(hands)]
    objects = ([{"id": h, "category": "hand", "score": 0.97} for h in names]
               + [{"id": c, "category": "cup", "score": 0.92} for c in cups]
               + [{"id": "table", "category": "table", "score": 0.99}] + _distractors(n - 2 * hands - 1))
    distractors = [str(o["id"]) for o in objects[2 * hands + 1:]]
    order = {str(o["id"]): i for i, o in enumerate(objects)}

    def put(state: dict[tuple[str, str], tuple[str, str, str]], a: str, b: str, values: tuple[str, str, str]) -> None:
        if order[a] > order[b]:  # the converse for the other order (contact and dsr are symmetric)
            values = (values[0], {"on": "below", "above": "below", "below": "above"}.get(values[1], values[1]),
                      values[2])
            a, b = b, a
        state[(a, b)] = values

    churn = max(1, len(distractors) // 10)
    others = list(itertools.combinations(distractors, 2))
    states = []
    for k in range(events):
        state: dict[tuple[str, str], tuple[str, str, str]] = {}
        for d in distractors:
            put(state, d, "table", _RESTING)
        for i, (h, c) in enumerate(zip(names, cups)):
            hand_cup, cup_table = _hand_cup(k + i)
            put(state, h, c, hand_cup)
            put(state, c, "table", cup_table)
            put(state, h, "table", _HAND_ON_TABLE)
        if family == "busy" and len(others) > 0:
            for a, b in rng.sample(others, min(churn, len(others))):
                put(state, a, b, rng.choice(_CHANGES))
        states.append(state)
    return _document(objects, states, confidence, rng)


FAMILIES = ("friendly", "resting", "busy", "hands")


def padded(document: dict[str, Any], n: int, seed: int = 0) -> dict[str, Any]:
    """A perceived chain brought to ``n`` objects by distractors that rest on its support (the object
    most others are ``on``; none: they stand apart from everything), every new pair with all three
    relations, and about one pair in ten of the new ones changing at each event (``busy``)."""
    rng = random.Random(seed)
    objects = list(document["objects"])
    if n <= len(objects):
        return document
    bearing: dict[str, int] = {}
    for rel in document["events"][0]["relations"]:
        if rel["type"] == "ssr" and rel["value"] == "on":
            bearing[rel["object"]] = bearing.get(rel["object"], 0) + 1
    support = max(bearing, key=lambda o: bearing[o]) if bearing else None
    known = {o["id"] for o in objects}
    extra = [o for o in _distractors(4 * n) if o["id"] not in known][: n - len(objects)]
    added = [o["id"] for o in extra]
    new_pairs = [(o["id"], d) for o in objects for d in added] + list(itertools.combinations(added, 2))
    events = []
    for event in document["events"]:
        changing = set(rng.sample(range(len(new_pairs)), max(1, len(new_pairs) // 10)))
        relations = list(event["relations"])
        for i, (a, b) in enumerate(new_pairs):
            values = _RESTING if b == support or a == support else _APART
            if a == support:  # the support is the first of the pair: the converse
                values = ("T", "below", "halting_together")
            if i in changing and support not in (a, b):
                values = rng.choice(_CHANGES)
            relations += [{"type": ty, "subject": a, "object": b, "value": v, "confidence": 0.8}
                          for ty, v in zip(("contact", "ssr", "dsr"), values)]
        events.append({**event, "relations": relations})
    return {**document, "objects": objects + extra, "events": events}
