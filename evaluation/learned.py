"""The learned library against the hand-written one and the classical eSEC, on the same Meta-World chains.

    results = compare(tasks, train_seeds=(0, 1), test_seeds=(2, 3), paths=("truth", "masks"))

Rows, on the same test chains of each path (event-level Top-1 over events k >= 1, as
evaluation.simulated scores them): the hand-written tabletop library (the domain's own files),
the shipped learned library (kb/learn/tabletop.lp on top of the domain, learned from the train
seeds by `esec-lam kb learn --metaworld`), a library learned on this path's train chains alone,
the classical eSEC (templates of the same train chains) and, for next, the count baselines.
Top-5 for current reads `alternatives` (the chosen instance first); for next the reasoner gives one
answer, so Top-1 only. Generalisation: leave-one-task-out (learned on the other tasks' train chains,
tested on the task's test chains) and a learning curve over the number of train seeds per task.
Nothing here looks at the test seeds before scoring them.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from evaluation.baselines import Bigram, Majority
from evaluation.classical import ClassicalESEC
from evaluation.datasets import metaworld as mw
from evaluation.labelled import labelled_chain
from evaluation.simulated import _next_targets, _runs, classical_next, classical_top1, top1
from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.knowledge import DEFAULT_ROOT, domain_files
from kb.learn.library import learn, write_checked

DOMAIN = "tabletop"
#: the shipped learned library (`esec-lam kb learn --metaworld`), added on top of the domain; not yet
#: loaded by default (it would change every tabletop answer; README has its measured rows)
SHIPPED_PATH = DEFAULT_ROOT / "learn" / "tabletop.lp"


def hand_written() -> KnowledgeBase:
    return KnowledgeBase.from_files(DOMAIN, domain_files(DOMAIN))


def shipped() -> KnowledgeBase:
    return KnowledgeBase.from_files(DOMAIN, [*domain_files(DOMAIN), SHIPPED_PATH])


def learned_on(chains: list[dict[str, Any]]) -> KnowledgeBase:
    """A library learned from ``chains`` (labelled esec/1 documents), on top of the hand-written one."""
    base = domain_files(DOMAIN)
    result = learn([parse_chain(c) for c in chains], DOMAIN, base, score=False)
    folder = Path(tempfile.mkdtemp(prefix="esec-learned-"))
    out = folder / "learned.lp"
    write_checked(result.text, out, DOMAIN, base)
    return KnowledgeBase.from_files(DOMAIN, [*base, out])


def decide(kb: KnowledgeBase, chain: dict[str, Any]) -> dict[str, Any]:
    reasoner, parsed = Reasoner(kb), parse_chain(chain)
    options = Options(horizon=1, top_k=4, time_limit=60.0)
    decisions = [reasoner.decide_event(parsed, k, options) for k in range(len(parsed.events))]
    return {"current": [d.current.primitive for d in decisions],
            "ranked": [[d.current.primitive, *(a.primitive for a in d.alternatives)] for d in decisions],
            "next": [d.next.primitive for d in decisions]}


def _scores(results: list[dict[str, Any]]) -> dict[str, Any]:
    cur, nxt = top1(results), top1(results, "next")
    hits5 = sum(label in r["ranked"][k][:5] for r in results for k, label in enumerate(r["labels"]) if k > 0)
    idle = sum(c == "idle" for r in results for c in r["current"][1:])
    return {"top1": cur["top1"], "top5": hits5 / cur["n"] if cur["n"] else 0.0, "n": cur["n"],
            "next_top1": nxt["top1"], "next_n": nxt["n"], "idle_share": idle / cur["n"] if cur["n"] else 0.0}


def _baselines(train: list[dict[str, Any]], test: list[dict[str, Any]], primitives: list[str]) -> dict[str, Any]:
    out = {}
    for method in (Majority(primitives), Bigram(primitives)):
        method.fit([_runs(r["labels"]) for r in train])
        hits = n = 0
        for r in test:
            for k, gold in _next_targets(r["labels"]):
                hits += method.rank(_runs(r["labels"][:k + 1]))[0] == gold
                n += 1
        out[method.name] = {"next_top1": hits / n if n else 0.0}
    return out


def _chains(tasks: list[str], seeds: tuple[int, ...], path: str, noise: str = "clean") -> list[dict[str, Any]]:
    out = []
    for task in tasks:
        for seed in seeds:
            doc = labelled_chain(mw.record_episode(task, seed), path, noise=noise)
            out.append({"task": task, "seed": seed, "chain": doc,
                        "labels": [e["label"] if isinstance(e["label"], str) else e["label"]["primitive"]
                                   for e in doc["events"]]})
    return out


def _run(kb: KnowledgeBase, items: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{**item, **decide(kb, item["chain"])} for item in items]


def compare(tasks: list[str], train_seeds: tuple[int, ...], test_seeds: tuple[int, ...],
            paths: tuple[str, ...] = ("truth", "masks"), noise: tuple[str, ...] = ("high",),
            generalisation: bool = True) -> dict[str, Any]:
    began = time.perf_counter()
    hand, library = hand_written(), shipped()
    primitives = sorted(set(hand.library.signatures) | {"idle"})
    out: dict[str, Any] = {"protocol": {"tasks": tasks, "train_seeds": list(train_seeds),
                                        "test_seeds": list(test_seeds), "paths": list(paths)}}
    for path in paths:
        train, test = _chains(tasks, train_seeds, path), _chains(tasks, test_seeds, path)
        own = learned_on([t["chain"] for t in train])
        classical = ClassicalESEC().fit((t["chain"], t["labels"]) for t in train)
        rows = {"hand-written": _scores(_run(hand, test)), "learned (shipped)": _scores(_run(library, test)),
                "learned (this path)": _scores(_run(own, test)),
                "classical eSEC": {**classical_top1(classical, test), **{
                    f"next_{k}": v for k, v in classical_next(classical, test).items() if k != "n"}}}
        rows["classical eSEC"].pop("confusion", None)
        rows.update(_baselines(train, test, primitives))
        out[path] = rows
        for level in noise if path == "masks" else ():
            noisy = _chains(tasks, test_seeds, path, level)
            out[f"{path}, {level} noise"] = {
                "hand-written": _scores(_run(hand, noisy)), "learned (shipped)": _scores(_run(library, noisy)),
                "classical eSEC": {k: v for k, v in classical_top1(classical, noisy).items() if k != "confusion"}}
        if generalisation and path == paths[0]:  # (its cost: a library learned per task)
            loto = []
            for task in tasks:
                kb = learned_on([t["chain"] for t in train if t["task"] != task])
                loto += _run(kb, [t for t in test if t["task"] == task])
            out[f"{path}, leave-one-task-out"] = {"learned (other tasks)": _scores(loto)}
            curve = {}
            for n in range(1, len(train_seeds) + 1):
                kb = learned_on([t["chain"] for t in train if t["seed"] in train_seeds[:n]])
                curve[f"{n} train seed(s) per task"] = _scores(_run(kb, test))
            out[f"{path}, learning curve"] = curve
    out["seconds"] = round(time.perf_counter() - began, 1)
    return out


def markdown(results: dict[str, Any]) -> str:
    p = results["protocol"]
    lines = [f"# Learned vs hand-written library (Meta-World, {len(p['tasks'])} tasks, train seeds "
             f"{p['train_seeds']}, test seeds {p['test_seeds']})", "",
             "| rows | recognition Top-1 | Top-5 | next Top-1 | idle | events |", "|---|---|---|---|---|---|"]
    for section, rows in results.items():
        if section in ("protocol", "seconds"):
            continue
        lines.append(f"| **{section}** | | | | | |")
        for name, r in rows.items():
            def pct(key: str, r=r) -> str:
                return f"{100 * r[key]:.1f}" if key in r else "-"
            lines.append(f"| {name} | {pct('top1')} | {pct('top5')} | {pct('next_top1')} | {pct('idle_share')} | "
                         f"{r.get('n', '-')} |")
    lines.append(f"\n{results['seconds']} s.")
    return "\n".join(lines) + "\n"
