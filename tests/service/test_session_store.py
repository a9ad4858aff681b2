"""The session store: what an append sends to a worker."""

from __future__ import annotations

from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.testing.scenes import scene
from service.session_store import Session


def _session(events: int) -> Session:
    document = scene("busy", 6, events=events)
    session = Session("s", document["domain"], {"horizon": 3, "explain": True})
    session.append({"objects": document["objects"], "events": document["events"]}, max_events=100)
    return session


def test_an_append_sends_the_events_it_decides_and_placeholders_before():
    session = _session(9)
    window = session.document(from_k=7)
    assert [len(e["relations"]) for e in window["events"][:6]] == [0] * 6
    assert window["events"][6:] == session.events[6:]
    assert [e["k"] for e in window["events"]] == list(range(9))


def test_a_windowed_append_decides_as_the_whole_chain():
    session = _session(9)
    reasoner, options = Reasoner(KnowledgeBase.load("kitchen")), Options(**session.options)
    whole = reasoner.decide_tail(parse_chain(session.document()), 7, options)
    window = reasoner.decide_tail(parse_chain(session.document(from_k=7)), 7, options)
    assert window[0] == whole[0] and window[1] == whole[1]
    assert window[0].explanation is not None
