"""A real `esec-lam serve` on 127.0.0.1 for the tests that need one (a subprocess, its log in a file)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

from tests.conftest import REPO


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Server:
    url: str
    process: subprocess.Popen
    log: Path

    def tail(self, n: int = 3000) -> str:
        return self.log.read_text()[-n:]

    def ready(self, within: float = 90) -> None:
        deadline = time.monotonic() + within
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"the server exited: {self.tail()}")
            try:
                if httpx.get(f"{self.url}/readyz", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        raise RuntimeError(f"the server did not become ready in {within:g} s: {self.tail()}")


@contextmanager
def serve(folder: Path, env: dict[str, str] | None = None, ready_within: float = 90,
          **settings: object) -> Iterator[Server]:
    """``esec-lam serve`` with ESEC_LAM_* ``settings`` (and more ``env``), ready on return, stopped after."""
    port = free_port()
    env = {**os.environ, **(env or {}), **{f"ESEC_LAM_{k.upper()}": str(v) for k, v in settings.items()}}
    log = folder / "server.log"
    # the log goes to a file: a pipe nobody reads fills up and blocks the server mid-run
    with log.open("w") as out:
        process = subprocess.Popen([sys.executable, "-m", "service.cli", "serve", "--port", str(port)], cwd=REPO,
                                   env=env, stdout=out, stderr=subprocess.STDOUT, text=True)
    server = Server(f"http://127.0.0.1:{port}", process, log)
    try:
        server.ready(ready_within)
        yield server
    finally:
        process.terminate()
        try:
            process.wait(20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
