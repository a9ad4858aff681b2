"""Experiment 2 (next-primitive prediction): the split, the baselines, the psi ranking, a quick run."""

from __future__ import annotations

import random
import re

import clingo
import pytest

from evaluation.baselines import Bigram, Majority, Trigram
from evaluation.next_primitive import PsiPrior, evaluate, run
from evaluation.sequences import (
    DataMissing,
    VideoSequence,
    assembly101_split,
    epic_100_split,
    kit_bimanual_split,
    split_videos,
)
from kb.knowledge import DEFAULT_ROOT
from kb.primitives import DOMAIN_PRIMITIVES
from tests.conftest import SHARED_DATA

KITCHEN = DOMAIN_PRIMITIVES["kitchen"]


def _real(load):
    try:
        return load(SHARED_DATA)
    except DataMissing as e:
        pytest.skip(str(e))


# ---- the split -----------------------------------------------------------------------------------


def test_split_is_disjoint_exact_and_independent_of_order():
    videos = [f"P{i:02d}_{j:02d}" for i in range(20) for j in range(7)]
    train, test = split_videos(videos)
    assert not set(train) & set(test) and set(train) | set(test) == set(videos)
    assert len(test) == round(0.2 * len(videos))
    shuffled = videos[:]
    random.Random(1).shuffle(shuffled)
    assert split_videos(shuffled) == (train, test)


def test_split_is_pinned():
    """A change of the salt or the hash moves videos between train and test: it must be deliberate."""
    assert split_videos([f"v{i:02d}" for i in range(10)])[1] == ["v02", "v04"]


@pytest.mark.parametrize(("load", "sizes"), [(epic_100_split, (396, 99)), (assembly101_split, (25, 6)),
                                             (kit_bimanual_split, (864, 216))])
def test_real_splits_are_by_video_and_stable(load, sizes):
    split = _real(load)
    train, test = {s.video for s in split.train}, {s.video for s in split.test}
    assert not train & test and (len(train), len(test)) == sizes
    assert [s.video for s in _real(load).test] == [s.video for s in split.test]
    for seq in split.train + split.test:
        assert len(seq.primitives) == len(seq.starts) and (not seq.starts or seq.starts[0])


def test_kit_bimanual_keeps_both_hands_of_a_take_on_one_side():
    split = _real(kit_bimanual_split)
    take = lambda s: s.video.rsplit("/", 1)[0]  # noqa: E731
    train, test = {take(s) for s in split.train}, {take(s) for s in split.test}
    assert not train & test and len(test) == round(0.2 * 540)
    assert all("idle" not in s.primitives for s in split.train + split.test)


# ---- the baselines, on a hand-made train set -------------------------------------------------------

# grasp -> lift (3), lift -> place (2), lift -> pour (1), place -> release (2), release -> grasp (1),
# pour -> place (1); next-primitive counts: lift 3, place 3, release 2, grasp 1, pour 1
TRAIN = [
    ["grasp", "lift", "place", "release", "grasp", "lift", "pour", "place"],
    ["grasp", "lift", "place", "release"],
]


@pytest.mark.parametrize(("history", "expected"), [
    (["grasp"], ["lift", "place", "release", "grasp", "pour"]),
    (["lift"], ["place", "pour", "lift", "release", "grasp"]),     # 2 vs 1, then by global frequency
    (["place"], ["release", "lift", "place", "grasp", "pour"]),
    (["pour"], ["place", "lift", "release", "grasp", "pour"]),
    (["cut"], ["lift", "place", "release", "grasp", "pour"]),      # unseen: the majority ranking
    (["release", "grasp"], ["lift", "place", "release", "grasp", "pour"]),  # only the last one counts
])
def test_bigram_ranks_by_pair_counts_then_global_frequency(history, expected):
    ranking = Bigram(KITCHEN).fit(TRAIN).rank(history)
    assert ranking[:5] == expected and sorted(ranking) == sorted(KITCHEN)


def test_bigram_probabilities_are_add_one_smoothed():
    model = Bigram(KITCHEN).fit(TRAIN)
    assert model.probability("lift", "place") == pytest.approx((2 + 1) / (3 + 16))
    assert model.probability("cut", "cut") == pytest.approx(1 / 16)


def test_majority_and_trigram():
    assert Majority(KITCHEN).fit(TRAIN).rank(["grasp"])[:3] == ["lift", "place", "release"]
    trigram = Trigram(KITCHEN).fit(TRAIN)
    assert trigram.rank(["grasp", "lift"])[:2] == ["place", "pour"]  # (grasp, lift): place 2, pour 1
    assert trigram.rank(["cut", "lift"])[:2] == ["place", "pour"]  # unseen context: the bigram
    assert trigram.rank(["lift", "pour"])[0] == "place"


def test_evaluate_counts_boundaries_apart():
    seq = VideoSequence("v", ("grasp", "lift", "place", "release"), (True, False, True, False), 2)
    scores = evaluate(Bigram(KITCHEN).fit(TRAIN), [seq])
    assert scores["all"]["n"] == 3 and scores["boundaries"]["n"] == 1 and scores["within_verb"]["n"] == 2
    assert scores["all"]["top1"] == 1.0


# ---- psi: the reasoner's own tie-breaking -------------------------------------------------------------

_ARGMAX = re.compile(r"^top\(T, R\) :-.*?^best\(T, P, Args\) :-.*?\.\n", re.S | re.M)


def _clingo_ranking(psi: PsiPrior, before: str) -> list[str]:
    """Rank by solving decide.lp's own argmax rules (top/best) over the prior term
    alone, removing the winner each time."""
    rules = _ARGMAX.search((DEFAULT_ROOT / "rules" / "decide.lp").read_text()).group(0)
    left, ranking = list(psi.primitives), []
    while left:
        facts = "".join(f"score(1, {p}, a, {psi.prior_term(before, p)}). conditions({p}, {psi.specificity[p]}). "
                        for p in left)
        ctl = clingo.Control(["--warn=none"])
        ctl.add("base", [], facts + rules)
        ctl.ground([("base", [])])
        with ctl.solve(yield_=True) as handle:
            model = next(iter(handle))
            (best,) = [str(s.arguments[1]) for s in model.symbols(atoms=True) if s.match("best", 3)]
        ranking.append(best)
        left.remove(best)
    return ranking


@pytest.mark.parametrize("before", ["grasp", "lift", "cut", "idle"])
def test_psi_ranks_as_the_reasoner_breaks_ties(before):
    # many exact ties: unseen pairs share one smoothed permille and are decided by specificity, then name
    psi = PsiPrior("kitchen").fit(TRAIN)
    assert psi.rank([before] if before != "idle" else []) == _clingo_ranking(psi, before)


# ---- the quick run on the real data ------------------------------------------------------------------


def test_quick_run_on_the_real_data():
    try:
        result = run(SHARED_DATA, quick=True)
    except DataMissing as e:
        pytest.skip(str(e))
    assert set(result["datasets"]) == {"EPIC-100", "Assembly101", "KIT Bimanual"}
    for ds in result["datasets"].values():
        methods = ds["methods"]
        for scores in methods.values():
            for part in ("all", "boundaries"):
                s = scores[part]
                assert s["n"] > 0 and 0 <= s["top1"] <= s["top5"] <= 1
        for part in ("all", "boundaries"):
            assert methods["bigram"][part]["top1"] > methods["majority"][part]["top1"]
            assert methods["bigram"][part]["top5"] > methods["majority"][part]["top5"]
