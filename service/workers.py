"""Solving and perception off the event loop, in a pool of worker processes.

Each worker loads the knowledge base once (lazily per domain) and is replaced after
`max_tasks_per_worker` tasks: clingo interns every symbol it ever sees and never frees them,
so a long-lived solver process grows. A pool belongs to one *generation* of the knowledge
base; reloading the KB starts a new pool and lets the old one finish what it has, so every
answer comes wholly from the old or wholly from the new rules.

The functions below run inside the workers; they take and return plain data (JSON-like
dicts), which is what crosses the process boundary.
"""

from __future__ import annotations

import asyncio
import hashlib
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kb import KnowledgeBase, Options, Reasoner
from kb.knowledge import domain_files

# ---- inside a worker -------------------------------------------------------------------------

_ROOT: Path | None = None
_REASONERS: dict[str, Reasoner] = {}


def _init(root: str) -> None:
    global _ROOT
    _ROOT = Path(root)
    _REASONERS.clear()


def _reasoner(domain: str) -> Reasoner:
    if domain not in _REASONERS:
        _REASONERS[domain] = Reasoner(KnowledgeBase.load(domain, _ROOT))
    return _REASONERS[domain]


def decide_document(document: dict[str, Any], options: dict[str, Any], perception: dict[str, Any] | None = None,
                    last_only: bool = False) -> dict[str, Any]:
    """The CONTRACT section 3 response for an esec/1 document or detections (`chain` added for those)."""
    from service.pipeline import PerceptionOptions, read_document
    source = read_document(document, "request", PerceptionOptions(**(perception or {})))
    return _decide(source, options, last_only)


def decide_tail(document: dict[str, Any], options: dict[str, Any], from_k: int) -> dict[str, Any]:
    """A session's append: the decision for the last event, and current/next for events from_k on."""
    from dataclasses import replace

    from service.pipeline import read_document
    source = read_document(document, "session")
    opts = Options(**options)
    reasoner = _reasoner(source.chain.domain)
    last = len(source.chain.events) - 1
    early = replace(opts, horizon=1 if opts.rollout == "greedy" else opts.horizon, explain=False)
    per_event = []
    for k in range(min(from_k, last), last):
        d = reasoner.decide_event(source.chain, k, early)
        per_event.append({"k": k, "current": d["current"], "next": d["next"]})
    decision = reasoner.decide_event(source.chain, last, opts)
    per_event.append({"k": last, "current": decision["current"], "next": decision["next"]})
    return {**decision, "domain": source.chain.domain, "per_event": per_event,
            "chain": source.document if source.perceived else None}


def decide_video(path: str, options: dict[str, Any], perception: dict[str, Any], domain: str | None) -> dict[str, Any]:
    from service.pipeline import PerceptionOptions, read_input
    perception = {**perception, "profile": Path(perception["profile"]) if perception.get("profile") else None}
    source = read_input(path, PerceptionOptions(**perception), domain)
    return _decide(source, options, last_only=False)


def _decide(source, options: dict[str, Any], last_only: bool) -> dict[str, Any]:
    opts = Options(**options)
    reasoner = _reasoner(source.chain.domain)
    if last_only:
        decision = reasoner.decide_event(source.chain, len(source.chain.events) - 1, opts)
        decision["domain"] = source.chain.domain
    else:
        decision = reasoner.decide(source.chain, opts)
    if source.perceived:
        decision["chain"] = source.document
    return decision


def warm(domain: str) -> str:
    """Load a domain in this worker (readiness); returns the worker's process name."""
    _reasoner(domain)
    return multiprocessing.current_process().name


# ---- in the server ---------------------------------------------------------------------------------


def kb_digest(root: Path, domains: list[str]) -> str:
    """A short content hash of every rule file of the installed domains: the KB's version."""
    h = hashlib.sha256()
    for domain in sorted(domains):
        for path in domain_files(domain, root):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:12]


@dataclass
class Pool:
    """A process pool for one generation of the knowledge base."""

    executor: ProcessPoolExecutor
    generation: int
    version: str

    @classmethod
    def start(cls, root: Path, workers: int, max_tasks: int, generation: int, version: str) -> Pool:
        # spawn: workers must not inherit the server's event loop and threads (and the pool's
        # max_tasks_per_child needs a start method other than fork)
        executor = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                       initializer=_init, initargs=(str(root),), max_tasks_per_child=max_tasks)
        return cls(executor, generation, version)

    async def run(self, fn, *args: Any) -> Any:
        return await asyncio.get_running_loop().run_in_executor(self.executor, fn, *args)

    def retire(self) -> None:
        """Finish the queued and running tasks, then stop (in the background)."""
        self.executor.shutdown(wait=False, cancel_futures=False)
