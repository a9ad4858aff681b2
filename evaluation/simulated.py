"""The Meta-World experiments (0, 1, 3, 4, 5 and the Meta-World part of 2), batched over episodes.

    results = run(Protocol.full())          # or Protocol.quick()

Protocol: the expert episodes of every task for the train seeds fit what is learned (the
classical eSEC's templates, the video path's colour profile, the count baselines of
experiment 2, and the learned library: evaluation.learned, learned here with kb.learn from the
train seeds' labelled chains, so every run measures the learner as it is now); the test seeds
are scored. Every esec-lam row is measured twice, with the hand-written tabletop library
("esec-lam") and with that learned file added on top of it ("esec-lam learned"). Every job
(one episode through one path, noise level, ablation, library) runs in a process pool, with a
progress bar; recording an episode the first time is a job too (episodes are cached, evaluation/datasets/metaworld.py).

Scores are event-level (evaluation.episodes: an event's label is the expert's phase at its
first frame; event 0 is left out):
  recognition  Top-1 of `current`, and its confusion matrix (experiments 1, 3, 4); Top-5 from the
               decision's ranked candidates (`current` first, then `alternatives`, distinct primitives);
  next         Top-1 of `next` against the next different expert phase after event k's own
               (experiment 2), Top-5 from `next` then `next_alternatives` (the look-ahead's ranking
               of step 1, distinct primitives); the count baselines are given the true phase
               history, esec-lam the perceived chain only;
  explanation  grounding: the share of correctly recognised events whose trace for `current`
               holds a relation that changed at that event with a type and value among the
               primitive's post-conditions (the transition that defines it); stability: the
               temporal consistency of kb.explain.trace over each chain (experiment 5);
  generalisation  the learned library on what it was not learned from: leave-one-task-out (a
               library per task, learned on the other tasks' train chains, deciding that task's test
               chains), the learning curve (libraries learned on the first n train seeds of every
               task) and another camera (OTHER_CAMERA's episodes of the first test seed, masks and
               rgbd paths, with the library and the classical eSEC's templates of the front camera).
"""

from __future__ import annotations

import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from evaluation import libraries
from evaluation.classical import ClassicalESEC
from evaluation.datasets import metaworld as mw
from evaluation.episodes import event_chain_of, event_labels, fit_profile
from evaluation.labelled import TRAIN_SEEDS
from evaluation.predicates import PATHS as PREDICATE_PATHS
from evaluation.predicates import confusions, summarise
from evaluation.scoring import (
    HAND,
    LEARNED,
    _abstention,
    _next_baselines,
    _no_confusion,
    classical_next,
    classical_top1,
    generalisation,
    top1,
)
from kb import KnowledgeBase, Options, Reasoner
from kb.explain.trace import changed_pairs, consistency
from kb.knowledge import domain_files
from kb.reasoner import MAX_TOP_K
from kb.vocabulary import value_from_asp
from perception.noise import LEVELS

ABLATIONS = ("confidence", "affordance", "roles", "primitives")
EXPERIMENTS = ("predicates", "recognition", "next", "robustness", "ablation", "explanation", "generalisation")
#: a second camera of the Meta-World model for the cross-camera rows ("corner": the model's own
#: view from the front corner, rendered upside down and turned; evaluation/datasets/metaworld.py)
OTHER_CAMERA = "corner"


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
    #: learn a library from the train seeds (evaluation.libraries) and measure it beside the hand-written
    learned: bool = True
    camera: str | None = OTHER_CAMERA           # generalisation: tested on this camera's test episodes
    camera_tasks: tuple[str, ...] | None = None  # ... of these tasks (None: every task)
    camera_seeds: int = 1                        # ... and the first this many test seeds (recording is slow)
    time_learning: bool = True                   # time `kb learn` on ten chains (the aim's figure)
    held_out: tuple[str, ...] | None = None      # leave-one-task-out for these tasks (None: every task)
    scenario_variants: tuple[str, ...] | None = None  # of the KB scenario table (None: all four)

    @classmethod
    def full(cls) -> Protocol:
        return cls(tuple(mw.TASKS), TRAIN_SEEDS, (2, 3, 4, 5, 6))

    @classmethod
    def quick(cls) -> Protocol:
        return cls(("pick-place", "drawer-open", "push"), (0,), (1,), noise=("clean", "high"),
                   ablations=("primitives",), label="quick", camera_tasks=("pick-place",), time_learning=False,
                   held_out=("pick-place",), scenario_variants=("clean",))


# ---- jobs (run in the pool's processes) -------------------------------------------------------

_REASONERS: dict[tuple[str, ...], Reasoner] = {}


def _reasoner(rules: tuple[str, ...] = ()) -> Reasoner:
    """The tabletop reasoner of the written rules, with the rule files ``rules`` (a learned library)
    added; one per process. Never the learned library the domain ships for grippers (KnowledgeBase.load):
    the hand-written rows are the written rules', the learned rows the library this run learned."""
    if rules not in _REASONERS:
        kb = KnowledgeBase.from_files("tabletop", [*domain_files("tabletop"), *map(Path, rules)])
        _REASONERS[rules] = Reasoner(kb)
    return _REASONERS[rules]


def record(task: str, seed: int, camera: str = "front") -> tuple[str, int, int]:
    """Record (or find in the cache) one episode: (task, seed, frames)."""
    return task, seed, len(mw.record_episode(task, seed, camera=camera).frames)


def decide(job: dict[str, Any]) -> dict[str, Any]:
    """One episode through one path, noise level, ablation and library: its chain, labels and decisions."""
    episode = mw.record_episode(job["task"], job["seed"], camera=job.get("camera", "front"))
    chain = event_chain_of(episode, job["path"], noise=job["noise"], seed=job["seed"], profile=job.get("profile"))
    labels = event_labels(chain, episode)
    reasoner = _reasoner(tuple(job.get("rules", ())))
    options = Options(horizon=1, ablate=frozenset(job["ablate"]), explain=job["explain"], top_k=MAX_TOP_K)
    decisions = [reasoner.decide_event(chain, k, options) for k in range(len(chain.events))]
    out = {**{k: v for k, v in job.items() if k != "profile"}, "chain": chain.document(), "labels": labels,
           "current": [d.current.primitive for d in decisions],
           # the primitives in the order decide.lp ranks their instances, current first (Top-5)
           "ranked": [list(dict.fromkeys([d.current.primitive, *(a.primitive for a in d.alternatives)]))[:5]
                      for d in decisions],
           "next": [d.next.primitive for d in decisions],
           # next's candidates in the look-ahead's order, next first (distinct primitives; greedy rollout)
           "next_ranked": [list(dict.fromkeys([d.next.primitive,
                                               *(a.primitive for a in d.next_alternatives or ())]))[:5]
                           for d in decisions]}
    if job["explain"]:
        out["stability"] = consistency(chain, decisions)
        out["grounded"] = _grounded(chain, decisions, labels, reasoner.kb.library)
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


# ---- the run ---------------------------------------------------------------------------------------

def _pool_map(fn, jobs: list, workers: int, label: str) -> list:
    if workers <= 1:
        return [fn(*j) if isinstance(j, tuple) else fn(j) for j in tqdm(jobs, desc=label, leave=False)]
    # spawn: MuJoCo's GL context does not survive a fork
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(fn, *j) if isinstance(j, tuple) else pool.submit(fn, j) for j in jobs]
        return [f.result() for f in tqdm(futures, desc=label, leave=False)]


def _learn(protocol: Protocol, folder: Path) -> dict[str, Any]:
    """The run's learned libraries (evaluation.libraries.plan), learned in the pool from the train
    seeds' labelled chains; the `kb learn` timing and the scenario table of the main one."""
    paths = libraries.LEARN_PATHS
    rgbd = "rgbd" in protocol.paths
    docs = _pool_map(libraries.labelled, libraries.learning_jobs(protocol.tasks, protocol.train_seeds, rgbd),
                     protocol.workers, "label")
    plan = libraries.plan(protocol.tasks, protocol.train_seeds, folder, "generalisation" in protocol.experiments,
                          protocol.held_out, rgbd)
    learned = _pool_map(libraries.learn_library, [(libraries.chains_for(docs, v["episodes"], v["paths"]),
                                                   Path(v["file"])) for v in plan.values()], protocol.workers, "learn")
    for v, (_, seconds) in zip(plan.values(), learned):
        v["seconds"] = round(seconds, 1)
    # timed alone, before the decisions fill the pool (the aim is a time on this machine)
    timing = libraries.learn_timing(docs, folder) if protocol.time_learning else None
    return {"libraries": plan, "timing": timing, "paths": list(paths)}


def _apply(fn: Any, args: tuple) -> Any:
    """A pool job of any kind (the pool passes a tuple job's items as the arguments)."""
    return fn(*args)


def run(protocol: Protocol) -> dict[str, Any]:
    """Every Meta-World experiment of the protocol (raises DataMissing without Meta-World)."""
    with tempfile.TemporaryDirectory(prefix="esec-eval-") as folder:
        return _run(protocol, Path(folder))


def _run(protocol: Protocol, folder: Path) -> dict[str, Any]:
    began = time.perf_counter()
    mw.record_episode(protocol.tasks[0], protocol.train_seeds[0])  # fails fast, with the install hint
    want = set(protocol.experiments)
    train = [(t, s) for t in protocol.tasks for s in protocol.train_seeds]
    test = [(t, s) for t in protocol.tasks for s in protocol.test_seeds]
    episodes = [(t, s) for t in protocol.tasks for s in (*protocol.train_seeds, *protocol.test_seeds)]
    camera = protocol.camera if protocol.learned and "generalisation" in want else None
    camera_test = [(t, s) for t, s in test if t in (protocol.camera_tasks or protocol.tasks)
                   and s in protocol.test_seeds[:protocol.camera_seeds]] if camera else []
    camera_paths = [p for p in ("masks", "rgbd") if p in protocol.paths] if camera else []
    frames = _pool_map(record, [*episodes, *((t, s, camera) for t, s in camera_test)], protocol.workers, "record")
    profile = fit_profile([mw.record_episode(t, s) for t, s in train]) if "video" in protocol.paths else None
    learning = _learn(protocol, folder) if protocol.learned and want - {"predicates", "explanation"} else None
    libs = {"hand": ()} | ({name: (v["file"],) for name, v in learning["libraries"].items()} if learning else {})

    def job(t, s, path, noise="clean", ablate=(), explain=False, library="hand", cam="front"):
        # the rgbd path's learned rows: the library learned from the depth sensor's own chains
        rules = libs[libraries.RGBD_LIBRARY if library == "learned" and path == "rgbd" and
                     libraries.RGBD_LIBRARY in libs else library]
        return {"task": t, "seed": s, "path": path, "noise": noise, "ablate": tuple(ablate), "explain": explain,
                "profile": profile if path == "video" else None, "library": library, "rules": rules,
                "camera": cam}

    both = [p for p in ("truth", "masks") if p in protocol.paths]  # the paths ablation and explanation use
    mine = [lib for lib in ("hand", "learned") if lib in libs]
    jobs = []
    if want & {"recognition", "next", "robustness", "ablation", "generalisation"}:  # clean decisions
        jobs += [job(t, s, p) for p in protocol.paths for t, s in train]
        jobs += [job(t, s, p, library=lib) for lib in mine for p in protocol.paths for t, s in test]
    if "robustness" in want and "masks" in protocol.paths:
        jobs += [job(t, s, "masks", n, library=lib) for lib in mine for n in protocol.noise if n != "clean"
                 for t, s in test]
    if "ablation" in want:
        jobs += [job(t, s, p, ablate=(a,), library=lib) for lib in mine for a in protocol.ablations for p in both
                 for t, s in test]
    if "explanation" in want:
        jobs += [job(t, s, p, explain=True) for p in both for t, s in test]
    if "generalisation" in want and learning:
        jobs += [job(t, s, p, library=name) for name in libs if name.startswith(("loto", "seeds")) for p in both
                 for t, s in test if not name.startswith("loto") or name == f"loto {t}"]
        jobs += [job(t, s, p, library=lib, cam=camera) for lib in mine for p in camera_paths for t, s in camera_test]
    extra = [(libraries.scenario_table, (learning["libraries"]["learned"]["file"], protocol.scenario_variants))
             ] if learning else []
    results = _pool_map(_apply, [*((decide, (j,)) for j in jobs), *extra], protocol.workers, "decide")
    done = results[:len(jobs)]
    if learning:  # the KB scenario table with the learned file (an aim), decided in the same pool
        learning["scenario_table"] = results[len(jobs)]

    def pick(path, seeds, noise="clean", ablate=(), explain=False, library="hand", cam="front"):
        return [r for r in done if r["path"] == path and r["seed"] in seeds and r["noise"] == noise
                and r["ablate"] == tuple(ablate) and r["explain"] == explain and r["library"] == library
                and r["camera"] == cam]

    tests, trains = set(protocol.test_seeds), set(protocol.train_seeds)
    classical = {p: ClassicalESEC().fit((r["chain"], r["labels"]) for r in pick(p, trains)) for p in protocol.paths}
    primitives = sorted(set(_reasoner().kb.library.signatures) | {"idle"})
    rows = {HAND: "hand", LEARNED: "learned"}
    rows = {name: lib for name, lib in rows.items() if lib in libs}
    out: dict[str, Any] = {
        "protocol": {"tasks": list(protocol.tasks), "train_seeds": list(protocol.train_seeds),
                     "test_seeds": list(protocol.test_seeds), "noise_seeds": "the episode's seed",
                     "run": protocol.label, "workers": protocol.workers,
                     "episodes": len(episodes), "frames": sum(f for _, _, f in frames),
                     "test_events": {p: top1(pick(p, tests))["n"] for p in protocol.paths}},
    }
    if learning:
        out["learning"] = learning
    if "predicates" in want:
        counts = _pool_map(predicates, test, protocol.workers, "predicates")
        out["predicates"] = {path: summarise({k: sum(c[path][k] for c in counts) for k in counts[0][path]})
                             for path in PREDICATE_PATHS}
    if "recognition" in want:
        out["recognition"] = {p: {**{name: {**top1(pick(p, tests, library=lib)),
                                            **_abstention(pick(p, tests, library=lib))} for name, lib in rows.items()},
                                  "classical eSEC": classical_top1(classical[p], pick(p, tests))}
                              for p in protocol.paths}
    if "next" in want:
        out["next"] = {p: {**{name: _no_confusion(top1(pick(p, tests, library=lib), "next"))
                              for name, lib in rows.items()},
                           **_next_baselines(pick(p, trains), pick(p, tests), primitives),
                           "classical eSEC": classical_next(classical[p], pick(p, tests))}
                       for p in both}
    if "robustness" in want and "masks" in protocol.paths:
        out["robustness"] = {n: {**{name: top1(pick("masks", tests, n, library=lib))["top1"]
                                    for name, lib in rows.items()},
                                 "classical eSEC": classical_top1(classical["masks"], pick("masks", tests, n))["top1"],
                                 **_abstention(pick("masks", tests, n)),
                                 **({"learned_idle_share": _abstention(pick("masks", tests, n, library="learned"))
                                     ["idle_share"]} if "learned" in libs else {})}
                             for n in protocol.noise}
    if "ablation" in want:
        for key, lib in (("ablation", "hand"), ("ablation learned", "learned")):
            if lib in libs:
                out[key] = {p: {"full": top1(pick(p, tests, library=lib))["top1"],
                                **{f"w/o {a}": top1(pick(p, tests, ablate=(a,), library=lib))["top1"]
                                   for a in protocol.ablations}} for p in both}
    if "explanation" in want:
        out["explanation"] = {p: _explanation(pick(p, tests, explain=True)) for p in both}
    if "generalisation" in want and learning:
        out["generalisation"] = generalisation(protocol.tasks, protocol.held_out or protocol.tasks,
                                               protocol.train_seeds, tests, both, camera, camera_paths, pick, classical)
    out["seconds"] = round(time.perf_counter() - began, 1)
    return out


def _explanation(results: list[dict[str, Any]]) -> dict[str, Any]:
    grounded = [g for r in results for g in r["grounded"]]
    compared = sum(r["stability"]["compared"] for r in results)
    unstable = sum(r["stability"]["unstable"] for r in results)
    return {"grounding": sum(grounded) / len(grounded) if grounded else 0.0, "correct_events": len(grounded),
            "stability": 1 - unstable / compared if compared else 1.0, "compared": compared}
