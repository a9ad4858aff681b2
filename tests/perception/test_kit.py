"""KIT Bimanual Actions derived data: a take's 3d_objects replayed, its ground truth read as labelled chains."""

from __future__ import annotations

import json

import pytest

from evaluation.datasets.kit import labelled, read_ground_truth
from kb.errors import ChainError
from perception.formats.kit import is_kit_take, read_kit_take
from perception.perceive import perceive

FRAMES = 40


def _box(x, y, z, w, h, d):
    return {"x0": x - w / 2, "x1": x + w / 2, "y0": y, "y1": y + h, "z0": z - d / 2, "z1": z + d / 2}


def make_take(folder, frames: int = FRAMES):
    """A right hand (mm, y up) reaches a bowl on the table from 300 mm above it, then lifts it."""
    (folder / "3d_objects").mkdir(parents=True)
    for k in range(frames):
        descent = max(0.0, 300 - 600 * k / (frames / 2))                 # down onto the bowl by frame 10
        lift = max(0.0, 8 * (k - 25))                                     # lifted from frame 25
        objects = [
            {"bounding_box": _box(0, lift, 500, 200, 80, 200), "class_name": "bowl", "instance_name": "bowl_1",
             "certainty": 0.95, "past_bounding_box": _box(0, 0, 500, 200, 80, 200)},
            {"bounding_box": _box(0, -50, 500, 1600, 50, 1000), "class_name": "table", "instance_name": "table_1",
             "certainty": 0.99},
            {"bounding_box": _box(0, 80 + descent + lift, 500, 100, 100, 100), "class_name": "RightHand",
             "instance_name": "RightHand_1", "certainty": 0.9}]
        (folder / "3d_objects" / f"frame_{k}.json").write_text(json.dumps(objects))
    truth = {"right_hand": [0, [1, "bowl", 1], 10, [3, "bowl", 1], 35, [5, "bowl", 1], frames],
             "left_hand": [0, [0, None, None], frames]}
    (folder / "ground_truth.json").write_text(json.dumps(truth))
    return folder


def test_a_kit_take_replays_as_3d_boxes(tmp_path):
    take = make_take(tmp_path / "take_0")
    assert is_kit_take(take)
    recording = read_kit_take(take, fps=30)
    assert recording.up == (0.0, 1.0, 0.0) and len(recording) == FRAMES
    first = recording.frames[0].detections
    assert list(first.category) == ["bowl", "table", "hand"] and first.box3d[0, 3] == pytest.approx(0.1)
    chain = perceive(recording)
    values = {(r["type"], r["subject"], r["object"]): r["value"] for r in chain["events"][0]["relations"]}
    assert values[("ssr", "bowl_1", "table_1")] == "on" and values[("contact", "bowl_1", "table_1")] == "T"
    assert values[("ssr", "bowl_1", "RightHand_1")] == "below"   # written once per pair, in track order
    late = {(r["type"], r["subject"], r["object"]): r["value"] for r in chain["events"][-1]["relations"]}
    assert late[("contact", "bowl_1", "table_1")] == "N"  # lifted off


def test_ground_truth_labels_the_events_per_hand(tmp_path):
    take = make_take(tmp_path / "take_0")
    segments = read_ground_truth(take / "ground_truth.json")
    assert [s.action for s in segments["right_hand"]] == ["approach", "lift", "hold"]
    chain = labelled(perceive(read_kit_take(take)), segments["right_hand"], "right_hand")
    labels = [(e["frame"], e.get("label")) for e in chain["events"]]
    assert all(lab["args"] == ["RightHand_1", "bowl_1"] for _, lab in labels if lab)
    by_frame = [(f, lab["primitive"]) for f, lab in labels if lab]
    assert by_frame[0][1] == "approach" and {p for _, p in by_frame} <= {"approach", "grasp", "lift"}
    assert all(lab is None for f, lab in labels if f >= 35)       # hold: no primitive, context only


@pytest.mark.parametrize(("edit", "fragment"), [
    (lambda f: (f / "3d_objects" / "frame_3.json").write_text("{not json"), "frame_3.json"),
    (lambda f: (f / "3d_objects" / "frame_4.json").write_text(json.dumps([{"bounding_box": {**_box(0, 0, 0, 1, 1, 1),
                                                                           "x1": -5}, "class_name": "cup"}])),
     "x1 < x0"),
    (lambda f: (f / "3d_objects" / "frame_5.json").write_text(json.dumps([{"class_name": "cup"}])), "bounding_box"),
])
def test_bad_kit_takes_name_the_file(tmp_path, edit, fragment):
    take = make_take(tmp_path / "take_0", frames=8)
    edit(take)
    with pytest.raises(ChainError) as caught:
        read_kit_take(take)
    assert any(fragment in p.loc or fragment in p.msg for p in caught.value.problems), caught.value.problems


@pytest.mark.parametrize("truth", [{"right_hand": [0, [99, None, None], 5]}, {"right_hand": [5, [1, None, None], 2]},
                                   {"right_hand": [0, [1]]}, {"feet": []}])
def test_bad_ground_truth(truth):
    with pytest.raises(ChainError):
        read_ground_truth(truth)
