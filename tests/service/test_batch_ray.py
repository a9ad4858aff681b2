"""esec-lam batch on a real Ray cluster: a head on 127.0.0.1 and a second node on this machine.

Every answer must be what ``esec-lam infer FILE --json`` prints for the same input; a corrupt input is
one error line; a worker process killed in the middle of a task loses nothing; a run cut short by
Ctrl-C leaves whole lines, and --resume finishes it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from kb.knowledge import DEFAULT_ROOT
from perception.formats.detections_json import write_detections_json
from perception.noise import degrade
from perception.scenes import Scene
from perception.video import write_video
from service.batch.cluster import LocalCluster
from service.cli import main
from tests.conftest import REPO

pytest.importorskip("ray")

TASK = "ray::answer"     # a Ray worker's process title while it runs a batch task
MORE = 6                 # inputs of the runs that are cut


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(nodes=2, cpus=1) as running:
        yield running


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> Path:
    """in/: detections of the pick-and-place scene at three noise seeds, the bundled chain, a short
    video, a corrupt file; more/: MORE detection files for the runs that are cut."""
    root = tmp_path_factory.mktemp("batch")
    (root / "in" / "sub").mkdir(parents=True)
    (root / "more").mkdir()
    for i, where in enumerate(["in/d0.json", "in/d1.json", "in/sub/d2.json"]):
        (root / where).write_text(json.dumps(write_detections_json(degrade(Scene().recording(), "low", seed=i))))
    for i in range(MORE):
        recording = degrade(Scene().recording(), "low", seed=10 + i)
        (root / "more" / f"m{i}.json").write_text(json.dumps(write_detections_json(recording)))
    (root / "in" / "chain.json").write_text((DEFAULT_ROOT / "examples" / "pick_and_place.json").read_text())
    scene = Scene(160, 120, fps=10)
    write_video(root / "in" / "clip.mp4", [scene.render(i / scene.fps) for i in range(scene.frame_count)], scene.fps)
    (root / "in" / "bad.json").write_text('{"format": "detections/1", "width": 64')
    (root / "lists.csv").write_text("path,domain\nin/d1.json,assembly\n")
    return root


def _interruptible() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def batch(cluster: LocalCluster | None, cwd: Path, *argv: str, wait: bool = True):
    env = dict(cluster.env) if cluster else {**os.environ, "PYTHONPATH": str(REPO)}
    command = [sys.executable, "-m", "service.cli", "batch", *argv, "--no-hands"]
    if cluster is not None:
        command += ["--address", cluster.address]
    # Ctrl-C as a terminal gives it: a test run started in the background (`cmd &` in a shell without
    # job control) hands its children SIGINT ignored, and the command then cannot be interrupted
    proc = subprocess.Popen(command, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_interruptible)
    if not wait:
        return proc
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err


def lines(path: Path) -> list[dict]:
    return [json.loads(raw) for raw in path.read_text().splitlines()]   # every line whole, or this fails


def infer(capsys, cwd: Path, path: str, *argv: str) -> tuple[int, str]:
    old = Path.cwd()
    os.chdir(cwd)
    try:
        code = main(["infer", path, "--json", "--no-hands", *argv])
    finally:
        os.chdir(old)
    out = capsys.readouterr()
    return code, out.out if code == 0 else out.err


def test_answers_are_the_clis(cluster, recordings, capsys):
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    proc = batch(cluster, recordings, "lists.csv", "in/*.*", "in/d0.json", "--out", "r.jsonl",
                 "--table", "s.parquet", "--horizon", "2", wait=False)
    expected = {name: infer(capsys, recordings, name, "--horizon", "2", *extra)   # while the batch runs
                for name, extra in [("in/bad.json", ()), ("in/chain.json", ()), ("in/clip.mp4", ()),
                                    ("in/d0.json", ()), ("in/d1.json", ("--domain", "assembly"))]}
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1, err        # one input is corrupt
    assert "2 CPUs" in err and "5 inputs (2 reached twice)" in err and "4 ok, 1 failed" in err
    got = {line["input"]: line for line in lines(recordings / "r.jsonl")}
    assert sorted(got) == sorted(expected)
    for name, line in got.items():
        status, printed = expected[name]
        if name == "in/bad.json":
            assert status == 2 and line["ok"] is False and line["error"]["kind"] == "input"
            assert printed.strip() == f"error: {line['error']['detail']}"
        else:
            assert status == 0 and line["ok"] is True, line.get("error")
            assert line["response"] == json.loads(printed), name
    assert got["in/d1.json"]["response"]["domain"] == "assembly"
    table = pq.read_table(recordings / "s.parquet").to_pylist()
    assert len(table) == sum(len(line["response"]["segments"]) for line in got.values() if line["ok"])
    assert {row["input"] for row in table} == {name for name, line in got.items() if line["ok"]}


def _kill_a_running_task(killed: list[int], stop: threading.Event) -> None:
    """SIGKILL the first worker process seen running a batch task."""
    while not stop.is_set():
        for pid in os.listdir("/proc"):
            if not pid.isdigit():
                continue
            try:
                title = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[0].decode()
            except OSError:
                continue
            if title.startswith(TASK):
                os.kill(int(pid), signal.SIGKILL)
                killed.append(int(pid))
                return
        time.sleep(0.05)


def _killing():
    killed: list[int] = []
    stop = threading.Event()
    thread = threading.Thread(target=_kill_a_running_task, args=(killed, stop), daemon=True)
    thread.start()
    return killed, stop, thread


def test_a_worker_killed_mid_task_loses_nothing(cluster, recordings):
    killed, stop, thread = _killing()
    code, err = batch(cluster, recordings, "more", "--out", "killed.jsonl", "--no-explain")
    stop.set()
    thread.join()
    assert killed, "no worker was seen running a task"
    assert code == 0, err
    got = lines(recordings / "killed.jsonl")
    assert sorted(line["input"] for line in got) == [f"more/m{i}.json" for i in range(MORE)]
    assert all(line["ok"] for line in got)


def test_a_cut_run_is_finished_by_resume(cluster, recordings):
    """No retries: the killed worker's input is reported, then Ctrl-C; --resume answers the rest
    (the lost worker's input again) and each input ends with one line."""
    out = recordings / "cut.jsonl"
    killed, stop, thread = _killing()
    proc = batch(cluster, recordings, "more", "--out", "cut.jsonl", "--retries", "0", wait=False)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not (killed and out.exists() and len(out.read_text().splitlines()) >= 3):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    stop.set()
    thread.join()
    assert killed and proc.returncode == 130, err
    first = lines(out)
    assert 3 <= len(first) < MORE and "--resume answers the" in err
    assert [line["error"]["kind"] for line in first if not line["ok"]] == ["worker"]
    code, err = batch(cluster, recordings, "more", "--out", "cut.jsonl", "--resume")
    assert code == 0, err
    assert f"{len(first) - 1} already in cut.jsonl" in err
    final = lines(out)
    assert sorted(line["input"] for line in final) == [f"more/m{i}.json" for i in range(MORE)]
    assert all(line["ok"] for line in final)


def test_local_runtime_started_and_stopped_by_the_command(recordings, capsys):
    code, err = batch(None, recordings, "in/sub", "--out", "local.jsonl", "--workers", "1")
    assert code == 0, err
    assert "local Ray runtime, 1 CPUs" in err
    got = {line["input"]: line for line in lines(recordings / "local.jsonl")}
    assert sorted(got) == ["in/sub/d2.json"]
    for name, line in got.items():
        status, printed = infer(capsys, recordings, name)
        assert status == 0 and line["response"] == json.loads(printed)
