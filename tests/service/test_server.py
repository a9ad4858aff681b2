"""Against a real uvicorn process on 127.0.0.1: end to end, health under load, and a bounded
property-based run of schemathesis over the app's own OpenAPI (no 5xx for any input)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

from kb.testing.scenes import pick_and_place
from tests.conftest import REPO


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    port = _free_port()
    env = {**os.environ, "ESEC_LAM_WORKERS": "1", "ESEC_LAM_QUEUE_LIMIT": "64",
           "XDG_DATA_HOME": str(tmp_path_factory.mktemp("data"))}  # the served KB's links: not in the home
    # the log goes to a file: a pipe nobody reads fills up and blocks the server mid-run
    log = (tmp_path_factory.mktemp("server") / "server.log").open("w+")
    process = subprocess.Popen([sys.executable, "-m", "service.cli", "serve", "--port", str(port)], cwd=REPO, env=env,
                               stdout=log, stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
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
            pytest.fail("the server did not become ready in 90 s")
        yield url
    finally:
        process.terminate()
        try:
            process.wait(20)
        except subprocess.TimeoutExpired:
            process.kill()
        log.close()


def test_end_to_end_over_http(server):
    response = httpx.post(f"{server}/v1/infer", params={"horizon": 3, "explain": "true"}, json=pick_and_place(5),
                          timeout=60)
    assert response.status_code == 200
    body = response.json()
    assert body["current"]["primitive"] == "retreat" and len(body["rollout"]) == 3 and body["explanation"]["text"]
    assert response.headers["x-request-id"] and response.headers["x-kb-version"]


def test_a_slow_request_does_not_block_health_checks(server):
    slow = threading.Thread(target=lambda: httpx.post(f"{server}/v1/infer", params={"explain": "true"},
                                                      json=pick_and_place(40), timeout=120))
    slow.start()
    time.sleep(0.2)
    worst = 0.0
    for _ in range(10):
        start = time.perf_counter()
        assert httpx.get(f"{server}/healthz", timeout=5).status_code == 200
        worst = max(worst, time.perf_counter() - start)
    slow.join()
    assert worst < 0.5, f"a health check took {worst:.2f} s"


#: examples per operation (bounded for CI; ESEC_LAM_FUZZ_EXAMPLES=200 for a longer run)
EXAMPLES = int(os.environ.get("ESEC_LAM_FUZZ_EXAMPLES", "15"))


def test_no_input_makes_a_server_error(server):
    """Every operation of the app's own OpenAPI, fed what schemathesis generates (bounded)."""
    schema = schemathesis.openapi.from_url(f"{server}/openapi.json")
    failures: list[str] = []
    operations = 0
    for result in schema.get_all_operations():
        operation = result.ok()
        operations += 1

        @given(case=operation.as_strategy())
        @settings(max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=list(HealthCheck))
        def call(case):
            response = case.call(timeout=60)
            if response.status_code >= 500:
                failures.append(f"{case.method} {case.formatted_path}: {response.status_code} {response.text[:200]}")

        call()
    assert operations >= 10
    assert not failures, failures[:5]
