"""Inputs/s of ``esec-lam batch`` against the sequential loop, on detection files and on videos.

    python benchmarks/batch.py [--detections 100] [--videos 20] [--cli-sample 5] [--configs ...]

Inputs: detections of the pick-and-place scene (perception.scenes) degraded at noise level "low"
with a different seed each, and videos of the scene rendered at 320x240, 10 fps (79 frames),
perceived without the hand landmarker (the scene's hand is a cartoon). Every run answers as
``infer --json`` does (explanation on, horizon 3) and writes each line to a JSON Lines file.

Configurations, each timed "once started" over the same inputs, start-up stated apart:

* ``sequential`` (the baseline of ``x seq``): one process answering the inputs one after another
  with one knowledge base loaded once, writing each line as the batch does
  (service.batch.work.answer_line in a loop, into service.batch.results.Results): the strict
  baseline, the best a sequential loop over the same answer function can do. Its "cores" (CPU
  time / wall time) shows it runs on one core: it gets no help from threads the Ray workers lack.
  Start-up: loading and compiling the rules, and the first explained decision.
* ``cli loop`` (the baseline of ``x cli``): the literal sequential CLI loop, ``esec-lam infer FILE
  --json`` once per input (what users do without batch), on a sample; each call pays the
  interpreter, the imports and the rules.
* ``2 procs``: the sequential loop in two plain processes at once, each answering every other
  input (no Ray): what this machine's two cores give two processes, the ceiling of ``local 2``.
* ``local N``: the batch on a Ray runtime of its own with N workers. Start-up: starting Ray, then a
  warm-up round of 2N inputs (outside the timed set) in which each worker loads the rules.
* ``cluster``: a two-node cluster on this machine (service.batch.cluster, one CPU each), the batch
  given ``--address``. Start-up: starting both nodes, connecting, the warm-up round.

The machine is shared: the load average is printed before and after each configuration, next to
the figures; ratios are only worth reading from a run on a quiet machine (load below 1 before).
Last run here (``--videos 10 --cli-sample 3``), load 10.8 falling to 7.9 with other agents working,
so each row shows the CPU share it got more than its scaling (the sequential loop got a third of a
core; the later rows more as the load fell):

                  det in/s  x seq  x cli  video in/s  x seq  x cli   start-up
    sequential        0.78   1.00  12.50        0.72   1.00  10.18   10.9 s
    cli loop          0.06   0.08   1.00        0.07   0.10   1.00   paid per input (sample of 3)
    2 procs           0.59   0.76   9.46        0.71   0.98  10.02   as sequential
    local 1           1.10   1.42  17.70        0.86   1.20  12.23   30.4 s (Ray 17.3 s)
    local 2           1.72   2.21  27.57        0.96   1.33  13.52   26.0 s (Ray 11.7 s)
    cluster           2.76   3.54  44.26        1.78   2.48  25.26   42.8 s (Ray 30.9 s)
    sequential cores (CPU / wall): det 0.33, video 0.36
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from perception.formats.detections_json import write_detections_json
from perception.noise import degrade
from perception.scenes import Scene
from perception.video import write_video
from service.batch.cluster import LocalCluster
from service.batch.inputs import Job, discover
from service.batch.results import Results, read_lines
from service.batch.runner import Runtime, run
from service.batch.work import Settings, answer_line
from service.pipeline import PerceptionOptions

SETTINGS = Settings(perception=PerceptionOptions(hands=False))
SETS = ("det", "vid")


def make_inputs(root: Path, detections: int, videos: int) -> None:
    for name in ("det", "vid", "warm"):
        (root / name).mkdir()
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


def find_inputs(root: Path) -> dict[str, list[Job]]:
    return {name: discover([str(root / name)]).jobs for name in (*SETS, "warm")}


def load() -> str:
    return "load {:.1f} {:.1f} {:.1f}".format(*os.getloadavg())


def cpu_seconds() -> float:
    used = resource.getrusage(resource.RUSAGE_SELF)
    return used.ru_utime + used.ru_stime


def answer_all(jobs: list[Job], out: Path) -> None:
    """The sequential loop: every job answered in this process, each line written as the batch writes it."""
    with Results.open(out) as results:
        for job in jobs:
            line = answer_line(job, SETTINGS)
            assert line.ok, line.text[:500]
            results.write(line)


def sequential(jobs: dict[str, list[Job]], folder: Path) -> dict[str, float]:
    start = time.perf_counter()
    answer_line(jobs["warm"][0], SETTINGS)
    out = {"startup": time.perf_counter() - start}
    for name in SETS:
        start, cpu = time.perf_counter(), cpu_seconds()
        answer_all(jobs[name], folder / f"{name}-sequential.jsonl")
        wall = time.perf_counter() - start
        out[name] = len(jobs[name]) / wall if jobs[name] else 0.0
        out[f"{name} cores"] = (cpu_seconds() - cpu) / wall
    return out


def part(folder: Path, index: int, of: int) -> None:
    """A child of ``procs``: the sequential loop over every ``of``-th input from ``index``, each set
    started when the parent says go, its start and end (a clock all processes share) printed."""
    jobs = find_inputs(folder)
    answer_line(jobs["warm"][index], SETTINGS)
    for name in SETS:
        print("ready", flush=True)
        sys.stdin.readline()
        start = time.monotonic()
        answer_all(jobs[name][index::of], folder / f"{name}-part{index}-{of}.jsonl")
        print(json.dumps([start, time.monotonic()]), flush=True)


def procs(folder: Path, jobs: dict[str, list[Job]], n: int) -> dict[str, float]:
    """The sequential loop in ``n`` plain processes at once, each set timed from the first start to the last end."""
    command = [sys.executable, __file__, "--part", str(folder), "--workers", str(n)]
    children = [subprocess.Popen([*command, "--index", str(i)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 text=True) for i in range(n)]
    out = {}
    for name in SETS:
        for child in children:
            assert child.stdout.readline().strip() == "ready"
        for child in children:
            child.stdin.write("go\n")
            child.stdin.flush()
        spans = [json.loads(child.stdout.readline()) for child in children]
        wall = max(end for _, end in spans) - min(start for start, _ in spans)
        out[name] = len(jobs[name]) / wall if jobs[name] else 0.0
    for child in children:
        child.stdin.close()
        if child.wait():
            raise RuntimeError(f"a process of the {n}-process loop failed ({child.returncode})")
    return out


def cli_loop(jobs: list[Job]) -> float:
    start = time.perf_counter()
    for job in jobs:
        subprocess.run([sys.executable, "-m", "service.cli", "infer", str(job.path), "--json", "--no-hands"],
                       check=True, stdout=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": str(Path.cwd())})
    return len(jobs) / (time.perf_counter() - start)


def on_ray(jobs: dict[str, list[Job]], folder: Path, workers: int | None, address: str | None = None
           ) -> dict[str, Any]:
    start = time.perf_counter()
    with Runtime(address, workers) as runtime:
        with Results.open(folder / f"warm-{workers}-{address}.jsonl") as results:
            run(jobs["warm"][: 2 * runtime.cpus], SETTINGS, results, runtime)
        out = {"startup": time.perf_counter() - start, "ray": runtime.started_s}
        for name in SETS:
            path = folder / f"{name}-{workers}-{address}.jsonl"
            with Results.open(path) as results:
                counts = run(jobs[name], SETTINGS, results, runtime)
            out[name] = counts.rate
            lines = read_lines(path)
            if counts.failed:  # stated beside the figures, not lost with the run (a loaded machine can time solves out)
                failed = [line for line in lines if not line["ok"]]
                out[f"{name} failed"] = f"{counts.failed} failed, first: {failed[0]['error']}"
            seconds = [line["seconds"] for line in lines]
            # a task far slower than the others paid for loading the rules: the warm-up missed a worker
            out[f"{name} slowest"] = max(seconds) / statistics.median(seconds) if seconds else 0.0
    return out


def _child(folder: Path, workers: int | None, address: str | None, env: dict[str, str]) -> dict[str, Any]:
    """One Ray configuration in a process of its own (Ray keeps one connection, and its token, per process)."""
    command = [sys.executable, __file__, "--only", str(folder)]
    command += ["--workers", str(workers)] if workers else []
    command += ["--address", address] if address else []
    done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
    if done.returncode:
        raise RuntimeError(done.stderr[-3000:])
    return json.loads(done.stdout.splitlines()[-1])


def table(rows: dict[str, dict[str, Any]], sample: int) -> str:
    base, cli = rows["sequential"], rows.get("cli loop")

    def ratio(row: dict[str, float], of: dict[str, float] | None, key: str) -> str:
        return f"{row[key] / of[key]:6.2f}" if of and of[key] else f"{'-':>6}"

    out = [f"{'':12} {'det in/s':>9} {'x seq':>6} {'x cli':>6} {'video in/s':>11} {'x seq':>6} {'x cli':>6}   start-up"]
    for name, row in rows.items():
        if "startup" not in row:
            startup = f"paid per input (sample of {sample})" if name == "cli loop" else "as sequential"
        else:
            startup = f"{row['startup']:.1f} s" + (f" (Ray {row['ray']:.1f} s)" if "ray" in row else "")
        out.append(f"{name:12} {row['det']:9.2f} {ratio(row, base, 'det')} {ratio(row, cli, 'det')} "
                   f"{row['vid']:11.2f} {ratio(row, base, 'vid')} {ratio(row, cli, 'vid')}   {startup}")
    out.append(f"sequential cores (CPU / wall): det {base['det cores']:.2f}, video {base['vid cores']:.2f}")
    for name, row in rows.items():
        out += [f"{name}: {key.split()[0]} {row[key]}" for key in (f"{s} failed" for s in SETS) if key in row]
        slow = [f"{key.split()[0]} {row[key]:.1f}x" for key in (f"{s} slowest" for s in SETS) if row.get(key, 0) > 3]
        if slow:
            out.append(f"{name}: a timed task ran {', '.join(slow)} the median (a worker loaded the rules then)")
    return "\n".join(out)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--detections", type=int, default=100)
    p.add_argument("--videos", type=int, default=20)
    p.add_argument("--cli-sample", type=int, default=5, help="inputs the per-process CLI loop runs")
    p.add_argument("--configs", default="cli,procs2,local1,local2,cluster",
                   help="what runs beside the sequential baseline (comma-separated)")
    p.add_argument("--only", type=Path, help=argparse.SUPPRESS)   # a child: one Ray configuration on FOLDER
    p.add_argument("--part", type=Path, help=argparse.SUPPRESS)   # a child: one of the plain processes
    p.add_argument("--index", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--workers", type=int, help=argparse.SUPPRESS)
    p.add_argument("--address", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.part is not None:
        part(args.part, args.index, args.workers)
        return
    if args.only is not None:
        print(json.dumps(on_ray(find_inputs(args.only), args.only, args.workers, args.address)))
        return
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(Path.cwd()), os.environ.get("PYTHONPATH")]))}
    configs = args.configs.split(",")
    with tempfile.TemporaryDirectory(prefix="esbatch") as tmp:
        folder = Path(tmp)
        make_inputs(folder, args.detections, args.videos)
        jobs = find_inputs(folder)
        print(f"{args.detections} detection files, {args.videos} videos (320x240, 79 frames); {os.cpu_count()} cores; "
              f"{load()}", flush=True)
        rows: dict[str, dict[str, Any]] = {"sequential": sequential(jobs, folder)}
        print(f"sequential done; {load()}", flush=True)
        if "cli" in configs:
            sample = {name: jobs[name][: args.cli_sample] for name in SETS}
            rows["cli loop"] = {name: cli_loop(sample[name]) for name in SETS}
            print(f"cli loop done; {load()}", flush=True)
        if "procs2" in configs:
            rows["2 procs"] = procs(folder, jobs, 2)
            print(f"2 procs done; {load()}", flush=True)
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
    print()
    print(table(rows, args.cli_sample))


if __name__ == "__main__":
    main()
