"""Issue 13's aims and the learned library's plan (evaluation/learned_report.py, evaluation/libraries.py)."""

from __future__ import annotations

import pytest

from evaluation.classical import ClassicalESEC
from evaluation.learned_report import aims, aims_section
from evaluation.libraries import RGBD_LIBRARY, chains_for, learning_jobs, plan
from evaluation.scoring import curve
from kb.testing.scenes import pick_and_place


def _results(truth: float, masks: float, classical_masks: float, next_truth: float, bigram: float,
             clean: float, high: float, classical_clean: float, classical_high: float) -> dict:
    return {"recognition": {"truth": {"esec-lam learned": {"top1": truth}, "classical eSEC": {"top1": 0.8}},
                            "masks": {"esec-lam learned": {"top1": masks},
                                      "classical eSEC": {"top1": classical_masks}}},
            "next": {"truth": {"esec-lam learned": {"top1": next_truth}, "bigram": {"top1": bigram},
                               "classical eSEC": {"top1": 0.5}}},
            "robustness": {"clean": {"esec-lam learned": clean, "classical eSEC": classical_clean},
                           "high": {"esec-lam learned": high, "classical eSEC": classical_high}},
            "learning": {"scenario_table": {"tabletop": {"hand-written": 64, "learned": 60, "cases": 64}},
                         "timing": {"chains": 10, "seconds": 12.5, "load": 1.0, "tasks": ["push"]}}}


def test_each_aim_is_met_or_missed_by_how_much():
    text = "\n".join(aims(_results(0.96, 0.80, 0.78, 0.70, 0.75, 0.9, 0.7, 0.9, 0.5)))
    assert "truth path >= 95.0 %: 96.0 %, met." in text
    assert "masks path >= 85.0 %: 80.0 %, missed by 5.0 points" in text
    assert "+2.0 points, missed by 3.0 points" in text                 # 5 points above classical eSEC
    assert "70.0 %, missed by 10.0 points; above every baseline (best: bigram 75.0 %): -5.0 points, missed" in text
    assert "learned 20.0 points, classical eSEC 40.0 (allowed 20.0): met." in text
    assert "learned 60 / 64, hand-written 64 / 64: missed by 4 cases." in text
    assert "under 60 s: 12.5 s at load 1.0: met." in text


def test_a_robustness_loss_over_half_the_classical_one_misses():
    text = "\n".join(aims(_results(0.9, 0.9, 0.8, 0.9, 0.5, 0.9, 0.5, 0.9, 0.5)))
    assert "learned 40.0 points, classical eSEC 40.0 (allowed 20.0): missed by 20.0 points." in text
    assert "masks path >= 85.0 %: 90.0 %, met; at least 5 points above classical eSEC (80.0 %): +10.0 points, met." \
        in text
    assert "above every baseline (best: classical eSEC 50.0 %): +40.0 points, met." in text


def test_aims_not_measured_say_so():
    assert aims_section({}) == []  # no learned library in the run: no section
    text = "\n".join(aims({"learning": {"libraries": {}}}))
    assert text.count("not measured") >= 4 and "not timed" in text


def test_the_plan_holds_every_task_out_once_and_grows_the_seeds(tmp_path):
    libs = plan(("push", "reach", "sweep"), (0, 1), tmp_path, generalisation=True)
    assert libs["learned"]["episodes"] == [(t, s) for t in ("push", "reach", "sweep") for s in (0, 1)]
    assert libs["loto reach"]["episodes"] == [("push", 0), ("push", 1), ("sweep", 0), ("sweep", 1)]
    assert libs["seeds 1"]["episodes"] == [("push", 0), ("reach", 0), ("sweep", 0)]
    assert set(libs) == {"learned", "loto push", "loto reach", "loto sweep", "seeds 1"}
    assert set(plan(("push",), (0,), tmp_path, generalisation=False)) == {"learned"}


@pytest.mark.parametrize(("seeds", "sizes"), [(1, []), (2, [1]), (5, [1, 2]), (8, [1, 2, 5]), (10, [1, 2, 5])])
def test_the_learning_curve_is_1_2_5_and_all_the_train_seeds(tmp_path, seeds, sizes):
    train = tuple(range(seeds))
    assert curve(train) == sizes
    libs = plan(("push", "reach"), train, tmp_path, generalisation=True)
    assert sorted(n for n in libs if n.startswith("seeds")) == [f"seeds {n}" for n in sizes]
    for n in sizes:
        assert {s for _, s in libs[f"seeds {n}"]["episodes"]} == set(train[:n])


def test_the_rgbd_path_gets_a_library_of_its_own_sensor(tmp_path):
    libs = plan(("push",), (0, 1), tmp_path, generalisation=False, rgbd=True)
    assert set(libs) == {"learned", RGBD_LIBRARY}
    assert libs["learned"]["paths"] == ["truth", "masks"] and libs[RGBD_LIBRARY]["paths"] == ["truth", "rgbd"]
    assert sorted({p for _, _, p, _, _ in learning_jobs(("push",), (0,), rgbd=True)}) == ["masks", "rgbd", "truth"]
    docs = [{"task": "push", "seed": 0, "path": p, "camera": "front", "noise": "clean", "chain": p}
            for p in ("truth", "masks", "rgbd")]
    assert chains_for(docs, [("push", 0)], libs[RGBD_LIBRARY]["paths"]) == ["truth", "rgbd"]
    assert chains_for(docs, [("push", 0)]) == ["truth", "masks"]


def test_the_classical_ranking_starts_with_its_recognition():
    chain = pick_and_place(4)
    labels = ["approach", "approach", "grasp", "lift", "move", "place", "release"][: len(chain["events"])]
    model = ClassicalESEC().fit([(chain, labels)])
    ranked = model.ranked(chain)
    assert ranked[0] == [] and [r[0] for r in ranked[1:]] == model.recognise(chain)[1:]
    assert all(len(set(r)) == len(r) <= 5 for r in ranked)
    with pytest.raises(ValueError, match="no templates"):
        ClassicalESEC().ranked(chain)
