"""Rule text from a request, checked in a child process bounded in time and memory.

Checking rules means grounding them, and legal ASP can ground without bound
(``p(X) :- X = 1..200000000.``): in the server process that would take the CPU, the memory
and every other request with it, and clingo's grounder cannot be interrupted. So each check
runs in a fresh ``python -m service.rulecheck`` with an address-space limit (RLIMIT_AS, the
memory cap), a CPU-time limit and a wall-clock timeout after which it is killed; the server
awaits it without blocking and answers 422 when a limit is hit.

The child reads ``{"base": [paths], "files": {name: text}, "domain": name}`` (or a draft of the
rule editor, ``{"draft": true, "root", "domain", "files"}``, checked by service.drafts) on standard
input, writes the files to a temporary folder of its own, checks and compiles them after the
base files, and prints ``{"diagnostics": [...]}``, each file named as the caller knows it
(``x.lp``, ``rules/decide.lp``), never by a server path.
"""

from __future__ import annotations

import asyncio
import json
import os
import resource
import signal
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

from kb.errors import Diagnostic


@dataclass(frozen=True)
class Limits:
    seconds: float
    memory_mb: float


class LimitExceeded(Exception):
    """The check ran past a limit: the rules ground without bound (or nearly)."""


def _limit(limits: Limits):
    def apply() -> None:  # in the child, before it runs Python
        memory = int(limits.memory_mb * 2**20)
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        cpu = int(limits.seconds) + 2  # the wall clock kills first; this stops a child that outlives the server
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu))
    return apply


async def check_rules(files: dict[str, str], base: list[Path], root: Path, domain: str,
                      limits: Limits) -> list[Diagnostic]:
    """Every finding for ``files`` loaded after ``base`` (paths under ``root``); raises
    LimitExceeded when the check runs past ``limits``."""
    return await _in_child({"base": [str(p) for p in base], "root": str(root), "files": files, "domain": domain},
                           limits)


async def check_draft(root: Path, domain: str, files: dict[str, str], limits: Limits) -> list[Diagnostic]:
    """service.drafts.check_draft (installed files replaced or added) in the bounded child; raises
    LimitExceeded as check_rules does, ValueError for a key naming no installed file."""
    return await _in_child({"draft": True, "root": str(root), "files": files, "domain": domain}, limits)


async def _in_child(request: dict, limits: Limits) -> list[Diagnostic]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    child = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "service.rulecheck", stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE, preexec_fn=_limit(limits), env=env, start_new_session=True)
    try:
        out, err = await asyncio.wait_for(child.communicate(json.dumps(request).encode()), limits.seconds)
    except TimeoutError:
        raise LimitExceeded(f"checking the rules ran past {limits.seconds:g} s (ESEC_LAM_SOLVE_TIMEOUT) and was "
                            f"stopped: do they ground without bound?") from None
    finally:
        if child.returncode is None:
            child.kill()
            await child.wait()
    if child.returncode != 0:
        text = err.decode(errors="replace")
        if child.returncode == -signal.SIGXCPU:
            raise LimitExceeded(f"checking the rules used more than {int(limits.seconds) + 2} s of CPU time and "
                                f"was stopped: do they ground without bound?")
        if child.returncode < 0 or "MemoryError" in text or "bad_alloc" in text:
            raise LimitExceeded(f"checking the rules needed more than the cap of {limits.memory_mb:g} MB "
                                f"(ESEC_LAM_RULE_CHECK_MB) and was stopped: do they ground without bound?")
        raise RuntimeError(f"the rule checker failed: {text[-2000:]}")
    answer = json.loads(out)
    if "refused" in answer:
        raise ValueError(answer["refused"])
    return [Diagnostic(**d) for d in answer["diagnostics"]]


# ---- in the child ---------------------------------------------------------------------------------


def _run(request: dict) -> list[Diagnostic]:
    from kb import KnowledgeBase
    from kb.errors import RuleError
    from kb.knowledge import check_files

    root = Path(request["root"])
    with tempfile.TemporaryDirectory(prefix="esec-lam-check-") as tmp:
        folder = Path(tmp)
        names = {}
        for name, text in sorted(request["files"].items()):
            (folder / name).write_text(text)
            names[str(folder / name)] = name
        base = [Path(p) for p in request["base"]]
        names.update({str(p): str(p.relative_to(root)) if p.is_relative_to(root) else p.name for p in base})
        paths = base + [folder / n for n in sorted(request["files"])]
        findings = check_files(paths)
        if not any(d.severity == "error" for d in findings):
            try:
                KnowledgeBase.from_files(request["domain"], paths).compiled  # noqa: B018 -- checks and compiles
            except RuleError as exc:
                findings = exc.diagnostics

        def named(file: str) -> str:
            return names.get(file) or (Path(file).name if file.startswith(tmp) else file)

        return [Diagnostic(named(d.file), d.line, d.column, d.message.replace(tmp + os.sep, ""), d.severity)
                for d in findings]


def main() -> int:
    request = json.loads(sys.stdin.read())
    if request.get("draft"):
        from service.drafts import check_draft
        try:
            diagnostics = check_draft(Path(request["root"]), request["domain"], request["files"])
        except ValueError as exc:  # a key naming no installed file
            sys.stdout.write(json.dumps({"refused": str(exc)}))
            return 0
    else:
        diagnostics = _run(request)
    sys.stdout.write(json.dumps({"diagnostics": [asdict(d) for d in diagnostics]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
