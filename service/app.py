"""The FastAPI application: `create_app(settings)`; `uvicorn --factory service.app:app` serves the default
(``app`` is a factory: the settings are read when the server starts, not at import).

The lifespan validates the knowledge base and starts the worker pool once; routers are thin
(service/routes/), the pipeline lives in service/pipeline.py and the workers. Every response
carries an `X-Request-ID` (the client's own, or a new one), also in the access log; every
error is JSON {"detail": ..., "request_id": ...}, and no client input makes a 500.
"""

from __future__ import annotations

import errno
import gc
import importlib.util
import logging
from collections.abc import AsyncIterator
from concurrent.futures.process import BrokenProcessPool
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from kb.errors import (
    ChainError,
    EsecError,
    PerceptionError,
    RuleError,
    SolveError,
    SolveTimeout,
    UnknownDomain,
    Unsatisfiable,
)
from kb.schema import EventChain
from service.body import HTTPProblem
from service.middleware import RequestContext
from service.problems import DESCRIPTIONS
from service.routes import drafts, health, infer, kb, sessions, ui
from service.settings import Settings
from service.state import ServiceState
from service.workers import WorkerOutOfMemory

log = logging.getLogger("esec_lam.http")


def _error(request: Request, status: int, detail, headers: dict[str, str] | None = None) -> JSONResponse:
    rid = getattr(request.state, "request_id", "")
    return JSONResponse({"detail": detail, "request_id": rid}, status_code=status,
                        headers={**(headers or {}), "X-Request-ID": rid})


#: errors answered with their message alone (the most specific class decides the status)
MESSAGE_STATUS: dict[type[Exception], int] = {SolveTimeout: 504, PerceptionError: 503, SolveError: 500, EsecError: 500}


def _handlers(app: FastAPI) -> None:
    @app.exception_handler(HTTPProblem)
    async def http_problem(request: Request, exc: HTTPProblem):
        return _error(request, exc.status, exc.reason, exc.headers)

    @app.exception_handler(StarletteHTTPException)
    async def http_exception(request: Request, exc: StarletteHTTPException):  # 404, 405 of the router
        return _error(request, exc.status_code, exc.detail, exc.headers)

    @app.exception_handler(ChainError)
    async def chain_error(request: Request, exc: ChainError):
        return _error(request, 422, [{"loc": p.loc, "msg": p.msg, "type": "input"} for p in exc.problems])

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, exc: RequestValidationError):
        return _error(request, 422, [{"loc": ".".join(str(p) for p in e["loc"]), "msg": e["msg"], "type": e["type"]}
                                     for e in exc.errors()])

    @app.exception_handler(RuleError)
    async def rule_error(request: Request, exc: RuleError):
        return _error(request, 422, [{"loc": f"{d.file}:{d.line}:{d.column}", "msg": d.message, "type": "rule",
                                      "severity": d.severity} for d in exc.diagnostics])

    @app.exception_handler(UnknownDomain)
    async def unknown_domain(request: Request, exc: UnknownDomain):
        return _error(request, 422, [{"loc": "domain", "msg": str(exc), "type": "domain"}])

    @app.exception_handler(Unsatisfiable)
    async def unsatisfiable(request: Request, exc: Unsatisfiable):  # the domain's rules reject every answer
        return _error(request, 422, [{"loc": "domain", "msg": str(exc), "type": "rules"}])

    @app.exception_handler(BrokenProcessPool)
    async def broken_pool(request: Request, exc: BrokenProcessPool):
        # a worker died (killed, out of memory): ServiceState.submit started a fresh pool; retry
        return _error(request, 503, "a worker process died; the pool was restarted", {"Retry-After": "1"})

    @app.exception_handler(WorkerOutOfMemory)
    async def out_of_memory(request: Request, exc: WorkerOutOfMemory):  # the pool is being replaced
        return _error(request, 503, str(exc))

    @app.exception_handler(OSError)
    async def os_error(request: Request, exc: OSError):  # the disk is full, say: the change was not made
        if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
            return _error(request, 507, f"no space left to write ({exc.strerror}); nothing was changed")
        return await unexpected(request, exc)

    @app.exception_handler(ValueError)
    async def value_error(request: Request, exc: ValueError):  # e.g. Options rejecting a value
        return _error(request, 422, [{"loc": "", "msg": str(exc), "type": "input"}])

    @app.exception_handler(Exception)
    async def unexpected(request: Request, exc: Exception):  # a bug: logged with its traceback, answered as JSON
        log.exception("%s: unexpected error", getattr(request.state, "request_id", ""), exc_info=exc)
        return _error(request, 500, "internal error; the log holds its traceback under this request id")

    async def message(request: Request, exc: Exception):
        status = next(MESSAGE_STATUS[c] for c in type(exc).__mro__ if c in MESSAGE_STATUS)
        return _error(request, status, str(exc))

    for kind in MESSAGE_STATUS:
        app.add_exception_handler(kind, message)


def _docs(app: FastAPI) -> None:
    """/docs: Swagger UI from the files of the pinned swagger-ui-py package (Swagger UI 5, Apache-2.0,
    its LICENSE beside them), so the page works offline; FastAPI's default loads it from a CDN."""
    assets = Path(importlib.util.find_spec("swagger_ui").origin).parent / "static"
    app.mount("/docs/assets", StaticFiles(directory=assets), name="docs-assets")

    @app.get("/docs", include_in_schema=False)
    async def docs() -> HTMLResponse:
        return get_swagger_ui_html(openapi_url=app.openapi_url, title=f"{app.title} API",
                                   swagger_js_url="/docs/assets/swagger-ui-bundle.js",
                                   swagger_css_url="/docs/assets/swagger-ui.css",
                                   swagger_favicon_url="/docs/assets/favicon-32x32.png")


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        state = ServiceState(settings)
        app.state.service = state
        await state.start_pool()
        # what was loaded at start-up lives as long as the server: keep it out of the cyclic
        # collector's generations, and collect the young one less often (a request allocates a
        # lot and frees nearly all of it by reference counting): its passes showed up as latency
        # spikes (p99 at concurrency 16 with wrk: about 100 ms before, 87 ms after)
        gc.collect()
        gc.freeze()
        gc.set_threshold(100_000, 20, 100)
        try:
            yield
        finally:
            state.shutdown()

    app = FastAPI(title="esec-lam", version="1.0", lifespan=lifespan, docs_url=None, redoc_url=None,
                  description="Manipulation understanding over enriched Semantic Event Chains: video, detections or "
                              "esec/1 event chains in; current and next primitive, rollout, segments and "
                              "explanations out (CONTRACT section 3).")
    for router in (infer.router, sessions.router, kb.router, drafts.router, health.router):
        app.include_router(router)
    _docs(app)
    ui.mount(app)
    _handlers(app)

    app.add_middleware(RequestContext)

    def openapi():
        if app.openapi_schema is None:
            from fastapi.openapi.utils import get_openapi
            schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
            definitions = EventChain.model_json_schema(ref_template="#/components/schemas/{model}")
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            components.update(definitions.pop("$defs", {}))
            components["EventChain"] = definitions
            app.openapi_schema = documented_errors(schema)
        return app.openapi_schema

    app.openapi = openapi
    return app


def documented_errors(schema: dict) -> dict:
    """Every 422 documented as it is sent (service.problems.ErrorBody, not FastAPI's default
    HTTPValidationError, which no handler sends)."""
    error = {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}}
    for operations in schema.get("paths", {}).values():
        for operation in operations.values():
            answer = operation.get("responses", {}).get("422")
            if answer is not None:
                answer["content"] = error
                answer["description"] = DESCRIPTIONS[422]
    components = schema.get("components", {}).get("schemas", {})
    for unused in ("HTTPValidationError", "ValidationError"):
        components.pop(unused, None)
    return schema


def app() -> FastAPI:
    """For `uvicorn --factory service.app:app`."""
    return create_app()
