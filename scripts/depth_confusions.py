"""Experiment 0 per relation and value: where a path's relations disagree with MuJoCo's.

    PYTHONPATH=$PWD python scripts/depth_confusions.py pick-place,drawer-open,push 0,1 [rgbd|masks] [--cells N]

Per episode the accuracy of each relation type, then over all of them the accuracy, the
coverage (cells perception decides) and the confusion table (rows MuJoCo's value, columns
perception's); with ``--cells N`` also the N largest error cells: (task, relation, subject,
object, MuJoCo's value, perception's) with their frame counts, where to look first. Use train
seeds (0, 1) when changing perception; the test seeds are the report's.
Episodes come from the Meta-World cache (recorded where absent, which is slow).
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from evaluation.datasets import metaworld as mw
from evaluation.predicates import confusions, relations, summarise
from kb.vocabulary import RELATION_TYPES, RELATION_VALUES


def _errors(episode: mw.Episode, path: str) -> Counter[tuple[str, ...]]:
    """Frame counts of every (relation, subject, object, truth, seen) that disagrees (UNK apart)."""
    ids, truth, seen = relations(episode, path)
    out: Counter[tuple[str, ...]] = Counter()
    for kind in RELATION_TYPES:
        values = RELATION_VALUES[kind]
        gold, guess = truth.of(kind)[0], seen.of(kind)[0]
        wrong = (gold != guess) & (guess != len(values) - 1) & (gold != len(values) - 1)
        cells = np.argwhere(wrong)
        keys, counts = np.unique(np.stack([cells[:, 1], cells[:, 2], gold[wrong], guess[wrong]], 1), axis=0,
                                 return_counts=True) if len(cells) else (np.zeros((0, 4), int), [])
        for (i, j, g, s), c in zip(keys, counts):
            out[(episode.task, kind, ids[i], ids[j], values[g], values[s])] += int(c)
    return out


def main(tasks: list[str], seeds: list[int], path: str, cells: int = 0) -> None:
    total: dict[str, np.ndarray] = {}
    errors: Counter[tuple[str, ...]] = Counter()
    for task in tasks:
        for seed in seeds:
            episode = mw.record_episode(task, seed)
            counts = confusions(episode, path)
            share = {k: round(float(np.trace(c[:-1, :-1]) / max(c[:-1, :-1].sum(), 1)), 3) for k, c in counts.items()}
            print(task, seed, share, flush=True)
            total = {k: total.get(k, 0) + c for k, c in counts.items()}
            if cells:
                errors += _errors(episode, path)
    for kind, row in summarise(total).items():
        print(f"{kind}: accuracy {row['accuracy'] * 100:.1f} %, coverage {row['coverage'] * 100:.1f} %")
        values, c = RELATION_VALUES[kind], np.array(row["confusion"])
        shown = [i for i in range(len(values)) if c[i].sum() or c[:, i].sum()]
        print("   truth \\ seen " + " ".join(f"{values[i][:8]:>8}" for i in shown))
        for i in shown:
            print(f"   {values[i][:12]:>12} " + " ".join(f"{c[i, j]:>8}" for j in shown))
    if cells:
        print(f"largest error cells (frames; task, relation, subject, object, MuJoCo, {path}):")
        for key, count in errors.most_common(cells):
            print(f"  {count:>5}  {' '.join(key)}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tasks")
    parser.add_argument("seeds")
    parser.add_argument("path", nargs="?", default="rgbd", choices=("rgbd", "masks"))
    parser.add_argument("--cells", type=int, default=0, help="also the N largest error cells")
    args = parser.parse_args()
    main(args.tasks.split(","), [int(s) for s in args.seeds.split(",")], args.path, args.cells)
