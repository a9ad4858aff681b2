"""Solving and perception off the event loop, in a pool of worker processes.

Each worker loads the knowledge base once (lazily per domain) and is replaced after
`max_tasks_per_worker` tasks: clingo interns every symbol it ever sees and never frees them,
so a long-lived solver process grows. A pool belongs to one *generation* of the knowledge
base; reloading the KB starts a new pool and lets the old one finish what it has, so every
answer comes wholly from the old or wholly from the new rules.

The functions below run inside the workers; they take plain data (JSON-like dicts) and return
the typed decisions of kb.decision, which is what crosses the process boundary.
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
from kb.decision import Decision, EventDecision, EventSummary
from kb.knowledge import domain_files
from service.progress import ProgressFile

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


def decide_document(document: dict[str, Any], options: dict[str, Any], domain: str | None = None,
                    detections: bool = False) -> Decision:
    """The CONTRACT section 3 response for an esec/1 document or detections (`chain` added for those,
    and `detections` where asked), in ``domain`` where given instead of the document's own."""
    from service.pipeline import read_document
    return _decide(read_document(document, "request", domain=domain), options, detections)


def decide_tail(document: dict[str, Any], options: dict[str, Any], from_k: int
                ) -> tuple[EventDecision, list[EventSummary], dict[str, Any] | None]:
    """A session's append: the decision for the last event, current/next for events from_k on, and
    the chain where it was perceived."""
    from service.pipeline import read_document
    source = read_document(document, "session")
    decision, per_event = _reasoner(source.chain.domain).decide_tail(source.chain, from_k, Options(**options))
    return decision, per_event, source.document if source.perceived else None


def decide_video(path: str, options: dict[str, Any], perception: dict[str, Any], domain: str | None,
                 detections: bool = False, progress: str | None = None) -> Decision:
    """A video's or an archive's decision; the frames perceived are reported to the file ``progress``
    where given (service.progress)."""
    from service.pipeline import PerceptionOptions, read_input
    perception = {**perception, "profile": Path(perception["profile"]) if perception.get("profile") else None}
    reporter = ProgressFile(progress) if progress else None
    source = read_input(path, PerceptionOptions(**perception), domain, progress=reporter)
    if reporter is not None:
        reporter.finish()
    return _decide(source, options, detections)


def _decide(source, options: dict[str, Any], detections: bool = False) -> Decision:
    decision = _reasoner(source.chain.domain).decide(source.chain, Options(**options))
    if not source.perceived:
        return decision
    return decision.model_copy(update={"chain": source.document} | (
        {"detections": source.detections()} if detections else {}))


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

    def kill(self) -> None:
        """Stop every worker now (their tasks fail with BrokenProcessPool)."""
        for process in list((self.executor._processes or {}).values()):
            process.kill()
        self.executor.shutdown(wait=False, cancel_futures=True)

    def retire(self) -> None:
        """Finish the queued and running tasks, then stop (in the background)."""
        self.executor.shutdown(wait=False, cancel_futures=False)
