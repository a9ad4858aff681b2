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
from service.problems import problems
from service.session_store import Conflict, SessionsFull
from service.workers import decide_tail

router = APIRouter(prefix="/v1/sessions", tags=["sessions"])


class NewSession(BaseModel):
    model_config = ConfigDict(extra="forbid")
    domain: str = DEFAULT_DOMAIN
    horizon: Annotated[int, Field(ge=0, le=MAX_HORIZON)] = 3
    top_k: Annotated[int, Field(ge=0, le=MAX_TOP_K)] = 3
    explain: bool = False
    rollout: Literal["greedy", "joint"] = "greedy"


APPEND = {"requestBody": {"required": True, "content": {"application/json": {"schema": {
    "type": "object", "description": "events (esec/1, with the objects they introduce) or frames of detections "
                                     "(detections/1); an event re-sent under a k the session holds must be the same",
    "properties": {
        "objects": {"type": "array", "items": {"$ref": "#/components/schemas/ObjectSpec"}},
        "events": {"type": "array", "minItems": 1, "items": {"$ref": "#/components/schemas/Event"},
                   "description": "consecutive k, continuing the session's (k may be left out)"},
        "frames": {"type": "array", "items": {"type": "object"}, "description": "detections/1 frames"},
        "width": {"type": "integer", "minimum": 1}, "height": {"type": "integer", "minimum": 1},
        "fps": {"type": "number", "exclusiveMinimum": 0}}},
    "example": {"objects": [{"id": "hand", "category": "hand"}, {"id": "cup", "category": "cup"}],
                "events": [{"k": 0, "relations": [{"type": "contact", "subject": "hand", "object": "cup",
                                                   "value": "N", "confidence": 0.9}]}]}}}}}


def _session(state, sid: str):
    session = state.sessions.get(sid)
    if session is None:
        raise HTTPProblem(404, f"no session {sid!r} (expired, deleted or never made)")
    return session


LINKS = {name: {"operationId": op, "parameters": {"sid": "$response.body#/id"}}
         for name, op in (("AppendEvents", "append_events"), ("ReadSession", "read_session"),
                          ("EndSession", "end_session"))}


@router.post("", status_code=201, summary="Start a session", operation_id="create_session",
             responses={201: {"links": LINKS}, **problems(413, 422, 429)})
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
             operation_id="append_events", openapi_extra=APPEND, responses=problems(404, 409, 413, 422, 429, 503, 504),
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
    try:
        appended = session.append(body, state.settings.max_session_events)
    except Conflict as exc:
        raise HTTPProblem(409, str(exc)) from exc
    if not appended.added and appended.last is not None:  # a retry of events the session holds
        return await _answer_again(session, sid, appended.last, state)
    from_k = 0 if session.frames else sizes[1]
    try:
        document, first_k = session.tail(from_k)
        (decision, per_event, chain, library), _ = await state.submit(decide_tail, document, session.options, from_k,
                                                                      first_k)
    except ChainError as exc:
        session.rollback(*sizes)  # a rejected append leaves the session as it was
        key = "frames" if session.frames or "frames" in body else "events"
        raise ChainError([appended.located(p, key) for p in exc.problems]) from exc
    except BaseException:
        session.rollback(*sizes)
        raise
    session.per_event = [e for e in session.per_event if e.k < from_k] + per_event
    perceived = {"chain": chain} if chain is not None else {}  # left out for sessions fed events
    if chain is not None:
        session.perceived = chain
    learned = {"library": library} if library else {}
    return SessionDecision(**decision.fields(), domain=session.domain, **learned, **perceived, session=sid,
                           events=len(session.per_event), segments=segments(session.per_event))


async def _answer_again(session, sid: str, k: int, state) -> SessionDecision:
    """The answer an append ending at event k had: the decision for k over the chain up to it."""
    document, first_k = session.tail(k)
    document = {**document, "events": document["events"][:k + 1 - first_k]} if "events" in document else document
    (decision, _, _, library), _ = await state.submit(decide_tail, document, session.options, k, first_k)
    return SessionDecision(**decision.fields(), domain=session.domain, **({"library": library} if library else {}),
                           session=sid, events=k + 1,
                           segments=segments(session.per_event[:k + 1]))


@router.get("/{sid}", summary="The chain so far and its segments", operation_id="read_session",
            responses=problems(404))
async def read(sid: str, state: State) -> dict[str, Any]:
    session = _session(state, sid)
    chain = session.perceived or session.document()
    return {"id": sid, "domain": session.domain, "options": session.options, "chain": chain,
            "per_event": [e.data() for e in session.per_event],
            "segments": [s.data() for s in segments(session.per_event)]}


@router.delete("/{sid}", status_code=204, summary="End a session", operation_id="end_session",
               responses=problems(404))
async def delete(sid: str, state: State) -> Response:
    if not state.sessions.delete(sid):
        raise HTTPProblem(404, f"no session {sid!r}")
    return Response(status_code=204)
