"""The report's parts on the learned library (issue 13): generalisation, the learning, and its aims.

    lines = generalisation_section(m) + aims_section(m)     # m: results["metaworld"]

Every aim is computed from the run's results, met or missed by how much; an aim whose rows the
run did not measure says so.
"""

from __future__ import annotations

from typing import Any

from evaluation.scoring import HAND, LEARNED

#: issue 13's aims (fractions; seconds for the learning time)
AIMS = {"truth": 0.95, "masks": 0.85, "masks over classical": 0.05, "next truth": 0.80,
        "robustness share": 0.5, "learn seconds": 60.0, "learn chains": 10}
BASELINES = ("majority", "bigram", "trigram", "classical eSEC")


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def _table(head: list[str], rows: list[list[str]]) -> str:
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                     + ["| " + " | ".join(r) + " |" for r in rows])


def _row(name: str, s: dict[str, Any]) -> list[str]:
    return [name, _pct(s["top1"]), _pct(s.get("top5")), _pct(s.get("next_top1")), _pct(s.get("next_top5")),
            _pct(s.get("idle_share")), str(s["n"])]


def generalisation_section(m: dict[str, Any]) -> list[str]:
    g, learning = m.get("generalisation"), m.get("learning")
    if not g or not learning:
        return []
    p = m["protocol"]
    head = ["Rows", "recognition Top-1", "Top-5", "next Top-1", "next Top-5", "idle", "events"]
    lines = ["## Generalisation of the learned library", "",
             f"Test seeds {p['test_seeds']}; every library learned by this run with kb.learn from the train "
             f"seeds' labelled chains ({', '.join(learning['paths'])} pooled, as `esec-lam kb learn --metaworld`).",
             ""]
    held = g["leave-one-task-out"].get("held out", [])
    for path, rows in ((k, v) for k, v in g["leave-one-task-out"].items() if k != "held out"):
        lines += [f"**Leave-one-task-out, {path} path** (each task's test chains decided with a library learned "
                  f"on the other tasks' train chains; held out: {', '.join(held)}):", "",
                  _table(head, [_row(name, s) for name, s in rows.items()]), ""]
    for path, rows in g["learning curve"].items():
        lines += [f"**Learning curve, {path} path** (libraries of the first n train seeds of every task; the "
                  f"protocol's: {p['train_seeds']}):", "",
                  _table(head, [_row(f"{n} train seed(s)", s) for n, s in rows.items()]), ""]
    camera = g["camera"].get("camera")
    paths = [k for k in g["camera"] if k != "camera"]
    if camera and paths:
        first = g["camera"][paths[0]]
        lines += [f"**Another camera** (learned, and the classical eSEC's templates taken, on the front camera's "
                  f"train chains; tested on the `{camera}` camera's test episodes of {', '.join(first['tasks'])}; "
                  "recognition Top-1 %, the same episodes on both cameras):", "",
                  _table(["Path", "Camera", "hand-written", "learned", "classical eSEC", "events"],
                         [[path, cam, _pct(g["camera"][path][cam][HAND]), _pct(g["camera"][path][cam][LEARNED]),
                           _pct(g["camera"][path][cam]["classical eSEC"]),
                           str(g["camera"][path]["events"]) if cam == camera else "-"]
                          for path in paths for cam in ("front", camera)]), ""]
    libs = learning["libraries"]
    took = ", ".join(f"{name} {v['seconds']} s" for name, v in libs.items())
    lines += [f"Libraries learned: {len(libs)} ({took}; in parallel, without training-set scoring).", ""]
    return lines


def _verdict(value: float, aim: float, unit: str = "points", scale: float = 100.0) -> str:
    return "met" if value >= aim else f"missed by {scale * (aim - value):.1f} {unit}"


def aims(m: dict[str, Any]) -> list[str]:
    """Issue 13's aims, each met or missed by how much (markdown list items)."""
    rec, nxt, rob = m.get("recognition", {}), m.get("next", {}), m.get("robustness", {})
    learning = m.get("learning") or {}
    out = []

    def learned(rows: dict[str, Any], key: str = "top1") -> float | None:
        return rows.get(LEARNED, {}).get(key) if isinstance(rows.get(LEARNED), dict) else rows.get(LEARNED)

    truth = learned(rec.get("truth", {}))
    out.append(f"- Meta-World recognition, truth path >= {_pct(AIMS['truth'])} %: "
               + ("not measured." if truth is None else f"{_pct(truth)} %, {_verdict(truth, AIMS['truth'])}."))
    masks = learned(rec.get("masks", {}))
    if masks is None:
        out.append(f"- Recognition, masks path >= {_pct(AIMS['masks'])} % and 5 points above classical eSEC: "
                   "not measured.")
    else:
        margin = masks - rec["masks"]["classical eSEC"]["top1"]
        out.append(f"- Recognition, masks path >= {_pct(AIMS['masks'])} %: {_pct(masks)} %, "
                   f"{_verdict(masks, AIMS['masks'])}; at least 5 points above classical eSEC "
                   f"({_pct(rec['masks']['classical eSEC']['top1'])} %): {100 * margin:+.1f} points, "
                   f"{_verdict(margin, AIMS['masks over classical'])}.")
    nt = nxt.get("truth", {})
    if LEARNED in nt:
        value = nt[LEARNED]["top1"]
        best, name = max((nt[b]["top1"], b) for b in BASELINES if b in nt)
        top5 = f" (Top-5 {_pct(nt[LEARNED]['top5'])} %)" if "top5" in nt[LEARNED] else ""
        out.append(f"- Next primitive, truth path >= {_pct(AIMS['next truth'])} %: {_pct(value)} %{top5}, "
                   f"{_verdict(value, AIMS['next truth'])}; above every baseline (best: {name} {_pct(best)} %): "
                   f"{100 * (value - best):+.1f} points, {'met' if value > best else 'missed'}.")
    else:
        out.append("- Next primitive, truth path >= 80 % and above every baseline: not measured.")
    if rob and LEARNED in rob.get("clean", {}):
        top = list(rob)[-1]
        lost = {k: rob["clean"][k] - rob[top][k] for k in (LEARNED, "classical eSEC")}
        allowed = AIMS["robustness share"] * max(lost["classical eSEC"], 0.0)
        out.append(f"- Robustness, clean -> {top} noise, the learned model loses at most half of what classical eSEC "
                   f"loses: learned {100 * lost[LEARNED]:.1f} points, classical eSEC {100 * lost['classical eSEC']:.1f}"
                   f" (allowed {100 * allowed:.1f}): "
                   + ("met." if lost[LEARNED] <= allowed + 1e-9  # (scores are fractions of whole events)
                      else f"missed by {100 * (lost[LEARNED] - allowed):.1f} points."))
    else:
        out.append("- Robustness (learned loses at most half of the classical loss): not measured.")
    table = learning.get("scenario_table", {})
    if "skipped" in table or not table:
        out.append(f"- KB scenario tables, learned no worse than hand-written: not measured "
                   f"({table.get('skipped', 'no learned library')}).")
    for domain, t in ((d, t) for d, t in table.items() if d != "skipped"):
        short = t["hand-written"] - t["learned"]
        variants = ", ".join(t.get("variants", ["all"]))
        grip = t.get("gripper")
        if grip is None:  # a run before the domain shipped the learned file for its grippers
            out.append(f"- KB scenario table ({domain}, tests/kb/scenarios.py, variants {variants}), the learned "
                       f"library no worse than the hand-written one: learned {t['learned']} / {t['cases']}, "
                       f"hand-written {t['hand-written']} / {t['cases']}: "
                       + ("met." if short <= 0 else f"missed by {short} cases."))
            continue
        grip_short = grip["hand-written"] - grip["learned"]
        out.append(f"- KB scenario table ({domain}, tests/kb/scenarios.py, variants {variants}), the learned library "
                   f"no worse than the hand-written one where both apply. As shipped the learned file decides the "
                   f"chains of a gripper (learned_for), the hand's scenes of the table keep the hand-written library "
                   f"({t['hand-written']} / {t['cases']}; the learned file on them: {t['learned']}); the same scenes "
                   f"with a gripper: learned {grip['learned']} / {t['cases']}, hand-written {grip['hand-written']} / "
                   f"{t['cases']}: " + ("met." if grip_short <= 0 else f"missed by {grip_short} cases."))
    timing = learning.get("timing")
    if not timing:
        out.append(f"- `kb learn` on 10 demonstrations under {AIMS['learn seconds']:.0f} s: not timed in this "
                   "protocol (the quick one leaves it out).")
    else:
        seconds, n = timing["seconds"], timing["chains"]
        few = "" if n >= AIMS["learn chains"] else f" (only {n} train chains in this protocol, not 10)"
        out.append(f"- `kb learn` on {n} demonstrations ({', '.join(timing['tasks'])}; training-set scoring "
                   f"included) under {AIMS['learn seconds']:.0f} s: {seconds} s at load {timing['load']}{few}: "
                   + ("met." if seconds < AIMS["learn seconds"] else
                      f"missed by {seconds - AIMS['learn seconds']:.1f} s."))
    return out


def aims_section(m: dict[str, Any]) -> list[str]:
    if not m.get("learning"):
        return []
    return ["## Aims of issue 13 (the learned library)", "",
            "Measured on this run's test seeds with the library this run learned from its train seeds "
            f"(`{LEARNED}` rows; `{HAND}` is the hand-written library).", "", *aims(m), ""]
