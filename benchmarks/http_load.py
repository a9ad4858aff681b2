"""Throughput, latency and memory of the HTTP service (`esec-lam serve`) under a fixed concurrency.

    python benchmarks/http_load.py [--concurrency 1 4 16] [--workers 1 2] [--repeated 300] [--distinct 80]
                                   [--sessions 480] [--growth 1000] [--memo-entries 512]
                                   [--long 20000] [--long-distinct 2000] [--no-long] [--cache-entries 512]

What it does, on 127.0.0.1 only:

* For each worker count it starts the server as a subprocess
  (``python -m service.cli serve --port P --workers W``, ``ESEC_LAM_CACHE_ENTRIES`` from
  ``--cache-entries``, ``ESEC_LAM_MEMO_ENTRIES`` from each of ``--memo-entries``: the table is
  repeated per value, e.g. ``--memo-entries 0 512`` for the workers' decision memo off and on) on a
  free port, waits for ``GET /readyz`` and, at the end, stops it (SIGTERM, then SIGKILL after a
  grace period; also on Ctrl-C and on errors). The server's log goes to a temporary file, whose
  tail is printed if it fails to start.
* The load generator is ``C`` keep-alive HTTP/1.1 connections (plain asyncio streams sending
  prepared bytes: see ``Connection``) and ``C`` tasks, each sending its next request as soon as
  its previous one is answered (a closed loop at concurrency ``C``), until ``N`` requests are done
  or a time bound passes. Every request is
  ``POST /v1/infer?horizon=3`` with the 10-object pick-and-place chain of
  ``kb.testing.scenes.pick_and_place(10)`` (7 events, every pair with 3 relations, ~90 kB of JSON).
  Latency is measured per request on the client, from sending to the whole body read; any
  status other than 200 (or a transport error) counts as an error.
* Two modes: ``repeated`` sends the same body every time, so the response cache answers every
  request after the first (the cost of the HTTP layer and the cache key, which hashes the raw body);
  ``distinct`` changes one relation's confidence by the request's index (a counter over the
  whole run, so no two bodies are ever equal and the cache never hits): every request is
  solved by a worker process. Each cell starts with ``C`` warm-up requests that are not counted.
* ``sessions`` (``--sessions N``, at concurrency ``--session-concurrency``): each of ``C`` robots
  opens a session (``POST /v1/sessions``, horizon 3) and appends the events of its own busy scene
  (``kb.testing.scenes.scene("busy", --objects, seed=robot)``: its own confidences and its own
  changing pairs, so no two appends anywhere carry the same event) one event per request, the
  objects with the first; N appends in all, each answered by one solved decision. Reported as
  decisions/s, p50, p99 and errors against the sessions target (>= 150 decisions/s, p99 <= 100 ms
  at 16 sessions). Then one session alone appends ``--growth`` events (1,000): the p50 of its
  appends 0..9 and of its last ten says whether a decision gets slower as a session grows.
* Memory: the resident set (``VmRSS`` of ``/proc/PID/status``) of the server and of every
  process under it (the solver workers, multiprocessing's resource tracker; children read from
  ``/proc/PID/task/*/children``), before and after ``--long`` repeated requests at concurrency 16
  with ``--rss-workers`` workers, and after ``--long-distinct`` distinct requests that exercise the
  solvers. Growth is reported per process; a worker that was replaced (``max_tasks_per_worker``)
  shows as a process that went and one that came.

The headline, printed last, is solved decisions: the sessions row (one solved event per append) and
the distinct rows at the highest concurrency; the repeated rows measure the response cache.
Figures only; nothing is asserted. The targets of the service's issue are printed beside them:
>= 200 req/s and p99 <= 100 ms at concurrency 16, RSS growth <= 50 MB over 20,000 requests, no
errors. The load generator runs on the same machine as the server and its workers, so on a
small machine it takes CPU from them: the figures are a lower bound of what the server alone
does.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from benchmarks.serving import HOST, Server, process_tree  # noqa: E402
from kb.testing.scenes import pick_and_place, scene  # noqa: E402

MARKER = 0.123456789  # a confidence that appears once in the serialised chain and is replaced per request
TARGET_RPS, TARGET_P99_MS, TARGET_RSS_MB = 200.0, 100.0, 50.0
TARGET_DECISIONS = 150.0  # decisions/s of 16 concurrent sessions (p99 and errors as above)


# ---- the request bodies ---------------------------------------------------------------------------


class Bodies:
    """The chain serialised once; a distinct body is the template with one confidence changed."""

    def __init__(self, n_objects: int):
        document = pick_and_place(n_objects)  # distinct bodies differ in the last event: the others recur
        self.repeated = json.dumps(document, separators=(",", ":")).encode()
        # the last relation of the last event (a pair of distractors far apart) carries the marker
        document["events"][-1]["relations"][-1]["confidence"] = MARKER
        text = json.dumps(document, separators=(",", ":"))
        assert text.count(repr(MARKER)) == 1
        prefix, suffix = text.split(repr(MARKER))
        self.prefix, self.suffix = prefix.encode(), suffix.encode()
        self.counter = 0

    def distinct(self) -> bytes:
        """A body never sent before in this run: confidence 0.7 - i * 1e-6 for the i-th one."""
        i, self.counter = self.counter, self.counter + 1
        return self.prefix + f"{0.7 - i * 1e-6:.6f}".encode() + self.suffix


def show_tree(label: str, tree: dict[int, tuple[str, int]]) -> None:
    parts = ", ".join(f"{role} {pid} {kb / 1024:.1f}" for pid, (role, kb) in sorted(tree.items()))
    print(f"RSS {label}: total {sum(kb for _, kb in tree.values()) / 1024:.1f} MB  ({parts})")


def show_growth(label: str, before: dict[int, tuple[str, int]], after: dict[int, tuple[str, int]]) -> float:
    growth = (sum(kb for _, kb in after.values()) - sum(kb for _, kb in before.values())) / 1024
    rows = []
    for pid in sorted(before.keys() | after.keys()):
        role = (after.get(pid) or before[pid])[0]
        if pid in before and pid in after:
            rows.append(f"{role} {pid} {(after[pid][1] - before[pid][1]) / 1024:+.1f}")
        elif pid in after:
            rows.append(f"{role} {pid} new ({after[pid][1] / 1024:.1f})")
        else:
            rows.append(f"{role} {pid} gone (was {before[pid][1] / 1024:.1f})")
    verdict = "meets" if growth <= TARGET_RSS_MB else "MISSES"
    print(f"RSS growth {label}: total {growth:+.1f} MB [target <= {TARGET_RSS_MB:g} MB: {verdict}]  "
          f"per process MB: {', '.join(rows)}")
    return growth


# ---- the load generator ------------------------------------------------------------------------------


@dataclass
class Result:
    mode: str
    workers: int
    concurrency: int
    latencies: list[float] = field(default_factory=list)  # seconds, of the answered requests
    errors: int = 0
    statuses: dict[str, int] = field(default_factory=dict)
    elapsed: float = 0.0
    bounded: bool = False  # stopped by the time bound before N requests
    memo: str = "-"  # the workers' ESEC_LAM_MEMO_ENTRIES ("-": the server's default)

    @property
    def requests(self) -> int:
        return len(self.latencies) + self.errors

    def percentile_ms(self, q: float) -> float:
        if not self.latencies:
            return float("nan")
        ordered = sorted(self.latencies)
        return 1000 * ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]

    @property
    def rps(self) -> float:
        return self.requests / self.elapsed if self.elapsed else float("nan")


class Connection:
    """One keep-alive HTTP/1.1 connection that sends prepared request bytes and reads the answer by
    its Content-Length. A full client library (httpx) spends more CPU per request than the
    server's cached path: on a 2-core machine it took that CPU from the server and tripled the
    measured p99 (174 vs 60-76 ms at concurrency 16, same server, same run)."""

    def __init__(self, port: int, timeout: float):
        self.port, self.timeout = port, timeout
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None
        self.body = b""  # of the last answer

    async def send(self, request: bytes) -> str:
        """The answer's status code, or the name of what went wrong (the connection is then closed)."""
        try:
            return await asyncio.wait_for(self._exchange(request), self.timeout)
        except TimeoutError:  # (an OSError: first)
            self.close()
            return "timeout"
        except (OSError, asyncio.IncompleteReadError, asyncio.LimitOverrunError, ValueError) as exc:
            self.close()
            return type(exc).__name__

    async def _exchange(self, request: bytes) -> str:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(HOST, self.port)
        self.writer.write(request)
        await self.writer.drain()
        head = (await self.reader.readuntil(b"\r\n\r\n")).decode("latin-1").split("\r\n")
        status = head[0].split(" ")[1]
        fields = dict(line.lower().split(":", 1) for line in head[1:] if ":" in line)
        if "content-length" not in fields:
            raise ValueError("an answer without Content-Length")
        self.body = await self.reader.readexactly(int(fields["content-length"]))
        if fields.get("connection", "").strip() == "close":
            self.close()
        return status

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        self.reader = self.writer = None


def _request(body: bytes, path: str = "/v1/infer?horizon=3") -> bytes:
    return (f"POST {path} HTTP/1.1\r\nHost: {HOST}\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\n\r\n").encode() + body


async def _load(port: int, bodies: Bodies, mode: str, concurrency: int, n: int, max_seconds: float,
                request_timeout: float, result: Result, warmup: int) -> None:
    repeated = _request(bodies.repeated) if mode == "repeated" else None
    connections = [Connection(port, request_timeout) for _ in range(concurrency)]

    async def one(connection: Connection, record: bool) -> None:
        request = repeated if repeated is not None else _request(bodies.distinct())
        start = time.perf_counter()
        status = await connection.send(request)
        elapsed = time.perf_counter() - start
        if record:
            result.statuses[status] = result.statuses.get(status, 0) + 1
            if status == "200":
                result.latencies.append(elapsed)
            else:
                result.errors += 1

    try:
        # connections opened, cache filled
        await asyncio.gather(*(one(connections[i % concurrency], False) for i in range(warmup)))
        issued = 0
        start = time.perf_counter()
        deadline = start + max_seconds

        async def loop(connection: Connection) -> None:
            nonlocal issued
            while issued < n:
                if time.perf_counter() >= deadline:
                    result.bounded = True
                    return
                issued += 1
                await one(connection, True)

        await asyncio.gather(*(loop(c) for c in connections))
        result.elapsed = time.perf_counter() - start
    finally:
        for connection in connections:
            connection.close()


def _memo(server: Server) -> str:
    return "-" if server.memo_entries is None else str(server.memo_entries)


def run_cell(server: Server, bodies: Bodies, mode: str, concurrency: int, n: int, args: argparse.Namespace) -> Result:
    result = Result(mode, server.workers, concurrency, memo=_memo(server))
    asyncio.run(_load(server.port, bodies, mode, concurrency, n, args.max_seconds, args.request_timeout, result,
                      warmup=concurrency))
    if server.process.poll() is not None:
        raise RuntimeError(f"the server exited with status {server.process.returncode} during the "
                           f"{mode} run:\n{server.tail()}")
    return result


# ---- sessions: robots appending their own events ----------------------------------------------------


class Robot:
    """One session's appends: the events of its own busy scene, one a request, the objects with the first."""

    def __init__(self, n_objects: int, seed: int, events: int):
        document = scene("busy", n_objects, events, seed=seed)
        self.objects, self.events, self.next = document["objects"], document["events"], 0

    def append(self, sid: str) -> bytes:
        event = self.events[self.next % len(self.events)]
        body = {"events": [{**event, "k": self.next}], **({"objects": self.objects} if self.next == 0 else {})}
        self.next += 1
        return _request(json.dumps(body, separators=(",", ":")).encode(), f"/v1/sessions/{sid}/events")


async def _open(connection: Connection) -> str | None:
    if await connection.send(_request(b'{"horizon":3}', "/v1/sessions")) != "201":
        return None
    return json.loads(connection.body)["id"]


async def _sessions(port: int, args: argparse.Namespace, result: Result, events: int) -> list[float]:
    """Closed loop: ``C`` robots append until ``N`` appends are done; the latencies of each robot's
    appends in order are returned for the growth check (one robot)."""
    robots = [Robot(args.objects, seed, events) for seed in range(result.concurrency)]
    connections = [Connection(port, args.request_timeout) for _ in robots]
    sids = await asyncio.gather(*(_open(c) for c in connections))
    if None in sids:
        raise RuntimeError("POST /v1/sessions failed")
    issued, order = 0, []
    start = time.perf_counter()
    deadline = start + args.max_seconds

    async def loop(robot: Robot, connection: Connection, sid: str) -> None:
        nonlocal issued
        while issued < args.sessions:
            if time.perf_counter() >= deadline:
                result.bounded = True
                return
            issued += 1
            request = robot.append(sid)
            t = time.perf_counter()
            status = await connection.send(request)
            elapsed = time.perf_counter() - t
            result.statuses[status] = result.statuses.get(status, 0) + 1
            order.append(elapsed)
            if status == "200":
                result.latencies.append(elapsed)
            else:
                result.errors += 1

    try:
        await asyncio.gather(*(loop(r, c, s) for r, c, s in zip(robots, connections, sids, strict=True)))
        result.elapsed = time.perf_counter() - start
    finally:
        for connection in connections:
            connection.close()
    return order


def sessions(server: Server, args: argparse.Namespace) -> tuple[int, Result | None]:
    """The sessions table row and the growth check; the errors of both, and the sessions row."""
    errors, result = 0, None
    if args.sessions:
        result = Result("sessions", server.workers, args.session_concurrency, memo=_memo(server))
        asyncio.run(_sessions(server.port, args, result, -(-args.sessions // args.session_concurrency) + 1))
        print(row(result), flush=True)  # a request is one decision: req/s are decisions/s
        errors += result.errors
    if args.growth:
        alone = Result("growth", server.workers, 1)
        saved = args.sessions, args.max_seconds
        args.sessions, args.max_seconds = args.growth, max(args.max_seconds, args.long_seconds)
        try:
            order = asyncio.run(_sessions(server.port, args, alone, args.growth))
        finally:
            args.sessions, args.max_seconds = saved
        if len(order) >= 20:
            early, late = statistics.median(order[:10]) * 1000, statistics.median(order[-10:]) * 1000
            statuses = ", ".join(f"{k}: {v}" for k, v in sorted(alone.statuses.items()))
            print(f"session growth: one session alone, {len(order)} appends of one event (statuses {statuses}): "
                  f"p50 of appends 0..9 {early:.1f} ms, of appends {len(order) - 10}..{len(order) - 1} "
                  f"{late:.1f} ms ({late / early:.2f}x)", flush=True)
        errors += alone.errors
    return errors, result


def headline(solved: list[Result]) -> None:
    """The figure the service is judged by: solved decisions per second (sessions: one event solved per
    append; distinct /v1/infer: no response cache hit, the chain's last event solved, the others looked
    up in the workers' memo where it is on), not the cached requests of the repeated rows."""
    print()
    for r in solved:
        unit = "decisions/s (one solved event per append)" if r.mode == "sessions" else \
            "req/s (solved: no cache hit)"
        print(f"headline, solved: {r.mode} at concurrency {r.concurrency}, {r.workers} workers, memo {r.memo}: "
              f"{r.rps:.1f} {unit}, p50 {r.percentile_ms(0.5):.1f} ms, p99 {r.percentile_ms(0.99):.1f} ms, "
              f"{r.errors} errors", flush=True)


HEADER = (f"| {'mode':<8} | {'memo':>5} | {'workers':>7} | {'concurrency':>11} | {'requests':>8} | {'req/s':>7} | "
          f"{'p50 ms':>7} | {'p99 ms':>7} | {'errors':>6} |")


def row(r: Result) -> str:
    note = ""
    if r.concurrency == 16:
        rate, unit = (TARGET_DECISIONS, "decisions/s") if r.mode == "sessions" else (TARGET_RPS, "req/s")
        ok = r.rps >= rate and r.percentile_ms(0.99) <= TARGET_P99_MS and r.errors == 0
        note = f" target >= {rate:g} {unit}, p99 <= {TARGET_P99_MS:g} ms, 0 errors: {'meets' if ok else 'MISSES'}"
    if r.bounded:
        note += f" (time bound {r.elapsed:.0f} s reached)"
    if r.errors:
        note += " statuses " + ", ".join(f"{k}: {v}" for k, v in sorted(r.statuses.items()))
    return (f"| {r.mode:<8} | {r.memo:>5} | {r.workers:>7} | {r.concurrency:>11} | {r.requests:>8} | {r.rps:>7.1f} | "
            f"{r.percentile_ms(0.5):>7.1f} | {r.percentile_ms(0.99):>7.1f} | {r.errors:>6} |{note}")


def memory(server: Server, bodies: Bodies, args: argparse.Namespace) -> None:
    print()
    print(f"Memory: server and its processes, {server.workers} workers, concurrency {args.long_concurrency}")
    before = process_tree(server.process.pid)
    show_tree("before", before)
    saved = args.max_seconds
    try:
        args.max_seconds = args.long_seconds
        long = run_cell(server, bodies, "repeated", args.long_concurrency, args.long, args)
        print(HEADER)
        print(row(long))
        after = process_tree(server.process.pid)
        show_tree(f"after {long.requests} repeated", after)
        show_growth(f"over {long.requests} repeated requests", before, after)
        if args.long_distinct:
            distinct = run_cell(server, bodies, "distinct", args.long_concurrency, args.long_distinct, args)
            print(row(distinct))
            solved = process_tree(server.process.pid)
            show_tree(f"after {distinct.requests} distinct", solved)
            show_growth(f"over {distinct.requests} distinct requests (solved)", after, solved)
            show_growth(f"over both runs ({long.requests + distinct.requests} requests)", before, solved)
    finally:
        args.max_seconds = saved


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--concurrency", type=int, nargs="+", default=[1, 4, 16])
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="solver processes (ESEC_LAM_WORKERS)")
    p.add_argument("--repeated", type=int, default=300, help="requests per repeated cell")
    p.add_argument("--distinct", type=int, default=80, help="requests per distinct cell")
    p.add_argument("--objects", type=int, default=10, help="objects of the pick-and-place chain and of the sessions")
    p.add_argument("--sessions", type=int, default=480, help="appends of the sessions cell (0: skip it)")
    p.add_argument("--session-concurrency", type=int, default=16, help="sessions appending at once")
    p.add_argument("--growth", type=int, default=1000, help="events of the one-session growth check (0: skip)")
    p.add_argument("--modes", nargs="*", default=["repeated", "distinct"], choices=["repeated", "distinct"],
                   help="the /v1/infer cells of the table (--modes with --concurrency; --sessions apart)")
    p.add_argument("--cache-entries", type=int, default=512, help="ESEC_LAM_CACHE_ENTRIES of the server")
    p.add_argument("--memo-entries", type=int, nargs="+", default=[None],
                   help="ESEC_LAM_MEMO_ENTRIES of the workers, one table per value (default: the server's)")
    p.add_argument("--max-seconds", type=float, default=60.0, help="time bound of one table cell")
    p.add_argument("--request-timeout", type=float, default=60.0, help="client timeout of one request, seconds")
    p.add_argument("--ready-timeout", type=float, default=120.0, help="seconds to wait for /readyz")
    p.add_argument("--long", type=int, default=20_000, help="repeated requests of the memory run")
    p.add_argument("--long-distinct", type=int, default=2000, help="distinct requests after it (0: none)")
    p.add_argument("--long-concurrency", type=int, default=16)
    p.add_argument("--long-seconds", type=float, default=240.0, help="time bound of each memory run")
    p.add_argument("--rss-workers", type=int, default=2, help="workers of the server of the memory runs")
    p.add_argument("--no-long", dest="run_long", action="store_false", help="skip the memory runs")
    args = p.parse_args()

    def terminated(signum, frame):  # a kill ends the run like Ctrl-C: the server is stopped too
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, terminated)
    bodies = Bodies(args.objects)
    began = time.perf_counter()
    print(f"esec-lam HTTP load: POST /v1/infer?horizon=3, pick_and_place({args.objects}) "
          f"({len(bodies.repeated) / 1000:.0f} kB body), {HOST}, cache {args.cache_entries} entries, "
          f"{os.cpu_count()} CPUs shared by client and server, Python {sys.version.split()[0]}")
    print(f"targets at concurrency 16: >= {TARGET_RPS:g} req/s, p99 <= {TARGET_P99_MS:g} ms, 0 errors; "
          f"RSS growth <= {TARGET_RSS_MB:g} MB over 20,000 requests")
    print()
    print(HEADER)
    print("|" + "|".join("-" * (len(c)) for c in HEADER.split("|")[1:-1]) + "|")
    all_errors = 0
    solved: list[Result] = []  # the headline: sessions, and distinct requests at the highest concurrency
    last: Server | None = None
    try:
        for memo, w in ((m, w) for m in args.memo_entries for w in args.workers):
            server = Server(w, args.cache_entries, args.ready_timeout, memo)
            try:
                for mode, n in (("repeated", args.repeated), ("distinct", args.distinct)):
                    for c in args.concurrency if mode in args.modes else ():
                        r = run_cell(server, bodies, mode, c, n, args)
                        all_errors += r.errors
                        print(row(r), flush=True)
                        if mode == "distinct" and c == max(args.concurrency):
                            solved.append(r)
                if args.sessions or args.growth:
                    errors, result = sessions(server, args)
                    all_errors += errors
                    solved += [result] if result is not None else []
            except BaseException:
                server.stop()
                raise
            if args.run_long and w == args.rss_workers and w == args.workers[-1] and memo == args.memo_entries[-1]:
                last = server  # the memory runs reuse it (warm: what it holds after the table is the baseline)
            else:
                server.stop()
        if args.run_long:
            server = last or Server(args.rss_workers, args.cache_entries, args.ready_timeout,
                                    args.memo_entries[-1])
            last = server
            memory(server, bodies, args)
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
    finally:
        if last is not None:
            last.stop()
    headline(solved)
    print()
    print(f"table errors: {all_errors}; wall time {time.perf_counter() - began:.0f} s")


if __name__ == "__main__":
    main()
