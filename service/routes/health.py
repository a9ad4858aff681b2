"""Liveness, readiness and Prometheus metrics; answered by the server itself, never queued."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse, PlainTextResponse
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from service.deps import State

router = APIRouter(tags=["health"])


@router.get("/healthz", summary="The process is alive")
async def healthz() -> dict[str, str]:
    return {"status": "ok"}


@router.get("/readyz", summary="A worker pool with a loaded knowledge base is serving",
            responses={503: {"description": "starting: no worker pool yet (Retry-After)"}})
async def readyz(state: State) -> JSONResponse:
    pool = state.pool
    if pool is None or (state.replacing is not None and not state.replacing.done()):
        return JSONResponse({"status": "starting"}, status_code=503, headers={"Retry-After": "1"})
    return JSONResponse({"status": "ready", "kb_version": pool.version, "generation": pool.generation,
                         "workers": state.settings.workers, "queue": state.inflight})


@router.get("/metrics", summary="Prometheus metrics", response_class=PlainTextResponse)
async def metrics(state: State) -> PlainTextResponse:
    return PlainTextResponse(generate_latest(state.metrics.registry).decode(), media_type=CONTENT_TYPE_LATEST)
