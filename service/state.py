"""What the service holds while it runs: the worker pool of the current KB, the response cache,
the sessions, the admission count and the metrics. One per app, made in its lifespan."""

from __future__ import annotations

import asyncio
import hashlib
import json
import time
from collections import OrderedDict
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

from kb import KnowledgeBase
from kb.errors import GroundTimeout, KnowledgeBaseError, SolveTimeout
from kb.knowledge import available_domains
from service.body import HTTPProblem
from service.session_store import SessionStore
from service.settings import Settings
from service.workers import Pool, WorkerOutOfMemory, kb_digest, warm


def require_kb(root: Path) -> list[str]:
    """The domains of the knowledge base at ``root``; raises KnowledgeBaseError saying what is
    missing where it holds none."""
    core = sorted((root / "rules").glob("*.lp"))
    domains = available_domains(root)
    if not core or not domains:
        missing = " and ".join(what for what, absent in (("no rules/*.lp", not core),
                                                         ("no domains/*/*.lp", not domains)) if absent)
        raise KnowledgeBaseError(f"{root} is not a knowledge base ({missing}): ESEC_LAM_KB_DIR must hold rules/*.lp, "
                                 f"the core rules (a copy of the bundled kb/rules), and domains/<name>/*.lp, one "
                                 f"folder of rule files per domain (at least one, e.g. a copy of kb/domains/kitchen)")
    return domains


class Metrics:
    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter("esec_lam_requests", "HTTP requests", ["endpoint", "method", "status"],
                                registry=self.registry)
        self.latency = Histogram("esec_lam_request_seconds", "HTTP request latency", ["endpoint"],
                                 registry=self.registry,
                                 buckets=(0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30))
        self.solve = Histogram("esec_lam_solve_seconds", "time a worker took for one inference", ["kind"],
                               registry=self.registry, buckets=(0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 5, 30))
        self.queue = Gauge("esec_lam_queue_depth", "requests waiting for or running on a worker",
                           registry=self.registry)
        self.cache = Counter("esec_lam_cache", "response cache lookups", ["result"], registry=self.registry)
        self.reloads = Counter("esec_lam_kb_reloads", "knowledge base reloads", ["result"], registry=self.registry)


class ResponseCache:
    """Answers (serialised) to byte-identical requests under the same KB version (LRU, bounded
    in entries). The key is the raw body's hash: looking it up costs no JSON parsing."""

    def __init__(self, entries: int):
        self.entries = entries
        self.store: OrderedDict[str, bytes] = OrderedDict()

    @staticmethod
    def key(version: str, kind: str, options: dict[str, Any], body: bytes) -> str:
        head = json.dumps([version, kind, options], sort_keys=True).encode()
        return hashlib.sha256(head + b"\0" + body).hexdigest()

    def get(self, key: str) -> bytes | None:
        if key in self.store:
            self.store.move_to_end(key)
            return self.store[key]
        return None

    def put(self, key: str, value: bytes) -> None:
        if self.entries == 0:
            return
        self.store[key] = value
        self.store.move_to_end(key)
        while len(self.store) > self.entries:
            self.store.popitem(last=False)


class ServiceState:
    def __init__(self, settings: Settings):
        self.settings = settings
        self.metrics = Metrics()
        self.cache = ResponseCache(settings.cache_entries)
        #: requests being answered, by cache key: identical ones arriving meanwhile wait for them
        self.pending: dict[str, asyncio.Future] = {}
        #: GET /v1/kb's answer for the generation it was made for
        self.described: dict[str, Any] = {}
        self.sessions = SessionStore(settings.session_ttl, settings.max_sessions)
        self.inflight = 0
        self.generation = 0
        self.pool: Pool | None = None
        self.reload_lock = asyncio.Lock()
        self.replacing: asyncio.Task | None = None
        self.started = time.time()
        self.root = settings.kb_root()


    def validate_kb(self) -> tuple[list[str], str]:
        """Load every domain of the KB directory in this process (raises RuleError, ...)."""
        domains = require_kb(self.root)
        for domain in domains:
            KnowledgeBase.load(domain, self.root).compiled  # noqa: B018 -- checks and compiles
        return domains, kb_digest(self.root, domains)

    async def start_pool(self) -> Pool:
        """Validate the KB, start a pool for it and make it current; the previous pool finishes
        what it has and stops. On any failure the previous pool stays."""
        async with self.reload_lock:
            domains, version = await asyncio.to_thread(self.validate_kb)
            s = self.settings
            pool = Pool.start(self.root, s.workers, s.max_tasks_per_worker, self.generation + 1, version,
                              s.memo_entries, s.worker_memory_mb, s.worker_growth_mb)
            try:  # every worker loads the default domain before the pool takes requests
                await asyncio.gather(*(pool.run(warm, s.default_domain if s.default_domain in domains
                                                else domains[0]) for _ in range(s.workers)))
            except BaseException:
                pool.retire()
                raise
            old, self.pool, self.generation = self.pool, pool, pool.generation
            if old is not None:
                old.retire()
            return pool

    async def submit(self, fn, *args: Any, kind: str = "infer") -> tuple[Any, Pool]:
        """Run ``fn`` on the current pool, within the admission limit (429 beyond it)."""
        if self.pool is None:
            raise HTTPProblem(503, "the service is starting: no worker pool yet", {"Retry-After": "1"})
        if self.inflight >= self.settings.queue_limit:
            raise HTTPProblem(429, f"{self.inflight} requests are queued or running (limit "
                                   f"{self.settings.queue_limit}); retry later", {"Retry-After": "1"})
        if self.replacing is not None and not self.replacing.done():  # the pool was killed: wait for the new one
            await asyncio.shield(self.replacing)
        pool = self.pool  # the whole answer comes from this generation
        self.inflight += 1
        self.metrics.queue.set(self.inflight)
        start = time.perf_counter()
        try:
            answer = await asyncio.wait_for(pool.run(fn, *args), self.settings.task_timeout)
            if pool.has_grown():  # a worker grew past ESEC_LAM_WORKER_GROWTH_MB: a new pool takes over
                self._replace(pool)
            return answer, pool
        except (GroundTimeout, WorkerOutOfMemory):
            # answered as they are; that worker has a grounding thread running on or a heap at its cap: a new
            # pool takes over, the old one finishes what it has
            self._replace(pool)
            raise
        except SolveTimeout:  # the worker's own limit (a TimeoutError too): answered 504 as it is
            raise
        except TimeoutError:
            # a worker stuck past any sane time (grounding without bound): kill the pool, answer at once
            # while a new one starts
            pool.kill()
            self._replace(pool)
            raise HTTPProblem(504, f"the request held a worker past ESEC_LAM_TASK_TIMEOUT "
                                   f"({self.settings.task_timeout:g} s); the worker was stopped") from None
        except BrokenProcessPool:
            # a worker died (killed, out of memory): the pool is replaced once, whoever sees it first
            replacing = self._replace(pool)
            if replacing is not None:
                await asyncio.shield(replacing)
            raise
        finally:
            self.inflight -= 1
            self.metrics.queue.set(self.inflight)
            self.metrics.solve.labels(kind).observe(time.perf_counter() - start)

    def _replace(self, pool: Pool) -> asyncio.Task | None:
        """Start a new pool in place of ``pool`` unless that is under way or done already."""
        if self.pool is pool and (self.replacing is None or self.replacing.done()):
            self.replacing = asyncio.create_task(self.start_pool())
        return self.replacing if self.replacing is not None and not self.replacing.done() else None

    def shutdown(self) -> None:
        if self.pool is not None:
            self.pool.executor.shutdown(wait=True, cancel_futures=True)
            self.pool = None
