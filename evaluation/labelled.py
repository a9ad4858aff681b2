"""Labelled Meta-World chains (CONTRACT section 5): the expert's phases as `label`s on esec/1 events.

    doc = labelled_chain(episode, "truth")      # event_chain_of's document, every event labelled

Each event's label is the expert's phase at its first frame (evaluation.episodes.event_labels:
the same labels the evaluation scores against), with its arguments bound as the task names them:
the manipulator (the gripper, track ``hand``), the task's target, and for the phases that act
between the target and a third object (THIRD, as the core library's signatures have it), the
support (``table``) or the task's recipient. The arguments are the task's, fixed here, not read
from a library: the library may be the one learned from these labels. An argument the chain has
no track for leaves the label without arguments (the learner then binds it by roles).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from evaluation.datasets import metaworld as mw
from evaluation.episodes import event_chain_of, event_labels
from kb.knowledge import DEFAULT_ROOT

HAND, SUPPORT = "hand", "table"
#: phases with a third argument, and its kind
THIRD = {"lift": "support", "place": "support", "push": "support", "insert": "recipient"}


def labelled_chain(episode: mw.Episode, path: str, *, noise: str = "clean", seed: int | None = None) -> dict[str, Any]:
    """The esec/1 document of ``episode`` through ``path``, each event labelled with the expert's phase."""
    chain = event_chain_of(episode, path, noise=noise, seed=episode.seed if seed is None else seed)
    document = chain.document()
    spec, ids = mw.TASKS[episode.task], {o.id for o in chain.objects}
    for event, phase in zip(document["events"], event_labels(chain, episode)):
        third = {"support": SUPPORT, "recipient": spec.recipient}.get(THIRD.get(phase, ""))
        args = [HAND, spec.target] + ([third] if phase in THIRD else [])
        event["label"] = {"primitive": phase, "args": args} if all(a in ids for a in args) else phase
    return document


def write_chains(tasks: list[str], seeds: list[int], path: str, out: Path, noise: str = "clean") -> list[Path]:
    """Labelled chains of every task and seed through ``path`` at ``noise``, one file each under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for task in tasks:
        for seed in seeds:
            doc = labelled_chain(mw.record_episode(task, seed), path, noise=noise)
            file = out / f"{task}_s{seed}_{path}{'' if noise == 'clean' else '_' + noise}.json"
            file.write_text(json.dumps(doc))
            written.append(file)
    return written


#: the paths the shipped tabletop library learns from (pooled: the simulator's relations and the
#: 2D perception of the ground-truth masks, so that it holds for both)
LEARN_PATHS = ("truth", "masks")
#: the paths the library serving the `rgbd` path learns from: the simulator's relations and the depth
#: sensor's own chains (leave-one-seed-out on the train seeds, rgbd Top-1: truth+masks 65.2 %,
#: truth+masks+rgbd 69.6, truth+rgbd 71.0, rgbd alone 73.9 but truth 60.3; README, "per sensor")
RGBD_LEARN_PATHS = ("truth", "rgbd")
LEARN_CONTEXT = True  # the context slot, chosen by leave-one-seed-out (README, "Learning the library")
#: noisy copies of the train chains to learn from besides the clean ones: the evaluation's own noise
#: family (perception.noise, as experiment 3 applies it to the masks path's detections, drawn with the
#: episode's seed), at the levels named, on NOISY_PATH. Chosen on the validation seeds (train seeds
#: 0, 1, 7, 8, 9; README, "Learning the library"): medium alone kept truth and masks (-0.7 / +1.0) and
#: gained 8.0 at high noise; low + medium and low + medium + high cost more on the clean paths
LEARN_NOISE: tuple[str, ...] = ("medium",)
NOISY_PATH = "masks"
#: the recognition model's L1 and bias floor for the tabletop library (kb.learn.model's defaults)
LEARN_L1 = 0.001
LEARN_THETA_MIN = 0.5
#: the expert prior's strength for the tabletop library (kb/learn/induce.py; README, "The expert prior")
LEARN_PRIOR = 0.0
#: the Meta-World seeds learned from (every task's expert episode of each); the evaluation's test seeds
#: are 2-6 (evaluation.simulated.Protocol.full), and the learner's choices are made on VALIDATION_SEEDS,
#: neither learned from nor reported (benchmarks/learned_library.py; README, "Learning the library")
TRAIN_SEEDS = (0, 1, 7, 8, 9)
VALIDATION_SEEDS = (10, 11, 12)
#: the tabletop domain's shipped learned library (`esec-lam kb learn --metaworld` writes it): the
#: domain decides the chains of its manipulators (learned_for(gripper)) by it, kb/knowledge.py
SHIPPED_LIBRARY = DEFAULT_ROOT / "domains" / "tabletop" / "learned" / "metaworld.lp"


def learn_tabletop(out: str | Path | None = None, report: str | Path | None = None, *,
                   tasks: list[str] | None = None, seeds: tuple[int, ...] = TRAIN_SEEDS,
                   paths: tuple[str, ...] = LEARN_PATHS, noise: tuple[str, ...] = LEARN_NOISE,
                   prior: float = LEARN_PRIOR):
    """`esec-lam kb learn --metaworld`: the tabletop library from the train seeds' labelled chains."""
    import tempfile

    from kb.learn import learn_files
    from kb.learn.library import HISTORY
    from kb.learn.model import BALANCE

    out = Path(out) if out else SHIPPED_LIBRARY
    tasks = list(tasks or mw.TASKS)
    with tempfile.TemporaryDirectory() as tmp:
        files = [f for path in paths for f in write_chains(tasks, list(seeds), path, Path(tmp))]
        files += [f for level in noise for f in write_chains(tasks, list(seeds), NOISY_PATH, Path(tmp), level)]
        history = "history conditions, " if HISTORY else ""
        command = (f"esec-lam kb learn --metaworld: {len(tasks)} tasks, seeds {list(seeds)}, paths {list(paths)}, "
                   f"{NOISY_PATH} noise {list(noise) or 'none'}, context slot, {history}L1 {LEARN_L1}, "
                   f"theta_min {LEARN_THETA_MIN}, class balance {BALANCE}, expert prior {prior}")
        return learn_files(files, "tabletop", out, Path(report) if report else None, command=command,
                           context=LEARN_CONTEXT, l1=LEARN_L1, theta_min=LEARN_THETA_MIN, prior=prior)
