"""Scoring of the Meta-World experiments (evaluation/simulated.py), on hand-made results."""

from __future__ import annotations

import pytest

from evaluation.labelled import TRAIN_SEEDS, VALIDATION_SEEDS
from evaluation.simulated import Protocol, _next_baselines, top1

RESULTS = [
    {"labels": ["approach", "approach", "grasp", "lift"], "current": ["idle", "approach", "grasp", "move"],
     "next": ["approach", "grasp", "lift", "move"]},
    {"labels": ["approach", "grasp"], "current": ["idle", "idle"], "next": ["grasp", "lift"]},
]


def test_recognition_leaves_out_event_zero_and_counts_a_confusion_matrix():
    r = top1(RESULTS)
    assert (r["top1"], r["n"]) == (pytest.approx(2 / 4), 4)
    labels, counts = r["confusion"]["labels"], r["confusion"]["counts"]
    assert counts[labels.index("lift")][labels.index("move")] == 1
    assert counts[labels.index("grasp")][labels.index("idle")] == 1


def test_next_is_scored_against_the_next_different_phase():
    # first episode: k=1 (approach) -> grasp, guessed grasp; k=2 (grasp) -> lift, guessed lift; k=3 has
    # no later phase; the second episode's k=1 (grasp) has none either
    r = top1(RESULTS, "next")
    assert (r["top1"], r["n"]) == (1.0, 2)
    runs = [{"labels": ["approach", "approach", "approach", "grasp"], "next": ["x", "approach", "grasp", "y"]}]
    r = top1(runs, "next")  # both approach events target grasp
    assert (r["top1"], r["n"]) == (0.5, 2)


def test_count_baselines_are_fitted_on_train_and_ranked():
    out = _next_baselines(RESULTS[:1], RESULTS[:1], ["approach", "grasp", "lift", "move", "idle"])
    assert out["bigram"]["top1"] == 1.0 and out["bigram"]["n"] == 2  # runs collapsed: approach -> grasp
    assert 0 <= out["majority"]["top1"] <= out["majority"]["top5"] == 1.0


def test_protocols():
    full, quick = Protocol.full(), Protocol.quick()
    assert len(full.tasks) >= 10 and len(full.test_seeds) == 5
    assert not set(full.train_seeds) & set(full.test_seeds) and not set(quick.train_seeds) & set(quick.test_seeds)
    assert full.train_seeds == TRAIN_SEEDS and not set(VALIDATION_SEEDS) & {*full.train_seeds, *full.test_seeds}
    assert quick.label == "quick" and len(quick.tasks) < len(full.tasks)


def test_top5_counts_the_label_among_the_ranked_primitives():
    ranked = [{"labels": ["approach", "grasp", "lift"], "current": ["idle", "approach", "move"],
               "ranked": [["idle"], ["approach", "grasp"], ["move", "place", "lift"]], "next": ["x", "y", "z"]}]
    r = top1(ranked)
    assert (r["top1"], r["top5"]) == (0.0, 1.0)  # grasp 2nd at k=1, lift 3rd at k=2
    assert "top5" not in top1(RESULTS)  # results without a ranking have no Top-5


def test_next_top5_counts_the_next_phase_among_the_ranked_next_primitives():
    ranked = [{"labels": ["approach", "approach", "grasp", "lift"], "current": ["idle"] * 4,
               "next": ["x", "lift", "move", "x"],
               "next_ranked": [["x"], ["lift", "grasp"], ["move", "place"], ["x"]]}]
    r = top1(ranked, "next")  # targets: k=1 grasp (2nd of its list), k=2 lift (not in it)
    assert (r["top1"], r["top5"], r["n"]) == (0.0, 0.5, 2)
    assert "top5" not in top1(RESULTS, "next")


def test_the_quick_protocol_learns_and_tests_another_camera_on_few_episodes():
    quick, full = Protocol.quick(), Protocol.full()
    assert quick.learned and quick.camera and quick.camera != "front" and len(quick.camera_tasks) == 1
    assert not quick.time_learning and full.time_learning and full.camera_tasks is None
    assert "generalisation" in full.experiments and full.held_out is None and len(quick.held_out) == 1


def test_the_hand_written_rows_are_the_written_rules_even_for_a_gripper():
    """Meta-World's gripper is a `gripper`, for which the installed tabletop domain decides with its
    shipped learned library; the evaluation's hand-written rows must not (they would equal the learned)."""
    from evaluation.simulated import _reasoner
    from kb import KnowledgeBase
    from kb.knowledge import domain_files

    written = _reasoner()
    assert not written.kb.learned_libraries and KnowledgeBase.load("tabletop").learned_libraries
    assert written.kb.files == tuple(domain_files("tabletop"))
