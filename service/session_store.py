"""Sessions for robots that observe continuously: an event chain that grows one request at a time.

A session holds its objects and events (esec/1), or, when it is fed detections, the frames
(re-perceived as a whole on each append, since events are found over the whole stream),
and the current/next decided for each event so far, from which its segments follow.
Sessions expire after `session_ttl` seconds without use and are bounded in number and in
length; the store is in the server process (sessions do not survive a restart).
"""

from __future__ import annotations

import asyncio
import re
import secrets
import time
from dataclasses import dataclass, field
from typing import Any

from kb.decision import EventSummary
from kb.errors import ChainError, Problem


class SessionsFull(Exception):
    """No room for another session."""


class Conflict(Exception):
    """A re-sent event (same ``k``) or object (same id) differs from the one the session holds."""


@dataclass
class Session:
    id: str
    domain: str
    options: dict[str, Any]
    objects: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    frames: list[dict[str, Any]] = field(default_factory=list)        # detections/1 frames, when fed those
    size: dict[str, Any] = field(default_factory=dict)                # width/height/fps of those frames
    per_event: list[EventSummary] = field(default_factory=list)
    perceived: dict[str, Any] | None = None                            # the chain last perceived from frames
    #: appends to one session are answered one at a time, in order
    lock: asyncio.Lock = field(default_factory=asyncio.Lock, repr=False)
    created: float = field(default_factory=time.monotonic)
    used: float = field(default_factory=time.monotonic)

    def document(self) -> dict[str, Any]:
        """The session's input as a whole."""
        if self.frames:
            return {"format": "detections/1", "domain": self.domain, **self.size, "frames": self.frames}
        return {"format": "esec/1", "domain": self.domain, "objects": self.objects, "events": self.events}

    def tail(self, from_k: int) -> tuple[dict[str, Any], int]:
        """What a worker needs to decide events ``from_k`` on: the session's input from event k-1 on
        (a decision reads events k-1 and k only, and the earlier ones were checked when appended), and
        the number of events left out before it (the worker stands empty placeholders in for them,
        service.workers.decide_tail), so an append ships the same at event 10 and at event 10,000.
        Frames go whole: events are found over the whole stream."""
        if self.frames:
            return self.document(), 0
        kept = max(0, from_k - 1)
        return {"format": "esec/1", "domain": self.domain, "objects": self.objects, "events": self.events[kept:]}, kept

    def append(self, body: dict[str, Any], max_events: int) -> Appended:
        """Add events (esec/1 style, with any new objects) or frames of detections.

        Events are numbered by ``k`` (or, without it, after the last one): an event re-sent under
        a ``k`` the session holds must be the same event (a client's retry; it is not added
        again), else :class:`Conflict`; new events continue at the next ``k``, a gap is a
        ChainError. Frames likewise by their ``frame`` number. Nothing changes when an append
        is rejected."""
        if "frames" in body:
            return self._append_frames(body, max_events)
        if self.frames:
            raise ChainError([Problem("events", "this session is fed detections, not events")])
        events = body.get("events")
        if not isinstance(events, list) or not events:
            raise ChainError([Problem("events", "give a non-empty list of events (or frames of detections)")])
        objects = body.get("objects", [])
        if not isinstance(objects, list):
            raise ChainError([Problem("objects", "a list of objects")])
        known = {o["id"]: o for o in self.objects}
        new_objects = []
        for i, o in enumerate(objects):
            if isinstance(o, dict) and o.get("id") in known:
                if known[o["id"]] != o:
                    raise Conflict(f"objects[{i}]: object {o['id']!r} is in the session with other fields "
                                   f"({known[o['id']]})")
            else:
                new_objects.append(o)
        fresh, last, index = [], None, {}
        for i, e in enumerate(events):
            if not isinstance(e, dict):
                raise ChainError([Problem(f"events[{i}]", "an event object")])
            k = e.get("k", len(self.events) + len(fresh) if last is None else last + 1)
            if not isinstance(k, int) or isinstance(k, bool) or k < 0:
                raise ChainError([Problem(f"events[{i}].k", f"a non-negative integer, got {k!r}")])
            if last is not None and k != last + 1:
                raise ChainError([Problem(f"events[{i}].k", f"k={k} after k={last}: events are numbered "
                                                            f"consecutively, expected k={last + 1}")])
            event = {**e, "k": k}
            if k < len(self.events):
                if self.events[k] != event:
                    raise Conflict(f"events[{i}]: event k={k} is already in the session with other content; a "
                                   f"retry must send the same event")
            elif k == len(self.events) + len(fresh):
                index[k] = i
                fresh.append(event)
            else:
                raise ChainError([Problem(f"events[{i}].k", f"k={k} leaves a gap: the session holds k=0.."
                                                            f"{len(self.events) - 1}, expected k={len(self.events)}"
                                                            if self.events else
                                                            f"k={k} leaves a gap: a session starts at k=0")])
            last = k
        if len(self.events) + len(fresh) > max_events:
            raise ChainError([Problem("events", f"a session holds at most {max_events} events")])
        self.objects.extend(new_objects)
        self.events.extend(fresh)
        return Appended(len(fresh), last, index)

    def _append_frames(self, body: dict[str, Any], max_events: int) -> Appended:
        if self.events:
            raise ChainError([Problem("frames", "this session is fed events, not detections")])
        frames = body["frames"]
        if not isinstance(frames, list):
            raise ChainError([Problem("frames", "a list of frames of detections")])
        for key in ("width", "height", "fps"):
            if key in body and self.size.get(key, body[key]) != body[key]:
                raise ChainError([Problem(key, f"differs from the session's {self.size[key]}")])
        stored = {f.get("frame"): f for f in self.frames if isinstance(f, dict)}
        newest = self.frames[-1].get("frame") if self.frames and isinstance(self.frames[-1], dict) else None
        fresh, index = [], {}
        for i, f in enumerate(frames):
            number = f.get("frame") if isinstance(f, dict) else None
            if isinstance(number, int) and number in stored:
                if stored[number] != f:
                    raise Conflict(f"frames[{i}]: frame {number} is already in the session with other detections; "
                                   f"a retry must send the same frame")
                continue
            if isinstance(number, int) and isinstance(newest, int) and number < newest:
                raise ChainError([Problem(f"frames[{i}].frame", f"frame {number} is before the session's last "
                                                                f"frame {newest}")])
            index[len(self.frames) + len(fresh)] = i
            fresh.append(f)
        if len(self.frames) + len(fresh) > max_events:
            raise ChainError([Problem("frames", f"a session holds at most {max_events} frames")])
        self.size.update({key: body[key] for key in ("width", "height", "fps") if key in body})
        self.frames.extend(fresh)
        return Appended(len(fresh), None, index)

    def rollback(self, objects: int, events: int, frames: int) -> None:
        """Undo an append whose input was rejected (nothing half-written stays)."""
        del self.objects[objects:], self.events[events:], self.frames[frames:]


@dataclass(frozen=True)
class Appended:
    """What an append added: how many events (or frames), the last ``k`` the request named, and
    for each added position in the session the index it had in the request."""

    added: int
    last: int | None
    index: dict[int, int]

    def located(self, problem: Problem, key: str) -> Problem:
        """A problem found in the session's whole document, located in the request instead."""
        m = re.match(rf"{key}\[(\d+)\](.*)", problem.loc)
        if m and int(m[1]) in self.index:
            return Problem(f"{key}[{self.index[int(m[1])]}]{m[2]}", problem.msg)
        return problem


class SessionStore:
    def __init__(self, ttl: float, max_sessions: int):
        self.ttl = ttl
        self.max_sessions = max_sessions
        self.sessions: dict[str, Session] = {}

    def expire(self) -> int:
        now = time.monotonic()
        old = [sid for sid, s in self.sessions.items() if now - s.used > self.ttl]
        for sid in old:
            del self.sessions[sid]
        return len(old)

    def create(self, domain: str, options: dict[str, Any]) -> Session:
        self.expire()
        if len(self.sessions) >= self.max_sessions:
            raise SessionsFull(f"at most {self.max_sessions} sessions at once")
        session = Session(secrets.token_urlsafe(12), domain, options)
        self.sessions[session.id] = session
        return session

    def get(self, sid: str) -> Session | None:
        self.expire()
        session = self.sessions.get(sid)
        if session is not None:
            session.used = time.monotonic()
        return session

    def delete(self, sid: str) -> bool:
        return self.sessions.pop(sid, None) is not None
