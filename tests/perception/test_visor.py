"""perception.formats.visor: VISOR sparse masks and hand-object contacts (format from SOURCE.md)."""

from __future__ import annotations

import copy
import json

import pytest

from kb.errors import ChainError
from perception.formats import (
    read_detections,
    read_visor,
    visor_contacts,
)
from tests.conftest import shared_data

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
