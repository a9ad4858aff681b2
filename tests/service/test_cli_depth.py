"""The CLI on depth inputs: a TUM RGB-D folder, a KIT take, detections with depth files; bad ones exit 2."""

from __future__ import annotations

import json

from perception.synthetic import RgbdScene
from service.cli import main
from tests.perception.test_depth import _write
from tests.perception.test_kit import make_take
from tests.perception.test_tum import make_tum


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def _sources(chain) -> set:
    return {r.get("source") for e in chain["events"] for r in e["relations"]}


def test_perceive_a_tum_folder_with_a_profile(capsys, tmp_path):
    folder = make_tum(tmp_path / "rgbd", RgbdScene.tabletop(320, 240), frames=12)
    profile = tmp_path / "profile.json"
    profile.write_text(json.dumps({"cup": {"hsv": [[[0, 240, 200], [5, 255, 240]]], "max": 1},
                                   "hand": {"hsv": [[[100, 240, 200], [115, 255, 240]]], "max": 1}}))
    code, out, err = run(capsys, "perceive", str(folder), "--no-hands", "--profile", str(profile))
    assert code == 0, err
    assert _sources(json.loads(out)) == {"depth"}


def test_infer_a_kit_take_and_detections_with_depth(capsys, tmp_path):
    code, out, err = run(capsys, "infer", str(make_take(tmp_path / "take")), "--domain", "tabletop", "--json")
    assert code == 0, err
    assert _sources(json.loads(out)["chain"]) == {"box3d"}
    (tmp_path / "doc").mkdir()
    _write(tmp_path / "doc", RgbdScene.tabletop(160, 120), frames=8)
    code, out, err = run(capsys, "perceive", str(tmp_path / "doc" / "doc.json"))
    assert code == 0, err
    assert _sources(json.loads(out)) == {"depth"}


def test_bad_depth_inputs_exit_2_naming_the_field(capsys, tmp_path):
    folder = make_tum(tmp_path / "rgbd", RgbdScene.tabletop(160, 120), frames=4)
    (folder / "camera.json").write_text("{}")
    code, _, err = run(capsys, "infer", str(folder), "--no-hands")
    assert code == 2 and "camera.fx" in err
    (tmp_path / "plain").mkdir()
    code, _, err = run(capsys, "perceive", str(tmp_path / "plain"))
    assert code == 2 and "TUM RGB-D layout" in err
