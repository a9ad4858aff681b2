"""Replay formats: RLE and polygon codecs, detections/1 both ways, COCO results, Something-Else, VISOR."""

from __future__ import annotations

import copy
import json
from dataclasses import replace

import numpy as np
import pytest

from kb.errors import ChainError
from perception.detections import Recording
from perception.formats import (
    read_coco_results,
    read_detections,
    read_detections_json,
    read_something_else,
    read_visor,
    visor_contacts,
    write_detections_json,
)
from perception.formats.masks import (
    counts_from_string,
    counts_to_string,
    mask_runs,
    polygons_to_mask,
    rle_decode,
    rle_encode,
)
from tests.conftest import edited, shared_data

# --- masks -------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (7, 1), (3, 3), (33, 17), (480, 640)])
@pytest.mark.parametrize("density", [0.0, 0.01, 0.5, 1.0])
def test_rle_round_trip(shape, density):
    mask = np.random.default_rng(sum(shape)).random(shape) < density
    rle = rle_encode(mask)
    assert rle["size"] == list(shape) and isinstance(rle["counts"], str)
    assert np.array_equal(rle_decode(rle), mask)
    assert np.array_equal(rle_decode({"size": list(shape), "counts": mask_runs(mask).tolist()}), mask)


def test_rle_of_a_blocky_mask_with_long_runs():
    mask = np.zeros((1080, 1920), bool)
    mask[100:900, 300:1700] = True
    mask[500:510] = True
    assert np.array_equal(rle_decode(rle_encode(mask)), mask)


# Worked by hand from maskApi.c. Column-major runs of [[0,1,0],[0,1,1],[0,0,1]]: 0 0 0 | 1 1 | 0 0 | 1 1,
# so [3, 2, 2, 2]; the fourth is stored as 2 - 2 = 0: "3", "2", "2", "0". [100, 5, 200, 3]: 100 = 3 * 32 + 4 is
# "T" (48 + 4 + 0x20 more) then "3"; 200 = 6 * 32 + 8 is "X" "6"; 3 - 5 = -2 is one group 0b11110, "N".
@pytest.mark.parametrize(("runs", "string"), [([3, 2, 2, 2], "3220"), ([0, 1], "01"), ([100, 5, 200, 3], "T35X6N")])
def test_compressed_counts_by_hand(runs, string):
    assert counts_to_string(runs) == string
    assert counts_from_string(string).tolist() == runs


def test_known_masks():
    mask = np.array([[0, 1, 0], [0, 1, 1], [0, 0, 1]], bool)
    assert mask_runs(mask).tolist() == [3, 2, 2, 2]
    assert rle_encode(mask) == {"size": [3, 3], "counts": "3220"}
    assert rle_encode(np.ones((1, 1), bool))["counts"] == "01"
    # 14 x 22: 100 unset pixels in column-major order, then 5 set, 200 unset, 3 set
    flat = np.repeat([False, True, False, True], [100, 5, 200, 3])
    assert np.array_equal(rle_decode({"size": [14, 22], "counts": "T35X6N"}), flat.reshape((14, 22), order="F"))


@pytest.mark.parametrize(("rle", "fragment"), [
    ({"size": [2, 2], "counts": "3"}, "counts cover 3 pixels, size 2x2 has 4"),
    ({"size": [2, 2], "counts": "T"}, "ends inside a number"),
    ({"size": [2, 2], "counts": "4~"}, "outside '0'..'o'"),
    ({"size": [2, 2], "counts": "4é"}, "outside '0'..'o'"),
    ({"size": [2, 2], "counts": [5, -1]}, "negative"),
])
def test_bad_rle(rle, fragment):
    with pytest.raises(ValueError, match=fragment):
        rle_decode(rle)


def test_polygon_rasterisation():
    square = [[2, 2], [5, 2], [5, 5], [2, 5]]
    mask = polygons_to_mask([square], 8, 8)
    expected = np.zeros((8, 8), bool)
    expected[2:6, 2:6] = True  # the outline is filled too
    assert np.array_equal(mask, expected)
    assert np.array_equal(polygons_to_mask([[2, 2, 5, 2, 5, 5, 2, 5]], 8, 8), expected)  # COCO's flat form
    assert np.array_equal(polygons_to_mask([[[4, 4], [10, 4], [10, 10], [4, 10]]], 8, 8, scale=0.5), expected)
    overlapping = polygons_to_mask([square, [[4, 4], [7, 4], [7, 7], [4, 7]]], 8, 8)
    assert overlapping.sum() == 16 + 16 - 4  # a union: the overlap is not cancelled out
    assert not polygons_to_mask([[[1, 1], [5, 5]]], 8, 8).any()  # two points cover nothing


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


# --- COCO results -------------------------------------------------------------------------------

RESULTS = [
    {"image_id": 7, "category_id": 1, "bbox": [10, 20, 30, 40], "score": 0.8},
    {"image_id": 9, "category_id": 2, "bbox": [0, 0, 4, 4], "score": 0.6, "segmentation": rle_encode(CUP[:8, :8])},
    {"image_id": 7, "category_id": 2, "bbox": [2, 2, 3, 3], "score": 0.5,
     "segmentation": [[2, 2, 5, 2, 5, 5, 2, 5]], "id": 3, "area": 16, "iscrowd": 0},
]
IMAGES = [{"id": 9, "file_name": "0001.jpg"}, {"id": 7, "file_name": "0002.jpg"}, {"id": 8, "file_name": "0003.jpg"}]
CATEGORIES = [{"id": 1, "name": "hand"}, {"id": 2, "name": "cup"}]


def test_coco_results_with_images_and_categories():
    rec = read_coco_results(RESULTS, width=8, height=8, images=IMAGES, categories=CATEGORIES, fps=10)
    assert [f.index for f in rec] == [0, 1, 2] and [len(f.detections) for f in rec] == [1, 2, 0]
    second = rec.frames[1].detections
    assert second.category.tolist() == ["hand", "cup"]
    assert second.xyxy.tolist() == [[10, 20, 40, 60], [2, 2, 5, 5]]  # [x, y, w, h] -> [x1, y1, x2, y2]
    assert second.mask.sum(axis=(1, 2)).tolist() == [0, 16]
    assert rec.frames[0].detections.mask.shape == (1, 8, 8) and rec.frames[1].time == 0.1


def test_coco_results_alone():
    rec = read_detections(RESULTS + [{"image_id": 9, "category_id": 5, "bbox": [1, 1, 1, 1], "track_id": 4}],
                          width=8, height=8)
    assert [f.index for f in rec] == [7, 9]  # the image ids are the frames
    assert rec.frames[1].detections.category.tolist() == ["2", "5"]
    assert rec.frames[1].detections.track.tolist() == ["", "4"]
    assert rec.frames[1].detections.confidence.tolist()[1] == 1.0


@pytest.mark.parametrize(("row", "loc", "fragment"), [
    ({"bbox": [1, 2, 3]}, "results[0].bbox", "4 numbers [x, y, width, height]"),
    ({"bbox": [1, 2, -3, 4]}, "results[0].bbox", "width and height must be >= 0"),
    ({"score": -0.1}, "results[0].score", "greater than or equal to 0"),
    ({"image_id": 99}, "results[0].image_id", "99 is not the id of an image"),
    ({"category_id": 99}, "results[0].category_id", "99 is not a category id"),
    ({"segmentation": {"size": [4, 4], "counts": "0"}}, "results[0].segmentation.size", "size must equal"),
    ({"segmentation": [[1, 2, 3]]}, "results[0].segmentation[0]", "at least 3 points"),
    ({"segmentation": "x"}, "results[0].segmentation", "valid list"),
])
def test_bad_coco_results(row, loc, fragment):
    with pytest.raises(ChainError) as caught:
        read_coco_results([{**RESULTS[0], **row}], width=8, height=8, images=IMAGES, categories=CATEGORIES)
    assert any(p.loc == loc and fragment in p.msg for p in caught.value.problems), caught.value.problems


def test_coco_results_need_a_size():
    with pytest.raises(ChainError, match="pass width= and height="):
        read_detections(RESULTS)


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


# --- VISOR (format from SOURCE.md; the real sparse masks are not obtainable, correct.json is) ----------

BOARD = [[[800, 600], [1600, 600], [1600, 1000], [800, 1000]]]


def mask(id_, name, class_id, segments, contact=None):
    out = {"id": id_, "name": name, "class_id": class_id, "exhaustive": "y", "segments": segments}
    return out if contact is None else {**out, "in_contact_object": contact}


def visor_frame(video, number, annotations):
    name = f"{video}_frame_{number:010d}.jpg"
    return {"image": {"image_path": f"{video}/frame_{number:010d}.jpg", "name": name,
                      "subsequence": f"{video}_seq_00001", "video": video}, "annotations": annotations}


VISOR = {"video_annotations": [
    visor_frame("P01_01", 41, [
        mask("h2", "right hand", 301, [[[1000, 500], [1200, 500], [1200, 700], [1000, 700]]], "hand-not-in-contact"),
        mask("b2", "chopping board", 13, BOARD),
        mask("e2", "knife", 4, [[]]),  # an empty mask: no extent, left out
    ]),
    visor_frame("P01_01", 1, [
        mask("h1", "left hand", 300, [[[100, 100], [300, 100], [300, 400], [100, 400]], [[400, 100], [410, 110]]],
             "k1"),
        mask("k1", "knife", 4, [[[280, 300], [700, 300], [700, 340]]]),
        mask("b1", "chopping board", 13, BOARD),
        mask("h3", "right hand", 301, [[[1000, 500], [1200, 500], [1200, 700]]], "inconclusive"),
        mask("p1", "plate", 8, [[[0, 0], [40, 0], [40, 40]]]),
        mask("p2", "plate", 8, [[[1880, 1040], [1930, 1040], [1930, 1090]]]),  # beyond the image: clipped
    ]),
]}


def test_read_visor():
    rec = read_visor(VISOR)
    assert (rec.width, rec.height, rec.fps) == (480, 270, None) and [f.index for f in rec] == [0, 40]
    first, second = (f.detections for f in rec)
    assert first.track.tolist() == ["left_hand", "knife", "chopping_board", "right_hand", "plate", "plate_2"]
    assert first.category.tolist() == ["hand", "knife", "chopping board", "hand", "plate", "plate"]
    assert first.xyxy[0].tolist() == [25, 25, 75, 100]  # the 2-point polygon adds nothing, scaled by 0.25
    assert first.xyxy[5].tolist() == [470, 260, 480, 270]
    assert first.mask.shape == (6, 270, 480) and first.mask[2].sum() == 201 * 101
    assert second.track.tolist() == ["right_hand", "chopping_board"]  # the empty knife is left out
    assert first.xyxy[2].tolist() == second.xyxy[1].tolist()
    full = read_visor(VISOR, scale=1.0, fps=50)
    assert (full.width, full.height) == (1920, 1080) and full.frames[1].time == 0.8
    assert full.frames[0].detections.xyxy[0].tolist() == [100, 100, 300, 400]


def test_visor_contacts():
    assert visor_contacts(VISOR) == [(0, "left_hand", "knife"), (40, "right_hand", None)]
    fixes = {"P01_01_frame_0000000001.jpg": {"left hand": "b1", "right hand": "p2"}}
    assert visor_contacts(VISOR, corrections=fixes) == [
        (0, "left_hand", "chopping_board"), (0, "right_hand", "plate_2"), (40, "right_hand", None)]


@pytest.mark.parametrize(("change", "loc", "fragment"), [
    (lambda d: d["video_annotations"][1]["annotations"][0].update(in_contact_object="zz"),
     "video_annotations[1].annotations[0].in_contact_object", "'zz' is not the id of a mask of this frame"),
    (lambda d: d["video_annotations"][0]["image"].update(video="P02_01"), "video_annotations", "pass video="),
    (lambda d: d["video_annotations"][0]["image"].update(name="P01_01_first.jpg"),
     "video_annotations[0].image.name", "expected '<video>_frame_<number>.jpg'"),
    (lambda d: d["video_annotations"][0]["annotations"][0].update(segments=[[[1, 2, 3]]]),
     "video_annotations[0].annotations[0].segments[0][0]", "at most 2 items"),
])
def test_bad_visor(change, loc, fragment):
    doc = copy.deepcopy(VISOR)
    change(doc)
    with pytest.raises(ChainError) as caught:
        visor_contacts(doc)
    assert any(p.loc == loc and fragment in p.msg for p in caught.value.problems), caught.value.problems


def test_visor_video_choice():
    doc = copy.deepcopy(VISOR)
    doc["video_annotations"][0]["image"]["video"] = "P02_01"
    assert len(read_visor(doc, video="P02_01")) == 1 and len(read_detections(doc, video="P01_01")) == 1
    with pytest.raises(ChainError, match="has no video 'P03_01'"):
        read_visor(doc, video="P03_01")


def test_visor_hos_corrections_real_file():
    path = shared_data("epic-kitchens-visor", "correct.json")
    fixes = json.loads(path.read_text())
    assert len(fixes) == 11 and sum(len(hands) for hands in fixes.values()) == 16
    assert {hand for hands in fixes.values() for hand in hands} == {"left hand", "right hand"}
    # P04_109 frame 32872: both hands are corrected to one object; rebuild that frame around the real ids
    target = fixes["P04_109_frame_0000032872.jpg"]["left hand"]
    doc = {"video_annotations": [visor_frame("P04_109", 32872, [
        mask("a" * 32, "left hand", 300, BOARD, "hand-not-in-contact"),
        mask("b" * 32, "right hand", 301, BOARD, "inconclusive"),
        mask(target, "pan", 5, BOARD)])]}
    assert visor_contacts(doc) == [(32871, "left_hand", None)]
    assert visor_contacts(doc, corrections=path) == [(32871, "left_hand", "pan"), (32871, "right_hand", "pan")]
    assert len(read_visor(doc).frames[0].detections) == 3
