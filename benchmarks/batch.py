"""Inputs/s of ``esec-lam batch`` against the sequential loop, on detection files and on videos.

    python benchmarks/batch.py [--detections 100] [--videos 20] [--cli-sample 5]

Inputs: detections of the pick-and-place scene (perception.scenes) degraded at noise level "low"
with a different seed each, and videos of the scene rendered at 320x240, 10 fps (79 frames),
perceived without the hand landmarker (the scene's hand is a cartoon). Every run answers as
``infer --json`` does (explanation on, horizon 3).

Configurations, each timed "once started" over the same inputs, start-up stated apart:

* ``sequential``: one process answering the inputs one after another with one knowledge base loaded
  once (service.batch.work.answer in a loop): the best a sequential loop can do. Start-up: loading
  and compiling the rules, and the first explained decision.
* ``cli loop``: ``esec-lam infer FILE --json`` once per input (what users do without batch), on a
  sample; each call pays the interpreter, imports and the rules.
* ``local N``: the batch on a Ray runtime of its own with N workers. Start-up: starting Ray, then a
  warm-up round of 2N inputs (outside the timed set) in which each worker loads the rules.
* ``cluster``: a two-node cluster on this machine (service.batch.cluster, one CPU each), the batch
  given ``--address``. Start-up: starting both nodes, connecting, the warm-up round.

The machine is shared: the load average is printed before and after, next to the figures.

Measured here (2 cores shared with other agents, load average 12-18 throughout, so the figures are the
CPU share each configuration got as much as its scaling; the one-worker runtime beating the sequential
loop that does the same work in one process shows how large that noise is):

                  det in/s  x seq  video in/s  x seq   start-up
    sequential        0.50   1.00        0.50   1.00   10.5 s
    cli loop          0.07   0.15        0.07   0.14   paid per input (sample of 5)
    local 1           0.95   1.89        0.80   1.61   32.0 s (Ray 20.3 s)
    local 2           0.83   1.66        0.84   1.71   46.3 s (Ray 21.7 s)
    cluster           1.26   2.52        1.28   2.58   68.1 s (Ray 43.2 s)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from perception.formats.detections_json import write_detections_json
from perception.noise import degrade
from perception.scenes import Scene
from perception.video import write_video
from service.batch.cluster import LocalCluster
from service.batch.inputs import Job, discover
from service.batch.results import Results
from service.batch.runner import Runtime, run
from service.batch.work import Settings, answer
from service.pipeline import PerceptionOptions

SETTINGS = Settings(perception=PerceptionOptions(hands=False))


def make_inputs(root: Path, detections: int, videos: int) -> dict[str, list[Job]]:
    (root / "det").mkdir()
    (root / "vid").mkdir()
    (root / "warm").mkdir()
    for i in range(detections):
        recording = degrade(Scene().recording(), "low", seed=i)
        (root / "det" / f"d{i:03d}.json").write_text(json.dumps(write_detections_json(recording)))
    for i in range(8):
        recording = degrade(Scene().recording(), "low", seed=1000 + i)
        (root / "warm" / f"w{i}.json").write_text(json.dumps(write_detections_json(recording)))
    scene = Scene(320, 240, fps=10)
    frames = [scene.render(i / scene.fps) for i in range(scene.frame_count)]
    for i in range(videos):
        write_video(root / "vid" / f"v{i:02d}.mp4", frames, scene.fps)
    return {name: discover([str(root / name)]).jobs for name in ("det", "vid", "warm")}


def load() -> str:
    return "load {:.1f} {:.1f} {:.1f}".format(*os.getloadavg())


def sequential(jobs: dict[str, list[Job]]) -> dict[str, float]:
    start = time.perf_counter()
    answer(jobs["warm"][0], SETTINGS)
    out = {"startup": time.perf_counter() - start}
    for name in ("det", "vid"):
        start = time.perf_counter()
        lines = [answer(job, SETTINGS) for job in jobs[name]]
        assert all(line["ok"] for line in lines), [line for line in lines if not line["ok"]][:1]
        out[name] = len(lines) / (time.perf_counter() - start) if lines else 0.0
    return out


def cli_loop(jobs: list[Job]) -> float:
    start = time.perf_counter()
    for job in jobs:
        subprocess.run([sys.executable, "-m", "service.cli", "infer", str(job.path), "--json", "--no-hands"],
                       check=True, stdout=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": str(Path.cwd())})
    return len(jobs) / (time.perf_counter() - start)


def on_ray(jobs: dict[str, list[Job]], folder: Path, workers: int | None, address: str | None = None
           ) -> dict[str, float]:
    start = time.perf_counter()
    with Runtime(address, workers) as runtime:
        with Results.open(folder / f"warm-{workers}-{address}.jsonl") as results:
            run(jobs["warm"][: 2 * runtime.cpus], SETTINGS, results, runtime)
        out = {"startup": time.perf_counter() - start, "ray": runtime.started_s}
        for name in ("det", "vid"):
            with Results.open(folder / f"{name}-{workers}-{address}.jsonl") as results:
                counts = run(jobs[name], SETTINGS, results, runtime)
            assert counts.failed == 0, (folder / f"{name}-{workers}-{address}.jsonl")
            out[name] = counts.rate
    return out


def _child(folder: Path, workers: int | None, address: str | None, env: dict[str, str]) -> dict[str, float]:
    """One Ray configuration in a process of its own (Ray keeps one connection, and its token, per process)."""
    command = [sys.executable, __file__, "--only", str(folder)]
    command += ["--workers", str(workers)] if workers else []
    command += ["--address", address] if address else []
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    if done.returncode:
        raise RuntimeError(done.stderr[-3000:])
    return json.loads(done.stdout.splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--detections", type=int, default=100)
    p.add_argument("--videos", type=int, default=20)
    p.add_argument("--cli-sample", type=int, default=5, help="inputs the per-process CLI loop runs")
    p.add_argument("--configs", default="cli,local1,local2,cluster",
                   help="what runs beside the sequential baseline (comma-separated)")
    p.add_argument("--only", type=Path, help=argparse.SUPPRESS)   # a child: one configuration on FOLDER
    p.add_argument("--workers", type=int, help=argparse.SUPPRESS)
    p.add_argument("--address", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.only is not None:
        jobs = {name: discover([str(args.only / name)]).jobs for name in ("det", "vid", "warm")}
        print(json.dumps(on_ray(jobs, args.only, args.workers, args.address)))
        return
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(Path.cwd()), os.environ.get("PYTHONPATH")]))}
    with tempfile.TemporaryDirectory(prefix="esbatch") as tmp:
        folder = Path(tmp)
        jobs = make_inputs(folder, args.detections, args.videos)
        print(f"{args.detections} detection files, {args.videos} videos (320x240, 79 frames); {os.cpu_count()} cores; "
              f"{load()}", flush=True)
        rows: dict[str, dict[str, float]] = {"sequential": sequential(jobs)}
        print(f"sequential done; {load()}", flush=True)
        configs = args.configs.split(",")
        sample = args.cli_sample
        if "cli" in configs:
            rows["cli loop"] = {"det": cli_loop(jobs["det"][:sample]), "vid": cli_loop(jobs["vid"][:sample])}
            print(f"cli loop done; {load()}", flush=True)
        for workers in (1, 2):
            if f"local{workers}" in configs:
                rows[f"local {workers}"] = _child(folder, workers, None, env)
                print(f"local {workers} done; {load()}", flush=True)
        if "cluster" in configs:
            start = time.perf_counter()
            with LocalCluster(nodes=2, cpus=1) as cluster:
                started = time.perf_counter() - start
                rows["cluster"] = _child(folder, None, cluster.address, cluster.env)
                rows["cluster"]["startup"] += started
                rows["cluster"]["ray"] += started
            print(f"cluster done; {load()}", flush=True)
    base = rows["sequential"]

    def ratio(row: dict[str, float], key: str) -> float:
        return row[key] / base[key] if base[key] else float("nan")

    print()
    print(f"{'':12} {'det in/s':>9} {'x seq':>6} {'video in/s':>11} {'x seq':>6}   start-up")
    for name, row in rows.items():
        startup = (f"{row['startup']:.1f} s" + (f" (Ray {row['ray']:.1f} s)" if "ray" in row else "")
                   if "startup" in row else f"paid per input (sample of {args.cli_sample})")
        print(f"{name:12} {row['det']:9.2f} {ratio(row, 'det'):6.2f} {row['vid']:11.2f} "
              f"{ratio(row, 'vid'):6.2f}   {startup}")


if __name__ == "__main__":
    main()
