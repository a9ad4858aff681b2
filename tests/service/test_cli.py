"""The command line: infer, kb check, kb facts (and the expert's plain clingo run)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from kb.knowledge import DEFAULT_ROOT
from service.cli import main
from tests.conftest import REPO
from tests.kb.scenarios import SCENES, chain


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_infer_bundled_example(capsys):
    code, out, _ = run(capsys, "infer")
    assert code == 0
    assert "current  (k=6): retreat(hand, cup)" in out
    assert "segments" in out and "[1..1] grasp(hand, cup)" in out
    assert "explanation      : At event 6 the manipulator hand withdraws from cup" in out
    assert "proof of current : " in out


def test_infer_json_is_the_response_only(capsys, tmp_path):
    path = tmp_path / "grasp.json"
    path.write_text(json.dumps(chain(SCENES[1])))
    code, out, _ = run(capsys, "infer", str(path), "--json", "--horizon", "2")
    assert code == 0
    response = json.loads(out)
    assert response["current"]["primitive"] == "grasp" and len(response["rollout"]) == 2
    assert {"current", "next", "alternatives", "rollout", "segments", "per_event", "explanation"} <= set(response)
    assert response["explanation"]["proof"]["atom"] == "current(grasp,(hand,cup))"
    code, out, _ = run(capsys, "infer", str(path), "--json", "--no-explain")
    assert "explanation" not in json.loads(out)


@pytest.mark.parametrize(("content", "message"), [
    ("{", "is not JSON"),
    ('{"format": "esec/1", "objects": [], "events": []}', "error: objects: List should have at least 1 item"),
    ('{"format": "detections/1", "frames": []}', "error: width: Field required"),
    ('{"format": "detections/1", "width": 64, "height": 48, "frames": []}', "error: frames: no frames to perceive"),
])
def test_infer_bad_input_exits_2_naming_the_problem(capsys, tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    code, out, err = run(capsys, "infer", str(path))
    assert code == 2 and out == "" and message in err


def test_infer_unknown_domain(capsys):
    code, _, err = run(capsys, "infer", "--domain", "space")
    assert code == 1 and "unknown domain 'space'" in err


def test_kb_check_passes_on_the_shipped_rules(capsys):
    code, out, _ = run(capsys, "kb", "check")
    assert code == 0
    assert "kitchen:" in out and "0 errors" in out


def test_kb_check_reports_file_line_column(capsys, tmp_path):
    (tmp_path / "broken.lp").write_text("ok.\npre(grasp, contact 1, 2, n).\n")
    code, _, err = run(capsys, "kb", "check", str(tmp_path))
    assert code == 1
    assert f"{tmp_path / 'broken.lp'}:2:" in err and "syntax error" in err


def test_kb_facts_then_plain_clingo(capsys, tmp_path):
    """The expert's path: facts written by the CLI, solved by python -m clingo without glue."""
    path = tmp_path / "grasp.json"
    path.write_text(json.dumps(chain(SCENES[1])))
    code, facts, _ = run(capsys, "kb", "facts", str(path))
    assert code == 0 and "rel(0, contact, hand, cup, t, 920)." in facts
    files = sorted(str(p) for p in (DEFAULT_ROOT / "rules").glob("*.lp")) + \
        sorted(str(p) for p in (DEFAULT_ROOT / "domains" / "kitchen").glob("*.lp"))
    out = subprocess.run([sys.executable, "-m", "clingo", *files, "-", "-V0"], input=facts,
                         capture_output=True, text=True, timeout=60).stdout
    assert "current(grasp,(hand,cup))" in out


def test_kb_facts_rejects_a_missing_event(capsys, tmp_path):
    path = tmp_path / "grasp.json"
    path.write_text(json.dumps(chain(SCENES[1])))
    code, _, err = run(capsys, "kb", "facts", str(path), "--event", "5")
    assert code == 2 and "--event: k=5 is not an event" in err


def test_console_script_entry_point():
    out = subprocess.run([sys.executable, "-m", "service.cli", "infer", "--json", "--horizon", "1"],
                         capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["current"]["primitive"] == "retreat"


def test_kb_check_applies_the_library_limits_to_an_overlay_folder(capsys, tmp_path):
    (tmp_path / "float.lp").write_text("signature(float, manipulator, patient, patient).\n"
                                       "pre(float, contact, 1, 2, t).\n")
    code, _, err = run(capsys, "kb", "check", str(tmp_path))
    assert code == 1 and "primitive float: its conditions must relate at least two pairs" in err
