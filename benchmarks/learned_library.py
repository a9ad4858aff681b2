"""The learned tabletop library against the hand-written one and the classical eSEC, from the cache.

    python benchmarks/learned_library.py [--train-seeds 0 1 7 8 9] [--test-seeds 10 11 12] [--loso | --loto]

What `esec-lam eval learned` measures, on the episodes already in the Meta-World cache
(~/.cache/esec-lam/metaworld) of any recorded version: the truth and masks paths need no depth, so
episodes recorded before depth was (cache v1) serve as they are and nothing is simulated again.
Learned on the train seeds (evaluation.labelled.TRAIN_SEEDS), truth and masks chains pooled with the
masks chains' noisy copies (evaluation.labelled.LEARN_NOISE; as `esec-lam kb learn --metaworld`), and
decided on the validation seeds (VALIDATION_SEEDS: the learner's choices are made there, never on the
evaluation's test seeds 2-6);
rows per path: hand-written, learned (recognition and next, Top-1 and Top-5), classical eSEC
(templates of the same path's train chains), the bigram and trigram (next, given the true history).
``--loso``: leave-one-seed-out on the train seeds instead (each in turn decided by a library of the
others); ``--loto``: leave-one-task-out on the train seeds (learned on the other 11 tasks' train seeds,
decided on the held-out task's, every task in turn; no classical rows); no other seed is then read.
Prints figures.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from evaluation.classical import ClassicalESEC
from evaluation.datasets import metaworld as mw
from evaluation.labelled import (
    LEARN_L1,
    LEARN_NOISE,
    LEARN_PRIOR,
    LEARN_THETA_MIN,
    NOISY_PATH,
    TRAIN_SEEDS,
    VALIDATION_SEEDS,
    labelled_chain,
)
from evaluation.learned import _scores, decide
from evaluation.libraries import learn_library
from evaluation.scoring import _next_baselines
from evaluation.simulated import classical_next, classical_top1
from kb import KnowledgeBase
from kb.knowledge import domain_files
from kb.learn import following
from kb.learn import model as recognition
from kb.scoring import DEFAULT_SCORING, SCORINGS
from perception.detections import Frame, Recording


def cached_episode(task: str, seed: int) -> mw.Episode:
    """The episode from the cache, the newest version recorded (v1: without depth)."""
    for version in range(mw.VERSION, 0, -1):
        key = f"{task}_s{seed}_320x240_front_n{mw.MAX_STEPS}_v{version}"
        meta_file = mw.cache_dir() / f"{key}.json"
        if not meta_file.is_file():
            continue
        if version == mw.VERSION:
            return mw.record_episode(task, seed)
        meta = json.loads(meta_file.read_text())
        with np.load(mw.cache_dir() / f"{key}.npz") as arrays:
            labels = list(arrays["labels"])
        frames = [Frame(i, mw.boxes_from_labels(lab, meta["names"], meta["categories"]), i / meta["fps"])
                  for i, lab in enumerate(labels)]
        h, w = labels[0].shape
        return mw.Episode(task, seed, Recording(w, h, frames, meta["fps"], domain="tabletop"), [],
                          [{tuple(p) for p in c} for c in meta["contacts"]],
                          {n: np.asarray(p, float) for n, p in meta["positions"].items()}, meta["phases"],
                          meta["success"], dict(zip(meta["names"], meta["categories"])), "front")
    raise SystemExit(f"{task} seed {seed} is not in the cache {mw.cache_dir()}")


def chains(path: str, seeds: set[int], noise: str = "clean") -> list[dict]:
    return list(_chains(path, tuple(sorted(seeds)), noise))


@functools.cache
def _chains(path: str, seeds: tuple[int, ...], noise: str) -> tuple[dict, ...]:
    out = []
    for task in mw.TASKS:
        for seed in sorted(seeds):
            doc = labelled_chain(cached_episode(task, seed), path, noise=noise)
            out.append({"task": task, "seed": seed, "chain": doc,
                        "labels": [e["label"] if isinstance(e["label"], str) else e["label"]["primitive"]
                                   for e in doc["events"]]})
    return tuple(out)


def leave_one_seed_out(seeds: set[int]) -> list[tuple[set[int], set[int]]]:
    """(train, test) folds: each seed decided by the others."""
    return [(seeds - {s}, {s}) for s in sorted(seeds)]


def learned(train: list[dict], l1: float = LEARN_L1, theta_min: float = LEARN_THETA_MIN,
            scoring: str = DEFAULT_SCORING) -> KnowledgeBase:
    out = Path(tempfile.mkdtemp(prefix="esec-learned-")) / "learned.lp"
    learn_library([t["chain"] for t in train], out, l1=l1, theta_min=theta_min, scoring=scoring,
                  prior=recognition.PRIOR)
    return KnowledgeBase.from_files("tabletop", [*domain_files("tabletop"), out])


def row(name: str, results: list[dict]) -> str:
    s = _scores(results)
    return (f"  {name:12s} Top-1 {100 * s['top1']:5.1f}  Top-5 {100 * s['top5']:5.1f}  next {100 * s['next_top1']:5.1f}"
            f"  next Top-5 {100 * s['next_top5']:5.1f}  idle {100 * s['idle_share']:5.1f}  events {s['n']}"
            f"  next targets {s['next_n']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--test-seeds", type=int, nargs="+", default=list(VALIDATION_SEEDS),
                        help="the seeds decided (default: the validation seeds; the evaluation's test seeds are 2-6)")
    parser.add_argument("--train-seeds", type=int, nargs="+", default=list(TRAIN_SEEDS),
                        help="the seeds learned from (and, with --loso / --loto, the only ones read)")
    parser.add_argument("--loso", action="store_true")
    parser.add_argument("--loto", action="store_true")
    parser.add_argument("--scoring", action="append", choices=SCORINGS, default=[],
                        help=f"how confidences are scored (kb.scoring; repeat to compare; default {DEFAULT_SCORING})")
    parser.add_argument("--levels", nargs="*", default=["high"], choices=["low", "medium", "high"],
                        help="the masks path's noise levels decided besides clean")
    # the next model's variants (kb.learn.following; README, "The next model, chosen by leave-one-seed-out")
    parser.add_argument("--next-phases", default=",".join(following.NEXT_PHASES), help="of post, pre, change")
    parser.add_argument("--next-after", type=int, choices=(0, 1), default=int(following.NEXT_AFTER))
    parser.add_argument("--next-l1", type=float, default=following.L1_NEXT)
    parser.add_argument("--next-blanked", type=int, choices=(0, 1), default=int(following.NEXT_BLANKED))
    parser.add_argument("--next-trust", type=int, default=following.NEXT_TRUST)
    parser.add_argument("--next-target", type=int, choices=(0, 1), default=int(following.NEXT_TARGET))
    parser.add_argument("--balance", type=float, default=recognition.BALANCE,
                        help="the recognition model's class balance (kb.learn.model.BALANCE)")
    parser.add_argument("--prior", type=float, default=LEARN_PRIOR,
                        help="the expert prior's strength (evaluation.labelled.LEARN_PRIOR; 0: none)")
    parser.add_argument("--next-balance", type=float, default=following.NEXT_BALANCE,
                        help="the next model's class balance (kb.learn.following.NEXT_BALANCE)")
    args = parser.parse_args()
    recognition.BALANCE, following.NEXT_BALANCE = args.balance, args.next_balance
    recognition.PRIOR = args.prior
    scorings = args.scoring or [DEFAULT_SCORING]
    following.NEXT_PHASES = tuple(args.next_phases.split(","))
    following.NEXT_AFTER, following.NEXT_BLANKED = bool(args.next_after), bool(args.next_blanked)
    following.L1_NEXT, following.NEXT_TRUST = args.next_l1, args.next_trust
    following.NEXT_TARGET = bool(args.next_target)
    hand = KnowledgeBase.from_files("tabletop", domain_files("tabletop"))
    primitives = sorted(set(hand.library.signatures) | {"idle"})
    seeds = set(args.train_seeds)
    splits = leave_one_seed_out(seeds) if args.loso else [(seeds, set(args.test_seeds))]
    if args.loto:
        loto(seeds, args.levels, scorings[0])
        return
    cases = (("truth", "clean"), ("masks", "clean"), *(("masks", level) for level in args.levels))
    names = [f"{lib} {s}" if len(scorings) > 1 else lib for s in scorings for lib in ("hand-written", "learned")]
    got: dict[tuple[str, str], dict[str, list]] = {c: {n: [] for n in names} for c in cases}
    extra: dict[tuple[str, str], list[str]] = {c: [] for c in cases}
    for train_seeds, test_seeds in splits:
        train_chains = (chains("truth", train_seeds) + chains("masks", train_seeds)
                        + [c for level in LEARN_NOISE for c in chains(NOISY_PATH, train_seeds, level)])
        for scoring in scorings:
            kb = learned(train_chains, scoring=scoring)
            for path, noise in cases:
                for lib, base in (("hand-written", hand), ("learned", kb)):
                    name = f"{lib} {scoring}" if len(scorings) > 1 else lib
                    got[(path, noise)][name] += [{**t, **decide(base, t["chain"], scoring)}
                                                 for t in chains(path, test_seeds, noise)]
        for path, noise in cases:
            test, train = chains(path, test_seeds, noise), chains(path, train_seeds)
            classical = ClassicalESEC().fit((t["chain"], t["labels"]) for t in train)
            counts = _next_baselines(train, test, primitives)
            nxt = classical_next(classical, test)
            extra[(path, noise)].append(
                f"  classical    Top-1 {100 * classical_top1(classical, test)['top1']:5.1f}"
                f"  next {100 * nxt['top1']:5.1f} (Top-5 {100 * nxt['top5']:5.1f})"
                + "".join(f"  {m} next {100 * counts[m]['top1']:5.1f} ({100 * counts[m]['top5']:5.1f})"
                          for m in ("bigram", "trigram"))
                + f"  (train seeds {sorted(train_seeds)})")
    for (path, noise), rows in got.items():
        print(f"{path}, {noise}:")
        for name, results in rows.items():
            print(row(name, results))
        print("\n".join(extra[(path, noise)]))
    print(f"(load {os.getloadavg()[0]:.1f})")


def loto(seeds: set[int], levels: list[str], scoring: str) -> None:
    """``--loto`` (module doc): the learned rows per path, pooled over the twelve held-out tasks."""
    cases = (("truth", "clean"), ("masks", "clean"), *(("masks", level) for level in levels))
    got: dict[tuple[str, str], list] = {c: [] for c in cases}
    for task in mw.TASKS:
        def others(path: str, noise: str = "clean", task: str = task) -> list[dict]:
            return [t for t in chains(path, seeds, noise) if t["task"] != task]
        kb = learned(others("truth") + others("masks") + [c for level in LEARN_NOISE
                                                          for c in others(NOISY_PATH, level)], scoring=scoring)
        for path, noise in cases:
            got[(path, noise)] += [{**t, **decide(kb, t["chain"], scoring)} for t in chains(path, seeds, noise)
                                   if t["task"] == task]
    for (path, noise), results in got.items():
        print(f"{path}, {noise}, leave-one-task-out (train seeds {sorted(seeds)}):")
        print(row("learned", results))
    print(f"(load {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
