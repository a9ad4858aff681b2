"""The rule editor's endpoints: read an installed rule file, what a domain's library holds
(templates, priors, cues), and decide an input with draft rules without installing them.

    GET  /v1/kb/files/rules/decide.lp            -> the file's text
    GET  /v1/kb/domains/kitchen/library          -> templates, priors, cues, constants
    POST /v1/kb/drafts/check                     {"domain": "kitchen", "files": {...}} -> diagnostics
    POST /v1/kb/drafts/infer?explain=true        {"domain": "kitchen",
                                                  "files": {"rules/decide.lp": "...", "mine.lp": "..."},
                                                  "input": {esec/1 or detections}}

In a draft, a key naming an installed file (relative to the KB root) replaces it; a bare name
is added after the domain's files. Broken rules answer 422 with file:line:column diagnostics
named as the client named the files.
"""

from __future__ import annotations

import asyncio
import math
from typing import Annotated, Any

from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import PlainTextResponse, Response
from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from kb import KnowledgeBase
from kb.errors import Diagnostic, RuleError
from kb.knowledge import available_domains
from kb.vocabulary import DEFAULT_DOMAIN
from service.body import HTTPProblem
from service.deps import DecisionQuery, State
from service.drafts import decide_with_draft
from service.problems import problems
from service.routes.infer import respond
from service.rulecheck import LimitExceeded, Limits, check_draft

router = APIRouter(prefix="/v1/kb", tags=["knowledge base"])
NAME = r"^[a-z][a-z0-9_]{0,63}$"
#: an installed file (rules/x.lp, domains/d/x.lp) or a new bare name
KEY = r"^((rules|domains/[a-z][a-z0-9_]{0,63})/)?[a-z0-9_][a-z0-9_.-]{0,63}\.lp$"




def _rule_text(text: str) -> str:
    try:
        text.encode()
    except UnicodeEncodeError as exc:
        raise ValueError(f"not encodable as UTF-8 at character {exc.start}") from None
    # an #include would read any file the server can (and quote it in explanations); refused
    # wherever it is written, comments included, since a string can hide where a comment starts
    if "#include" in text:
        raise ValueError("#include is refused in draft rules: send the included file's text as a file of its own")
    return text


Files = Annotated[dict[Annotated[str, Field(pattern=KEY)],
                       Annotated[str, Field(max_length=1_000_000), AfterValidator(_rule_text)]],
                  Field(min_length=1, max_length=64)]


class DraftRules(BaseModel):
    model_config = ConfigDict(extra="forbid")
    domain: Annotated[str, Field(pattern=NAME)] = "kitchen"
    files: Files


class Draft(BaseModel):
    model_config = ConfigDict(extra="forbid")
    domain: Annotated[str | None, Field(pattern=NAME, description="default: the input's")] = None
    files: Files
    input: Annotated[dict[str, Any], Field(description="an esec/1 chain or detections")]


@router.get("/files/{path:path}", summary="The text of an installed rule file", response_class=PlainTextResponse,
            responses=problems(404))
async def read_file(path: str, state: State) -> PlainTextResponse:
    root = state.root.resolve()
    installed = {str(p.relative_to(root)) for p in root.glob("rules/*.lp")} | {
        str(p.relative_to(root)) for p in root.glob("domains/*/*.lp")}
    if path not in installed:  # also keeps any path outside the rule folders out
        raise HTTPProblem(404, f"no rule file {path!r} (rules/*.lp or domains/<name>/*.lp)")
    return PlainTextResponse((root / path).read_text())


def _permille(weight: int, log: bool) -> int:
    """psi in permille; a learned file states it as 1000 ln psi (log-linear with its scores)."""
    return round(1000 * math.exp(weight / 1000)) if log else weight


def _library(root, name: str) -> dict[str, Any]:
    lib = KnowledgeBase.load(name, root).library
    return {"domain": name, "constants": lib.constants, "templates": lib.templates,
            "priors": [{"after": a, "primitive": b, "permille": _permille(w, lib.log_priors)}
                       for (a, b), w in sorted(lib.priors.items())],
            "cues": {p: [{"slot": i, "affordance": f} for i, f in cues] for p, cues in sorted(lib.cues.items())},
            "affordances": lib.category_affordances, "roles": {c: sorted(r) for c, r in lib.category_roles.items()}}


#: (KB root, generation, domain) -> the library's description: loading a domain costs seconds
_LIBRARIES: dict[tuple[str, int, str], dict[str, Any]] = {}


@router.get("/domains/{name}/library", summary="A domain's templates, priors, cues, affordances and constants",
            responses=problems(404))
async def library(name: Annotated[str, PathParam(pattern=NAME)], state: State) -> dict[str, Any]:
    if name not in available_domains(state.root):
        raise HTTPProblem(404, f"no domain {name!r}")
    key = (str(state.root), state.generation, name)
    if key not in _LIBRARIES:
        for old in [k for k in _LIBRARIES if k[:2] != key[:2]]:  # an earlier KB's
            del _LIBRARIES[old]
        _LIBRARIES[key] = await asyncio.to_thread(_library, state.root, name)
    return _LIBRARIES[key]


async def _checked(state: State, domain: str, files: dict[str, str]) -> list[Diagnostic]:
    """The draft's findings, from the rule-check child (service.rulecheck): grounding rule text from a
    request in the server process could take its CPU and memory without bound."""
    if domain not in available_domains(state.root):
        raise HTTPProblem(422, [{"loc": "domain", "msg": f"no domain {domain!r}", "type": "domain"}])
    s = state.settings
    try:
        return await check_draft(state.root, domain, files, Limits(s.solve_timeout, s.rule_check_mb))
    except LimitExceeded as exc:
        raise HTTPProblem(422, str(exc)) from exc


@router.post("/drafts/check", summary="Check draft rules (installed files replaced or added) without installing",
             responses=problems(413, 415, 422))
async def check_draft_rules(body: DraftRules, state: State) -> dict[str, Any]:
    findings = await _checked(state, body.domain, body.files)
    return {"ok": not any(d.severity == "error" for d in findings),
            "diagnostics": [{"file": d.file, "line": d.line, "column": d.column, "severity": d.severity,
                             "message": d.message} for d in findings]}


@router.post("/drafts/infer", summary="Decide an input with draft rules, without installing them",
             responses=problems(413, 415, 422, 429, 503, 504))
async def infer_with_draft(body: Draft, state: State, decision: DecisionQuery) -> Response:
    options = decision.as_dict(state.settings.solve_timeout)
    own = body.input.get("domain")
    domain = body.domain or (own if isinstance(own, str) else DEFAULT_DOMAIN)
    # checked in the bounded child first: the worker compiles only rules known to ground within the limits
    if errors := [d for d in await _checked(state, domain, body.files) if d.severity == "error"]:
        raise RuleError(errors)
    answer, pool = await state.submit(decide_with_draft, str(state.root), domain, body.files, body.input,
                                      options, kind="draft")
    return respond(answer.encode(), pool.version)
