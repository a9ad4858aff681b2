"""Per-request context as plain ASGI middleware: the request id in and out, metrics, the access log.

Plain ASGI rather than ``@app.middleware("http")``: Starlette's BaseHTTPMiddleware runs every
request through an extra task group and memory streams, which cost about a third of the
cached path's time and stretched its latency tail.
"""

from __future__ import annotations

import logging
import time
import uuid
from typing import Any

from starlette.exceptions import HTTPException

log = logging.getLogger("esec_lam.http")

_HEADER = b"x-request-id"


def _limited(scope: dict, receive: Any, limit: int) -> Any:
    """``receive`` that ends a body past ``limit`` bytes with 413, whatever the route (uploads,
    multipart or video/*, have their own limit, applied as they stream: service.body)."""
    headers = dict(scope["headers"])
    kind = headers.get(b"content-type", b"").split(b";")[0].strip().lower()
    if kind.startswith((b"multipart/", b"video/")):
        return receive
    too_large = HTTPException(413, f"the body exceeds the limit of {limit / 1e6:g} MB")
    declared = headers.get(b"content-length", b"")
    size = 0

    async def limited() -> dict:
        nonlocal size
        if declared.isdigit() and int(declared) > limit:
            raise too_large
        message = await receive()
        size += len(message.get("body", b""))
        if size > limit:
            raise too_large
        return message

    return limited


class RequestContext:
    def __init__(self, app: Any):
        self.app = app

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        given = next((v for k, v in scope["headers"] if k == _HEADER), b"")
        rid = given.decode("latin-1") or uuid.uuid4().hex[:16]
        scope.setdefault("state", {})["request_id"] = rid  # request.state.request_id downstream
        status = 500
        start = time.perf_counter()

        async def send_with_id(message: dict) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
                headers = list(message.get("headers", ()))
                if not any(k.lower() == _HEADER for k, _ in headers):  # error responses carry it already
                    headers.append((_HEADER, rid.encode("latin-1")))
                message["headers"] = headers
            await send(message)

        service = getattr(scope["app"].state, "service", None) if "app" in scope else None
        if service is not None:
            receive = _limited(scope, receive, int(service.settings.max_body_mb * 1e6))
        try:
            await self.app(scope, receive, send_with_id)
        finally:
            elapsed = time.perf_counter() - start
            endpoint = getattr(scope.get("route"), "path", "unmatched")
            if service is not None:
                service.metrics.requests.labels(endpoint, scope["method"], str(status)).inc()
                service.metrics.latency.labels(endpoint).observe(elapsed)
            log.info("%s %s %s %d %.1fms", rid, scope["method"], scope["path"], status, elapsed * 1000)
