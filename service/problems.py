"""What an error answer looks like, for the handlers (service.app) and the OpenAPI document alike.

Every error is JSON ``{"detail": ..., "request_id": ...}``: ``detail`` is a message, or for
invalid input (422) a list of problems, each naming where (``loc``: a dotted path such as
``events[1].relations[0].confidence``, ``query.horizon``, ``file`` or ``x.lp:1:3``), why
(``msg``) and what kind (``type``).
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field


class Problem(BaseModel):
    loc: str = Field(description="where: a dotted path into the input, a query parameter, a form field, or "
                                 "file:line:column of a rule file")
    msg: str
    type: str = Field(description="input (a document's field), request (a query, header or body parameter), "
                                  "rule (a rule file), domain (an unknown domain)")
    severity: str | None = Field(None, description="rules: error or warning")


class ErrorBody(BaseModel):
    detail: str | list[Problem]
    request_id: str


DESCRIPTIONS = {
    401: "a valid bearer token is required (Authorization: Bearer ESEC_LAM_TOKEN)",
    403: "changing the knowledge base is disabled: no ESEC_LAM_TOKEN configured",
    404: "no such resource (a session expired, deleted or never made)",
    405: "the method is not allowed here",
    409: "a retried event differs from the one stored under the same k",
    413: "the body or upload exceeds ESEC_LAM_MAX_BODY_MB / ESEC_LAM_MAX_UPLOAD_MB",
    415: "unsupported media type",
    422: "invalid input: each problem names the field (loc), the reason (msg) and its type",
    429: "too many requests queued (ESEC_LAM_QUEUE_LIMIT) or sessions open; see Retry-After",
    503: "starting, or a worker died and the pool was restarted (see Retry-After), or the decision needed more "
         "memory than a worker may use (ESEC_LAM_WORKER_MEMORY_MB)",
    504: "grounding or solving an event ran past ESEC_LAM_SOLVE_TIMEOUT, or the request held a worker past "
         "ESEC_LAM_TASK_TIMEOUT",
    507: "no space left on the device to install the domain; nothing was changed",
}


def problems(*codes: int) -> dict[int | str, dict[str, Any]]:
    """The documented error answers of an operation (FastAPI's ``responses=``)."""
    return {code: {"model": ErrorBody, "description": DESCRIPTIONS[code]} for code in codes}
