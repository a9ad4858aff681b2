"""Answering one recording, as ``esec-lam infer FILE --json`` does, into one result line.

This is what a batch worker runs; it imports nothing of Ray, so the same function answers in a
Ray task, in a plain loop (the benchmark's sequential baseline) or in a test. Each process keeps
the knowledge bases it loaded (one per domain and rule set): a worker loads and compiles the
rules once, on its first input of that domain, not once per input.

Result lines (CONTRACT section 7) carry ``seconds``, the time the worker spent on the input, and
for a failure an error ``kind``:

* ``input``: the recording was rejected (unreadable, not a supported format, invalid); what the
  CLI prints for it, one ``field: reason`` per problem, ``; ``-joined;
* ``kb``: the knowledge base could not be loaded for it (an unknown domain, a rule error);
* ``solve``: the solver failed or ran past its time limit;
* ``perception``: a detector cannot run (its model is missing or malformed);
* ``worker``: the process answering it died, on every try (see service.batch.runner);
* ``internal``: anything else, with the exception's type.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from kb import KnowledgeBase, Options, Reasoner
from kb.errors import ChainError, EsecError, KnowledgeBaseError, PerceptionError, SolveError
from kb.knowledge import DEFAULT_ROOT, domain_files, learned_files
from service.batch.inputs import Job
from service.batch.results import Line
from service.pipeline import PerceptionOptions, read_input


@dataclass(frozen=True)
class Settings:
    """Everything but the recording that decides an answer: the same for every job of a batch
    (by default what ``infer`` decides with, the explanation included)."""

    options: Options = field(default_factory=lambda: Options(explain=True))
    perception: PerceptionOptions = field(default_factory=PerceptionOptions)
    root: Path = DEFAULT_ROOT
    #: extra rule files loaded after the domain's own (``--rules``)
    rules: tuple[Path, ...] = ()


def load_kb(domain: str, root: Path = DEFAULT_ROOT, rules: tuple[Path, ...] = ()) -> KnowledgeBase:
    """The knowledge base of ``domain`` with ``rules`` added after its own files (and under its learned
    libraries, as KnowledgeBase.load); raises
    UnknownDomain or RuleError."""
    if not rules:
        return KnowledgeBase.load(domain, root)
    return KnowledgeBase.from_files(domain, [*domain_files(domain, root), *rules], learned_files(domain, root))


@cache
def reasoner(domain: str, root: Path, rules: tuple[Path, ...]) -> Reasoner:
    """This process's reasoner for a domain and rule set, loaded on first use."""
    return Reasoner(load_kb(domain, root, rules))


def respond(path: Path, settings: Settings, domain: str | None = None) -> dict[str, Any]:
    """The CONTRACT section 3 response for a recording: what ``infer FILE --json`` prints."""
    source = read_input(path, settings.perception, domain)
    decision = reasoner(source.chain.domain, settings.root, settings.rules).decide(source.chain, settings.options)
    if source.perceived:
        decision = decision.model_copy(update={"chain": source.document})
    return decision.data()


def failure(kind: str, detail: str) -> dict[str, str]:
    return {"kind": kind, "detail": detail}


def _error(exc: Exception) -> dict[str, str]:
    if isinstance(exc, ChainError):
        return failure("input", "; ".join(str(p) for p in exc.problems))
    if isinstance(exc, KnowledgeBaseError):
        return failure("kb", str(exc))
    if isinstance(exc, SolveError):
        return failure("solve", str(exc))
    if isinstance(exc, PerceptionError):
        return failure("perception", str(exc))
    if isinstance(exc, EsecError | ValueError):
        return failure("input", str(exc))
    return failure("internal", f"{type(exc).__name__}: {exc}")


def answer(job: Job, settings: Settings) -> dict[str, Any]:
    """The result line for one job; never raises for a bad recording (only the process can die)."""
    start = time.perf_counter()
    try:
        line: dict[str, Any] = {"input": job.input, "ok": True, "response": respond(job.path, settings, job.domain)}
    except Exception as exc:  # every failure of one input is that input's line, the batch goes on
        error = _error(exc)
        # the worker read the file by its absolute path; the line names it as the batch was given it
        error["detail"] = error["detail"].replace(str(job.path), job.input)
        line = {"input": job.input, "ok": False, "error": error}
    line["seconds"] = round(time.perf_counter() - start, 3)
    return line


def answer_line(job: Job, settings: Settings) -> Line:
    """``answer`` encoded as the line the output file gets: what a batch task returns."""
    return Line.of(answer(job, settings))
