"""The command line: infer, kb check, kb facts (and the expert's plain clingo run)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from kb.knowledge import DEFAULT_ROOT
from service.cli import main
from tests.conftest import REPO, copy_kb
from tests.kb.scenarios import SCENES, as_gripper, chain


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_infer_bundled_example_clip(capsys):
    """The README's main job: the bundled clip through MediaPipe hands and the colour profile."""
    pytest.importorskip("mediapipe")
    from perception.detectors.hand_model import default_bundle_path
    if not default_bundle_path().is_file():
        pytest.skip("the hand landmarker bundle is not built")
    code, out, _ = run(capsys, "infer")
    assert code == 0 and "(bundled example pick_and_place.mp4)" in out
    for part in ("approach(hand_1, cup_1)", "grasp(hand_1, cup_1)", "lift(hand_1, cup_1, table_1)",
                 "place(hand_1, cup_1, table_1)", "release(hand_1, cup_1)", "retreat(hand_1, cup_1)"):
        assert part in out.split("segments")[1]
    assert "explanation      : " in out


def test_infer_bundled_example_chain(capsys):
    code, out, _ = run(capsys, "infer", str(DEFAULT_ROOT / "examples" / "pick_and_place.json"))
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


def test_kb_check_checks_the_learned_libraries_a_domain_ships(capsys, tmp_path):
    code, out, _ = run(capsys, "kb", "check")
    assert code == 0 and re.search(r"^tabletop: \d+ files and 1 learned, 0 errors", out, re.M)
    root = copy_kb(tmp_path)
    learned = root / "domains" / "tabletop" / "learned" / "metaworld.lp"
    learned.write_text(learned.read_text() + "\nthreshold(grasp, X).\n")
    code, _, err = run(capsys, "kb", "check", str(root))
    assert code == 2 and "metaworld.lp:" in err and "unsafe" in err


def test_infer_names_the_learned_library_that_decided_a_grippers_chain(capsys, tmp_path):
    doc = as_gripper(json.loads((REPO / "kb" / "examples" / "pick_and_place.json").read_text()))
    (tmp_path / "gripper.json").write_text(json.dumps(doc))
    code, out, _ = run(capsys, "infer", str(tmp_path / "gripper.json"))
    assert code == 0 and "domain tabletop (its learned library domains/tabletop/learned/metaworld.lp)" in out
    code, out, _ = run(capsys, "infer", str(REPO / "kb" / "examples" / "pick_and_place.json"), "--domain", "tabletop")
    assert code == 0 and "learned library" not in out


def test_kb_check_reports_file_line_column(capsys, tmp_path):
    (tmp_path / "broken.lp").write_text("ok.\npre(grasp, contact 1, 2, n).\n")
    code, _, err = run(capsys, "kb", "check", str(tmp_path))
    assert code == 2
    assert f"{tmp_path / 'broken.lp'}:2:" in err and "syntax error" in err


def test_kb_check_takes_one_rule_file(capsys, tmp_path):
    (tmp_path / "unsafe.lp").write_text("p(X) :- not q(X).\n")
    code, _, err = run(capsys, "kb", "check", str(tmp_path / "unsafe.lp"))
    assert code == 2 and f"{tmp_path / 'unsafe.lp'}:1:1: error: unsafe" in err


@pytest.mark.parametrize("name", ["missing", "empty", "notes.txt"])
def test_kb_check_refuses_what_holds_no_rules(capsys, tmp_path, name):
    (tmp_path / "empty").mkdir()
    (tmp_path / "notes.txt").write_text("p.")
    code, out, err = run(capsys, "kb", "check", str(tmp_path / name))
    assert code == 2 and "not a knowledge base root" in err and not out  # nothing checked and called fine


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
    example = str(DEFAULT_ROOT / "examples" / "pick_and_place.json")
    out = subprocess.run([sys.executable, "-m", "service.cli", "infer", example, "--json", "--horizon", "1"],
                         capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["current"]["primitive"] == "retreat"


def test_kb_check_applies_the_library_limits_to_an_overlay_folder(capsys, tmp_path):
    (tmp_path / "float.lp").write_text("signature(float, manipulator, patient, patient).\n"
                                       "pre(float, contact, 1, 2, t).\n")
    code, _, err = run(capsys, "kb", "check", str(tmp_path))
    assert code == 2 and "primitive float: its conditions must relate at least two pairs" in err


# ---- perception from the command line ---------------------------------------------------------

CARTOON_PROFILE = {"hand": {"hsv": [[[5, 60, 190], [20, 130, 255]]], "max": 1},
                   "cup": {"hsv": [[[100, 180, 90], [115, 240, 200]]], "max": 1},
                   "table": {"hsv": [[[10, 135, 130], [20, 185, 190]]], "max": 1}}


@pytest.fixture(scope="module")
def cartoon(tmp_path_factory):
    from perception.scenes import Scene
    from perception.video import write_video
    folder = tmp_path_factory.mktemp("clip")
    scene = Scene(320, 240)
    video = write_video(folder / "scene.avi", (scene.render(i / scene.fps) for i in range(scene.frame_count)),
                        scene.fps)
    profile = folder / "cartoon.profile.json"
    profile.write_text(json.dumps(CARTOON_PROFILE))
    return video, profile


def test_perceive_writes_the_chain_and_infer_reads_video(capsys, cartoon, tmp_path):
    video, profile = cartoon
    out = tmp_path / "chain.json"
    code, _, err = run(capsys, "perceive", str(video), "-o", str(out), "--no-hands", "--profile", str(profile))
    assert code == 0 and "-> " in err
    chain = json.loads(out.read_text())
    assert chain["format"] == "esec/1" and {o["id"] for o in chain["objects"]} == {"hand_1", "cup_1", "table_1"}
    code, out_text, _ = run(capsys, "infer", str(video), "--json", "--no-hands", "--profile", str(profile))
    response = json.loads(out_text)
    assert code == 0 and response["chain"]["events"] and response["explanation"]["text"]
    assert [s["primitive"] for s in response["segments"] if s["primitive"] != "idle"][:3] == \
        ["approach", "grasp", "lift"]


def test_infer_detections_json(capsys, tmp_path):
    from perception.formats import write_detections_json
    from perception.scenes import Scene
    path = tmp_path / "detections.json"
    path.write_text(json.dumps(write_detections_json(Scene().recording())))
    code, out, _ = run(capsys, "infer", str(path), "--json", "--no-explain")
    assert code == 0 and json.loads(out)["chain"]["objects"]


def test_render_draws_the_video_and_the_matrix(capsys, cartoon, tmp_path):
    import cv2

    from perception.video import Video
    video, profile = cartoon
    out, matrix = tmp_path / "annotated.mp4", tmp_path / "matrix.png"
    code, _, err = run(capsys, "render", str(video), "-o", str(out), "--matrix", str(matrix), "--no-hands",
                       "--profile", str(profile))
    assert code == 0 and f"wrote {out}" in err
    with Video.open(out) as annotated, Video.open(video) as source:
        assert (annotated.width, annotated.height) == (320, 240)
        assert sum(1 for _ in annotated.frames()) == sum(1 for _ in source.frames())
    picture = cv2.imread(str(matrix))
    assert picture is not None and picture.shape[0] > 100 and picture.shape[1] > 300


def test_a_corrupt_video_exits_2_naming_the_file(capsys, tmp_path):
    path = tmp_path / "broken.mp4"
    path.write_bytes(b"\x00" * 1000)
    code, out, err = run(capsys, "infer", str(path), "--no-hands")
    assert code == 2 and out == "" and "broken.mp4: not a decodable video" in err


REFUSED = [("unsafe variable", "p(X) :- not q(X).\n", "x.lp:1:1: error: unsafe variables"),
           ("include", '#include "/etc/hostname".\n', "x.lp:1:1: error: #include is refused")]


@pytest.mark.parametrize(("text", "message"), [pytest.param(t, m, id=n) for n, t, m in REFUSED])
def test_kb_check_rejects_with_the_diagnostic_and_exit_2(capsys, tmp_path, text, message):
    (tmp_path / "x.lp").write_text(text)
    code, _, err = run(capsys, "kb", "check", str(tmp_path))
    assert code == 2 and message in err and "Traceback" not in err and "hostname:" not in err


def test_infer_help_shows_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["infer", "--help"])
    out = capsys.readouterr().out
    assert "look-ahead steps of the rollout (default: 3)" in out and "(default: greedy)" in out


def test_perceiving_a_video_shows_a_progress_bar(capsys, cartoon, tmp_path):
    import io

    from service.cli_support import Progress
    from service.pipeline import PerceptionOptions, read_input
    shown = io.StringIO()
    progress = Progress(shown, enabled=True)
    read_input(cartoon[0], PerceptionOptions(profile=cartoon[1], hands=False), progress=progress)
    progress.close()
    assert "perceiving" in shown.getvalue() and "frame" in shown.getvalue()


def test_rules_with_no_answer_exit_2_naming_the_domain(capsys, tmp_path):
    rules = tmp_path / "nothing.lp"
    rules.write_text(":- object(_).\n")
    assert main(["infer", str(REPO / "kb" / "examples" / "pick_and_place.json"), "--rules", str(rules)]) == 2
    assert "domain 'kitchen' have no answer for event k=0" in capsys.readouterr().err
