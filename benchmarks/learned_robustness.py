"""Leave-one-seed-out on the Meta-World train seeds for variants of the learner aimed at noise.

    python benchmarks/learned_robustness.py --variant base --variant "noise=low,medium" \
        --variant "l1=0.004" --variant "theta=0.25"

Each variant is a space-separated list of ``key=value``: ``noise`` the evaluation's own noise levels
(perception.noise, applied to the masks path's detections as experiment 3 applies them) whose copies
of the train seeds' masks chains are added to the training chains (the clean truth and masks chains
are always there), ``l1`` the recognition model's L1 (default kb.learn.model.L1's 0.001: the
state before evaluation.labelled.LEARN_L1 was chosen), ``copies`` how many draws of each
noise level (default 1: the evaluation's own draw, seeded by the episode's seed), ``theta`` its bias floor
(kb.learn.model.THETA_MIN). Protocol of `benchmarks/learned_library.py --loso`: learn on train seed 0,
test on 1 and back; rows truth clean, masks clean, masks high noise (a level never trained on when
``noise`` leaves it out), learned library only, through the real reasoner. The test seeds (2-3) are
never read. Prints one line per variant as it finishes.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.learned_library import cached_episode, learned, row
from evaluation.datasets import metaworld as mw
from evaluation.labelled import labelled_chain
from evaluation.learned import _scores, decide
from kb.learn import model

CASES = (("truth", "clean"), ("masks", "clean"), ("masks", "high"))


@functools.cache
def cached(path: str, seed: int, noise: str, copy: int = 0) -> tuple[dict, ...]:
    """Every task's labelled chain of train seed ``seed``; ``copy`` > 0: another draw of the noise
    (the noise's seed moved by 1000 per copy; copy 0 is the evaluation's own draw)."""
    out = []
    for task in mw.TASKS:
        doc = labelled_chain(cached_episode(task, seed), path, noise=noise, seed=seed + 1000 * copy)
        out.append({"task": task, "seed": seed, "chain": doc,
                    "labels": [e["label"] if isinstance(e["label"], str) else e["label"]["primitive"]
                               for e in doc["events"]]})
    return tuple(out)


def parse(spec: str) -> dict[str, str]:
    out = dict(item.split("=", 1) for item in spec.split() if item != "base")
    unknown = set(out) - {"noise", "copies", "l1", "theta"}
    if unknown:
        raise SystemExit(f"variant {spec!r}: unknown keys {sorted(unknown)} (noise, copies, l1, theta)")
    return out


def run(spec: str) -> str:
    v = parse(spec)
    noise = [n for n in v.get("noise", "").split(",") if n]
    copies = int(v.get("copies", 1))
    model.L1 = float(v.get("l1", 0.001))
    model.THETA_MIN = float(v.get("theta", 0.5))
    got: dict[tuple[str, str], list[dict]] = {c: [] for c in CASES}
    for train_seed, test_seed in ((0, 1), (1, 0)):
        train = [*cached("truth", train_seed, "clean"), *cached("masks", train_seed, "clean"),
                 *(c for n in noise for i in range(copies) for c in cached("masks", train_seed, n, i))]
        kb = learned(list(train), l1=model.L1, theta_min=model.THETA_MIN)
        for path, level in CASES:
            got[(path, level)] += [{**t, **decide(kb, t["chain"])} for t in cached(path, test_seed, level)]
    lines = [f"variant {spec!r} (l1 {model.L1}, theta_min {model.THETA_MIN}, "
             f"train noise {noise or 'none'} x {copies}):"]
    for (path, level), results in got.items():
        lines.append(row(f"{path} {level}", results))
    s = {c: 100 * _scores(r)["top1"] for c, r in got.items()}
    lines.append("  summary truth / masks / masks high: " + " / ".join(f"{x:.1f}" for x in s.values()))
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variant", action="append", default=[], help="e.g. 'noise=low,medium l1=0.002'")
    args = parser.parse_args()
    for spec in args.variant or ["base"]:
        began = time.perf_counter()
        text = run(spec)
        print(f"{text}\n  ({time.perf_counter() - began:.0f} s, load {os.getloadavg()[0]:.1f})", flush=True)


if __name__ == "__main__":
    main()
