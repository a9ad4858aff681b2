"""Faults against a real server on 127.0.0.1: a worker killed during a decision, a reload during
load, a full disk while installing a domain, a client gone mid-upload. No request is left without
an answer, the previous KB stays, and the server is healthy afterwards."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import httpx
import pytest

from kb.testing.scenes import pick_and_place
from tests.conftest import copy_kb
from tests.service.serving import Server, serve

TOKEN = "fault-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _workers(server: Server) -> list[int]:
    """The pids of the server's pool workers (its spawned children), from /proc."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            args = (stat.parent / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == server.process.pid and b"spawn_main" in args:
            pids.append(int(stat.parent.name))
    return pids


def _healthy(server: Server) -> None:
    assert server.process.poll() is None
    assert httpx.get(f"{server.url}/readyz", timeout=10).status_code == 200
    answer = httpx.post(f"{server.url}/v1/infer", params={"horizon": 1}, json=pick_and_place(3), timeout=60)
    assert answer.status_code == 200, answer.text


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("faults")
    (folder / "tmp").mkdir()
    with serve(folder, {"TMPDIR": str(folder / "tmp")}, workers=2, kb_dir=copy_kb(folder), token=TOKEN,
               cache_entries=0) as running:
        running.folder = folder
        yield running


def _in_threads(calls: list) -> list:
    answers: list = [None] * len(calls)

    def run(i):
        try:
            answers[i] = calls[i]()
        except httpx.HTTPError as exc:  # no answer at all: what must not happen
            answers[i] = exc

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(calls))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return answers


def test_a_worker_killed_during_decisions_leaves_no_request_unanswered(server):
    def slow(i):
        chain = pick_and_place(40)
        chain["events"][0]["relations"][0]["confidence"] = 0.5 + i / 100  # distinct: no shared answer
        return lambda: httpx.post(f"{server.url}/v1/infer", params={"explain": "true"}, json=chain, timeout=120)

    killed: list[int] = []

    def kill_when_busy():  # the decisions take seconds: 1.5 s in, every worker is inside one
        time.sleep(1.5)
        for pid in _workers(server):
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    killer = threading.Thread(target=kill_when_busy)
    killer.start()
    answers = _in_threads([slow(i) for i in range(4)])
    killer.join()
    assert killed, server.tail()
    assert all(isinstance(a, httpx.Response) for a in answers), answers
    statuses = sorted(a.status_code for a in answers)
    assert set(statuses) <= {200, 503} and 503 in statuses, statuses
    for a in answers:
        if a.status_code == 503:
            assert a.headers["retry-after"] == "1" and a.json()["request_id"] == a.headers["x-request-id"]
    _healthy(server)


def test_a_failed_reload_during_load_keeps_the_previous_kb(server):
    root = server.folder / "kb"
    before = httpx.get(f"{server.url}/readyz").json()
    broken = root / "domains" / "tabletop" / "zz_broken.lp"
    stop, answers = threading.Event(), []

    def load():
        while not stop.is_set():
            answers.append(httpx.post(f"{server.url}/v1/infer", params={"horizon": 1}, json=pick_and_place(3),
                                      timeout=60))

    threads = [threading.Thread(target=load) for _ in range(2)]
    for t in threads:
        t.start()
    try:
        broken.write_text("p(X) :- not q(X).\n")
        failed = httpx.post(f"{server.url}/v1/kb/reload", headers=AUTH, timeout=120)
        broken.unlink()
        reloaded = httpx.post(f"{server.url}/v1/kb/reload", headers=AUTH, timeout=120)
        time.sleep(0.5)
    finally:
        stop.set()
        for t in threads:
            t.join()
    assert failed.status_code == 422 and "zz_broken.lp" in failed.text, failed.text
    assert reloaded.status_code == 200 and reloaded.json()["version"] == before["kb_version"]
    assert answers and all(a.status_code == 200 for a in answers), {a.status_code for a in answers}
    assert {a.headers["x-kb-version"] for a in answers} == {before["kb_version"]}
    _healthy(server)


def test_a_client_gone_mid_upload_leaves_nothing_behind(server):
    host, port = server.url.removeprefix("http://").split(":")
    boundary = "XyZ"
    head = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"clip.mp4\"\r\n"
            f"Content-Type: video/mp4\r\n\r\n").encode()
    with socket.create_connection((host, int(port))) as s:
        s.sendall(f"POST /v1/infer HTTP/1.1\r\nHost: {host}\r\nContent-Type: multipart/form-data; boundary="
                  f"{boundary}\r\nContent-Length: 5000000\r\n\r\n".encode() + head + b"\0" * 200_000)
        time.sleep(0.5)
    time.sleep(1.0)
    others = _in_threads([lambda: httpx.get(f"{server.url}/healthz", timeout=10)] * 3)
    assert all(a.status_code == 200 for a in others)
    assert not list((server.folder / "tmp").iterdir())  # the partial upload was removed
    _healthy(server)


def _tmpfs(path: Path, size: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


def test_a_full_disk_during_an_install_keeps_the_previous_kb(tmp_path):
    disk = tmp_path / "disk"
    if not _tmpfs(disk, "400k"):
        pytest.skip("a small tmpfs needs root and mount(2)")
    try:
        root = copy_kb(disk)
        with serve(tmp_path, workers=1, kb_dir=root, token=TOKEN) as running:
            before = httpx.get(f"{running.url}/readyz").json()["kb_version"]
            files = {p.name: p.read_text() for p in (root / "domains" / "tabletop").glob("*.lp")}
            padding = {f"pad{i}.lp": "% padding\n" + "% " + "x" * 100_000 + "\n" for i in range(4)}
            full = httpx.put(f"{running.url}/v1/kb/domains/tabletop", json={"files": {**files, **padding}},
                             headers=AUTH, timeout=120)
            assert full.status_code == 507, full.text
            assert full.json()["request_id"] == full.headers["x-request-id"] and "nothing was changed" in full.text
            assert {p.name: p.read_text() for p in (root / "domains" / "tabletop").glob("*.lp")} == files
            assert not [p for p in (root / "domains").iterdir() if p.name.startswith(".")]
            assert httpx.get(f"{running.url}/readyz").json()["kb_version"] == before
            _healthy(running)
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


#: grounds nothing at check time, and without bound on a request holding a relation of confidence below 0.5
RUNAWAY = "big(N) :- rel(_, _, _, _, _, P), P < 500, N = 1..200000000.\n"


def _doubtful(events: int) -> dict:
    chain = pick_and_place(events)
    for event in chain["events"]:
        event["relations"][0]["confidence"] = 0.3
    return chain


def _install_runaway(server: Server) -> None:
    installed = httpx.put(f"{server.url}/v1/kb/domains/runaway", json={"files": {"runaway.lp": RUNAWAY}},
                          headers=AUTH, timeout=120)
    assert installed.status_code == 200, installed.text


def _bounded_server(tmp_path: Path, **settings: object):
    folder = tmp_path
    return serve(folder, workers=1, kb_dir=copy_kb(folder), token=TOKEN, cache_entries=0, task_timeout=300,
                 **settings)


def test_a_decision_grounding_without_bound_answers_within_the_solve_timeout(tmp_path):
    with _bounded_server(tmp_path, solve_timeout=8) as running:
        running.folder = tmp_path
        _install_runaway(running)
        calm = httpx.post(f"{running.url}/v1/infer", params={"domain": "runaway", "horizon": 1},
                          json=pick_and_place(3), timeout=60)
        assert calm.status_code == 200, calm.text  # and the worker has loaded the domain
        before = _workers(running)
        start = time.monotonic()
        stuck = httpx.post(f"{running.url}/v1/infer", params={"domain": "runaway", "horizon": 1},
                           json=_doubtful(3), timeout=60)
        seconds = time.monotonic() - start
        assert stuck.status_code == 504 and stuck.json()["request_id"] == stuck.headers["x-request-id"], stuck.text
        assert "grounding event k=" in stuck.json()["detail"] and seconds < 8 + 1, (seconds, stuck.text)
        assert httpx.get(f"{running.url}/healthz", timeout=2).status_code == 200  # alive while the pool is replaced
        running.ready(60)
        _healthy(running)
        assert not set(before) & set(_workers(running))  # the worker with the grounding thread was replaced


def test_a_worker_over_its_memory_cap_answers_and_is_replaced(tmp_path):
    # 900 MB: a warm worker maps about 0.7 GB, so the runaway grounding reaches the cap within seconds,
    # long before the solve timeout
    with _bounded_server(tmp_path, solve_timeout=120, worker_memory_mb=900) as running:
        running.folder = tmp_path
        _install_runaway(running)
        before = _workers(running)
        start = time.monotonic()
        capped = httpx.post(f"{running.url}/v1/infer", params={"domain": "runaway", "horizon": 1},
                            json=_doubtful(3), timeout=120)
        seconds = time.monotonic() - start
        assert capped.status_code == 503, (seconds, capped.text)
        assert "ESEC_LAM_WORKER_MEMORY_MB" in capped.json()["detail"] and seconds < 120, (seconds, capped.text)
        assert capped.json()["request_id"] == capped.headers["x-request-id"]
        running.ready(60)
        _healthy(running)
        assert not set(before) & set(_workers(running))
