"""Sessions: a robot appends events (or frames of detections) and gets the latest decision."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel, ConfigDict, Field

from kb.decision import SessionDecision, segments
from kb.errors import ChainError, Problem
from kb.reasoner import MAX_HORIZON, MAX_TOP_K
from kb.vocabulary import DEFAULT_DOMAIN
from service.body import HTTPProblem, read_json
from service.deps import State
from service.session_store import SessionsFull
from service.workers import decide_tail

router = APIRouter(prefix="/v1/sessions", tags=["sessions"])


class NewSession(BaseModel):
    model_config = ConfigDict(extra="forbid")
    domain: str = DEFAULT_DOMAIN
    horizon: Annotated[int, Field(ge=0, le=MAX_HORIZON)] = 3
    top_k: Annotated[int, Field(ge=0, le=MAX_TOP_K)] = 3
    explain: bool = False
    rollout: Literal["greedy", "joint"] = "greedy"


def _session(state, sid: str):
    session = state.sessions.get(sid)
    if session is None:
        raise HTTPProblem(404, f"no session {sid!r} (expired, deleted or never made)")
    return session


@router.post("", status_code=201, summary="Start a session")
async def create(body: NewSession, state: State) -> dict[str, Any]:
    from kb.knowledge import domain_files
    domain_files(body.domain, state.root)  # an unknown domain fails now, not at the first append
    try:
        session = state.sessions.create(body.domain, {**body.model_dump(exclude={"domain"}),
                                                      "time_limit": state.settings.solve_timeout})
    except SessionsFull as exc:
        raise HTTPProblem(429, str(exc), {"Retry-After": "60"}) from exc
    return {"id": session.id, "domain": session.domain, "options": session.options}


@router.post("/{sid}/events", summary="Append events or frames; the decision for the latest event",
             response_model=SessionDecision, response_model_exclude_unset=True)
async def append(sid: str, request: Request, state: State) -> SessionDecision:
    session = _session(state, sid)
    body = await read_json(request, int(state.settings.max_body_mb * 1e6))
    if not isinstance(body, dict):
        raise ChainError([Problem("body", "an object with `events` (and new `objects`) or `frames`")])
    async with session.lock:
        return await _append(session, sid, body, state)


async def _append(session, sid: str, body: dict[str, Any], state) -> SessionDecision:
    sizes = len(session.objects), len(session.events), len(session.frames)
    session.append(body, state.settings.max_session_events)
    from_k = 0 if session.frames else sizes[1]
    try:
        (decision, per_event, chain), _ = await state.submit(decide_tail, session.document(from_k), session.options,
                                                          from_k)
    except BaseException:
        session.rollback(*sizes)  # a rejected append leaves the session as it was
        raise
    session.per_event = [e for e in session.per_event if e.k < from_k] + per_event
    perceived = {"chain": chain} if chain is not None else {}  # left out for sessions fed events
    if chain is not None:
        session.perceived = chain
    return SessionDecision(**decision.fields(), domain=session.domain, **perceived, session=sid,
                           events=len(session.per_event), segments=segments(session.per_event))


@router.get("/{sid}", summary="The chain so far and its segments")
async def read(sid: str, state: State) -> dict[str, Any]:
    session = _session(state, sid)
    chain = session.perceived or session.document()
    return {"id": sid, "domain": session.domain, "options": session.options, "chain": chain,
            "per_event": [e.data() for e in session.per_event],
            "segments": [s.data() for s in segments(session.per_event)]}


@router.delete("/{sid}", status_code=204, summary="End a session")
async def delete(sid: str, state: State) -> Response:
    if not state.sessions.delete(sid):
        raise HTTPProblem(404, f"no session {sid!r}")
    return Response(status_code=204)
