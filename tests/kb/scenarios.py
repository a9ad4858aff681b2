"""Scenario table: every core primitive as a two-event chain, in four variants.

A scene is written as relations, one per string: ``"contact hand cup N .9"``. Event 0
holds the primitive's pre-conditions, event 1 its effects; ``context`` relations
hold at both events (the cup resting on the table while the hand approaches it).
Variants: ``clean``; ``distractors`` (objects resting on the table around the
scene); ``noisy`` (confidences x 0.8, and the relations between the hand and the
support unknown); ``unknown`` (categories without priors: roles by behaviour).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

from kb.decision import Instance, Step


@dataclass(frozen=True)
class Scene:
    name: str
    objects: dict[str, str]          # id -> category
    before: list[str]
    after: list[str]
    context: list[str] = field(default_factory=list)
    current: str = ""                # expected current at event 1, "primitive(a, b)"
    next: str = ""                   # expected next at event 1 (clean variant), "" = not asserted
    unknown: dict[str, str] = field(default_factory=dict)  # categories of the `unknown` variant


HAND_TABLE = ["contact hand table N .9", "ssr hand table above .8", "dsr hand table stable .7"]
ON_TABLE = ["contact cup table T .95", "ssr cup table on .9", "dsr cup table halting_together .8"]

SCENES = [
    Scene("approach", {"hand": "hand", "cup": "cup", "table": "table"},
          ["contact hand cup N .9", "dsr hand cup stable .8"],
          ["contact hand cup N .9", "dsr hand cup getting_close .85"],
          HAND_TABLE + ON_TABLE, "approach(hand, cup)", "grasp(hand, cup)",
          {"cup": "widget", "table": "slab"}),
    Scene("grasp", {"hand": "hand", "cup": "cup", "table": "table"},
          ["contact hand cup N .9", "dsr hand cup getting_close .85"],
          ["contact hand cup T .92", "dsr hand cup halting_together .8"],
          HAND_TABLE + ON_TABLE, "grasp(hand, cup)", "lift(hand, cup, table)",
          {"cup": "widget", "table": "slab"}),
    Scene("lift", {"hand": "hand", "cup": "cup", "table": "table"},
          ["contact hand cup T .92", "dsr hand cup halting_together .8"] + ON_TABLE,
          ["contact hand cup T .92", "dsr hand cup moving_together .8",
           "contact cup table N .9", "ssr cup table above .85", "dsr cup table moving_apart .85"],
          HAND_TABLE, "lift(hand, cup, table)", "",
          {"cup": "widget", "table": "slab"}),
    Scene("move", {"hand": "hand", "cup": "cup", "table": "table"},
          ["contact hand cup T .92", "dsr hand cup halting_together .8",
           "contact cup table N .9", "ssr cup table above .85", "dsr cup table stable .8"],
          ["contact hand cup T .92", "dsr hand cup moving_together .85",
           "contact cup table N .9", "ssr cup table above .85", "dsr cup table stable .8"],
          HAND_TABLE, "move(hand, cup)", "",
          {"cup": "widget"}),
    Scene("place", {"hand": "hand", "cup": "cup", "table": "table"},
          ["contact hand cup T .92", "dsr hand cup moving_together .8",
           "contact cup table N .9", "ssr cup table above .85", "dsr cup table getting_close .85"],
          ["contact hand cup T .92", "dsr hand cup halting_together .8"] + ON_TABLE,
          HAND_TABLE, "place(hand, cup, table)", "release(hand, cup)",
          {"cup": "widget", "table": "slab"}),
    Scene("release", {"hand": "hand", "cup": "cup", "table": "table"},
          ["contact hand cup T .92", "dsr hand cup halting_together .85"],
          ["contact hand cup N .9", "dsr hand cup halting_together .7"],
          HAND_TABLE + ON_TABLE, "release(hand, cup)", "",
          {"cup": "widget", "table": "slab"}),
    Scene("retreat", {"hand": "hand", "cup": "cup", "table": "table"},
          ["contact hand cup N .9", "dsr hand cup stable .8"],
          ["contact hand cup N .9", "dsr hand cup moving_apart .85"],
          HAND_TABLE + ON_TABLE, "retreat(hand, cup)", "",
          {"cup": "widget", "table": "slab"}),
    Scene("push", {"hand": "hand", "cup": "cup", "table": "table"},
          ["contact hand cup T .92", "dsr hand cup halting_together .8", "contact cup table T .95",
           "ssr cup table on .9", "dsr cup table halting_together .85"],
          ["contact hand cup T .92", "dsr hand cup moving_together .8", "contact cup table T .95",
           "ssr cup table on .9", "dsr cup table fixed_moving_together .85"],
          HAND_TABLE, "push(hand, cup, table)", "",
          {"cup": "widget", "table": "slab"}),
    Scene("tilt", {"hand": "hand", "bottle": "bottle", "cup": "cup", "table": "table"},
          ["contact hand bottle T .92", "dsr hand bottle moving_together .8", "contact bottle cup N .9",
           "ssr bottle cup above .85", "dsr bottle cup getting_close .85"],
          ["contact hand bottle T .92", "dsr hand bottle halting_together .8", "contact bottle cup N .9",
           "ssr bottle cup above .85", "dsr bottle cup stable .85"],
          HAND_TABLE + ON_TABLE, "tilt(hand, bottle, cup)", "pour(hand, bottle, cup)",
          {"bottle": "flask_x", "cup": "vessel_x", "table": "slab"}),
    Scene("pour", {"hand": "hand", "bottle": "bottle", "cup": "cup", "table": "table"},
          ["contact hand bottle T .92", "dsr hand bottle halting_together .8", "contact bottle cup N .9",
           "ssr bottle cup above .85", "dsr bottle cup stable .85"],
          ["contact hand bottle T .92", "dsr hand bottle moving_together .8", "contact bottle cup N .9",
           "ssr bottle cup above .85", "dsr bottle cup moving_apart .85"],
          HAND_TABLE + ON_TABLE, "pour(hand, bottle, cup)", "",
          {"bottle": "flask_x", "cup": "vessel_x", "table": "slab"}),
    Scene("cut", {"hand": "hand", "knife": "knife", "cucumber": "cucumber", "board": "board"},
          ["contact hand knife T .92", "dsr hand knife moving_together .8", "contact knife cucumber N .9",
           "ssr knife cucumber above .8", "dsr knife cucumber getting_close .85"],
          ["contact hand knife T .92", "dsr hand knife moving_together .8", "contact knife cucumber T .9",
           "ssr knife cucumber above .8", "dsr knife cucumber fixed_moving_together .85"],
          ["contact cucumber board T .95", "ssr cucumber board on .9", "dsr cucumber board halting_together .8"],
          "cut(hand, knife, cucumber)", "",
          {"knife": "blade_x", "cucumber": "thing_x", "board": "slab"}),
    Scene("insert", {"hand": "hand", "carrot": "carrot", "pot": "pot", "table": "table"},
          ["contact hand carrot T .92", "dsr hand carrot moving_together .8", "contact carrot pot N .9",
           "ssr carrot pot above .85", "dsr carrot pot getting_close .85"],
          ["contact hand carrot T .92", "dsr hand carrot moving_together .8", "contact carrot pot T .9",
           "ssr carrot pot inside .85", "dsr carrot pot moving_together .7"],
          HAND_TABLE, "insert(hand, carrot, pot)", "",
          {"carrot": "thing_x", "pot": "vessel_x"}),
    Scene("remove", {"hand": "hand", "carrot": "carrot", "pot": "pot", "table": "table"},
          ["contact hand carrot T .92", "dsr hand carrot halting_together .8", "contact carrot pot T .9",
           "ssr carrot pot inside .85", "dsr carrot pot halting_together .8"],
          ["contact hand carrot T .92", "dsr hand carrot moving_together .8", "contact carrot pot N .9",
           "ssr carrot pot above .85", "dsr carrot pot moving_apart .85"],
          HAND_TABLE, "remove(hand, carrot, pot)", "",
          {"carrot": "thing_x", "pot": "vessel_x"}),
    Scene("open", {"hand": "hand", "fridge": "fridge"},
          ["contact hand fridge T .9", "dsr hand fridge halting_together .8"],
          ["contact hand fridge T .9", "dsr hand fridge moving_apart .85"],
          [], "open(hand, fridge)", "", {"fridge": "cabinet_x"}),
    Scene("close", {"hand": "hand", "fridge": "fridge"},
          ["contact hand fridge T .9", "dsr hand fridge halting_together .8"],
          ["contact hand fridge T .9", "dsr hand fridge getting_close .85"],
          [], "close(hand, fridge)", "", {"fridge": "cabinet_x"}),
    Scene("stir", {"hand": "hand", "spoon": "spoon", "pot": "pot", "table": "table"},
          ["contact hand spoon T .92", "dsr hand spoon halting_together .8", "contact spoon pot T .9",
           "ssr spoon pot inside .85", "dsr spoon pot halting_together .8"],
          ["contact hand spoon T .92", "dsr hand spoon moving_together .8", "contact spoon pot T .9",
           "ssr spoon pot inside .85", "dsr spoon pot fixed_moving_together .85"],
          HAND_TABLE, "stir(hand, spoon, pot)", "",
          {"spoon": "stick_x", "pot": "vessel_x"}),
]

VARIANTS = ("clean", "distractors", "noisy", "unknown")
DISTRACTORS = {"bowl_d": "bowl", "plate_d": "plate", "apple_d": "apple"}


def _relation(text: str, scale: float = 1.0) -> dict[str, Any]:
    ty, subject, obj, value, confidence = text.split()
    return {"type": ty, "subject": subject, "object": obj, "value": value,
            "confidence": round(float(confidence) * scale, 3)}


def chain(scene: Scene, variant: str = "clean") -> dict[str, Any]:
    """The esec/1 document of a scene in one of the VARIANTS."""
    objects = dict(scene.objects)
    before, after, context = list(scene.before), list(scene.after), list(scene.context)
    scale = 1.0
    if variant == "distractors":
        support = next((o for o, c in objects.items() if c in ("table", "board")), None)
        objects.update(DISTRACTORS)
        for d in DISTRACTORS:
            if support:
                context += [f"contact {d} {support} T .9", f"ssr {d} {support} on .85",
                            f"dsr {d} {support} halting_together .8"]
            context += [f"contact hand {d} N .85", f"dsr hand {d} stable .75", f"ssr hand {d} none .7"]
    elif variant == "noisy":
        scale = 0.8
        context = [r for r in context if r.split()[1:3] != ["hand", "table"]]
    elif variant == "unknown":
        objects.update(scene.unknown)
    elif variant != "clean":
        raise ValueError(variant)
    events = [{"k": k, "frame": 10 * k, "relations": [_relation(r, scale) for r in context + rels]}
              for k, rels in enumerate((before, after))]
    return {"format": "esec/1", "domain": "kitchen",
            "objects": [{"id": o, "category": c, "score": 0.9} for o, c in objects.items()],
            "events": copy.deepcopy(events)}


def as_gripper(doc: dict[str, Any], domain: str = "tabletop") -> dict[str, Any]:
    """The document with its hands robot grippers (same ids, so the relations stand), in ``domain``."""
    objects = [{**o, "category": "gripper"} if o["category"] == "hand" else o for o in doc["objects"]]
    return {**doc, "objects": objects, "domain": domain}


def instance(decision: Instance | Step) -> str:
    return f"{decision.primitive}({', '.join(decision.args)})" if decision.args else decision.primitive
