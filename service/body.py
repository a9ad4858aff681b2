"""Request bodies read as streams, within limits: nothing is read whole into memory first.

JSON bodies are read chunk by chunk up to `max_body` bytes; a video or archive upload
(multipart form data, field `file`, or a raw ``video/*``, ``application/zip``, ``application/x-tar``
or ``application/gzip`` body) is streamed to a temporary file up to `max_upload` bytes. Past a
limit the request ends with 413 at once, whatever the client declared; a body of another type
ends with 415.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

from python_multipart.multipart import MultipartParser, parse_options_header
from starlette.requests import Request

from kb.errors import ChainError, Problem
from perception.formats.rosbag import SUFFIX as ROSBAG
from perception.video import SUFFIXES
from service.archive import MEDIA, is_archive


class HTTPProblem(Exception):
    """An HTTP error the client caused, with its status and reason."""

    def __init__(self, status: int, reason: str, headers: dict[str, str] | None = None):
        super().__init__(reason)
        self.status = status
        self.reason = reason
        self.headers = headers or {}


def _too_large(limit: int) -> HTTPProblem:
    return HTTPProblem(413, f"the body exceeds the limit of {limit / 1e6:g} MB")


async def read_bytes(request: Request, limit: int) -> bytes:
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise _too_large(limit)
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise _too_large(limit)
        chunks.append(chunk)
    return b"".join(chunks)


def parse_json(raw: bytes) -> Any:
    try:
        return json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ChainError([Problem("body", f"not JSON: {exc}")]) from exc


async def read_json(request: Request, limit: int) -> Any:
    return parse_json(await read_bytes(request, limit))


FIELD_LIMIT = 64 * 1024  # other form fields (a colour profile) are small text


async def save_video(request: Request, limit: int, folder: Path) -> tuple[Path, dict[str, bytes]]:
    """Stream an uploaded video to a file in ``folder``; returns its path and the form's other
    (small) fields."""
    content_type, params = parse_options_header(request.headers.get("content-type", ""))
    kind = content_type.decode().lower()
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit + 64 * 1024:
        raise _too_large(limit)
    if kind.startswith("video/"):
        suffix = {"video/mp4": ".mp4", "video/x-msvideo": ".avi", "video/webm": ".webm",
                  "video/x-matroska": ".mkv"}.get(kind)
        if suffix is None:
            raise HTTPProblem(415, f"unsupported video type {kind}; send mp4, avi, webm or mkv")
        return await _save_stream(request, limit, folder, suffix), {}
    if kind in MEDIA:  # an archive (a TUM RGB-D folder, a KIT take, detections with depth files)
        return await _save_stream(request, limit, folder, MEDIA[kind]), {}
    if kind != "multipart/form-data" or b"boundary" not in params:
        raise HTTPProblem(415, f"unsupported media type {kind or '(none)'}; send application/json (esec/1 or "
                               "detections/1), a video as multipart/form-data (field 'file') or video/*, or a zip "
                               "or tar archive")
    return await _save_multipart(request, params[b"boundary"], limit, folder)


async def _save_stream(request: Request, limit: int, folder: Path, suffix: str) -> Path:
    """The raw body streamed to a file ending in ``suffix``."""
    path = Path(tempfile.mkstemp(suffix=suffix, dir=folder)[1])
    size = 0
    with path.open("wb") as out:
        async for chunk in request.stream():
            size += len(chunk)
            if size > limit:
                raise _too_large(limit)
            out.write(chunk)
    return path


async def _save_multipart(request: Request, boundary: bytes, limit: int,
                          folder: Path) -> tuple[Path, dict[str, bytes]]:
    state: dict[str, Any] = {"name": b"", "filename": None, "out": None, "path": None, "size": 0, "header": b"",
                             "value": b""}
    fields: dict[str, bytearray] = {}

    def on_header_field(data: bytes, start: int, end: int) -> None:
        state["header"] = data[start:end].lower()

    def on_header_value(data: bytes, start: int, end: int) -> None:
        state["value"] += data[start:end]

    def on_header_end() -> None:
        if state["header"] == b"content-disposition":
            _, params = parse_options_header(state["value"])
            state["name"] = params.get(b"name", b"")
            state["filename"] = params.get(b"filename")
        state["value"] = b""

    def on_headers_finished() -> None:
        if state["name"] == b"file" and state["path"] is None:
            name = (state["filename"] or b"upload.mp4").decode(errors="replace")
            suffix = Path(name).suffix.lower()
            if is_archive(name):
                suffix = ".tar.gz" if name.lower().endswith(".tar.gz") else suffix
            elif suffix not in (*SUFFIXES, ROSBAG):
                raise HTTPProblem(415, f"unsupported video type {suffix or '(none)'} ({name}); "
                                       f"supported: {', '.join(SUFFIXES)}, a ROS bag ({ROSBAG}), or a zip or tar "
                                       "archive")
            state["path"] = Path(tempfile.mkstemp(suffix=suffix, dir=folder)[1])
            state["out"] = state["path"].open("wb")

    def on_part_data(data: bytes, start: int, end: int) -> None:
        if state["out"] is not None and state["name"] == b"file":
            state["size"] += end - start
            if state["size"] > limit:
                raise _too_large(limit)
            state["out"].write(data[start:end])
        elif state["name"]:
            value = fields.setdefault(state["name"].decode(errors="replace"), bytearray())
            value += data[start:end]
            if len(value) > FIELD_LIMIT:
                raise HTTPProblem(413, f"form field {state['name'].decode(errors='replace')!r} exceeds "
                                       f"{FIELD_LIMIT // 1024} KB")

    def on_part_end() -> None:
        if state["out"] is not None:
            state["out"].close()
            state["out"] = None
        state["name"] = b""

    parser = MultipartParser(boundary, {
        "on_header_field": on_header_field, "on_header_value": on_header_value, "on_header_end": on_header_end,
        "on_headers_finished": on_headers_finished, "on_part_data": on_part_data, "on_part_end": on_part_end})
    try:
        async for chunk in request.stream():
            parser.write(chunk)
        parser.finalize()
    finally:
        if state["out"] is not None:
            state["out"].close()
    if state["path"] is None:
        raise ChainError([Problem("file", "the form has no field 'file' with a video")])
    return state["path"], {name: bytes(value) for name, value in fields.items()}
