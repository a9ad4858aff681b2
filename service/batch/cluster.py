"""A Ray cluster of several nodes on this machine, for the tests, the benchmark and trying ``--address``.

    with LocalCluster(nodes=2, cpus=1) as cluster:
        esec-lam batch ... --address cluster.address     (with cluster.env in the environment)

Each node is a ``ray start --block`` process of its own (a head on 127.0.0.1, then the others
joining it), in its own process group under a temporary folder of its own, so stopping the cluster
stops exactly the processes it started (``ray stop`` would stop every Ray process on the machine).
Ray versions that require token authentication get a token made for this cluster only
(``RAY_AUTH_TOKEN_PATH``, in ``env``).
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

STARTED = "Ray runtime started"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_command() -> str:
    beside = Path(sys.executable).with_name("ray")
    return str(beside) if beside.is_file() else (shutil.which("ray") or "ray")


@dataclass
class LocalCluster:
    nodes: int = 2
    cpus: int = 1                 # per node
    timeout: float = 180.0        # seconds for a node to start
    port: int = field(default_factory=free_port)
    env: dict[str, str] = field(default_factory=dict)
    folder: Path | None = None
    _procs: list[subprocess.Popen] = field(default_factory=list)

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.port}"

    def __enter__(self) -> LocalCluster:
        # short: Ray's Unix sockets live under it, and their paths are limited to ~100 characters
        self.folder = Path(tempfile.mkdtemp(prefix="esray", dir="/tmp"))
        token = self.folder / "token"
        token.write_text(secrets.token_hex(32))
        here = str(Path(__file__).resolve().parents[2])  # the checkout, for workers of an uninstalled tree
        path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH")) if p)
        self.env = {**os.environ, "RAY_AUTH_TOKEN_PATH": str(token), "RAY_USAGE_STATS_ENABLED": "0",
                    "PYTHONPATH": path}
        common = ["--block", "--node-ip-address=127.0.0.1", f"--num-cpus={self.cpus}", "--disable-usage-stats"]
        try:
            # Ray starts a Ray Client server (on 10001, shared by every cluster) only where its dependency
            # (grpcio, the ``ray[client]`` extra) is installed, and refuses the port option without it
            client = [f"--ray-client-server-port={free_port()}"] if importlib.util.find_spec("grpc") else []
            self._start(["--head", f"--port={self.port}", "--include-dashboard=false", *client,
                         f"--temp-dir={self.folder / 'ray'}", *common])
            for _ in range(self.nodes - 1):
                self._start([f"--address={self.address}", *common])
        except BaseException:
            self.stop()
            raise
        return self

    def _start(self, arguments: list[str]) -> None:
        log = self.folder / f"node{len(self._procs)}.log"
        with log.open("w") as out:
            proc = subprocess.Popen([_ray_command(), "start", *arguments], env=self.env, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        self._procs.append(proc)
        deadline = time.monotonic() + self.timeout
        while STARTED not in log.read_text():
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"a Ray node did not start ({log}):\n{log.read_text()[-2000:]}")
            time.sleep(0.2)

    def stop(self, grace: float = 5.0) -> None:
        """Stop every node started: TERM lets each ``ray start --block`` stop its node, KILL then takes
        whatever of its process group is left."""
        for sig in (signal.SIGTERM, signal.SIGKILL):
            for proc in self._procs:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, sig)
            deadline = time.monotonic() + grace
            for proc in self._procs:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    proc.wait(max(0.1, deadline - time.monotonic()))
        self._procs.clear()

    def __exit__(self, *exc: object) -> None:
        self.stop()
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)
