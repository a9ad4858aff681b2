"""Experiment 0 per relation and value: where a path's relations disagree with MuJoCo's.

    PYTHONPATH=$PWD python scripts/depth_confusions.py pick-place,drawer-open,push 0,1 [rgbd|masks]

Per episode the accuracy of each relation type, then over all of them the accuracy, the
coverage (cells perception decides) and the confusion table (rows MuJoCo's value, columns
perception's). Use train seeds (0, 1) when changing perception; the test seeds are the report's.
Episodes come from the Meta-World cache (recorded where absent, which is slow).
"""

from __future__ import annotations

import sys

import numpy as np

from evaluation.datasets import metaworld as mw
from evaluation.predicates import confusions, summarise
from kb.vocabulary import RELATION_VALUES


def main(tasks: list[str], seeds: list[int], path: str) -> None:
    total: dict[str, np.ndarray] = {}
    for task in tasks:
        for seed in seeds:
            counts = confusions(mw.record_episode(task, seed), path)
            share = {k: round(float(np.trace(c[:-1, :-1]) / max(c[:-1, :-1].sum(), 1)), 3) for k, c in counts.items()}
            print(task, seed, share, flush=True)
            total = {k: total.get(k, 0) + c for k, c in counts.items()}
    for kind, row in summarise(total).items():
        print(f"{kind}: accuracy {row['accuracy'] * 100:.1f} %, coverage {row['coverage'] * 100:.1f} %")
        values, c = RELATION_VALUES[kind], np.array(row["confusion"])
        shown = [i for i in range(len(values)) if c[i].sum() or c[:, i].sum()]
        print("   truth \\ seen " + " ".join(f"{values[i][:8]:>8}" for i in shown))
        for i in shown:
            print(f"   {values[i][:12]:>12} " + " ".join(f"{c[i, j]:>8}" for j in shown))


if __name__ == "__main__":
    main(sys.argv[1].split(","), [int(s) for s in sys.argv[2].split(",")], sys.argv[3] if len(sys.argv) > 3 else "rgbd")
