"""The learned model of next: its targets are the next different phase, it is written as rules,
and the look-ahead reads it (never the current primitive again)."""

from __future__ import annotations

import json
import re

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.knowledge import domain_files
from kb.learn.following import following
from tests.kb.test_learn import planted  # noqa: F401  (the fixture)


def _chain(labels: list[dict]) -> dict:
    return {"format": "esec/1", "domain": "kitchen",
            "objects": [{"id": "hand", "category": "hand"}, {"id": "cup", "category": "cup"},
                        {"id": "table", "category": "table"}],
            "events": [{"k": k, "relations": [], "label": lab} for k, lab in enumerate(labels)]}


def test_the_targets_are_the_next_different_phase_with_its_context():
    doc = _chain(["approach", {"primitive": "approach", "args": ["hand", "cup"]},
                  {"primitive": "grasp", "args": ["hand", "cup"]}, "idle", "grasp"])
    doc["events"][0]["label"] = {"primitive": "approach", "args": ["hand", "cup"]}
    targets = following([parse_chain(doc)], frozenset({"grasp"}), {0: "table"})
    assert targets[(0, 0)] == targets[(0, 1)] == ("grasp", ("hand", "cup", "table"))
    assert (0, 2) not in targets      # an idle phase follows: nothing to predict
    assert (0, 4) not in targets      # the last phase


def test_the_learned_next_is_read_by_the_look_ahead(planted):  # noqa: F811
    out, _ = planted
    text = out.read_text()
    assert re.search(r"^next_bias\(lift, -?\d+\)\.$", text, re.M)
    assert re.search(r"^next_pre\(\w+, \w+, \d, \d, \w+, -?\d+\)\.$", text, re.M)
    kb = KnowledgeBase.from_files("kitchen", [*domain_files("kitchen"), out])
    chain = parse_chain(json.loads(sorted(out.parent.glob("chain*.json"))[0].read_text()))
    reasoner, learned = Reasoner(kb), set(kb.library.learned)
    for k in range(1, len(chain.events)):
        d = reasoner.decide_event(chain, k, Options(horizon=1))
        assert d.next.primitive != d.current.primitive
        assert d.next.primitive in learned  # the model ranks its own primitives
