"""`esec-lam eval`: the report of the paper's experiments (evaluation/report.py), through the CLI."""

from __future__ import annotations

import json

import pytest

from evaluation.report import EXPERIMENTS, markdown, run
from service.cli import main


def test_eval_all_quick_writes_the_report(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["eval", "all", "--quick", "--out", str(out), "--workers", "2"]) == 0
    text = (out / "report.md").read_text()
    assert capsys.readouterr().out.strip() == text.strip()
    results = json.loads((out / "results.json").read_text())
    assert results["quick"] is True
    # each part ran or says why not: the data sets are not in the repository, Meta-World is an extra
    if "sequences" in results:
        assert "## Experiment 2: next-primitive prediction" in text and "EPIC-100" in text
    else:
        assert "Skipped: EPIC-100 / Assembly101" in text
    if "metaworld" in results:
        for section in ("Experiment 0", "Experiment 1", "Experiment 3", "Experiment 4", "Experiment 5"):
            assert f"## {section}" in text
        assert (out / "robustness.png").stat().st_size > 1000
        assert "Aim, recognition on the ground-truth-mask path" in text
        _the_learned_rows_are_there(results["metaworld"], text)
    else:
        assert "Skipped: Meta-World" in text and "pip install metaworld" in text


def _the_learned_rows_are_there(m: dict, text: str) -> None:
    """The learned library's rows (issue 13) of the quick run, side by side with the hand-written."""
    p = m["protocol"]
    libs = m["learning"]["libraries"]
    # learned by this run from the protocol's train seeds (every task), one library per held-out task
    assert libs["learned"]["episodes"] == [[t, s] for t in p["tasks"] for s in p["train_seeds"]]  # (JSON lists)
    held_out = m["generalisation"]["leave-one-task-out"]["held out"]
    assert held_out and {f"loto {t}" for t in held_out} <= set(libs) and set(held_out) <= set(p["tasks"])
    for path, rows in m["recognition"].items():
        for name in ("esec-lam", "esec-lam learned", "classical eSEC"):
            assert rows[name]["n"] == rows["esec-lam"]["n"] == p["test_events"][path]  # the same test events
            assert 0 <= rows[name]["top1"] <= rows[name]["top5"] <= 1
    methods = {"esec-lam", "esec-lam learned", "majority", "bigram", "trigram", "classical eSEC"}
    assert methods <= set(m["next"]["truth"])
    assert all("esec-lam learned" in level for level in m["robustness"].values())
    assert set(m["ablation learned"]) == set(m["ablation"])
    g = m["generalisation"]
    held = g["leave-one-task-out"]["truth"]
    n = held["learned on the other tasks"]["n"]
    assert 0 < n == held["learned on every task"]["n"] == held["hand-written"]["n"]  # the same held-out chains
    assert list(g["learning curve"]["truth"]) == [str(n) for n in range(1, len(p["train_seeds"]) + 1)]
    assert g["camera"]["camera"] == "corner" and g["camera"]["masks"]["events"] > 0
    table = m["learning"]["scenario_table"]
    assert "skipped" in table or table["tabletop"]["hand-written"] == table["tabletop"]["cases"] == 16  # clean
    for section in ("| esec-lam learned |", "## Generalisation of the learned library", "Leave-one-task-out",
                    "**Another camera**", "## Aims of issue 13", "Meta-World recognition, truth path >= 95.0 %",
                    "KB scenario table", "The same switches with the learned library added"):
        assert section in text, section


def test_eval_learned_checks_its_seeds_first(capsys):
    # `eval learned` goes through the report's run: a test seed that is a train seed is refused before anything runs
    assert main(["eval", "learned", "--quick", "--test-seeds", "0"]) == 1
    assert "test seeds [0] are train seeds [0]" in capsys.readouterr().err


def test_a_missing_data_folder_is_reported_not_raised(tmp_path):
    results = run(tmp_path / "out", data=tmp_path / "nowhere", quick=True, experiments=("next",))
    assert "EPIC-100 / Assembly101" in results["skipped"]
    assert "Skipped: EPIC-100 / Assembly101" in (tmp_path / "out" / "report.md").read_text()


def test_workers_must_be_positive(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "next", "--workers", "0"])
    assert "must be at least 1" in capsys.readouterr().err


def test_unknown_experiment():
    with pytest.raises(ValueError, match="unknown experiment juggling"):
        run(None, experiments=("juggling",))


def test_the_report_puts_the_papers_numbers_beside_ours():
    results = {"quick": False, "python": "3.11", "seconds": 1.0, "skipped": {}, "metaworld": {
        "protocol": {"tasks": ["push"], "train_seeds": [0], "test_seeds": [1], "episodes": 2, "frames": 100,
                     "test_events": {"masks": 4}, "noise_seeds": "the episode's seed"},
        "robustness": {"clean": {"esec-lam": 0.5, "classical eSEC": 0.6},
                       "high": {"esec-lam": 0.4, "classical eSEC": 0.2}},
        "ablation": {"masks": {"full": 0.5, "w/o roles": 0.25}}}}
    text = markdown(results, {})
    assert "| esec-lam hand-written | 50.0 | 40.0 |" in text and "| classical eSEC | 60.0 | 20.0 |" in text
    assert "esec-lam hand-written 10.0 points, classical eSEC 40.0 points" in text and "classical loss: met" in text
    assert "| w/o roles | 25.0 | (39.8, 40.6) |" in text
    assert "Generated by `esec-lam eval all`" in text  # results without the run's choices: a full run


def test_the_report_names_the_run_that_wrote_it():
    base = {"quick": True, "python": "3.11", "seconds": 1.0, "skipped": {}}
    narrow = markdown({**base, "experiments": ["recognition", "next"], "sequences_run": False}, {})
    assert "Generated by `esec-lam eval` (experiments: recognition, next; no annotation sequences)" in narrow
    full = markdown({**base, "experiments": list(EXPERIMENTS), "sequences_run": True}, {})
    assert "Generated by `esec-lam eval all`" in full
