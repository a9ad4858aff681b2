"""Replay formats: the detections/1 document both ways, its errors, and telling the formats apart."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from kb.errors import ChainError
from perception.formats import (
    read_detections,
    read_detections_json,
    write_detections_json,
)
from perception.formats.masks import (
    rle_encode,
)
from tests.conftest import edited

# --- detections/1 ------------------------------------------------------------------------------

CUP = np.zeros((480, 640), bool)
CUP[150:230, 200:260] = True
DOC = {"format": "detections/1", "domain": "kitchen", "width": 640, "height": 480, "fps": 30,
       "frames": [{"frame": 0, "detections": [
           {"track": "hand_1", "category": "hand", "box": [12.0, 40.5, 130.0, 170.0], "score": 0.97,
            "keypoints": [[50.1, 60.2, 0.9], [55.0, 61.0, 0.8]]},
           {"track": "cup_1", "category": "cup", "box": [200, 150, 260, 230], "score": 0.91, "mask": rle_encode(CUP)},
           {"category": "table", "box": [0, 220, 640, 480], "score": 0.99,
            "polygon": [[0, 220], [639, 220], [639, 479], [0, 479]]}]},
           {"frame": 3, "detections": [
               {"track": "hand_1", "category": "hand", "box": [14, 41, 131, 171], "score": 0.9}]},
           {"frame": 7}]}


def test_read_detections_json():
    rec = read_detections_json(DOC)
    assert (rec.width, rec.height, rec.fps, rec.domain) == (640, 480, 30, "kitchen")
    assert [f.index for f in rec] == [0, 3, 7]
    assert [f.time for f in rec] == [0.0, 0.1, 7 / 30]
    first = rec.frames[0].detections
    assert first.track.tolist() == ["hand_1", "cup_1", ""]
    assert first.mask.shape == (3, 480, 640)
    assert first.mask.sum(axis=(1, 2)).tolist() == [0, 80 * 60, 640 * 260]  # no mask, RLE, polygon
    assert first.keypoints.shape == (3, 2, 3)
    assert np.isnan(first.keypoints[1:]).all()
    assert rec.frames[1].detections.mask is None and rec.frames[1].detections.keypoints is None
    assert len(rec.frames[2].detections) == 0
    no_fps = read_detections_json({k: v for k, v in DOC.items() if k not in ("fps", "domain")})
    assert no_fps.fps is None and no_fps.frames[1].time is None and no_fps.domain == "kitchen"


def test_round_trip(tmp_path):
    rec = read_detections_json(DOC)
    doc = write_detections_json(rec)
    path = tmp_path / "detections.json"
    path.write_text(json.dumps(doc))
    again = read_detections(path)
    assert write_detections_json(again) == doc
    assert doc["frames"][0]["detections"][0]["score"] == 0.97  # short decimals, not float32 noise
    assert "track" not in doc["frames"][0]["detections"][2] and "keypoints" not in doc["frames"][0]["detections"][1]
    for a, b in zip(rec, again, strict=True):
        assert (a.index, a.time) == (b.index, b.time)
        for name in ("xyxy", "confidence", "category", "track", "mask", "keypoints"):
            left, right = getattr(a.detections, name), getattr(b.detections, name)
            assert (left is None and right is None) or np.array_equal(left, right, equal_nan=name == "keypoints")


def test_a_sampled_recording_keeps_its_frame_times(tmp_path):
    """Every 3rd frame of a 30 fps video: frame numbers count at 30 fps, the sampled rate is 10."""
    rec = read_detections_json(DOC)
    frames = [replace(f, index=3 * k, time=3 * k / 30) for k, f in enumerate(rec)]
    sampled = replace(rec, frames=frames, fps=10.0)
    doc = write_detections_json(sampled)
    assert doc["fps"] == 30
    path = tmp_path / "detections.json"
    path.write_text(json.dumps(doc))
    assert [f.time for f in read_detections(path)] == pytest.approx([f.time for f in frames])


def edit(path: str, value):
    return edited(DOC, path, value)


D0 = "frames.0.detections.0"
BAD = [
    ("box length", edit(f"{D0}.box", [1, 2, 3]), "frames[0].detections[0].box",
     "box must be 4 numbers [x1, y1, x2, y2], got 3"),
    ("x2 < x1", edit(f"{D0}.box", [130, 40, 12, 170]), "frames[0].detections[0].box", "x1 <= x2"),
    ("box not finite", edit(f"{D0}.box", [0, 0, float("inf"), 1]), "frames[0].detections[0].box[2]", "finite"),
    ("score", edit(f"{D0}.score", 1.5), "frames[0].detections[0].score", "less than or equal to 1"),
    ("no category", edit(f"{D0}.category", KeyError), "frames[0].detections[0].category", "Field required"),
    ("mask size", edit("frames.0.detections.1.mask.size", [240, 320]), "frames[0].detections[1].mask.size",
     "size must equal [height, width] = [480, 640], got [240, 320]"),
    ("mask counts", edit("frames.0.detections.1.mask.counts", "3"), "frames[0].detections[1].mask.counts",
     "counts cover 3 pixels"),
    ("counts type", edit("frames.0.detections.1.mask.counts", 7), "frames[0].detections[1].mask.counts",
     "COCO RLE string or a list"),
    ("mask and polygon", edit("frames.0.detections.1.polygon", [[0, 0], [1, 0], [1, 1]]), "frames[0].detections[1]",
     "not both"),
    ("short polygon", edit("frames.0.detections.2.polygon", [[0, 0], [1, 1]]), "frames[0].detections[2].polygon",
     "at least 3"),
    ("keypoint", edit(f"{D0}.keypoints.0", [1, 2]), "frames[0].detections[0].keypoints[0][2]", "Field required"),
    ("frames order", edit("frames.1.frame", 0), "frames[1].frame", "frames must increase, got 0 after 0"),
    ("negative frame", edit("frames.0.frame", -1), "frames[0].frame", "greater than or equal to 0"),
    ("unknown field", edit(f"{D0}.colour", "red"), "frames[0].detections[0].colour", "Extra inputs are not permitted"),
    ("no width", edit("width", KeyError), "width", "Field required"),
    ("height", edit("height", 0), "height", "greater than 0"),
    ("domain", edit("domain", "Kitchen!"), "domain", "pattern"),
    ("format", edit("format", "detections/2"), "format", "detections/1"),
]


@pytest.mark.parametrize(("doc", "loc", "fragment"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_detections(doc, loc, fragment):
    with pytest.raises(ChainError) as caught:
        read_detections(doc)
    assert any(p.loc == loc and fragment in p.msg for p in caught.value.problems), caught.value.problems


def test_problems_are_collected():
    doc = edit(f"{D0}.score", 2.0)
    doc["frames"][1]["detections"][0]["box"] = [1, 2]
    with pytest.raises(ChainError) as caught:
        read_detections(doc)
    assert {p.loc for p in caught.value.problems} == {"frames[0].detections[0].score", "frames[1].detections[0].box"}


@pytest.mark.parametrize(("content", "fragment"), [(None, "cannot be read"), ("{not json", "is not a JSON file")])
def test_unreadable_files(tmp_path, content, fragment):
    path = tmp_path / "detections.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ChainError, match=fragment) as caught:
        read_detections(path)
    assert caught.value.problems[0].loc == str(path)


@pytest.mark.parametrize("data", [{}, {"frames": []}, 5, None, [1, 2], {"v": [{"name": "v/0001.jpg"}]}])
def test_unrecognised_format(data):
    with pytest.raises(ChainError, match="not a recognised detections format"):
        read_detections(data)
