"""The paper's section 4, measured here: one Markdown report with its tables, plots and JSON.

    esec-lam eval all [--quick] [--test-seeds 2 3] [--out eval-report] [--data ../shared/data]
    esec-lam eval learned [--quick] [--test-seeds 2 3]     # the learned library's experiments only
    esec-lam eval sequences [--quick] [--data ../shared/data]  # experiment 2 on the annotations, no simulator

Runs experiment 2 on EPIC-100 / Assembly101 (evaluation.next_primitive) and every Meta-World
experiment (evaluation.simulated), then writes ``report.md``, ``results.json`` and the PNG
plots into the output folder. A part whose data or software is missing is reported as
skipped, with the reason, and the rest still runs. The paper's numbers stand beside ours;
its protocol differs (see PROTOCOL_NOTES), so they are context, not a like-for-like match.
"""

from __future__ import annotations

import json
import platform
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from evaluation import next_primitive, simulated
from evaluation.learned_report import aims_section, generalisation_section
from evaluation.scoring import HAND, LEARNED
from evaluation.sequences import DEFAULT_DATA
from evaluation.sequences import DataMissing as SequencesMissing
from kb.errors import PerceptionError

EXPERIMENTS = simulated.EXPERIMENTS  # "next" also runs EPIC-100 / Assembly101
#: `esec-lam eval learned`: the experiments that carry the learned library's rows
LEARNED_EXPERIMENTS = ("recognition", "next", "robustness", "ablation", "generalisation")

#: Tables 2-5 of the paper (Top-1 %), EPIC-KITCHENS-100 / Assembly101
PAPER = {
    "recognition": {"eSEC-LAM": (42.5, 43.0), "classical eSEC": (27.3, 31.5)},
    "next": {"eSEC-LAM": (51.0, 54.5)},
    "robustness": {"eSEC-LAM": (42.5, 40.8, 37.1, 31.5), "classical eSEC": (27.3, 22.1, 16.4, 10.2)},
    "ablation": {"full": (42.5, 43.0), "w/o confidence": (39.1, 40.2), "w/o affordance": (40.3, 41.1),
                 "w/o roles": (39.8, 40.6), "w/o primitives": (37.5, 38.9)},
}
PROTOCOL_NOTES = {
    "recognition": "The paper recognises EPIC-100 / Assembly101 actions from perceived video; here recognition "
                   "is measured on Meta-World expert episodes whose phases are known from the simulator, "
                   "zero-shot for esec-lam (hand-written rules) and from labelled train-seed templates for the "
                   "classical eSEC.",
    "next": "EPIC-100 / Assembly101 / KIT Bimanual: the history is the annotated primitives (no perception) "
            "and esec-lam's next is its prior term alone (no scene evidence in annotation-only sequences). "
            "Meta-World: the target is the next different expert phase; esec-lam decides from the perceived "
            "chain, the count baselines are given the true phase history.",
    "robustness": "The paper perturbs EPIC-100 perception; here perception.noise's levels perturb the "
                  "ground-truth detections of the Meta-World episodes (the masks path).",
    "ablation": "The paper ablates on EPIC-100 / Assembly101; here on Meta-World, each ablation a switch "
                "of the one reasoner (kb.reasoner.ABLATIONS).",
    "explanation": "The paper's explanation study is qualitative; here two numbers: grounding and stability "
                   "(evaluation.simulated).",
}
AIMS = {"recognition masks": 0.90, "recognition video": 0.80, "next margin": 0.05, "robustness share": 0.5,
        "contact rgbd": 0.95, "ssr rgbd": 0.90, "dsr rgbd": 0.90}


NAMES = {HAND: "esec-lam hand-written", LEARNED: "esec-lam learned", "classical eSEC": "classical eSEC"}


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def _table(head: list[str], rows: list[list[str]]) -> str:
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                     + ["| " + " | ".join(r) + " |" for r in rows])


def run(out: Path, data: Path = DEFAULT_DATA, quick: bool = False, workers: int | None = None,
        experiments: tuple[str, ...] = EXPERIMENTS, test_seeds: tuple[int, ...] | None = None,
        sequences: bool = True, metaworld: bool = True) -> dict[str, Any]:
    """Run ``experiments`` (all by default) and write the report, the JSON and the plots into ``out``;
    ``test_seeds`` replace the protocol's Meta-World test seeds, ``sequences=False`` leaves out the
    annotation sequences (EPIC-100, Assembly101, KIT) of experiment 2, ``metaworld=False`` the
    Meta-World episodes (`esec-lam eval sequences`: the real annotations alone, no `sim` extra)."""
    if unknown := sorted(set(experiments) - set(EXPERIMENTS)):
        raise ValueError(f"unknown experiment {', '.join(unknown)}; experiments: {', '.join(EXPERIMENTS)}")
    began = time.perf_counter()
    results: dict[str, Any] = {"quick": quick, "python": platform.python_version(), "skipped": {},
                               "experiments": list(experiments), "sequences_run": sequences,
                               "metaworld_run": metaworld}
    if "next" in experiments and sequences:
        try:
            results["sequences"] = next_primitive.run(data, quick=quick)
        except SequencesMissing as exc:
            results["skipped"]["EPIC-100 / Assembly101"] = str(exc)
    protocol = simulated.Protocol.quick() if quick else simulated.Protocol.full()
    protocol = replace(protocol, experiments=tuple(experiments), workers=workers or protocol.workers)
    if test_seeds:
        if overlap := sorted(set(test_seeds) & set(protocol.train_seeds)):
            raise ValueError(f"test seeds {overlap} are train seeds {list(protocol.train_seeds)}")
        protocol = replace(protocol, test_seeds=tuple(test_seeds))
    if metaworld:
        try:
            results["metaworld"] = simulated.run(protocol)
        except PerceptionError as exc:  # Meta-World not installed (DataMissing), or MuJoCo cannot render here
            results["skipped"]["Meta-World"] = str(exc)
    results["seconds"] = round(time.perf_counter() - began, 1)
    out.mkdir(parents=True, exist_ok=True)
    plots = _plots(results, out)
    (out / "results.json").write_text(json.dumps(results, indent=1, default=str) + "\n")
    (out / "report.md").write_text(markdown(results, plots))
    return results


# ---- the report ----------------------------------------------------------------------------------

def _command(r: dict[str, Any]) -> str:
    """What wrote the report: `eval all`, or the experiments a narrower run chose (`eval learned`...)."""
    experiments = r.get("experiments", list(EXPERIMENTS))
    if not r.get("metaworld_run", True):
        return "`esec-lam eval sequences`"
    if list(experiments) == list(EXPERIMENTS) and r.get("sequences_run", True):
        return "`esec-lam eval all`"
    without = "" if r.get("sequences_run", True) else "; no annotation sequences"
    return f"`esec-lam eval` (experiments: {', '.join(experiments)}{without})"


def markdown(r: dict[str, Any], plots: dict[str, str]) -> str:
    lines = ["# esec-lam evaluation report", "",
             f"{'Quick run (a sample)' if r['quick'] else 'Full run'}, {r['seconds']} s, Python {r['python']}. "
             f"Generated by {_command(r)}; figures are Top-1 % unless marked.", ""]
    for part, why in r["skipped"].items():
        lines += [f"> **Skipped: {part}.** {why}", ""]
    m, seq = r.get("metaworld"), r.get("sequences")
    if m:
        p = m["protocol"]
        lines += ["## Data", "",
                  f"Meta-World: {len(p['tasks'])} tasks ({', '.join(p['tasks'])}), train seeds {p['train_seeds']}, "
                  f"test seeds {p['test_seeds']}; {p['episodes']} episodes, {p['frames']} frames; test events "
                  f"(k >= 1) per path: {p['test_events']}. Noise seed: {p['noise_seeds']}.", ""]
    if seq:
        for name, ds in seq["datasets"].items():
            lines.append(f"{name}: {ds['sizes']}, {ds['evaluated_test_videos']} test videos evaluated.")
        lines.append("")
    if m and "predicates" in m:
        lines += ["## Experiment 0: predicate accuracy (ground-truth masks, 2D and with depth, vs the simulator)", "",
                  _table(["Path", "Relation", "Cells", "Coverage", "Accuracy", "Macro-F1"],
                         [[path, k, str(v["cells"]), _pct(v["coverage"]), _pct(v["accuracy"]), _pct(v["macro_f1"])]
                          for path, kinds in m["predicates"].items() for k, v in kinds.items()]), "",
                  "Coverage: share of cells where perception gives a value (not UNK); accuracy and F1 over those. "
                  "masks: the 2D rules on the image alone; rgbd: the same detections with MuJoCo's metric depth "
                  "and the camera's intrinsics (perception.relations3d).", ""]
        if "rgbd" in m["predicates"]:
            lines += [_aim(f"{k} on the rgbd path", m["predicates"]["rgbd"][k]["accuracy"], AIMS[f"{k} rgbd"])
                      for k in ("contact", "ssr", "dsr")] + [""]
    if m and "recognition" in m:
        rec = m["recognition"]
        methods = [k for k in (HAND, LEARNED, "classical eSEC") if k in next(iter(rec.values()))]
        rows = [[path, *(f"{_pct(v[k]['top1'])} ({_pct(v[k].get('top5'))})" for k in methods), str(v[HAND]["n"])]
                for path, v in rec.items()]
        lines += ["## Experiment 1: action recognition (event-level `current`, Meta-World)", "",
                  _table(["Path", *(f"{NAMES[k]} Top-1 (Top-5)" for k in methods), "Events"], rows), "",
                  "Top-5: the decision's candidates in decide.lp's order (`current`, then `alternatives`), distinct "
                  "primitives; the classical eSEC's: the labels of its nearest templates."
                  + (" The learned column of the rgbd path is the library learned from the simulator's relations and "
                     "the depth sensor's own train chains (truth and rgbd pooled; the other paths': truth and masks)."
                     if LEARNED in methods and "rgbd" in rec else ""), "",
                  f"Paper (EPIC-100 / Assembly101): eSEC-LAM {PAPER['recognition']['eSEC-LAM']}, classical eSEC "
                  f"{PAPER['recognition']['classical eSEC']}. {PROTOCOL_NOTES['recognition']}", ""]
        for path in rec:
            if f"confusion_{path}" in plots:
                lines += [f"![confusion, {path} path]({plots[f'confusion_{path}']})", ""]
        ours = {path: v["esec-lam"]["top1"] for path, v in rec.items()}
        lines += [_aim("recognition on the ground-truth-mask path", ours.get("masks"), AIMS["recognition masks"]),
                  _aim("recognition on the video path", ours.get("video"), AIMS["recognition video"]), ""]
    lines += _next_section(seq, m)
    if m and "robustness" in m:
        rob = m["robustness"]
        levels = list(rob)
        lines += ["## Experiment 3: robustness to perception noise (masks path)", "",
                  _table(["Method", *levels], [[NAMES[meth], *(_pct(rob[n][meth]) for n in levels)]
                                               for meth in (HAND, LEARNED, "classical eSEC") if meth in rob["clean"]]),
                  "",
                  f"Paper (EPIC-100, clean/low/medium/high): eSEC-LAM {PAPER['robustness']['eSEC-LAM']}, classical "
                  f"{PAPER['robustness']['classical eSEC']}. {PROTOCOL_NOTES['robustness']}", ""]
        if "robustness" in plots:
            lines += [f"![robustness]({plots['robustness']})", ""]
        top = levels[-1]
        lost = {meth: rob["clean"][meth] - rob[top][meth] for meth in ("esec-lam", "classical eSEC")}
        if LEARNED in rob["clean"]:
            lines += [f"Learned library: {_pct(rob['clean'][LEARNED])} -> {_pct(rob[top][LEARNED])}, idle at "
                      f"{_pct(rob[top].get('learned_idle_share'))} % of the events at {top} noise (hand-written: "
                      f"{_pct(rob[top].get('idle_share'))} %).", ""]
        met = lost["esec-lam"] <= AIMS["robustness share"] * max(lost["classical eSEC"], 0)
        lines += [f"Loss clean -> {top}: esec-lam hand-written {_pct(lost['esec-lam'])} points, classical eSEC "
                  f"{_pct(lost['classical eSEC'])} points (aim: esec-lam loses at most half of the classical loss: "
                  f"{'met' if met else 'missed'}).", ""]
    if m and "ablation" in m:
        ab = m["ablation"]
        variants = list(next(iter(ab.values())))
        lines += ["## Experiment 4: ablation (switches of the one reasoner)", "",
                  _table(["Variant", *ab, "Paper EPIC-100 / Assembly101"],
                         [[v, *(_pct(ab[p][v]) for p in ab), str(PAPER["ablation"].get(v, "-"))] for v in variants]),
                  "", PROTOCOL_NOTES["ablation"], ""]
        if "ablation learned" in m:
            al = m["ablation learned"]
            lines += ["The same switches with the learned library added:", "",
                      _table(["Variant", *al], [[v, *(_pct(al[p][v]) for p in al)] for v in variants]), ""]
    if m:
        lines += generalisation_section(m) + aims_section(m)
        lines += _why(m)
    if m and "explanation" in m:
        ex = m["explanation"]
        lines += ["## Experiment 5: explanation consistency", "",
                  _table(["Path", "Grounding", "Correct events", "Stability", "Trace entries compared"],
                         [[p, _pct(v["grounding"]), str(v["correct_events"]), _pct(v["stability"]), str(v["compared"])]
                          for p, v in ex.items()]), "",
                  "Grounding: share of correctly recognised events whose `current` trace holds a relation that "
                  "changed at the event with a type and value among the primitive's post-conditions. Stability: "
                  "kb.explain.trace.consistency (entries of unchanged relations identical at consecutive events). "
                  + PROTOCOL_NOTES["explanation"], ""]
    return "\n".join(lines)


def _top_confusions(confusion: dict[str, Any], n: int = 4) -> list[tuple[str, str, int, int]]:
    """The largest off-diagonal cells: (expert phase, decided, count, events of that phase)."""
    labels, counts = confusion["labels"], confusion["counts"]
    cells = [(labels[i], labels[j], c, sum(row)) for i, row in enumerate(counts) for j, c in enumerate(row)
             if i != j and c]
    return sorted(cells, key=lambda x: -x[2])[:n]


def _why(m: dict[str, Any]) -> list[str]:
    """Why the aims are missed: the measured confusions, and what the other experiments show."""
    lines = ["## Why the aims are missed", ""]
    for path, v in m.get("recognition", {}).items():
        for name in (HAND, LEARNED):
            if "confusion" not in v.get(name, {}):
                continue
            if cells := "; ".join(f"{gold} read as {got} {c}/{total}" for gold, got, c, total
                                  in _top_confusions(v[name]["confusion"])):
                lines.append(f"- Recognition, {path} path, `{name}`, the largest confusions: {cells}.")
    rec = m.get("recognition", {})
    if "truth" in rec:
        lines.append(f"- Even with the simulator's relations (truth path) esec-lam reaches "
                     f"{_pct(rec['truth']['esec-lam']['top1'])}: the rules are written for the kitchen and the "
                     "paper's definitions, not fitted to Meta-World's phase machine (e.g. `open`/`close` are read "
                     "from the hand against the fixed box, while a drawer moves with the hand; `approach`'s effect, "
                     "getting close, still holds at the event where contact starts, so it competes with `grasp`). "
                     "The classical eSEC learns templates from the train seeds of the same tasks: supervised where "
                     "esec-lam is zero-shot.")
    if "predicates" in m:
        c = m["predicates"]["masks"]["contact"]
        lines.append(f"- From masks alone (one camera, no depth) contact is right in {_pct(c['accuracy'])} % of the "
                     "cells: a gripper in front of an object overlaps it in the image long before it touches it, "
                     "so events come early and carry the wrong contacts.")
        if "rgbd" in m["predicates"]:
            d = m["predicates"]["rgbd"]
            lines.append(f"- With depth (rgbd path) contact is right in {_pct(d['contact']['accuracy'])} %, SSR in "
                         f"{_pct(d['ssr']['accuracy'])} %, DSR in {_pct(d['dsr']['accuracy'])} %. Where they "
                         "disagree the simulator's reference points often decide: MuJoCo lists no contact between "
                         "bodies fixed to the world (a cabinet on the table touches it in the depth image, never "
                         "in the contact list), the gripper's reference is its tool centre between the pads (so a "
                         "grasped puck is 'above' the gripper in the truth, the gripper 'on' the puck in 3D), and a "
                         "puck behind the table's rim shows no contact to the camera.")
    rob = m.get("robustness", {})
    if rob and "idle_share" in next(iter(rob.values())):
        top = list(rob)[-1]
        learned = rob[top].get("learned_idle_share")
        lines.append(f"- Noise: at {top} noise the relations' mean confidence is {rob[top]['mean_confidence']:.2f} "
                     f"(clean {rob['clean']['mean_confidence']:.2f}) and the hand-written `current` is idle at "
                     f"{_pct(rob[top]['idle_share'])} % of the events"
                     + (f" (learned: {_pct(learned)} %)" if learned is not None else "") +
                     ". A lower confidence alone no longer makes esec-lam abstain (perception's thresholds are read "
                     "against the recording's score level, the KB's scores against each state's most confident "
                     "relation); the hand-written definitions ask for every condition's value, and under jitter and "
                     "dropout perception observes some with another value, where the classical eSEC takes the "
                     "nearest template whatever differs.")
    if "video" in rec:
        video = rec["video"]["esec-lam"]
        lines.append("- Video path: colour alone segments the scene. The profile fitted on the train masks finds the "
                     "cyan gripper and the table, but a red puck shares its hue with the red arm: its track breaks "
                     "into pieces (8 tracks for one puck on pick-place, seed 1) whose relations are noise. Their mean "
                     f"confidence is {video.get('mean_confidence', 0):.2f} and `current` is idle at "
                     f"{_pct(video.get('idle_share'))} % of the events: the same abstention as under noise.")
    lines.append("- Next (annotation sequences): esec-lam's next without scene evidence is its prior, a smoothed "
                 "bigram of the train split, so it ranks as the bigram does; beating it needs the relations that "
                 "these annotations lack.")
    if "next" in m:
        lines.append("- Next (Meta-World): esec-lam predicts what follows the primitive it recognised, so its "
                     "recognition errors carry over; the classical eSEC's templates and the bigram are fitted on "
                     "the same tasks' train episodes, and the bigram is given the true phase history.")
    lines.append("")
    return lines


def _aim(what: str, value: float | None, aim: float) -> str:
    if value is None:
        return f"- Aim, {what} >= {_pct(aim)}: not measured here."
    verdict = "met" if value >= aim else f"missed by {_pct(aim - value)} points"
    return f"- Aim, {what} >= {_pct(aim)}: {_pct(value)}, {verdict}."


def _margin_aim(where: str, ours: float, best: float, baseline: str) -> str:
    margin = ours - best
    verdict = "met" if margin >= AIMS["next margin"] else "missed"
    return (f"- Aim, {where}: above the best baseline ({baseline}) by >= 5 points: "
            f"{100 * margin:+.1f} points, {verdict}.")


def _next_section(seq: dict[str, Any] | None, m: dict[str, Any] | None) -> list[str]:
    if not seq and not (m and "next" in m):
        return []
    lines = ["## Experiment 2: next-primitive prediction", ""]
    rows = []
    if seq:
        for name, ds in seq["datasets"].items():
            for method, v in ds["methods"].items():
                rows.append([name, method, _pct(v["all"]["top1"]), _pct(v["all"]["top5"]),
                             _pct(v["boundaries"]["top1"]), _pct(v["boundaries"]["top5"])])
    if m and "next" in m:
        for path, methods in m["next"].items():
            for method, v in methods.items():
                rows.append([f"Meta-World ({path})", NAMES.get(method, method), _pct(v["top1"]), _pct(v.get("top5")),
                             "-", "-"])
    lines += [_table(["Dataset", "Method", "Top-1", "Top-5", "Top-1 (boundaries)", "Top-5 (boundaries)"], rows), "",
              f"Paper (EPIC-100 / Assembly101, Top-1): eSEC-LAM {PAPER['next']['eSEC-LAM']}. "
              f"{PROTOCOL_NOTES['next']}", ""]
    for name, ds in (seq or {}).get("datasets", {}).items():
        ours = ds["methods"].get("esec-lam psi", {}).get("boundaries", {}).get("top1")
        if ours is not None:
            best = max((v["boundaries"]["top1"], k) for k, v in ds["methods"].items() if k != "esec-lam psi")
            lines.append(_margin_aim(f"{name}, at boundaries", ours, *best))
    for path, methods in ((m or {}).get("next") or {}).items():
        best = max((v["top1"], k) for k, v in methods.items() if k not in (HAND, LEARNED))
        for ours in (k for k in (HAND, LEARNED) if k in methods):
            lines.append(_margin_aim(f"Meta-World ({path}), {NAMES[ours]}", methods[ours]["top1"], *best))
    if m and "next" in m:
        lines.append("esec-lam's next Top-5: `next`, then `next_alternatives` (the look-ahead's ranking of step 1, "
                     "distinct primitives).")
    lines.append("")
    return lines


# ---- plots ----------------------------------------------------------------------------------------

def _plots(r: dict[str, Any], out: Path) -> dict[str, str]:
    m = r.get("metaworld")
    if not m:
        return {}
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = {}
    if "robustness" in m:
        levels = list(m["robustness"])
        fig, ax = plt.subplots(figsize=(5, 3.2))
        for meth in (k for k in (HAND, LEARNED, "classical eSEC") if k in m["robustness"]["clean"]):
            ax.plot(levels, [100 * m["robustness"][n][meth] for n in levels], marker="o", label=NAMES[meth])
        ax.set(xlabel="noise level", ylabel="Top-1 %", title="Recognition under perception noise", ylim=(0, 100))
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "robustness.png", dpi=110)
        plt.close(fig)
        made["robustness"] = "robustness.png"
    for path, v in m.get("recognition", {}).items():
        conf = v["esec-lam"]["confusion"]
        if not conf["labels"]:
            continue
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
        ax.imshow(conf["counts"], cmap="Blues")
        ax.set_xticks(range(len(conf["labels"])), conf["labels"], rotation=60, ha="right")
        ax.set_yticks(range(len(conf["labels"])), conf["labels"])
        for i, row in enumerate(conf["counts"]):
            for j, c in enumerate(row):
                if c:
                    ax.text(j, i, str(c), ha="center", va="center", fontsize=7)
        ax.set(xlabel="esec-lam current", ylabel="expert phase", title=f"Recognition, {path} path")
        fig.tight_layout()
        fig.savefig(out / f"confusion_{path}.png", dpi=110)
        plt.close(fig)
        made[f"confusion_{path}"] = f"confusion_{path}.png"
    return made
