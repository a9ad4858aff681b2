"""The knowledge base over HTTP: what it holds, checking rule text, installing domains, reloading.

Changes need the bearer token of the settings (none configured: changes are disabled). A
change is checked first (parse errors as file:line:column, #script refused, every domain
loaded), installed by swapping folders, and served by a new worker pool; on any failure the
previous rules stay, on disk and in service.
"""

from __future__ import annotations

import asyncio
import secrets
import shutil
import tempfile
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Header
from fastapi import Path as PathParam
from pydantic import BaseModel, ConfigDict, Field

from kb import KnowledgeBase
from kb.errors import Diagnostic, RuleError
from kb.knowledge import available_domains, domain_files
from service.body import HTTPProblem
from service.datadir import remove
from service.deps import State
from service.problems import problems
from service.rulecheck import LimitExceeded, Limits, check_rules

router = APIRouter(prefix="/v1/kb", tags=["knowledge base"])
NAME = r"^[a-z][a-z0-9_]{0,63}$"
FILE = r"^[a-z0-9_][a-z0-9_.-]{0,63}\.lp$"


class RuleFiles(BaseModel):
    model_config = ConfigDict(extra="forbid")
    files: Annotated[dict[Annotated[str, Field(pattern=FILE)], Annotated[str, Field(max_length=1_000_000)]],
                     Field(min_length=1, max_length=64)]
    domain: Annotated[str | None, Field(pattern=NAME)] = None


def _authorise(state, authorization: str | None) -> None:
    token = state.settings.token
    if not token:
        raise HTTPProblem(403, "changing the knowledge base is disabled (no ESEC_LAM_TOKEN configured)")
    given = (authorization or "").removeprefix("Bearer ").strip()
    if not authorization or not secrets.compare_digest(given, token):
        raise HTTPProblem(401, "a valid bearer token is required", {"WWW-Authenticate": "Bearer"})


def _diagnostics(findings) -> list[dict[str, Any]]:
    return [{"file": d.file, "line": d.line, "column": d.column, "severity": d.severity,
             "message": d.message} for d in findings]


def _write(folder: Path, files: dict[str, str]) -> None:
    for name, text in sorted(files.items()):
        (folder / name).write_text(text)


def _describe(root: Path) -> dict[str, Any]:
    domains = {}
    for name in available_domains(root):
        kb = KnowledgeBase.load(name, root)
        lib = kb.library
        domains[name] = {"files": [str(p.relative_to(root)) for p in kb.files],
                         "primitives": {p: {"slots": list(slots), "pre": [list(c) for c in lib.pre.get(p, ())],
                                            "post": [list(c) for c in lib.post.get(p, ())]}
                                        for p, slots in sorted(lib.signatures.items())},
                         # the learned libraries it ships: each decides the chains of its manipulators
                         "learned": [{"file": str(v.files[-1].relative_to(root)), "for": sorted(v.library.learned_for),
                                      "primitives": sorted(v.library.learned)} for v in kb.learned_libraries]}
    return domains


# (loading and checking rules takes a while: off the event loop, so health checks stay answered)


@router.get("", summary="Domains, rule files and primitives with their pre/post-conditions")
async def describe(state: State) -> dict[str, Any]:
    pool = state.pool
    generation = state.generation
    if state.described.get("generation") != generation:  # loading every domain costs seconds: once per KB
        state.described = {"generation": generation, "domains": await asyncio.to_thread(_describe, state.root)}
    return {"version": pool.version if pool else None, "generation": generation,
            "domains": state.described["domains"]}


def _base(root: Path, domain: str | None) -> list[Path]:
    core = sorted((root / "rules").glob("*.lp"))
    return core if domain is None else core + sorted((root / "domains" / domain).glob("*.lp"))


async def _checked(state, files: dict[str, str], base: list[Path], domain: str) -> list[Diagnostic]:
    """The findings for ``files`` after ``base``, from a bounded child process (service.rulecheck)."""
    s = state.settings
    try:
        return await check_rules(files, base, state.root, domain, Limits(s.solve_timeout, s.rule_check_mb))
    except LimitExceeded as exc:
        raise HTTPProblem(422, str(exc)) from exc


@router.post("/check", summary="Check rule text without installing it",
             responses=problems(413, 422))
async def check(body: RuleFiles, state: State) -> dict[str, Any]:
    if body.domain is not None:
        domain_files(body.domain, state.root)  # an unknown domain is a 422 naming it
    findings = await _checked(state, body.files, _base(state.root, body.domain), body.domain or "check")
    return {"ok": not any(d.severity == "error" for d in findings), "diagnostics": _diagnostics(findings)}


@router.put("/domains/{name}", summary="Install or replace a domain's rule files",
            responses=problems(401, 403, 413, 422, 503, 507))
async def install(name: Annotated[str, PathParam(pattern=NAME)], body: RuleFiles, state: State,
                  authorization: Annotated[str | None, Header()] = None) -> dict[str, Any]:
    _authorise(state, authorization)
    findings = await _checked(state, body.files, _base(state.root, None), name)
    if any(d.severity == "error" for d in findings):
        raise RuleError(findings)
    domains = state.root / "domains"
    domains.mkdir(parents=True, exist_ok=True)
    staged = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=domains))
    target, backup = domains / name, domains / f".{name}.previous"
    try:
        _write(staged, body.files)
        remove(backup)
        if target.exists() or target.is_symlink():
            target.rename(backup)
        staged.rename(target)
    except BaseException:
        shutil.rmtree(staged, ignore_errors=True)
        raise
    try:
        pool = await state.start_pool()
    except BaseException:  # the new rules do not serve: put the previous ones back
        remove(target)
        if backup.exists() or backup.is_symlink():
            backup.rename(target)
        state.metrics.reloads.labels("failed").inc()
        raise
    remove(backup)
    state.metrics.reloads.labels("ok").inc()
    state.cache.store.clear()
    return {"domain": name, "files": sorted(body.files), "version": pool.version, "generation": pool.generation}


@router.post("/reload", summary="Reload the knowledge base from its folder", responses=problems(401, 403, 422, 503))
async def reload(state: State, authorization: Annotated[str | None, Header()] = None) -> dict[str, Any]:
    _authorise(state, authorization)
    try:
        pool = await state.start_pool()
    except BaseException:
        state.metrics.reloads.labels("failed").inc()
        raise
    state.metrics.reloads.labels("ok").inc()
    state.cache.store.clear()
    return {"version": pool.version, "generation": pool.generation}
