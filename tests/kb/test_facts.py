"""The facts of one decision: the two states, and the summary of the events before them (past/5)."""

from __future__ import annotations

import pytest

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.facts import decision_facts, past_of
from kb.testing.scenes import pick_and_place


def _chain(values: list[tuple[str, float]]):
    """hand and cup, one contact relation per event with the given value and confidence."""
    return parse_chain({"format": "esec/1", "domain": "kitchen",
                        "objects": [{"id": "hand", "category": "hand"}, {"id": "cup", "category": "cup"}],
                        "events": [{"k": k, "relations": [{"type": "contact", "subject": "hand", "object": "cup",
                                                   "value": v, "confidence": c}]} for k, (v, c) in enumerate(values)]})


@pytest.mark.parametrize(("k", "expected"), [
    (0, {}),
    (1, {}),                                                     # event 0 is state -1: nothing before it
    (2, {("contact", "hand", "cup", "N"): 600}),
    (3, {("contact", "hand", "cup", "N"): 900}),                 # the highest confidence of N so far
    (4, {("contact", "hand", "cup", "N"): 900}),                 # UNK and confidence 0 are never seen
    (5, {("contact", "hand", "cup", "N"): 900, ("contact", "hand", "cup", "T"): 800}),
])
def test_the_past_is_each_value_before_k_minus_1_at_its_highest_confidence(k, expected):
    chain = _chain([("N", 0.6), ("N", 0.9), ("UNK", 0.9), ("T", 0.8), ("T", 0.0), ("T", 1.0)])
    assert past_of(chain, k) == expected
    lines = [line for line in decision_facts(chain, k).splitlines() if line.startswith("past(")]
    assert lines == [f"past(contact, hand, cup, {v.lower()}, {w})." for (_, _, _, v), w in expected.items()]


def test_a_running_past_is_the_past_made_whole():
    chain = parse_chain(pick_and_place(n=5, events=9, confidence=0.8))
    past: dict = {}
    for k in range(len(chain.events)):
        past = past_of(chain, k, upto=past, start=max(0, k - 2))
        assert past == past_of(chain, k)
        assert decision_facts(chain, k, past=past) == decision_facts(chain, k)


def test_a_chain_decided_in_order_is_decided_as_each_event_alone():
    """Reasoner.decide shares one running summary over the events; each event decided on its own
    makes its own: the answers are the same."""
    kb = KnowledgeBase.load("tabletop")
    doc = pick_and_place(n=4, events=7)
    doc["domain"] = "tabletop"
    for o in doc["objects"]:
        o["category"] = {"hand": "gripper", "cup": "puck"}.get(o["category"], o["category"])
    chain = parse_chain(doc)
    reasoner = Reasoner(kb, memo_entries=0)
    options = Options(horizon=1)
    whole = reasoner.decide(chain, options).per_event
    alone = [reasoner.decide_event(chain, k, options).summary() for k in range(len(chain.events))]
    assert [(s.current, s.next) for s in whole] == [(s.current, s.next) for s in alone]
    assert reasoner.library_of(chain) is not None  # decided by the learned library, which reads the past


@pytest.mark.parametrize(("domain", "gripper", "recalls"), [("kitchen", False, False), ("tabletop", False, False),
                                                            ("tabletop", True, True)])
def test_only_a_library_with_history_conditions_reads_the_past(domain, gripper, recalls):
    """The hand-written libraries read no past/5 (the reasoner leaves it out of their facts); the
    shipped learned tabletop library, which decides a gripper's chains, does."""
    doc = pick_and_place(n=3, events=5)
    doc["domain"] = domain
    if gripper:
        doc["objects"][0]["category"] = "gripper"
    chain = parse_chain(doc)
    assert KnowledgeBase.load(domain).for_chain(chain).library.recalls_history is recalls
