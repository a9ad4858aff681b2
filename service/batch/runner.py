"""The batch on Ray: one task per recording, on a local runtime or on a cluster.

Without an address the command starts a Ray runtime of its own on this machine (``--workers``
CPUs, default all) and stops it when done; with ``--address HOST:PORT`` the tasks run on that
cluster, whose nodes must have esec-lam installed and see the recordings under the same paths
(a shared file system). Either way it is the same code: a task per input answers it with
``service.batch.work.answer_line``, whose worker process keeps the knowledge base it loaded, so a
worker compiles the rules once, not once per input; a worker process is replaced after
``MAX_CALLS`` inputs (clingo never frees the symbols it interns). A task returns its line already
encoded as JSON (``Line``), which the driver only writes.

Ray's own cost is kept off the tasks' CPUs: the settings (a kB) travel inside each task rather
than through the object store, and a runtime of its own runs without what only a dashboard or the
state API reads (metrics, task events, the log monitor's 10 Hz rescans, the agent's 5 s node
scans): during a 2-worker batch on this 2-core machine, Ray's processes besides the workers took
36-45 ms of CPU a second with them, 21 without (of the 2000 the workers could use).

Nothing is lost: an input whose worker process dies (killed, out of memory, its node gone) is
run again by Ray, up to ``retries`` more times, and then written as an error of kind ``worker``;
results are written as they arrive, and on Ctrl-C the tasks in flight are cancelled, so the
output holds whole lines only.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from kb.errors import ChainError, Problem
from service.batch.inputs import Job
from service.batch.results import Line, Results
from service.batch.work import Settings, answer_line, failure

#: inputs a worker process answers before Ray replaces it (as the HTTP service's workers)
MAX_CALLS = 2000
#: times a task whose worker died is run again before the input is reported
DEFAULT_RETRIES = 2
#: a runtime of its own serves no dashboard, metrics or state API: what feeds them is turned off
#: (environment for the processes it starts; the log monitor only feeds log_to_driver, off here)
QUIET_ENV = {"RAY_LOG_MONITOR_MANY_FILES_THRESHOLD": "0", "LOG_NAME_UPDATE_INTERVAL_S": "60",
             "REPORTER_UPDATE_INTERVAL_MS": "60000"}
QUIET_CONFIG = {"enable_metrics_collection": False, "task_events_report_interval_ms": 0}


def _ray():
    try:
        import ray
    except ImportError as exc:
        raise ChainError([Problem("batch", "needs Ray: pip install -e '.[ray]'")]) from exc
    return ray


@dataclass
class Runtime:
    """A connection to Ray: a runtime of its own (``address`` None) or a running cluster."""

    address: str | None = None
    workers: int | None = None       # local: the runtime's CPUs; cluster: at most this many tasks at once
    started_s: float = 0.0           # what starting (or connecting) took
    cpus: int = 0                    # the CPUs the tasks run on

    def __enter__(self) -> Runtime:
        ray = _ray()
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        start = time.perf_counter()
        quiet: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.WARNING}
        if self.address is None:
            for name, value in QUIET_ENV.items():
                os.environ.setdefault(name, value)
            # "local" always starts a runtime of its own, never joins one found running on this machine
            ray.init(address="local", num_cpus=self.workers or os.cpu_count() or 1, include_dashboard=False,
                     object_store_memory=256 * 2**20, _system_config=QUIET_CONFIG, **quiet)
        else:
            try:
                ray.init(address=self.address, **quiet)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise ChainError([Problem("--address", f"no Ray cluster at {self.address}: {exc}")]) from exc
        self.cpus = int(ray.cluster_resources().get("CPU", 1))
        self.started_s = time.perf_counter() - start
        return self

    @property
    def in_flight(self) -> int:
        """Tasks kept submitted: on a runtime of its own, two per CPU so no worker waits for the
        next; on a cluster given --workers, exactly that many."""
        if self.address is not None and self.workers:
            return self.workers
        return 2 * self.cpus

    def __exit__(self, *exc: object) -> None:
        _ray().shutdown()


@dataclass
class Counts:
    ok: int = 0
    failed: int = 0
    seconds: float = 0.0    # from the first submission to the last result

    @property
    def done(self) -> int:
        return self.ok + self.failed

    @property
    def rate(self) -> float:
        return self.done / self.seconds if self.seconds > 0 else 0.0


def _lost(job: Job, exc: Exception, since: float, kind: str) -> Line:
    detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return Line.of({"input": job.input, "ok": False, "error": failure(kind, f"{type(exc).__name__}: {detail}"),
                    "seconds": round(time.perf_counter() - since, 3)})


def run(jobs: Iterable[Job], settings: Settings, results: Results, runtime: Runtime,
        retries: int = DEFAULT_RETRIES, on_result: Callable[[Line, Counts], None] | None = None,
        counts: Counts | None = None) -> Counts:
    """Answer every job on ``runtime``, writing each line to ``results`` as it arrives; ``counts``
    (kept up to date, also when interrupted) says how many were answered."""
    ray = _ray()
    task = ray.remote(num_cpus=1, max_retries=retries, retry_exceptions=False, max_calls=MAX_CALLS)(answer_line)
    queue = iter(jobs)
    pending: dict[Any, tuple[Job, float]] = {}
    counts = counts if counts is not None else Counts()
    start = time.perf_counter()

    def submit() -> None:
        job = next(queue, None)
        if job is not None:
            pending[task.remote(job, settings)] = (job, time.perf_counter())

    try:
        for _ in range(runtime.in_flight):
            submit()
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job, since = pending.pop(ref)
                try:
                    line = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:  # answer() raised: it only does on a bug
                    line = _lost(job, exc, since, "internal")
                except ray.exceptions.RayError as exc:      # its worker process died on every try
                    line = _lost(job, exc, since, "worker")
                results.write(line)
                counts.ok += line.ok
                counts.failed += not line.ok
                counts.seconds = time.perf_counter() - start
                if on_result is not None:
                    on_result(line, counts)
                submit()
    finally:
        if pending:  # interrupted: nothing keeps running on a cluster for a run that is over
            # only what is still running: force-cancelling a task whose reply is arriving races in
            # Ray's core worker (2.61 aborts the driver: "An unexpected system state has occurred")
            _, running = ray.wait(list(pending), num_returns=len(pending), timeout=0)
            for ref in running:
                ray.cancel(ref, force=True)
    return counts


class Progress:
    """A tqdm bar on standard error: inputs done of the total, ok and failed, inputs/s."""

    def __init__(self, total: int):
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc="batch", unit="input", file=sys.stderr, dynamic_ncols=True, smoothing=0.1)

    def __call__(self, line: Line, counts: Counts) -> None:
        self.bar.set_postfix({"ok": counts.ok, "failed": counts.failed}, refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()
