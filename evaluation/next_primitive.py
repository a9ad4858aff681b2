"""Experiment 2 of the paper: next-primitive prediction on EPIC-100, Assembly101 and KIT Bimanual.

For every test video and every position t >= 1 the primitive at t is predicted from the
history of primitives up to t - 1 (of the same video); Top-1 / Top-5 accuracy per
dataset and method. The splits are by video (evaluation/sequences.py), every count is
fitted on the train split only.

Methods: the baselines of evaluation/baselines.py (majority class, bigram, trigram with
back-off) and ``esec-lam psi``: what the knowledge base's prior contributes to `next`.
In kb/rules/lookahead.lp step 1 scores

    score = sigma_pre + W * gamma / 1000 * sigma_unit + affordance,   W = prior(u, u', W)

(integer arithmetic, W the permille psi(u' | u)), and best/3 breaks exact ties by the
more specific primitive (conditions/2: |Pre| + |Post|), then by clingo's order of terms.
With sigma and the affordance term constant (every primitive feasible, no scene evidence)
the ranking is therefore by that integer prior term, then specificity, then name; this
module computes it with the knowledge base's own gamma, sigma_unit and condition counts.
Being rounded to permille, psi can tie where the bigram's counts do not: the tie-break
then follows the reasoner, not the data, which is why it may differ from the bigram.

psi is regenerated here from the TRAIN split with kb.priors.Transitions (as
``esec-lam kb priors`` does on all of the data). The committed kb/domains/*/priors.lp
must NOT be used for this: they were learned from all of EPIC-100 train and all of
Assembly101 validation_dev, i.e. from the test videos too, and would leak the test split.

Two numbers per method: "all steps" and "verb boundaries" (only positions where a new
annotated action starts). Several verbs map to more than one primitive (EPIC take ->
grasp, lift; put -> place, release; pour -> tilt, pour; ...), and the step inside such an
expansion is nearly determined by the one before, which inflates "all steps". The
boundary number is the honest one: it asks for the next *action*'s first primitive.

    python -m evaluation.next_primitive [--quick] [--data ../shared/data] [--out results.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import clingo

from evaluation.baselines import Bigram, Majority, Ranker, Trigram
from evaluation.sequences import (
    DEFAULT_DATA,
    SALT,
    TEST_FRACTION,
    DataMissing,
    Split,
    VideoSequence,
    assembly101_split,
    epic_100_split,
    kit_bimanual_split,
    split_key,
)
from kb import KnowledgeBase
from kb.primitives import DOMAIN_PRIMITIVES
from kb.priors import EPIC_100_VERBS, Transitions
from kb.vocabulary import IDLE

__all__ = ["PsiPrior", "Score", "evaluate", "main", "run"]

QUICK_TEST_VIDEOS = 50
TOP = (1, 5)


class PsiPrior:
    """The knowledge base's next-primitive ranking when the previous primitive is the only
    evidence: lookahead.lp's score with sigma (and the affordance term) constant."""

    name = "esec-lam psi"

    def __init__(self, domain: str):
        self.domain = domain
        self.primitives = DOMAIN_PRIMITIVES[domain]
        library = KnowledgeBase.load(domain).library
        self.gamma = int(library.constants["gamma"])
        self.sigma_unit = int(library.constants["sigma_unit"])
        # conditions(P, N) of decide.lp: the conditions of both phases
        self.specificity = {p: len(library.pre.get(p, ())) + len(library.post.get(p, ())) for p in self.primitives}
        self._rows: dict[str, list[str]] = {}

    def fit(self, train: Iterable[Sequence[str]]) -> PsiPrior:
        self.transitions = Transitions.count((list(s) for s in train), self.primitives)
        self.permille = self.transitions.permille()  # the prior/3 facts `esec-lam kb priors` would write
        self._rows = {}
        return self

    def prior_term(self, before: str, after: str) -> int:
        """The prior's part of step 1's score, in lookahead.lp's integer arithmetic."""
        return self.permille[(before, after)] * self.gamma // 1000 * self.sigma_unit

    def rank(self, history: Sequence[str]) -> list[str]:
        u = history[-1] if history else IDLE  # previous(i, idle) where nothing was done
        if u not in self._rows:
            self._rows[u] = sorted(self.primitives, key=lambda p: (
                -self.prior_term(u, p), -self.specificity[p], clingo.Function(p)))
        return list(self._rows[u])


@dataclass
class Score:
    """Hits at each k of TOP over n positions."""

    n: int = 0
    hits: dict[int, int] = field(default_factory=lambda: dict.fromkeys(TOP, 0))

    def add(self, ranking: list[str], truth: str) -> None:
        self.n += 1
        for k in TOP:
            self.hits[k] += truth in ranking[:k]

    def as_dict(self) -> dict[str, float | int]:
        return {"n": self.n, **{f"top{k}": self.hits[k] / self.n if self.n else float("nan") for k in TOP}}


def evaluate(ranker: Ranker, test: Iterable[VideoSequence]) -> dict[str, dict[str, float | int]]:
    """Top-k over all positions t >= 1, over verb boundaries only, and within verbs only."""
    scores = {"all": Score(), "boundaries": Score(), "within_verb": Score()}
    for seq in test:
        for t in range(1, len(seq.primitives)):
            ranking = ranker.rank(seq.primitives[:t])
            truth = seq.primitives[t]
            scores["all"].add(ranking, truth)
            scores["boundaries" if seq.starts[t] else "within_verb"].add(ranking, truth)
    return {part: s.as_dict() for part, s in scores.items()}


def _methods(domain: str) -> list[Ranker]:
    primitives = DOMAIN_PRIMITIVES[domain]
    return [Majority(primitives), Bigram(primitives), Trigram(primitives), PsiPrior(domain)]


def _actions(split: Split) -> dict[str, int]:
    """How the annotated actions of the whole dataset expand: dropped (verb maps to no
    primitive), one primitive, or several."""
    dropped = single = multi = 0
    for seq in split.train + split.test:
        firsts = [t for t, s in enumerate(seq.starts) if s]
        ends = [*firsts[1:], len(seq.starts)]
        lengths = [b - a for a, b in zip(firsts, ends)]
        single += sum(n == 1 for n in lengths)
        multi += sum(n > 1 for n in lengths)
        dropped += seq.actions - len(firsts)
    return {"dropped": dropped, "one_primitive": single, "several_primitives": multi}


def run(data: Path = DEFAULT_DATA, quick: bool = False,
        loaders: Iterable[Callable[[Path], Split]] = (epic_100_split, assembly101_split, kit_bimanual_split)) -> dict:
    """The experiment as a JSON-ready dict (raises kb.priors.DataMissing without the data)."""
    began = time.perf_counter()
    out: dict = {
        "experiment": "next-primitive prediction (paper, experiment 2)",
        "split": {"by": "video", "test_fraction": TEST_FRACTION, "salt": SALT,
                  "rule": "videos sorted by sha256(salt:video_id); the first round(fraction * n) are test"},
        "quick": quick,
        "datasets": {},
    }
    for load in loaders:
        t0 = time.perf_counter()
        split = load(data)
        test = split.test
        if quick:  # a fixed sample: the test videos first in the split's hash order
            test = tuple(sorted(test, key=lambda s: split_key(s.video))[:QUICK_TEST_VIDEOS])
        results = {}
        for method in _methods(split.domain):
            method.fit([s.primitives for s in split.train])
            results[method.name] = evaluate(method, test)
        out["datasets"][split.dataset] = {
            "domain": split.domain,
            "sizes": split.sizes(),
            "actions": _actions(split),
            "evaluated_test_videos": len(test),
            "methods": results,
            "seconds": round(time.perf_counter() - t0, 3),
        }
    out["mapping"] = {"epic_100_verbs": len(EPIC_100_VERBS),
                      "epic_100_verbs_by_steps": {str(n): sum(len(v) == n for v in EPIC_100_VERBS.values())
                                                  for n in sorted({len(v) for v in EPIC_100_VERBS.values()})},
                      "epic_100_multi_step_verbs": sorted(k for k, v in EPIC_100_VERBS.items() if len(v) > 1)}
    out["seconds"] = round(time.perf_counter() - began, 3)
    return out


def table(result: dict) -> str:
    """The paper's layout: dataset x method, Top-1 / Top-5, for all steps and verb boundaries."""
    head = "| Dataset | Method | Top-1 | Top-5 | Top-1 (boundaries) | Top-5 (boundaries) |"
    lines = [head, "|" + "|".join("---" for _ in range(head.count("|") - 1)) + "|"]
    for name, ds in result["datasets"].items():
        for method, r in ds["methods"].items():
            a, b = r["all"], r["boundaries"]
            lines.append(f"| {name} | {method} | {100 * a['top1']:.1f} | {100 * a['top5']:.1f} "
                         f"| {100 * b['top1']:.1f} | {100 * b['top5']:.1f} |")
    notes = []
    for name, ds in result["datasets"].items():
        r = next(iter(ds["methods"].values()))
        notes.append(f"{name}: {ds['evaluated_test_videos']} test videos, {r['all']['n']} positions, "
                     f"{r['boundaries']['n']} at verb boundaries")
    return "\n".join(lines + [""] + notes)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m evaluation.next_primitive", description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"only the first {QUICK_TEST_VIDEOS} test videos")
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the shared data folder")
    parser.add_argument("--out", type=Path, help="write the results as JSON here")
    args = parser.parse_args(argv)
    try:
        result = run(args.data, quick=args.quick)
    except DataMissing as e:  # a clear message, not a traceback: the data is not in the repository
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(table(result))
    print(f"({result['seconds']:.2f} s)")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
