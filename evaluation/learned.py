"""Helpers to decide labelled chains with the hand-written, the shipped and a freshly learned library.

    kb = learned_on(chains)                 # kb.learn's learn() + write_checked, on top of the domain
    decided = decide(kb, chain)             # current, ranked (Top-5) and next at every event

`esec-lam eval learned` and `eval all` measure the learned library through evaluation.simulated
(the rows of the report; evaluation.libraries learns it); these are the pieces
benchmarks/learned_library.py decides its cached episodes with.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from evaluation.labelled import SHIPPED_LIBRARY
from evaluation.libraries import learn_library
from evaluation.scoring import top1
from kb import KnowledgeBase, Options, Reasoner, parse_chain
from kb.knowledge import domain_files
from kb.reasoner import MAX_TOP_K
from kb.scoring import DEFAULT_SCORING

DOMAIN = "tabletop"


def hand_written() -> KnowledgeBase:
    return KnowledgeBase.from_files(DOMAIN, domain_files(DOMAIN))


def shipped() -> KnowledgeBase:
    return KnowledgeBase.from_files(DOMAIN, [*domain_files(DOMAIN), SHIPPED_LIBRARY])


def learned_on(chains: list[dict[str, Any]]) -> KnowledgeBase:
    """A library learned from ``chains`` (labelled esec/1 documents), on top of the hand-written one."""
    out, _ = learn_library(chains, Path(tempfile.mkdtemp(prefix="esec-learned-")) / "learned.lp")
    return KnowledgeBase.from_files(DOMAIN, [*domain_files(DOMAIN), Path(out)])


def decide(kb: KnowledgeBase, chain: dict[str, Any], scoring: str = DEFAULT_SCORING) -> dict[str, Any]:
    reasoner, parsed = Reasoner(kb), parse_chain(chain)
    options = Options(horizon=1, top_k=MAX_TOP_K, time_limit=60.0, scoring=scoring)
    decisions = [reasoner.decide_event(parsed, k, options) for k in range(len(parsed.events))]
    return {"current": [d.current.primitive for d in decisions],
            # distinct primitives in rank order, current first (an instance per binding would repeat one)
            "ranked": [list(dict.fromkeys([d.current.primitive, *(a.primitive for a in d.alternatives)]))
                       for d in decisions],
            "next": [d.next.primitive for d in decisions],
            # next's candidates in the look-ahead's order, next first (distinct primitives, as for current)
            "next_ranked": [list(dict.fromkeys([d.next.primitive, *(a.primitive for a in d.next_alternatives or ())]))
                            for d in decisions]}


def _scores(results: list[dict[str, Any]]) -> dict[str, Any]:
    cur, nxt = top1(results), top1(results, "next")
    hits5 = sum(label in r["ranked"][k][:5] for r in results for k, label in enumerate(r["labels"]) if k > 0)
    idle = sum(c == "idle" for r in results for c in r["current"][1:])
    return {"top1": cur["top1"], "top5": hits5 / cur["n"] if cur["n"] else 0.0, "n": cur["n"],
            "next_top1": nxt["top1"], "next_top5": nxt.get("top5"), "next_n": nxt["n"],
            "idle_share": idle / cur["n"] if cur["n"] else 0.0}
