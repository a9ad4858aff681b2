"""Template verbalisation of a decision (paper, section 3.6): controlled text, no free generation.

The sentence for a primitive comes from the knowledge base's ``template(P, "...")`` facts (at the
end of the file that defines it: kb/rules/primitives.lp, a domain's files), with ``default`` for
those with none; the salient relations of the trace, their events and confidences are appended.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from kb.decision import EventDecision
from kb.vocabulary import IDLE

FALLBACK = "{r1} {a1} performs the primitive on {a2}"


class _Blank(dict[str, str]):
    def __missing__(self, key: str) -> str:  # a placeholder the instance has no argument for
        return "?"


def sentence(templates: dict[str, str], signature: tuple[str, ...], primitive: str, args: list[str]) -> str:
    template = templates.get(primitive, templates.get("default", FALLBACK))
    values = _Blank()
    for i, obj in enumerate(args, start=1):
        values[f"a{i}"] = obj
        values[f"r{i}"] = signature[i - 1] if i <= len(signature) else "object"
    text = template.format_map(values)
    if primitive not in templates:
        text += f" ({primitive})"
    return text


def relation(e: dict[str, Any]) -> str:
    said = "became" if e["changed"] and e["phase"] == "post" else "was"
    if e["for"] == "next":
        said = "is"
    return f"{e['type']}({e['subject']}, {e['object']}) {said} {e['value']} at event {e['k']} ({e['confidence']:.2f})"


def _join(parts: list[str]) -> str:
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def because(trace: Iterable[dict[str, Any]], decided: str, limit: int = 4) -> str:
    salient = [relation(e) for e in trace if e["for"] == decided][:limit]
    return f", as {_join(salient)}" if salient else ""


def _confidence(p: float | None) -> str:
    return "" if p is None else f", {p:.2f}"


def idle_text(k: int, tau: float, best: dict[str, Any] | None, templates: dict[str, str],
              signatures: dict[str, tuple[str, ...]]) -> str:
    text = f"At event {k} no primitive reaches the feasibility threshold {tau:.2f}"
    if best is None:
        return text + ": no object pair matches any primitive's conditions."
    failed = [f"{c['type']}({c['subject']}, {c['object']}) = {c['value']} at event {c['k']} "
              f"(observed {c['observed']}{_confidence(c['confidence'])})" for c in best["conditions"] if not c["met"]]
    weak = [f"{c['type']}({c['subject']}, {c['object']}) = {c['value']} at event {c['k']} ({c['confidence']:.2f})"
            for c in best["conditions"] if c["met"] and c["confidence"] < tau]
    closest = sentence(templates, signatures.get(best["primitive"], ()), best["primitive"], best["args"])
    text += (f"; the closest, where {closest}, "
             f"scores {best['sigma']:.2f} ({best['short']:.2f} short)")
    if failed:
        return text + f": it lacks {_join(failed[:4])}."
    return text + (f": {_join(weak[:4])} {'is' if len(weak) == 1 else 'are'} too uncertain." if weak else ".")


def decision_text(decision: EventDecision, trace: list[dict[str, Any]], templates: dict[str, str],
                  signatures: dict[str, tuple[str, ...]], idle_current: str | None) -> str:
    cur, nxt = decision.current, decision.next
    if idle_current is not None:
        parts = [idle_current]
    else:
        parts = [f"At event {cur.k} {sentence(templates, signatures.get(cur.primitive, ()), cur.primitive, cur.args)} "
                 f"(score {cur.score:.2f}){because(trace, 'current')}."]
    if nxt.primitive == IDLE:
        parts.append("Nothing is feasible next.")
    else:
        text = sentence(templates, signatures.get(nxt.primitive, ()), nxt.primitive, nxt.args)
        parts.append(f"Next, {text} (score {nxt.score:.2f}){because(trace, 'next')}.")
    return " ".join(p[0].upper() + p[1:] for p in parts)
