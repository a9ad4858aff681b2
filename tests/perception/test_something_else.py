"""perception.formats.something_else: Something-Else boxes, from the real annotations where present."""

from __future__ import annotations

import pytest

from kb.errors import ChainError
from perception.detections import Recording
from perception.formats import (
    read_detections,
    read_something_else,
)
from tests.conftest import shared_data

# --- Something-Else (real annotations) ----------------------------------------------------------


@pytest.fixture(scope="module")
def something_else():
    return shared_data("something-something-v2", "something_else", "annotations_sample_13videos.json")


def test_something_else_real_file(something_else):
    videos = read_something_else(something_else)
    assert len(videos) == 13
    assert sum(len(r) for r in videos.values()) == 555
    assert sum(len(f.detections) for r in videos.values() for f in r) == 1062
    assert sum(int(f.detections.is_hand.sum()) for r in videos.values() for f in r) == 338
    assert {v for v, r in videos.items() if not any(f.detections.is_hand.any() for f in r)} == {"3201"}
    for video, rec in videos.items():
        assert rec.height == 240 and rec.fps == 12 and rec.domain == "tabletop"
        assert [f.index for f in rec] == list(range(len(rec))), video  # 0001.jpg ... in order, none missing
        assert all(f.detections.xyxy[:, 2].max() <= rec.width for f in rec if len(f.detections))
        assert all(len(set(f.detections.track)) == len(f.detections) for f in rec)
        category_of = {}  # a track is one object: the same category in every frame
        for f in rec:
            for track, category in zip(f.detections.track, f.detections.category, strict=True):
                assert category_of.setdefault(track, category) == category, (video, track)
        assert all((track == "hand") == (category == "hand") for track, category in category_of.items())
    puzzle = videos["4"]
    assert {str(t): str(c) for f in puzzle for t, c in zip(f.detections.track, f.detections.category, strict=True)} \
        == {"hand": "hand", "object_0": "puzzle piece", "object_1": "puzzle", "object_2": "puzzle piece"}
    assert videos["44862"].width == 427 and videos["151201"].frames[12].time == 1.0


def test_something_else_one_video(something_else):
    rec = read_something_else(something_else, video_id=151201, width=320)
    assert isinstance(rec, Recording) and len(rec) == 23 and rec.width == 320
    assert rec.frames[0].detections.track.tolist() == ["object_0", "hand"]
    assert rec.frames[0].detections.category.tolist() == ["bottle", "hand"]
    assert rec.frames[0].detections.confidence.tolist() == [1.0, 1.0]
    assert len(read_detections(something_else, video_id="151201")) == 23
    with pytest.raises(ChainError, match="13 videos"):
        read_detections(something_else)
    with pytest.raises(ChainError, match="no such video"):
        read_something_else(something_else, video_id="nope")


@pytest.mark.parametrize(("entry", "loc", "fragment"), [
    ({"name": "v/0001.jpg", "labels": [{"box2d": {"x1": 5, "y1": 0, "x2": 1, "y2": 1}, "category": "cup",
                                        "standard_category": "0000", "gt_annotation": "object 0"}]},
     "v[0].labels[0].box2d", "x1 <= x2"),
    ({"name": "v/0001.jpg", "labels": [{"box2d": {"x1": 0, "y1": 0, "x2": 1}, "category": "cup",
                                        "standard_category": "0000", "gt_annotation": "object 0"}]},
     "v[0].labels[0].box2d.y2", "Field required"),
    ({"name": "v/first.jpg", "labels": []}, "v[0].name", "expected '<video>/<number>.jpg'"),
])
def test_bad_something_else(entry, loc, fragment):
    with pytest.raises(ChainError) as caught:
        read_something_else({"v": [entry]})
    assert any(p.loc == loc and fragment in p.msg for p in caught.value.problems), caught.value.problems


