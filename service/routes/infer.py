"""POST /v1/infer: an esec/1 chain, detections, or a video in; the decision out (CONTRACT section 3)."""

from __future__ import annotations

import asyncio
import shutil
import tempfile
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response, StreamingResponse

from kb.decision import Decision, to_json
from kb.errors import ChainError, Problem
from kb.schema import EventChain
from kb.vocabulary import DEFAULT_DOMAIN
from service.archive import is_archive, unpack
from service.body import parse_json, read_bytes, save_video
from service.deps import DecisionQuery, State
from service.problems import problems
from service.progress import NDJSON, SCHEMA, stream, wants_progress
from service.workers import decide_document, decide_video

router = APIRouter(prefix="/v1", tags=["inference"])

EXAMPLE = {"format": "esec/1", "domain": DEFAULT_DOMAIN,
           "objects": [{"id": "hand", "category": "hand", "score": 0.97}, {"id": "cup", "category": "cup"},
                       {"id": "table", "category": "table"}],
           "events": [{"k": 0, "relations": [
               {"type": "contact", "subject": "hand", "object": "cup", "value": "N", "confidence": 0.9},
               {"type": "dsr", "subject": "hand", "object": "cup", "value": "getting_close", "confidence": 0.8},
               {"type": "contact", "subject": "cup", "object": "table", "value": "T", "confidence": 0.95},
               {"type": "ssr", "subject": "cup", "object": "table", "value": "on", "confidence": 0.9}]},
               {"k": 1, "relations": [
               {"type": "contact", "subject": "hand", "object": "cup", "value": "T", "confidence": 0.92},
               {"type": "dsr", "subject": "hand", "object": "cup", "value": "halting_together", "confidence": 0.8},
               {"type": "contact", "subject": "cup", "object": "table", "value": "T", "confidence": 0.95},
               {"type": "ssr", "subject": "cup", "object": "table", "value": "on", "confidence": 0.9}]}]}

BODY = {"requestBody": {"required": True, "content": {
    "application/json": {"schema": {"oneOf": [{"$ref": "#/components/schemas/EventChain"},
                                              {"type": "object", "description": "detections/1 (CONTRACT section 2), "
                                               "COCO results, Something-Else or VISOR annotations"}]},
                         "example": EXAMPLE},
    "multipart/form-data": {"schema": {"type": "object", "required": ["file"], "properties": {
        "file": {"type": "string", "format": "binary", "description": "mp4, avi, webm or mkv; or a zip / tar "
                 "(.tar.gz) of a TUM RGB-D folder, a KIT Bimanual take or a detections/1 JSON with its depth files"},
        "profile": {"type": "string", "description": "a colour profile (JSON) for the object segmenter"}}}},
    "video/mp4": {"schema": {"type": "string", "format": "binary"}},
    "application/zip": {"schema": {"type": "string", "format": "binary"}}}}}


def respond(content: bytes, version: str) -> Response:
    return Response(content, media_type="application/json", headers={"X-KB-Version": version})


def serialise(decision: Decision) -> bytes:
    return to_json(decision).encode()


@router.post("/infer", openapi_extra=BODY, summary="Decide current, next and the rollout", response_model=Decision,
             response_model_exclude_unset=True,
             responses={200: {"content": {NDJSON: SCHEMA}}} | problems(413, 415, 422, 429, 503, 504))
async def infer(request: Request, state: State, decision: DecisionQuery,
                domain: Annotated[str | None, Query(description="override the input's domain")] = None,
                fps: Annotated[float | None, Query(gt=0, le=240, description="video: frames sampled a second")]
                = None,
                hands: Annotated[bool, Query(description="video: detect hands with MediaPipe")] = True,
                detections: Annotated[bool, Query(description="video or detections in: add `detections`, what "
                                                  "perception saw (detections/1, each detection with its track id)")]
                = False,
                ) -> Response:
    s = state.settings
    options = decision.as_dict(s.solve_timeout)
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if kind in ("application/json", ""):
        return await _infer_document(request, state, options, domain, detections)
    folder = tempfile.mkdtemp(prefix="esec-lam-upload-")
    streamed = False
    try:
        path, fields = await save_video(request, int(s.max_upload_mb * 1e6), Path(folder))
        if is_archive(path.name):  # a TUM RGB-D folder, a KIT take or detections with their depth files
            path = await asyncio.to_thread(unpack, path, Path(folder) / "input", int(s.max_upload_mb * 1e6))
        perception: dict[str, Any] = {"fps": fps, "hands": hands}
        if "profile" in fields:  # a colour profile for the object segmenter, as a form field
            profile = Path(folder) / "profile.json"
            profile.write_bytes(fields["profile"])
            perception["profile"] = str(profile)
        progress = Path(folder) / "progress.json" if wants_progress(request) else None

        async def decide() -> tuple[Decision, Any]:
            try:
                return await state.submit(decide_video, str(path), options, perception, domain, detections,
                                          progress and str(progress), kind="video")
            except ChainError as exc:  # named by the form's fields, never by the server's temporary files
                fields_of = {str(path): "file", perception.get("profile"): "profile"}
                raise ChainError([Problem(fields_of.get(p.loc, p.loc), p.msg.replace(folder + "/", ""))
                                  for p in exc.problems]) from exc

        if progress is None:
            answer, pool = await decide()
            return respond(serialise(answer), pool.version)
        task = asyncio.ensure_future(decide())
        await asyncio.sleep(0)  # a refusal at once (429, 503) is answered with its status, not in the stream
        if task.done():
            task.result()
        streamed = True
        return StreamingResponse(stream(request, task, progress, serialise, lambda: shutil.rmtree(folder, True)),
                                 media_type=NDJSON, headers={"X-KB-Version": state.pool.version if state.pool else ""})
    finally:
        if not streamed:
            shutil.rmtree(folder, ignore_errors=True)


async def _infer_document(request: Request, state: State, options: dict[str, Any], domain: str | None,
                          detections: bool) -> Response:
    raw = await read_bytes(request, int(state.settings.max_body_mb * 1e6))
    version = state.pool.version if state.pool else ""
    key = state.cache.key(version, f"infer:{domain}:{detections}", options, raw)
    cached = state.cache.get(key)
    state.metrics.cache.labels("hit" if cached is not None else "miss").inc()
    if cached is not None:
        return respond(cached, version)
    pending = state.pending.get(key)
    if pending is not None:  # the same request is being answered: share its answer
        content, served = await asyncio.shield(pending)
        return respond(content, served)
    future: asyncio.Future = asyncio.get_running_loop().create_future()
    state.pending[key] = future
    try:
        answer, pool = await state.submit(decide_document, parse_json(raw), options, domain, detections)
        content = serialise(answer)
        future.set_result((content, pool.version))
    except BaseException as exc:
        future.set_exception(exc)
        future.exception()  # retrieved: waiters re-raise it, nobody else needs to
        raise
    finally:
        del state.pending[key]
    if pool.version == version:
        state.cache.put(key, content)
    return respond(content, pool.version)


@router.get("/schema/esec", summary="The esec/1 event chain's JSON Schema")
async def esec_schema() -> dict[str, Any]:
    return EventChain.model_json_schema()
