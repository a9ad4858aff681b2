"""Progress of a video being perceived, streamed to the client as NDJSON while a worker runs.

A client that sends ``Accept: application/x-ndjson`` with an upload to POST /v1/infer gets one JSON
object a line: ``{"progress": {...}}`` as frames are perceived, then ``{"result": <the decision>,
"kb_version": ...}`` or ``{"error": {"status", "detail", "request_id"}}`` (the error the plain request
would have been answered with). Every other client gets the plain JSON answer, as before.

The worker is another process (service.workers): it reports through a small file in the upload's
temporary folder, which the server reads while it waits. A file, because the pool's processes
share nothing else with the server, and a missed update costs nothing (the next one says more).
"""

from __future__ import annotations

import asyncio
import json
import os
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the workers import this module, and need no web framework
    from fastapi import Request

NDJSON = "application/x-ndjson"
#: how often the server looks at the file, and the worker writes it at most (seconds)
POLL = 0.2
EVERY = 0.1

#: the stream's lines, for OpenAPI
SCHEMA = {"description": "Accept: application/x-ndjson with an upload (video or archive): one JSON object a "
                         "line, {\"progress\": {\"phase\": \"perceiving\" | \"deciding\", \"frames_done\": int, "
                         "\"frames_total\": int | null}} while the video is perceived, then {\"result\": <the "
                         "decision, as application/json answers it>, \"kb_version\": str} or {\"error\": {\"status\": "
                         "int, \"detail\": ..., \"request_id\": str}}, the error the plain request answers with",
          "schema": {"type": "string", "format": "ndjson"}}


def wants_progress(request: Request) -> bool:
    return NDJSON in request.headers.get("accept", "")


class ProgressFile:
    """Frames done and in all, written by the worker (atomically: the server never reads half a file)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.last = 0.0
        self.done, self.total = 0, None

    def __call__(self, done: int, total: int | None) -> None:
        self.done, self.total = done, total
        now = time.monotonic()
        if now - self.last >= EVERY or (total is not None and done >= total):
            self.last = now
            self._write("perceiving", done, total)

    def finish(self) -> None:
        """Every frame that is read has been: the decision is being made."""
        self._write("deciding", self.done, self.done)

    def _write(self, phase: str, done: int, total: int | None) -> None:
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        try:
            tmp.write_text(json.dumps({"phase": phase, "frames_done": done, "frames_total": total}))
            os.replace(tmp, self.path)
        except OSError:  # the client went away and its folder with it: nobody reads this any more
            pass

    @staticmethod
    def read(path: str | Path) -> dict[str, Any] | None:
        try:
            return json.loads(Path(path).read_text())
        except (OSError, ValueError):
            return None


async def error_of(request: Request, exc: Exception) -> dict[str, Any]:
    """The error body (and status) the app's own handlers give ``exc``: a streamed error reads like any other."""
    handlers = request.app.exception_handlers
    handler = next(handlers[c] for c in type(exc).__mro__ if c in handlers)
    response = await handler(request, exc)
    return {"status": response.status_code, **json.loads(response.body)}


def _line(value: Any) -> bytes:
    return json.dumps(value, separators=(",", ":")).encode() + b"\n"


async def stream(request: Request, task: asyncio.Task, path: Path, serialise: Callable[[Any], bytes],
                 cleanup: Callable[[], None]) -> AsyncIterator[bytes]:
    """The NDJSON lines of ``task`` (a ``ServiceState.submit``), its progress read from ``path``;
    ``cleanup`` runs when the stream ends, the client gone or not."""
    try:
        last = None
        while True:
            finished, _ = await asyncio.wait({task}, timeout=POLL)
            now = ProgressFile.read(path)
            if now is not None and now != last:
                last = now
                yield _line({"progress": now})
            if finished:
                break
        try:
            answer, pool = task.result()
        except Exception as exc:  # every error is the client's to read, as the handlers put it
            yield _line({"error": await error_of(request, exc)})
            return
        yield b'{"result":' + serialise(answer) + b',"kb_version":' + json.dumps(pool.version).encode() + b"}\n"
    finally:
        if not task.done():  # the client went away: the worker finishes, nobody reads its answer
            task.add_done_callback(lambda t: t.cancelled() or t.exception())
        cleanup()
