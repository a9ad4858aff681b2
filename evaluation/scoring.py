"""Scores of the Meta-World experiments (evaluation.simulated's module doc says what each is)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable
from typing import Any

from evaluation.baselines import Bigram, Majority, Trigram
from evaluation.classical import ClassicalESEC

HAND, LEARNED = "esec-lam", "esec-lam learned"  # the two libraries' rows
#: the learning curve's points below all the train seeds (issue 13: 1, 2, 5 and all of them)
CURVE = (1, 2, 5)


def curve(train_seeds: tuple[int, ...]) -> list[int]:
    """The learning curve's sizes below len(train_seeds): each a library of the first n train seeds
    (evaluation.libraries.plan learns them, generalisation scores them)."""
    return [n for n in CURVE if n < len(train_seeds)]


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
    against the next different label after it (what the expert does next); and Top-5 where every
    result carries the ranked primitives (``ranked`` for current, ``next_ranked`` for next)."""
    hits = hits5 = total = 0
    ranked = True
    confusion: Counter[tuple[str, str]] = Counter()
    for r in results:
        pairs = (zip(r["labels"][1:], r["current"][1:]) if key == "current"
                 else ((gold, r["next"][k]) for k, gold in _next_targets(r["labels"])))
        for g, p in pairs:
            hits += g == p
            total += 1
            confusion[(g, p)] += 1
        if key == "current" and "ranked" in r:
            hits5 += sum(g in top[:5] for g, top in zip(r["labels"][1:], r["ranked"][1:]))
        elif key == "next" and "next_ranked" in r:
            hits5 += sum(gold in r["next_ranked"][k][:5] for k, gold in _next_targets(r["labels"]))
        else:
            ranked = False
    out = {"top1": hits / total if total else 0.0, "n": total, "confusion": _matrix(confusion)}
    if ranked:
        out["top5"] = hits5 / total if total else 0.0
    return out


def _matrix(confusion: Counter[tuple[str, str]]) -> dict[str, Any]:
    labels = sorted({g for g, _ in confusion} | {p for _, p in confusion})
    return {"labels": labels, "counts": [[confusion[(g, p)] for p in labels] for g in labels]}


def classical_top1(model: ClassicalESEC, results: Iterable[dict[str, Any]]) -> dict[str, Any]:
    as_decided = []
    for r in results:
        ranked = model.ranked(r["chain"])
        as_decided.append({"labels": r["labels"], "current": [None, *(top[0] for top in ranked[1:])],
                           "ranked": ranked})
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
    for method in (Majority(primitives), Bigram(primitives), Trigram(primitives)):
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


def _abstention(results: list[dict[str, Any]]) -> dict[str, float]:
    """How often `current` is idle (k >= 1), and the mean confidence of the chains' relations:
    sigma weighs every matched condition by its confidence, so uniformly low confidences keep
    every primitive under tau_feas."""
    currents = [c for r in results for c in r["current"][1:]]
    confidences = [rel["confidence"] for r in results for e in r["chain"]["events"] for rel in e["relations"]]
    return {"idle_share": sum(c == "idle" for c in currents) / len(currents) if currents else 0.0,
            "mean_confidence": sum(confidences) / len(confidences) if confidences else 0.0}


def _no_confusion(scores: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in scores.items() if k != "confusion"}


def generalisation(tasks: tuple[str, ...], held_out: tuple[str, ...], train_seeds: tuple[int, ...], tests: set[int],
                   both: list[str], camera: str | None, camera_paths: list[str],
                   pick: Callable[..., list[dict[str, Any]]], classical: dict[str, ClassicalESEC]) -> dict[str, Any]:
    """Leave-one-task-out, the learning curve and the other camera, on the test seeds (recognition
    Top-1 / Top-5 and next Top-1 of each library; the classical eSEC beside the camera rows)."""
    def scores(results: list[dict[str, Any]]) -> dict[str, Any]:
        cur, nxt = top1(results), top1(results, "next")
        return {"top1": cur["top1"], "top5": cur.get("top5"), "n": cur["n"], "next_top1": nxt["top1"],
                "next_top5": nxt.get("top5"), **_abstention(results)}

    out: dict[str, Any] = {"leave-one-task-out": {}, "learning curve": {}, "camera": {"camera": camera}}
    for p in both:
        if len(tasks) > 1 and held_out:
            held = [r for t in held_out for r in pick(p, tests, library=f"loto {t}") if r["task"] == t]

            def same(library: str, p=p) -> list[dict[str, Any]]:  # the held-out tasks' test chains
                return [r for r in pick(p, tests, library=library) if r["task"] in held_out]

            out["leave-one-task-out"][p] = {"learned on the other tasks": scores(held),
                                            "learned on every task": scores(same("learned")),
                                            "hand-written": scores(same("hand"))}
            out["leave-one-task-out"]["held out"] = list(held_out)
        sizes = {str(n): f"seeds {n}" for n in curve(train_seeds)} | {str(len(train_seeds)): "learned"}
        out["learning curve"][p] = {n: scores(pick(p, tests, library=library)) for n, library in sizes.items()}
    for p in camera_paths:
        moved = pick(p, tests, cam=camera)
        seen = {(r["task"], r["seed"]) for r in moved}

        def front(library: str, seen=seen, p=p) -> list[dict[str, Any]]:  # the same episodes, front camera
            return [r for r in pick(p, tests, library=library) if (r["task"], r["seed"]) in seen]

        out["camera"][p] = {
            "front": {HAND: top1(front("hand"))["top1"], LEARNED: top1(front("learned"))["top1"],
                      "classical eSEC": classical_top1(classical[p], front("hand"))["top1"]},
            camera: {HAND: top1(moved)["top1"], LEARNED: top1(pick(p, tests, library="learned", cam=camera))["top1"],
                     "classical eSEC": classical_top1(classical[p], moved)["top1"]},
            "tasks": sorted({r["task"] for r in moved}), "events": top1(moved)["n"]}
    return out


