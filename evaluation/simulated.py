"""The Meta-World experiments (0, 1, 3, 4, 5 and the Meta-World part of 2), batched over episodes.

    results = run(Protocol.full())          # or Protocol.quick()

Protocol: the expert episodes of every task for the train seeds fit what is learned (the
classical eSEC's templates, the video path's colour profile, the count baselines of
experiment 2); the test seeds are scored. Every job (one episode through one path, noise
level, ablation) runs in a process pool, with a progress bar; recording an episode the
first time is a job too (episodes are cached, evaluation/datasets/metaworld.py).

Scores are event-level (evaluation.episodes: an event's label is the expert's phase at its
first frame; event 0 is left out):
  recognition  Top-1 of `current`, and its confusion matrix (experiments 1, 3, 4);
  next         Top-1 of `next` against the next different expert phase after event k's own
               (experiment 2; the reasoner returns one `next`, so no Top-5 for it; the count
               baselines are given the true phase history, esec-lam the perceived chain only);
  explanation  grounding: the share of correctly recognised events whose trace for `current`
               holds a relation that changed at that event with a type and value among the
               primitive's post-conditions (the transition that defines it); stability: the
               temporal consistency of kb.explain.trace over each chain (experiment 5).
"""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any

import numpy as np
from tqdm import tqdm

from evaluation.baselines import Bigram, Majority
from evaluation.classical import ClassicalESEC
from evaluation.datasets import metaworld as mw
from evaluation.episodes import event_chain_of, event_labels, fit_profile
from evaluation.predicates import PATHS as PREDICATE_PATHS
from evaluation.predicates import confusions, summarise
from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.explain.trace import changed_pairs, consistency
from kb.vocabulary import value_from_asp
from perception.noise import LEVELS

ABLATIONS = ("confidence", "affordance", "roles", "primitives")
EXPERIMENTS = ("predicates", "recognition", "next", "robustness", "ablation", "explanation")


@dataclass(frozen=True)
class Protocol:
    tasks: tuple[str, ...]
    train_seeds: tuple[int, ...]
    test_seeds: tuple[int, ...]
    paths: tuple[str, ...] = ("truth", "masks", "rgbd", "video")
    noise: tuple[str, ...] = tuple(LEVELS)
    ablations: tuple[str, ...] = ABLATIONS
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    experiments: tuple[str, ...] = EXPERIMENTS
    label: str = "full"  # or "quick"

    @classmethod
    def full(cls) -> Protocol:
        return cls(tuple(mw.TASKS), (0, 1), (2, 3, 4, 5, 6))

    @classmethod
    def quick(cls) -> Protocol:
        return cls(("pick-place", "drawer-open", "push"), (0,), (1,), noise=("clean", "high"),
                   ablations=("primitives",), label="quick")


# ---- jobs (run in the pool's processes) -------------------------------------------------------

_REASONER = None


def _reasoner():
    global _REASONER
    if _REASONER is None:
        _REASONER = Reasoner(KnowledgeBase.load("tabletop"))
    return _REASONER


def record(task: str, seed: int) -> tuple[str, int, int]:
    """Record (or find in the cache) one episode: (task, seed, frames)."""
    return task, seed, len(mw.record_episode(task, seed).frames)


def decide(job: dict[str, Any]) -> dict[str, Any]:
    """One episode through one path, noise level and ablation: its chain, labels and decisions."""
    episode = mw.record_episode(job["task"], job["seed"])
    chain = event_chain_of(episode, job["path"], noise=job["noise"], seed=job["seed"], profile=job.get("profile"))
    labels = event_labels(chain, episode)
    reasoner, parsed = _reasoner(), parse_chain(chain)
    options = Options(horizon=1, ablate=frozenset(job["ablate"]), explain=job["explain"])
    decisions = [reasoner.decide_event(parsed, k, options) for k in range(len(parsed.events))]
    out = {**{k: v for k, v in job.items() if k != "profile"}, "chain": chain, "labels": labels,
           "current": [d.current.primitive for d in decisions],
           "next": [d.next.primitive for d in decisions]}
    if job["explain"]:
        out["stability"] = consistency(parsed, decisions)
        out["grounded"] = _grounded(parsed, decisions, labels, reasoner.kb.library)
    return out


def predicates(task: str, seed: int) -> dict[str, dict[str, np.ndarray]]:
    """Experiment 0's confusion counts of one episode on each of its paths (2D masks, RGB-D)."""
    episode = mw.record_episode(task, seed)
    return {path: confusions(episode, path) for path in PREDICATE_PATHS}


def _grounded(chain, decisions, labels, library) -> list[bool]:
    """For every correctly recognised event k >= 1: does its trace hold the defining transition?"""
    out = []
    for k in range(1, len(decisions)):
        cur = decisions[k].current
        if cur.primitive != labels[k]:
            continue
        posts = {(ty, value_from_asp(v, ty)) for ty, _i, _j, v in library.post.get(cur.primitive, ())}
        changed = changed_pairs(chain, k)
        out.append(any(e["for"] == "current" and e["phase"] == "post" and (e["type"], str(e["value"])) in posts
                       and (e["type"], frozenset((e["subject"], e["object"]))) in changed
                       for e in decisions[k].explanation.trace))
    return out


# ---- scoring -------------------------------------------------------------------------------------

def _next_targets(labels: list[str]) -> list[tuple[int, str]]:
    """(k, the next expert phase after event k's own) for every event k >= 1 that has one."""
    out = []
    for k in range(1, len(labels)):
        following = next((label for label in labels[k + 1:] if label != labels[k]), None)
        if following is not None:
            out.append((k, following))
    return out


def _runs(labels: list[str]) -> list[str]:
    return [label for i, label in enumerate(labels) if i == 0 or labels[i - 1] != label]


def top1(results: Iterable[dict[str, Any]], key: str = "current") -> dict[str, Any]:
    """Event-level Top-1 over events k >= 1: of `current` against event k's label, or of `next`
    against the next different label after it (what the expert does next)."""
    hits = total = 0
    confusion: Counter[tuple[str, str]] = Counter()
    for r in results:
        pairs = (zip(r["labels"][1:], r["current"][1:]) if key == "current"
                 else ((gold, r["next"][k]) for k, gold in _next_targets(r["labels"])))
        for g, p in pairs:
            hits += g == p
            total += 1
            confusion[(g, p)] += 1
    return {"top1": hits / total if total else 0.0, "n": total, "confusion": _matrix(confusion)}


def _matrix(confusion: Counter[tuple[str, str]]) -> dict[str, Any]:
    labels = sorted({g for g, _ in confusion} | {p for _, p in confusion})
    return {"labels": labels, "counts": [[confusion[(g, p)] for p in labels] for g in labels]}


def classical_top1(model: ClassicalESEC, results: Iterable[dict[str, Any]]) -> dict[str, Any]:
    as_decided = [{"labels": r["labels"], "current": [None, *model.recognise(r["chain"])[1:]]} for r in results]
    return top1(as_decided)


def classical_next(model: ClassicalESEC, results: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """The classical eSEC's next (nearest template's follower) on the same targets as `next`."""
    hits1 = hits5 = n = 0
    for r in results:
        ranked = model.predict(r["chain"])
        for k, gold in _next_targets(r["labels"]):
            hits1 += bool(ranked[k]) and ranked[k][0] == gold
            hits5 += gold in ranked[k][:5]
            n += 1
    return {"top1": hits1 / n if n else 0.0, "top5": hits5 / n if n else 0.0, "n": n}


def _next_baselines(train: list[dict[str, Any]], test: list[dict[str, Any]], primitives: list[str]) -> dict:
    """The count baselines on the same targets as `next`, fitted on the train episodes' phase
    sequences (runs collapsed) and given the true phase history up to event k (an oracle)."""
    out = {}
    for method in (Majority(primitives), Bigram(primitives)):
        method.fit([_runs(r["labels"]) for r in train])
        hits1 = hits5 = n = 0
        for r in test:
            for k, gold in _next_targets(r["labels"]):
                ranking = method.rank(_runs(r["labels"][:k + 1]))
                hits1 += ranking[0] == gold
                hits5 += gold in ranking[:5]
                n += 1
        out[method.name] = {"top1": hits1 / n if n else 0.0, "top5": hits5 / n if n else 0.0, "n": n}
    return out


# ---- the run ---------------------------------------------------------------------------------------

def _pool_map(fn, jobs: list, workers: int, label: str) -> list:
    if workers <= 1:
        return [fn(*j) if isinstance(j, tuple) else fn(j) for j in tqdm(jobs, desc=label, leave=False)]
    # spawn: MuJoCo's GL context does not survive a fork
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(fn, *j) if isinstance(j, tuple) else pool.submit(fn, j) for j in jobs]
        return [f.result() for f in tqdm(futures, desc=label, leave=False)]


def run(protocol: Protocol) -> dict[str, Any]:
    """Every Meta-World experiment of the protocol (raises DataMissing without Meta-World)."""
    began = time.perf_counter()
    mw.record_episode(protocol.tasks[0], protocol.train_seeds[0])  # fails fast, with the install hint
    episodes = [(t, s) for t in protocol.tasks for s in (*protocol.train_seeds, *protocol.test_seeds)]
    frames = _pool_map(record, episodes, protocol.workers, "record")
    train = [(t, s) for t in protocol.tasks for s in protocol.train_seeds]
    test = [(t, s) for t in protocol.tasks for s in protocol.test_seeds]
    profile = fit_profile([mw.record_episode(t, s) for t, s in train]) if "video" in protocol.paths else None

    def job(t, s, path, noise="clean", ablate=(), explain=False):
        return {"task": t, "seed": s, "path": path, "noise": noise, "ablate": tuple(ablate), "explain": explain,
                "profile": profile if path == "video" else None}

    want = set(protocol.experiments)
    both = [p for p in ("truth", "masks") if p in protocol.paths]  # the paths ablation and explanation use
    jobs = []
    if want & {"recognition", "next", "robustness", "ablation"}:  # the clean decisions, train and test
        jobs += [job(t, s, p) for p in protocol.paths for t, s in train + test]
    if "robustness" in want and "masks" in protocol.paths:
        jobs += [job(t, s, "masks", n) for n in protocol.noise if n != "clean" for t, s in test]
    if "ablation" in want:
        jobs += [job(t, s, p, ablate=(a,)) for a in protocol.ablations for p in both for t, s in test]
    if "explanation" in want:
        jobs += [job(t, s, p, explain=True) for p in both for t, s in test]
    done = _pool_map(decide, jobs, protocol.workers, "decide")

    def pick(path, seeds, noise="clean", ablate=(), explain=False):
        return [r for r in done if r["path"] == path and r["seed"] in seeds and r["noise"] == noise
                and r["ablate"] == tuple(ablate) and r["explain"] == explain]

    tests, trains = set(protocol.test_seeds), set(protocol.train_seeds)
    classical = {p: ClassicalESEC().fit((r["chain"], r["labels"]) for r in pick(p, trains)) for p in protocol.paths}
    primitives = sorted(set(_reasoner().kb.library.signatures) | {"idle"})
    out: dict[str, Any] = {
        "protocol": {"tasks": list(protocol.tasks), "train_seeds": list(protocol.train_seeds),
                     "test_seeds": list(protocol.test_seeds), "noise_seeds": "the episode's seed",
                     "run": protocol.label, "workers": protocol.workers,
                     "episodes": len(episodes), "frames": sum(f for _, _, f in frames),
                     "test_events": {p: top1(pick(p, tests))["n"] for p in protocol.paths}},
    }
    if "predicates" in want:
        counts = _pool_map(predicates, test, protocol.workers, "predicates")
        out["predicates"] = {path: summarise({k: sum(c[path][k] for c in counts) for k in counts[0][path]})
                             for path in PREDICATE_PATHS}
    if "recognition" in want:
        out["recognition"] = {p: {"esec-lam": {**top1(pick(p, tests)), **_abstention(pick(p, tests))},
                                  "classical eSEC": classical_top1(classical[p], pick(p, tests))}
                              for p in protocol.paths}
    if "next" in want:
        out["next"] = {p: {"esec-lam": {k: v for k, v in top1(pick(p, tests), "next").items() if k != "confusion"},
                           **_next_baselines(pick(p, trains), pick(p, tests), primitives),
                           "classical eSEC": classical_next(classical[p], pick(p, tests))}
                       for p in both}
    if "robustness" in want and "masks" in protocol.paths:
        out["robustness"] = {n: {"esec-lam": top1(pick("masks", tests, n))["top1"],
                                 "classical eSEC": classical_top1(classical["masks"], pick("masks", tests, n))["top1"],
                                 **_abstention(pick("masks", tests, n))}
                             for n in protocol.noise}
    if "ablation" in want:
        out["ablation"] = {p: {"full": top1(pick(p, tests))["top1"],
                               **{f"w/o {a}": top1(pick(p, tests, ablate=(a,)))["top1"] for a in protocol.ablations}}
                           for p in both}
    if "explanation" in want:
        out["explanation"] = {p: _explanation(pick(p, tests, explain=True)) for p in both}
    out["seconds"] = round(time.perf_counter() - began, 1)
    return out


def _abstention(results: list[dict[str, Any]]) -> dict[str, float]:
    """How often `current` is idle (k >= 1), and the mean confidence of the chains' relations:
    sigma weighs every matched condition by its confidence, so uniformly low confidences keep
    every primitive under tau_feas."""
    currents = [c for r in results for c in r["current"][1:]]
    confidences = [rel["confidence"] for r in results for e in r["chain"]["events"] for rel in e["relations"]]
    return {"idle_share": sum(c == "idle" for c in currents) / len(currents) if currents else 0.0,
            "mean_confidence": sum(confidences) / len(confidences) if confidences else 0.0}


def _explanation(results: list[dict[str, Any]]) -> dict[str, Any]:
    grounded = [g for r in results for g in r["grounded"]]
    compared = sum(r["stability"]["compared"] for r in results)
    unstable = sum(r["stability"]["unstable"] for r in results)
    return {"grounding": sum(grounded) / len(grounded) if grounded else 0.0, "correct_events": len(grounded),
            "stability": 1 - unstable / compared if compared else 1.0, "compared": compared}
