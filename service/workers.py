"""Solving and perception off the event loop, in a pool of worker processes.

Each worker loads the knowledge base once (lazily per domain) and is replaced after
`max_tasks_per_worker` tasks: clingo interns every symbol it ever sees and never frees them,
so a long-lived solver process grows. A pool belongs to one *generation* of the knowledge
base; reloading the KB starts a new pool and lets the old one finish what it has, so every
answer comes wholly from the old or wholly from the new rules.

The functions below run inside the workers; they take plain data (JSON-like dicts) and return
the typed decisions of kb.decision, which is what crosses the process boundary.

A worker also watches its own resident set: past ``ESEC_LAM_WORKER_GROWTH_MB`` of growth since its
first request (or its last task that perceived, since perception's libraries and models load once and
stay) it sets the pool's ``grown`` event, and the server replaces the pool (ServiceState.submit):
a task may decide one event or a chain of ten thousand, so a count of tasks does not bound the
symbols clingo interns.

A worker's memory is capped (RLIMIT_AS, ``ESEC_LAM_WORKER_MEMORY_MB``) and its grounding bounded in
time (kb.reasoner.Options.bounded_grounding): a task past either raises WorkerOutOfMemory or
GroundTimeout, answered at once, and the server replaces the pool (ServiceState.submit), since such
a worker has a grounding thread running on or a heap grown to its cap.
"""

from __future__ import annotations

import asyncio
import atexit
import ctypes
import ctypes.util
import functools
import hashlib
import multiprocessing
import os
import resource
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kb import KnowledgeBase, Options, Reasoner
from kb.decision import Decision, EventDecision, EventSummary
from kb.errors import GroundTimeout
from kb.knowledge import domain_files, learned_files
from service.progress import ProgressFile


class WorkerOutOfMemory(Exception):
    """A task needed more memory than a worker may use (``ESEC_LAM_WORKER_MEMORY_MB``)."""

    def __init__(self, cap_mb: float):
        self.cap_mb = cap_mb
        super().__init__(f"the decision needed more memory than a worker may use ({cap_mb:g} MB, "
                         f"ESEC_LAM_WORKER_MEMORY_MB) and was stopped; the worker is replaced")

    def __reduce__(self) -> tuple[Any, ...]:
        return WorkerOutOfMemory, (self.cap_mb,)


# ---- inside a worker -------------------------------------------------------------------------

_ROOT: Path | None = None
_MEMO_ENTRIES = 0
_REASONERS: dict[str, Reasoner] = {}
_MEMORY_MB: float = 0.0
_GROWN: Any = None          # the pool's multiprocessing Event, set when this worker has grown too much
_GROWTH_MB: float = 0.0     # how much (0: not watched)
_BASELINE_MB: float | None = None  # this worker's resident set after its first task
_PERCEIVED = False          # the running task perceived (video, frames, detections): its growth is no symbols
_UNCOUNTED = False          # the running task sets no baseline (warm): the next one does


def _init(root: str, memo_entries: int = 0, memory_mb: float | None = None, grown: Any = None,
          growth_mb: float = 0.0) -> None:
    global _ROOT, _MEMO_ENTRIES, _MEMORY_MB, _GROWN, _GROWTH_MB, _BASELINE_MB
    _ROOT, _MEMO_ENTRIES = Path(root), memo_entries
    _GROWN, _GROWTH_MB, _BASELINE_MB = grown, growth_mb, None
    _REASONERS.clear()
    if memory_mb:
        _MEMORY_MB = memory_mb
        cap = int(memory_mb * 2**20)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))


def _leave_at_once() -> None:
    # a grounding thread runs on in this worker: the interpreter's teardown would free the Control
    # under it (a segfault at exit), so the worker leaves without one
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


_PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 2**20


def resident_mb() -> float:
    """This process's resident set, MB (``/proc/self/statm``, its second field in pages; 0 where there
    is no /proc: nothing watched)."""
    try:
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * _PAGE_MB
    except OSError:
        return 0.0


def _load_malloc_trim() -> Any:
    """glibc's ``malloc_trim`` (None elsewhere: musl, macOS). A freed Control's pages stay in the
    allocator's free lists, not returned to the system, so the resident set counts them as growth."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        return libc.malloc_trim
    except (OSError, AttributeError):
        return None


_MALLOC_TRIM = _load_malloc_trim()


def trimmed_resident_mb() -> float:
    """The resident set after handing the allocator's free pages back to the system (``malloc_trim(0)``
    where glibc has it): what a worker really keeps, the interned symbols of clingo among it. It
    costs about a millisecond (up to ~8 under load), so it is called only where the untrimmed figure
    says the worker may have grown too much."""
    if _MALLOC_TRIM is not None:
        _MALLOC_TRIM(0)
    return resident_mb()


def _watch_growth() -> None:
    """After a task: set the pool's ``grown`` event once this worker's resident set has grown past
    ``_GROWTH_MB`` since its first task after ``warm`` (the one that imports the pipeline and warms clingo
    up), or since the last task that perceived."""
    global _BASELINE_MB, _PERCEIVED, _UNCOUNTED
    perceived, uncounted, _PERCEIVED, _UNCOUNTED = _PERCEIVED, _UNCOUNTED, False, False
    if _GROWN is None or not _GROWTH_MB:
        return
    if uncounted:
        _BASELINE_MB = None
        return
    if _BASELINE_MB is None or perceived:
        # perception's libraries, models and buffers are loaded once and kept: a new baseline, or
        # every video would replace the pool
        _BASELINE_MB = trimmed_resident_mb()
    elif resident_mb() - _BASELINE_MB > _GROWTH_MB and trimmed_resident_mb() - _BASELINE_MB > _GROWTH_MB:
        # past the bound even with the free pages returned: what is left is kept for good
        _GROWN.set()


def _perceiving() -> None:
    """The running task perceives: its growth is not counted (``_watch_growth``)."""
    global _PERCEIVED
    _PERCEIVED = True


def task(fn):
    """A function run in a worker: its MemoryError (the cap hit) becomes WorkerOutOfMemory; after a
    GroundTimeout the worker will leave without the interpreter's teardown; after any task the worker
    checks its growth (``_watch_growth``)."""
    @functools.wraps(fn)
    def run(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except MemoryError:
            raise WorkerOutOfMemory(_MEMORY_MB) from None
        except GroundTimeout:
            atexit.register(_leave_at_once)
            raise
        finally:
            _watch_growth()
    return run


def options_of(options: dict[str, Any]) -> Options:
    """A request's options as a worker decides with them: grounding bounded by the time limit."""
    return Options(**options, bounded_grounding=True)


def _reasoner(domain: str) -> Reasoner:
    if domain not in _REASONERS:
        _REASONERS[domain] = Reasoner(KnowledgeBase.load(domain, _ROOT), _MEMO_ENTRIES)
    return _REASONERS[domain]


@task
def decide_document(document: dict[str, Any], options: dict[str, Any], domain: str | None = None,
                    detections: bool = False) -> Decision:
    """The CONTRACT section 3 response for an esec/1 document or detections (`chain` added for those,
    and `detections` where asked), in ``domain`` where given instead of the document's own."""
    from service.pipeline import read_document
    return _decide(read_document(document, "request", domain=domain), options, detections)


@task
def decide_tail(document: dict[str, Any], options: dict[str, Any], from_k: int, first_k: int = 0
                ) -> tuple[EventDecision, list[EventSummary], dict[str, Any] | None, str | None]:
    """A session's append: the decision for the last event, current/next for events from_k on, the
    chain where it was perceived, and the learned library that decided (Reasoner.library_of). An
    esec/1 ``document`` may start at event ``first_k`` (service.session_store.Session.tail): the
    events before it, which no decision from k-1 on reads, are stood in for by empty placeholders
    here, so the server ships only the events it needs."""
    from service.pipeline import read_document
    if first_k:
        document = {**document, "events": [{"k": i, "relations": []} for i in range(first_k)] + document["events"]}
    source = read_document(document, "session")
    if source.perceived:
        _perceiving()
    reasoner = _reasoner(source.chain.domain)
    decision, per_event = reasoner.decide_tail(source.chain, from_k, options_of(options))
    return decision, per_event, source.document if source.perceived else None, reasoner.library_of(source.chain)


@task
def decide_video(path: str, options: dict[str, Any], perception: dict[str, Any], domain: str | None,
                 detections: bool = False, progress: str | None = None) -> Decision:
    """A video's or an archive's decision; the frames perceived are reported to the file ``progress``
    where given (service.progress)."""
    from service.pipeline import PerceptionOptions, read_input
    _perceiving()
    perception = {**perception, "profile": Path(perception["profile"]) if perception.get("profile") else None}
    reporter = ProgressFile(progress) if progress else None
    source = read_input(path, PerceptionOptions(**perception), domain, progress=reporter)
    if reporter is not None:
        reporter.finish()
    return _decide(source, options, detections)


def _decide(source, options: dict[str, Any], detections: bool = False) -> Decision:
    if source.perceived:
        _perceiving()
    decision = _reasoner(source.chain.domain).decide(source.chain, options_of(options))
    if not source.perceived:
        return decision
    return decision.model_copy(update={"chain": source.document} | (
        {"detections": source.detections()} if detections else {}))


@task
def warm(domain: str) -> str:
    """Load a domain in this worker (readiness); returns the worker's process name. The growth
    baseline is the resident set after the first task that follows (``_watch_growth``): that one
    imports the pipeline (perception's stack, about 60 MB resident), which a baseline taken here
    would count as growth, and importing it here would raise every warm worker's address space
    against ``ESEC_LAM_WORKER_MEMORY_MB``."""
    global _UNCOUNTED
    _reasoner(domain)
    _UNCOUNTED = True
    return multiprocessing.current_process().name


# ---- in the server ---------------------------------------------------------------------------------


def kb_digest(root: Path, domains: list[str]) -> str:
    """A short content hash of every rule file of the installed domains: the KB's version."""
    h = hashlib.sha256()
    for domain in sorted(domains):
        for path in [*domain_files(domain, root), *learned_files(domain, root)]:
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:12]


@dataclass
class Pool:
    """A process pool for one generation of the knowledge base."""

    executor: ProcessPoolExecutor
    generation: int
    version: str
    #: set by a worker that grew past ``growth_mb`` (``_watch_growth``): the pool is to be replaced
    grown: Any = None

    @classmethod
    def start(cls, root: Path, workers: int, max_tasks: int, generation: int, version: str,
              memo_entries: int = 0, memory_mb: float | None = None, growth_mb: float = 0.0) -> Pool:
        # spawn: workers must not inherit the server's event loop and threads (and the pool's
        # max_tasks_per_child needs a start method other than fork)
        context = multiprocessing.get_context("spawn")
        grown = context.Event()
        executor = ProcessPoolExecutor(workers, mp_context=context, initializer=_init,
                                       initargs=(str(root), memo_entries, memory_mb, grown, growth_mb),
                                       max_tasks_per_child=max_tasks)
        return cls(executor, generation, version, grown)

    def has_grown(self) -> bool:
        """Whether a worker of this pool grew past the bound (then the pool is replaced)."""
        return self.grown is not None and self.grown.is_set()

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
