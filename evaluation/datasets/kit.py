"""KIT Bimanual Actions ground truth, read as labelled event chains (CONTRACT section 5).

    segments = read_ground_truth("take_3/ground_truth.json")     # per hand, in frame order
    chain = labelled(perceive(read_kit_take("take_3/")), segments["right_hand"], "right_hand")

A ground-truth file holds, per hand, the alternating list ``start, [action id, object class,
instance], next start, [...], ..., end`` (frames; action ids 0 idle, 1 approach, 2 retreat,
3 lift, 4 place, 5 hold, 6 pour, 7 cut, 8 hammer, 9 saw, 10 stir, 11 screw, 12 drink, 13 wipe;
the object may be null). Each event of a chain gets the primitive of the hand's segment at
its frame, mapped by kb.priors.KIT_BIMANUAL_ACTIONS: an action that maps to several primitives
(lift: grasp then lift) gives them to the segment's events in order, the last one to any
further events; an action with none (hold, idle) leaves its events unlabelled (context, not
examples). ``args`` are the hand and the object where the chain has them as object ids.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kb.errors import ChainError, Problem
from kb.priors import IDLE, KIT_BIMANUAL_ACTIONS

ACTIONS = ("idle", "approach", "retreat", "lift", "place", "hold", "pour", "cut", "hammer", "saw", "stir", "screw",
           "drink", "wipe")
HANDS = ("left_hand", "right_hand")


@dataclass(frozen=True)
class Segment:
    start: int
    end: int             # exclusive
    action: str
    object: str | None   # the object's instance (class_instance) where given


def _segments(hand: str, raw: Any) -> list[Segment]:
    if not isinstance(raw, list) or len(raw) < 3 or len(raw) % 2 == 0:
        raise ChainError([Problem(hand, "expected [start, [action, object, instance], next start, ..., end]")])
    out = []
    for i in range(0, len(raw) - 1, 2):
        start, label, end = raw[i], raw[i + 1], raw[i + 2]
        where = f"{hand}[{i + 1}]"
        if not all(isinstance(f, int) and not isinstance(f, bool) for f in (start, end)) or end < start:
            raise ChainError([Problem(f"{hand}[{i}]", f"frames must be increasing integers, got {start!r}, {end!r}")])
        if not isinstance(label, list) or not label or not isinstance(label[0], int) \
                or not 0 <= label[0] < len(ACTIONS):
            raise ChainError([Problem(where, f"expected [action id 0..{len(ACTIONS) - 1}, object, instance], "
                                             f"got {label!r}")])
        obj = label[1] if len(label) > 1 else None
        inst = label[2] if len(label) > 2 else None
        name = None if obj is None else str(obj) if inst is None else f"{obj}_{inst}"
        out.append(Segment(start, end, ACTIONS[label[0]], name))
    return out


def read_ground_truth(source: str | Path | dict[str, Any]) -> dict[str, list[Segment]]:
    """Per hand (``left_hand``, ``right_hand``), its segments in frame order."""
    if isinstance(source, dict):
        data = source
    else:
        try:
            data = json.loads(Path(source).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ChainError([Problem(str(source), f"is not a readable JSON file: {exc}")]) from exc
    if not isinstance(data, dict) or not set(data) & set(HANDS):
        raise ChainError([Problem("", f"expected an object with {' and/or '.join(HANDS)}")])
    return {hand: _segments(hand, data[hand]) for hand in HANDS if hand in data}


def labelled(chain: dict[str, Any], segments: list[Segment], hand: str) -> dict[str, Any]:
    """``chain`` with each event's ``label`` from ``hand``'s segments (module doc)."""
    ids = {o["id"] for o in chain["objects"]}
    key = hand.replace("_", "")              # KIT names its hands RightHand / LeftHand (_1, ...)
    hand_id = next((i for i in sorted(ids) if "".join(c for c in i.lower() if c.isalpha()).startswith(key)), None)
    events = []
    seen: dict[int, int] = {}
    for event in chain["events"]:
        frame = event.get("frame", 0)
        s = next((k for k, seg in enumerate(segments) if seg.start <= frame < seg.end), None)
        event = {key: value for key, value in event.items() if key != "label"}
        if s is not None:
            seg = segments[s]
            primitives = [p for p in KIT_BIMANUAL_ACTIONS[seg.action] if p != IDLE]
            if primitives:
                nth = seen.get(s, 0)
                seen[s] = nth + 1
                args = [a for a in (hand_id, seg.object) if a in ids]
                event["label"] = {"primitive": primitives[min(nth, len(primitives) - 1)], "args": args}
        events.append(event)
    return {**chain, "events": events}
