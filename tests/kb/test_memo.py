"""The memo of decisions: a lookup answers exactly what solving answers, and it stays bounded."""

from __future__ import annotations

import pytest

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.memo import Memo
from kb.schema import EventChain
from kb.testing.scenes import scene
from tests.kb.scenarios import SCENES, VARIANTS, chain


@pytest.fixture
def fresh(kitchen: KnowledgeBase) -> Reasoner:
    return Reasoner(kitchen, memo_entries=64)


OPTIONS = [Options(horizon=3), Options(horizon=1, top_k=1), Options(horizon=3, rollout="joint"),
           Options(horizon=2, ablate=frozenset({"confidence"})), Options(horizon=2, ablate=frozenset({"affordance"}))]


@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: f"H{o.horizon}-{o.rollout}-{'+'.join(o.ablate)}")
def test_a_remembered_decision_is_the_solved_one(kitchen, fresh, options):
    """Scenarios decided twice through the memo (the second a hit) and once without it, the three
    decisions equal field for field: every scenario and variant under the default options, every
    scenario in one variant each (in turn) under the others."""
    unmemoised = Reasoner(kitchen, memo_entries=0)
    cases = [(s, v) for s in SCENES for v in VARIANTS] if options == OPTIONS[0] else \
        [(s, VARIANTS[i % len(VARIANTS)]) for i, s in enumerate(SCENES)]
    for s, v in cases:
        c = parse_chain(chain(s, v))
        first, again = fresh.decide(c, options), fresh.decide(c, options)
        assert first == again == unmemoised.decide(c, options), (s.name, v)
    assert fresh.memo.hits >= len(cases)
    assert unmemoised.memo.hits == 0 and not unmemoised.memo.answers


def test_options_that_change_the_answer_are_part_of_the_key(fresh):
    c = parse_chain(scene("busy", 8, 3))
    for options in OPTIONS:
        fresh.decide_event(c, 2, options)
    assert fresh.memo.hits == 0 and len(fresh.memo.answers) == len(OPTIONS)
    fresh.decide_event(c, 2, Options(horizon=1, top_k=3))  # top_k is decoding alone
    assert fresh.memo.hits == 1


def test_the_same_states_at_another_event_are_another_decision(fresh):
    """The facts hold the event numbers: equal relations at other k are not looked up."""
    document = scene("resting", 6, 4)
    for event in document["events"][1:]:  # the same relations at every event
        event["relations"] = document["events"][0]["relations"]
    c: EventChain = parse_chain(document)
    decisions = [fresh.decide_event(c, k, Options(horizon=1)) for k in (1, 2, 3)]
    assert fresh.memo.hits == 0 and [d.current.k for d in decisions] == [1, 2, 3]


def test_explained_decisions_are_not_kept(fresh):
    c = parse_chain(scene("friendly", 5, 2))
    fresh.decide_event(c, 1, Options(horizon=1, explain=True))
    assert not fresh.memo.answers
    assert fresh.decide_event(c, 1, Options(horizon=1, explain=True)).explanation is not None


def test_the_memo_is_bounded_least_recently_used_first(kitchen):
    reasoner = Reasoner(kitchen, memo_entries=3)
    c = parse_chain(scene("busy", 6, 6))
    for k in range(5):
        reasoner.decide_event(c, k, Options(horizon=1))
    assert len(reasoner.memo.answers) == 3
    reasoner.decide_event(c, 2, Options(horizon=1))  # kept: a hit, now the most recent
    reasoner.decide_event(c, 0, Options(horizon=1))  # dropped long ago: solved again
    assert (reasoner.memo.hits, reasoner.memo.misses) == (1, 6)


def test_negative_bound_is_refused():
    with pytest.raises(ValueError, match="memo entries must be >= 0"):
        Memo(-1)
