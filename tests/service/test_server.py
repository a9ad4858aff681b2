"""Against a real uvicorn process on 127.0.0.1: end to end, and health under load (the fuzz suite,
test_fuzz.py, throws schemathesis at every operation)."""

from __future__ import annotations

import threading
import time

import httpx
import pytest

from kb.testing.scenes import pick_and_place
from tests.service.serving import serve


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    data = tmp_path_factory.mktemp("data")  # the served KB's links: not in the home
    with serve(tmp_path_factory.mktemp("server"), {"XDG_DATA_HOME": str(data)}, workers=1, queue_limit=64) as running:
        yield running.url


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
