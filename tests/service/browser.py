"""Helpers of the browser tests: where the browser is, and a real server on 127.0.0.1."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from tests.conftest import REPO

#: Debian's Chromium (apt-get install chromium): Playwright drives it, no browser is downloaded
CHROMIUM = os.environ.get("ESEC_LAM_CHROMIUM", "/usr/bin/chromium")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(folder: Path, env: dict[str, str]) -> Iterator[str]:
    """`esec-lam serve` on a free port, one worker; yields its URL once ready, stops it after."""
    port = free_port()
    # the log goes to a file: a pipe nobody reads fills up and blocks the server mid-run
    log = (folder / "server.log").open("w+")
    process = subprocess.Popen([sys.executable, "-m", "service.cli", "serve", "--port", str(port)], cwd=REPO,
                               env={**os.environ, "ESEC_LAM_WORKERS": "1", **env}, stdout=log,
                               stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if process.poll() is not None:
                log.seek(0)
                pytest.fail(f"the server exited: {log.read()[-2000:]}")
            try:
                if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        else:
            pytest.fail("the server did not become ready in 120 s")
        yield url
    finally:
        process.terminate()
        try:
            process.wait(20)
        except subprocess.TimeoutExpired:
            process.kill()
        log.close()
