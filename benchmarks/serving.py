"""The server of benchmarks/http_load.py: ``esec-lam serve`` as a subprocess on a free port of
127.0.0.1, and the resident memory of it and its processes, read from /proc."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
HOST = "127.0.0.1"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


class Server:
    """``esec-lam serve`` as a subprocess on a free port of 127.0.0.1."""

    def __init__(self, workers: int, cache_entries: int, ready_timeout: float, memo_entries: int | None = None):
        self.workers, self.memo_entries = workers, memo_entries
        self.port = free_port()
        self.url = f"http://{HOST}:{self.port}"
        self.log = tempfile.NamedTemporaryFile(prefix="esec-lam-http-load-", suffix=".log", delete=False)  # noqa: SIM115
        env = {**os.environ, "ESEC_LAM_HOST": HOST, "ESEC_LAM_CACHE_ENTRIES": str(cache_entries)}
        if memo_entries is not None:
            env["ESEC_LAM_MEMO_ENTRIES"] = str(memo_entries)
        command = [sys.executable, "-m", "service.cli", "serve", "--host", HOST, "--port", str(self.port),
                   "--workers", str(workers)]
        self.process = subprocess.Popen(command, cwd=ROOT, env=env, stdout=self.log, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL)
        try:
            self._wait_ready(ready_timeout)
        except BaseException:
            self.stop()
            raise

    def _wait_ready(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        with httpx.Client(timeout=2.0) as client:
            while time.monotonic() < deadline:
                if self.process.poll() is not None:
                    raise RuntimeError(f"the server exited with status {self.process.returncode}:\n{self.tail()}")
                with contextlib.suppress(httpx.HTTPError):
                    if client.get(self.url + "/readyz").status_code == 200:
                        return
                time.sleep(0.2)
        raise RuntimeError(f"the server was not ready within {timeout:g} s:\n{self.tail()}")

    def tail(self, lines: int = 20) -> str:
        self.log.flush()
        return "\n".join(Path(self.log.name).read_text(errors="replace").splitlines()[-lines:])

    def stop(self, grace: float = 10.0) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(grace)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(5)
        self.log.close()
        with contextlib.suppress(OSError):
            os.unlink(self.log.name)

    def __enter__(self) -> Server:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


# ---- resident memory from /proc ----------------------------------------------------------------------


def _rss_kb(pid: int | str) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def rss_mb(pid: int | str = "self") -> float:
    """The resident set of one process (this one by default), MB."""
    return (_rss_kb(pid) or 0) / 1024


def _children(pid: int) -> list[int]:
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            out += [int(c) for c in (task / "children").read_text().split()]
    return out


def _name(pid: int) -> str:
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return "?"
    text = " ".join(a.decode(errors="replace") for a in argv if a)
    if "resource_tracker" in text:
        return "resource tracker"
    if "multiprocessing" in text or "spawn_main" in text:
        return "worker"
    return "server" if "service.cli" in text else text[:40]


def process_tree(root: int) -> dict[int, tuple[str, int]]:
    """pid -> (role, VmRSS kB) for ``root`` and every process below it."""
    tree, todo = {}, [root]
    while todo:
        pid = todo.pop()
        rss = _rss_kb(pid)
        if rss is None:  # gone meanwhile
            continue
        tree[pid] = (_name(pid), rss)
        todo += _children(pid)
    return tree
