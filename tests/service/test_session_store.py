"""The session store: what an append sends to a worker."""

from __future__ import annotations

from pathlib import Path

import kb
from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.testing.scenes import scene
from service import workers
from service.session_store import Session


def _session(events: int) -> Session:
    document = scene("busy", 6, events=events)
    session = Session("s", document["domain"], {"horizon": 3, "explain": True})
    session.append({"objects": document["objects"], "events": document["events"]}, max_events=100)
    return session


def test_an_append_sends_only_the_events_it_decides():
    session = _session(9)
    window, first_k = session.tail(7)
    assert first_k == 6 and window["events"] == session.events[6:]
    assert [e["k"] for e in window["events"]] == [6, 7, 8]
    assert window["objects"] == session.objects
    assert session.tail(0) == (session.document(), 0) and session.tail(1)[1] == 0


def test_a_windowed_append_decides_as_the_whole_chain():
    session = _session(9)
    reasoner, options = Reasoner(KnowledgeBase.load("kitchen")), Options(**session.options)
    whole = reasoner.decide_tail(parse_chain(session.document()), 7, options)
    document, first_k = session.tail(7)
    workers._init(str(Path(kb.__file__).parent))
    try:  # as a worker decides it: the events before 6 stood in for by placeholders there
        window = workers.decide_tail(document, session.options, 7, first_k)
    finally:
        workers._REASONERS.clear()
    assert window[0] == whole[0] and window[1] == whole[1]
    assert window[0].explanation is not None
