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
from kb.errors import RuleError
from kb.knowledge import available_domains
from kb.lint import check_files
from service.body import HTTPProblem
from service.deps import State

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
    return [{"file": Path(d.file).name, "line": d.line, "column": d.column, "severity": d.severity,
             "message": d.message} for d in findings]


def _write(folder: Path, files: dict[str, str]) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in sorted(files.items()):
        path = folder / name
        path.write_text(text)
        paths.append(path)
    return paths


def _describe(root: Path) -> dict[str, Any]:
    domains = {}
    for name in available_domains(root):
        kb = KnowledgeBase.load(name, root)
        lib = kb.library
        domains[name] = {"files": [str(p.relative_to(root)) for p in kb.files],
                         "primitives": {p: {"slots": list(slots), "pre": [list(c) for c in lib.pre.get(p, ())],
                                            "post": [list(c) for c in lib.post.get(p, ())]}
                                        for p, slots in sorted(lib.signatures.items())}}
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


def _check(root: Path, body: RuleFiles):
    with tempfile.TemporaryDirectory() as tmp:
        paths = _write(Path(tmp), body.files)
        core = sorted((root / "rules").glob("*.lp"))
        base = core if body.domain is None else core + sorted((root / "domains" / body.domain).glob("*.lp"))
        findings = check_files(base + paths)
        if not any(d.severity == "error" for d in findings):
            try:
                KnowledgeBase.from_files(body.domain or "check", base + paths).compiled  # noqa: B018
            except RuleError as exc:
                findings = exc.diagnostics
    return findings


@router.post("/check", summary="Check rule text without installing it")
async def check(body: RuleFiles, state: State) -> dict[str, Any]:
    findings = await asyncio.to_thread(_check, state.root, body)
    return {"ok": not any(d.severity == "error" for d in findings), "diagnostics": _diagnostics(findings)}


@router.put("/domains/{name}", summary="Install or replace a domain's rule files")
async def install(name: Annotated[str, PathParam(pattern=NAME)], body: RuleFiles, state: State,
                  authorization: Annotated[str | None, Header()] = None) -> dict[str, Any]:
    _authorise(state, authorization)
    domains = state.root / "domains"
    staged = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=domains))
    target, backup = domains / name, domains / f".{name}.previous"
    try:
        paths = _write(staged, body.files)
        core = sorted((state.root / "rules").glob("*.lp"))
        await asyncio.to_thread(lambda: KnowledgeBase.from_files(name, core + paths).compiled)
        shutil.rmtree(backup, ignore_errors=True)
        if target.exists():
            target.rename(backup)
        staged.rename(target)
    except BaseException:
        shutil.rmtree(staged, ignore_errors=True)
        raise
    try:
        pool = await state.start_pool()
    except BaseException:  # the new rules do not serve: put the previous ones back
        shutil.rmtree(target, ignore_errors=True)
        if backup.exists():
            backup.rename(target)
        state.metrics.reloads.labels("failed").inc()
        raise
    shutil.rmtree(backup, ignore_errors=True)
    state.metrics.reloads.labels("ok").inc()
    state.cache.store.clear()
    return {"domain": name, "files": sorted(body.files), "version": pool.version, "generation": pool.generation}


@router.post("/reload", summary="Reload the knowledge base from its folder")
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
