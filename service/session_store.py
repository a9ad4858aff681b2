"""Sessions for robots that observe continuously: an event chain that grows one request at a time.

A session holds its objects and events (esec/1), or, when it is fed detections, the frames
(re-perceived as a whole on each append, since events are found over the whole stream),
and the current/next decided for each event so far, from which its segments follow.
Sessions expire after `session_ttl` seconds without use and are bounded in number and in
length; the store is in the server process (sessions do not survive a restart).
"""

from __future__ import annotations

import asyncio
import secrets
import time
from dataclasses import dataclass, field
from typing import Any

from kb.decision import EventSummary
from kb.errors import ChainError, Problem


class SessionsFull(Exception):
    """No room for another session."""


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

    def document(self, from_k: int = 0) -> dict[str, Any]:
        """The session's input; for deciding events ``from_k`` on, the events before k-1 are sent as
        empty placeholders (a decision reads events k-1 and k only, and they were checked when
        appended), so an append costs the same at event 10 and at event 1000."""
        if self.frames:
            return {"format": "detections/1", "domain": self.domain, **self.size, "frames": self.frames}
        kept = max(0, from_k - 1)
        events = [{"k": i, "relations": []} for i in range(kept)] + self.events[kept:]
        return {"format": "esec/1", "domain": self.domain, "objects": self.objects, "events": events}

    def append(self, body: dict[str, Any], max_events: int) -> None:
        """Add events (esec/1 style, with any new objects) or frames of detections."""
        if "frames" in body:
            if self.events:
                raise ChainError([Problem("frames", "this session is fed events, not detections")])
            for key in ("width", "height", "fps"):
                if key in body:
                    if self.size.get(key, body[key]) != body[key]:
                        raise ChainError([Problem(key, f"differs from the session's {self.size[key]}")])
                    self.size[key] = body[key]
            frames = list(body["frames"])
            if len(self.frames) + len(frames) > max_events:
                raise ChainError([Problem("frames", f"a session holds at most {max_events} frames")])
            self.frames.extend(frames)
            return
        if self.frames:
            raise ChainError([Problem("events", "this session is fed detections, not events")])
        events = body.get("events")
        if not isinstance(events, list) or not events:
            raise ChainError([Problem("events", "give a non-empty list of events (or frames of detections)")])
        if len(self.events) + len(events) > max_events:
            raise ChainError([Problem("events", f"a session holds at most {max_events} events")])
        known = {o["id"] for o in self.objects}
        new_objects = [o for o in body.get("objects", []) if isinstance(o, dict) and o.get("id") not in known]
        start = len(self.events)
        self.objects.extend(new_objects)
        # the caller may number the events or not; the session numbers them in order
        self.events.extend({**e, "k": start + i} if isinstance(e, dict) else e for i, e in enumerate(events))

    def rollback(self, objects: int, events: int, frames: int) -> None:
        """Undo an append whose input was rejected (nothing half-written stays)."""
        del self.objects[objects:], self.events[events:], self.frames[frames:]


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
