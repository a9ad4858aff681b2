"""The learned libraries the evaluation measures, learned by the run itself with kb.learn.

    docs = [labelled(task, seed, path) for ...]             # labelled esec/1 chains (evaluation.labelled)
    path, seconds = learn_library(docs, folder / "learned.lp")

Every learned row of the report is a library learned here, from the protocol's train seeds, through
kb.learn's public path (``learn`` then ``write_checked``: checked with the domain before it is
written), on the paths `esec-lam kb learn --metaworld` pools (evaluation.labelled.LEARN_PATHS). So a
run measures the learner as it is when the run starts, never a copy of it or a stale file; the
shipped kb/domains/tabletop/learned/metaworld.lp is the same recipe on the train seeds
(evaluation.labelled.TRAIN_SEEDS) of all twelve tasks.

Also the two aims of issue 13 that are not Meta-World scores: the KB scenario table (tests/kb/
scenarios.py, 16 primitives x 4 variants) decided with and without a learned file, and the time
`kb learn` takes on ten demonstrations.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

from evaluation.datasets import metaworld as mw
from evaluation.labelled import (
    LEARN_CONTEXT,
    LEARN_L1,
    LEARN_NOISE,
    LEARN_PATHS,
    LEARN_PRIOR,
    LEARN_THETA_MIN,
    NOISY_PATH,
    RGBD_LEARN_PATHS,
    labelled_chain,
)
from evaluation.scoring import curve
from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.decision import Instance
from kb.knowledge import domain_files
from kb.learn.library import learn, write_checked
from kb.scoring import DEFAULT_SCORING

DOMAIN = "tabletop"
#: what `kb learn` is timed on (issue 13: "on 10 demonstrations of a task ... under 60 s")
TIMED_CHAINS = 10
#: the scenario table's domains where both libraries apply (the learned file is tabletop's)
SCENARIO_DOMAINS = ("tabletop",)
#: the library the `rgbd` path's learned rows are decided with (plan)
RGBD_LIBRARY = "learned rgbd"


def labelled(task: str, seed: int, path: str, camera: str = "front", noise: str = "clean") -> dict[str, Any]:
    """One labelled chain (a pool job): {task, seed, path, camera, noise, chain}."""
    doc = labelled_chain(mw.record_episode(task, seed, camera=camera), path, noise=noise)
    return {"task": task, "seed": seed, "path": path, "camera": camera, "noise": noise, "chain": doc}


def learning_jobs(tasks: tuple[str, ...], seeds: tuple[int, ...],
                  rgbd: bool = False) -> list[tuple[str, int, str, str, str]]:
    """The `labelled` jobs a run learns from: every task and seed on LEARN_PATHS (and RGBD_LEARN_PATHS
    with ``rgbd``), clean, and on NOISY_PATH at each LEARN_NOISE level (as `esec-lam kb learn --metaworld`)."""
    paths = dict.fromkeys([*LEARN_PATHS, *(RGBD_LEARN_PATHS if rgbd else ())])
    return ([(t, s, p, "front", "clean") for t in tasks for s in seeds for p in paths]
            + [(t, s, NOISY_PATH, "front", n) for t in tasks for s in seeds for n in LEARN_NOISE])


def learn_library(docs: list[dict[str, Any]], out: Path, score: bool = False, l1: float = LEARN_L1,
                  theta_min: float = LEARN_THETA_MIN, scoring: str = DEFAULT_SCORING,
                  prior: float = LEARN_PRIOR) -> tuple[str, float]:
    """Learn the tabletop library from labelled chains ``docs`` and write it, checked, to ``out``
    (a pool job): (the file, seconds spent learning). ``score``: also decide the training chains for
    the file's precision and recall comments, as `esec-lam kb learn` does (what the timing aim times);
    ``l1``, ``theta_min``, ``scoring`` (kb.scoring), ``prior`` (the expert prior's strength): the
    recipe's unless a variant is measured."""
    base = domain_files(DOMAIN)
    began = time.perf_counter()
    result = learn([parse_chain(d) for d in docs], DOMAIN, base, command="esec-lam eval", score=score,
                   context=LEARN_CONTEXT, l1=l1, theta_min=theta_min, scoring=scoring, prior=prior)
    seconds = time.perf_counter() - began
    write_checked(result.text, out, DOMAIN, base)
    return str(out), seconds


def plan(tasks: tuple[str, ...], train_seeds: tuple[int, ...], folder: Path,
         generalisation: bool, held_out: tuple[str, ...] | None = None,
         rgbd: bool = False) -> dict[str, dict[str, Any]]:
    """The libraries a run learns: name -> {file, the train chains' (task, seed) it learns from, the
    paths whose chains it learns from}.

    ``learned``: every task, every train seed, on LEARN_PATHS; with ``rgbd`` also ``learned rgbd``, the
    same on RGBD_LEARN_PATHS (the library the `rgbd` path's learned rows use: learned from the depth
    sensor's own chains). With ``generalisation``: ``loto <task>`` (every task but that one, for each
    task of ``held_out``, None: every task) and ``seeds <n>`` (the first n train seeds of every task,
    n in curve(train_seeds))."""
    everything = [(t, s) for t in tasks for s in train_seeds]
    out = {"learned": everything} | ({RGBD_LIBRARY: everything} if rgbd else {})
    if generalisation:
        out |= {f"loto {task}": [(t, s) for t, s in everything if t != task] for task in tasks
                if len(tasks) > 1 and task in (held_out or tasks)}
        out |= {f"seeds {n}": [(t, s) for t, s in everything if s in train_seeds[:n]]
                for n in curve(train_seeds)}
    return {name: {"file": str(folder / f"{name.replace(' ', '_')}.lp"), "episodes": eps,
                   "paths": list(RGBD_LEARN_PATHS if name == RGBD_LIBRARY else LEARN_PATHS)}
            for name, eps in out.items()}


def chains_for(docs: list[dict[str, Any]], episodes: list[tuple[str, int]],
               paths: tuple[str, ...] | list[str] = LEARN_PATHS) -> list[dict[str, Any]]:
    """The labelled chains (on ``paths``, front camera; clean, and the noisy copies of
    learning_jobs) of ``episodes``, in a fixed order."""
    wanted = set(episodes)
    return [d["chain"] for d in docs if (d["task"], d["seed"]) in wanted and d["path"] in paths
            and d["camera"] == "front"]


def learn_timing(docs: list[dict[str, Any]], folder: Path) -> dict[str, Any]:
    """`kb learn` (training-set scoring included) on the first TIMED_CHAINS train chains, timed here,
    in this process, with the machine's load: the aim is under 60 s on this machine."""
    picked = [d for d in docs if d["path"] in LEARN_PATHS and d["camera"] == "front"
              and d.get("noise", "clean") == "clean"][:TIMED_CHAINS]
    _, seconds = learn_library([d["chain"] for d in picked], folder / "timed.lp", score=True)
    return {"chains": len(picked), "seconds": round(seconds, 1), "load": round(os.getloadavg()[0], 2),
            "tasks": sorted({d["task"] for d in picked})}


#: the scenario table beside this package in a checkout (it imports nothing but kb)
SCENARIOS_FILE = Path(__file__).resolve().parents[1] / "tests" / "kb" / "scenarios.py"


def _scenarios() -> ModuleType:
    """tests/kb/scenarios.py: importable where the checkout's root is on the path (pytest, python -m),
    else read from the file beside this package (the `esec-lam` command of an editable install, whose
    path holds the declared packages only)."""
    try:
        from tests.kb import scenarios
        return scenarios
    except ImportError:
        spec = importlib.util.spec_from_file_location("tests.kb.scenarios", SCENARIOS_FILE)
        if spec is None or spec.loader is None or not SCENARIOS_FILE.is_file():
            raise
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # its dataclasses resolve their annotations through it
        spec.loader.exec_module(module)
        return module


def scenario_table(rules: str, variants: tuple[str, ...] | None = None) -> dict[str, Any]:
    """The KB scenario table decided with the hand-written library and with the learned file ``rules``,
    per domain where both apply: hits of `current` at event 1, in ``variants`` (None: all four). As
    written, its scenes are a hand's; ``gripper``: the same scenes with the hand a robot gripper, which
    a domain shipping ``rules`` in its learned/ folder decides by it (its learned_for/1; the hand's
    scenes keep the hand-written library there). A case is right where `current` is the scene's
    primitive on the scene's arguments; a learned context slot after them (kb learn --context: the
    scene's support) is no error, as the Meta-World rows score the primitive. Needs the repository's
    tests/ (not installed)."""
    try:
        scenarios = _scenarios()
    except (ImportError, OSError) as exc:  # an installed package without the repository's tests
        return {"skipped": f"tests/kb/scenarios.py cannot be read here ({exc})"}
    SCENES, VARIANTS, chain, as_gripper = scenarios.SCENES, scenarios.VARIANTS, scenarios.chain, scenarios.as_gripper
    out: dict[str, Any] = {}

    def right(decided: Instance, expected: str) -> bool:
        primitive, _, rest = expected.partition("(")
        args = [a.strip() for a in rest.rstrip(")").split(",")] if rest else []
        return decided.primitive == primitive and decided.args[:len(args)] == args
    options = Options(horizon=1)
    picked = variants or VARIANTS

    for domain in SCENARIO_DOMAINS:
        base = domain_files(domain)
        hand = Reasoner(KnowledgeBase.from_files(domain, base))
        learned = Reasoner(KnowledgeBase.from_files(domain, [*base, Path(rules)]))
        hits = {"hand-written": 0, "learned": 0}
        on_gripper = {"hand-written": 0, "learned": 0}
        for scene in SCENES:
            for variant in picked:
                doc = {**chain(scene, variant), "domain": domain}
                for name, reasoner in (("hand-written", hand), ("learned", learned)):
                    hits[name] += right(reasoner.decide_event(parse_chain(doc), 1, options).current, scene.current)
                    grip = parse_chain(as_gripper(doc, domain))
                    on_gripper[name] += right(reasoner.decide_event(grip, 1, options).current, scene.current)
        out[domain] = {**hits, "cases": len(SCENES) * len(picked), "variants": list(picked), "gripper": on_gripper}
    return out
