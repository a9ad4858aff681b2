"""Decisions remembered on the exact facts they were solved from: a bounded LRU of answers.

A decision is a function of its facts (kb.facts: the objects and the states of events k-1 and k,
the event numbers included, and the summary of the events before them where the rules read it),
of the look-ahead's steps, the rollout mode and the ablations: the
same input grounds the same program and clingo solves it the same way. Events are decided again
with the same facts whenever a chain is re-sent with one more event (``/v1/infer`` of a growing
chain decides every event of it), a session's append is retried, or an evaluation runs several
experiments over the same episodes; each of those decisions is then a lookup. Consecutive events
of one chain differ by construction, so a stream of new events gains nothing and pays one hash.

The key is a BLAKE2b digest of the facts and of the options that change the answer, so an entry
costs its answer's atoms and 32 bytes, whatever the size of the scene; at most ``entries`` are
kept, the least recently used dropped first. Answers that carry an explanation (their proof
structures belong to the Control that solved them) are not kept.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from kb.reasoner import Answer

#: entries of a Reasoner's memo unless it is given another bound (0: none kept)
DEFAULT_ENTRIES = 512


def memo_key(facts: str, *parts: object) -> bytes:
    """The digest of one decision's facts and of whatever else (steps, mode, ablations) fixes its answer."""
    h = hashlib.blake2b(facts.encode(), digest_size=32)
    h.update(repr(parts).encode())
    return h.digest()


class Memo:
    """At most ``entries`` answers by key, least recently used out first; hits and misses counted."""

    def __init__(self, entries: int = DEFAULT_ENTRIES):
        if entries < 0:
            raise ValueError(f"memo entries must be >= 0, got {entries}")
        self.entries = entries
        self.answers: OrderedDict[bytes, Answer] = OrderedDict()
        self.hits = self.misses = 0
        self._lock = threading.Lock()  # a Reasoner may serve several threads

    def get(self, key: bytes) -> Answer | None:
        with self._lock:
            answer = self.answers.get(key)
            if answer is None:
                self.misses += 1
                return None
            self.answers.move_to_end(key)
            self.hits += 1
            return answer

    def put(self, key: bytes, answer: Answer) -> None:
        if self.entries == 0 or answer.supports is not None:
            return
        with self._lock:
            self.answers[key] = answer
            self.answers.move_to_end(key)
            while len(self.answers) > self.entries:
                self.answers.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self.answers.clear()
            self.hits = self.misses = 0
