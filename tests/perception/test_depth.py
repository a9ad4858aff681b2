"""Depth input: detections/1 with a camera and depth files, 3D boxes, the metric relations and their fall-back."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from kb.errors import ChainError
from kb.vocabulary import RELATION_VALUES
from perception.camera import Camera, gravity_basis
from perception.depth import BOX3D, DEPTH, NONE
from perception.detections import Frame, Recording
from perception.formats import read_detections
from perception.perceive import perceive
from perception.relations import extract
from perception.relations3d import Relations3D, with_3d
from perception.support_plane import support_plane
from perception.synthetic import RgbdScene
from perception.tracking import build_tracks
from tests.conftest import edited

NAMES, CATEGORIES = ["cup", "hand", "box"], ["cup", "hand", "box"]


def _boxes(t: int, frames: int) -> dict[str, tuple[list[float], list[float]]]:
    """A cup and a box on the table; a hand comes straight down onto the cup, stopping on it."""
    z = max(0.0, 0.3 - 0.45 * t / (frames - 1))   # on the cup for the last third
    return {"cup": ([-0.04, -0.04, 0.0], [0.04, 0.04, 0.1]), "hand": ([-0.05, -0.05, 0.1 + z], [0.05, 0.05, 0.18 + z]),
            "box": ([0.15, -0.05, 0.0], [0.25, 0.05, 0.06])}


@pytest.fixture(scope="module")
def scene() -> RgbdScene:
    return RgbdScene.tabletop(320, 240)


def _recording(scene: RgbdScene, camera: Camera, frames: int = 45, drop: tuple[int, ...] = ()) -> Recording:
    out = []
    for t in range(frames):
        depth, labels = scene.render(_boxes(t, frames))
        out.append(Frame(t, scene.detections(labels, NAMES, CATEGORIES), t / 30, None if t in drop else depth))
    return Recording(scene.width, scene.height, out, 30.0, "kitchen", camera)


def _value(relations, kind: str, t: int, ids: list[str], a: str, b: str) -> str:
    return RELATION_VALUES[kind][relations.of(kind)[0][t, ids.index(a), ids.index(b)]]


@pytest.mark.parametrize("given_up", [True, False], ids=["up given", "support plane"])
def test_metric_relations_of_a_known_scene(scene, given_up):
    camera = scene.camera if given_up else Camera(scene.camera.fx, scene.camera.fy, scene.camera.cx, scene.camera.cy)
    tracks = build_tracks(_recording(scene, camera))
    rel = with_3d(tracks, extract(tracks))
    ids = tracks.ids
    assert isinstance(rel, Relations3D) and np.all(rel.contact_from[:, ~np.eye(len(ids), dtype=bool)] == DEPTH)
    for t in (0, 20, 40):  # resting objects, throughout
        assert _value(rel, "contact", t, ids, "cup", "table") == "T"
        assert _value(rel, "ssr", t, ids, "cup", "table") == "on"
        assert _value(rel, "ssr", t, ids, "table", "box") == "below"
        assert _value(rel, "contact", t, ids, "cup", "box") == "N"
        assert _value(rel, "dsr", t, ids, "cup", "box") in ("stable", "UNK")
    assert _value(rel, "ssr", 5, ids, "hand", "cup") == "above"      # over the cup, 0.26 m up
    assert _value(rel, "contact", 5, ids, "hand", "cup") == "N"
    assert _value(rel, "dsr", 15, ids, "hand", "cup") == "getting_close"
    assert _value(rel, "contact", 40, ids, "hand", "cup") == "T"     # resting on it
    assert _value(rel, "ssr", 40, ids, "hand", "cup") == "on"
    assert _value(rel, "ssr", 40, ids, "cup", "hand") == "below"
    assert _value(rel, "ssr", 5, ids, "hand", "table") == "above"    # a hand over a table: the 2D rules can't say
    assert _value(rel, "contact", 5, ids, "hand", "table") == "N"


def test_support_plane_is_the_table(scene):
    depth, _ = scene.render(_boxes(0, 10))
    v, u = np.mgrid[0:scene.height:4, 0:scene.width:4]
    normal = support_plane(scene.camera.backproject(u.ravel(), v.ravel(), depth[v, u].ravel()))
    assert normal @ np.asarray(scene.camera.up) > 0.999


def test_gravity_basis_is_a_rotation_with_up_last():
    for up in ([0, 1, 0], [0.0, -0.94, -0.34], [1, 1, 1]):
        r = gravity_basis(np.asarray(up, float))
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-9) and np.allclose(r[2], np.asarray(up) / np.linalg.norm(up))


def test_frames_without_depth_fall_back_to_2d_with_lower_confidence(scene):
    tracks = build_tracks(_recording(scene, scene.camera, drop=(30,)))
    flat = extract(tracks)
    rel = with_3d(tracks, flat)
    off = ~np.eye(len(tracks.ids), dtype=bool)
    assert np.all(rel.contact_from[30][off] == NONE) and np.all(rel.contact_from[29][off] == DEPTH)
    assert np.array_equal(rel.ssr[30], flat.ssr[30])
    assert np.allclose(rel.ssr_conf[30], 0.8 * flat.ssr_conf[30])


def _write(folder, scene, frames=12, names=("cup", "hand", "box")):
    """A detections/1 document with 16-bit PNG depth files in ``folder``."""
    (folder / "depth").mkdir()
    doc = {"format": "detections/1", "width": scene.width, "height": scene.height, "fps": 30,
           "camera": scene.camera.as_json(), "frames": []}
    for t in range(frames):
        depth, labels = scene.render(_boxes(t, frames))
        cv2.imwrite(str(folder / "depth" / f"{t:06d}.png"), np.round(np.nan_to_num(depth * 1000)).astype(np.uint16))
        dets = scene.detections(labels, list(names), list(names))
        doc["frames"].append({"frame": t, "depth": f"depth/{t:06d}.png", "detections": [
            {"track": str(dets.track[k]), "category": str(dets.category[k]), "box": dets.xyxy[k].tolist(), "score": 1}
            for k in range(len(dets))]})
    (folder / "doc.json").write_text(json.dumps(doc))
    return doc


def test_detections_with_depth_files_give_a_chain_that_says_so(tmp_path, scene):
    _write(tmp_path, scene)
    recording = read_detections(tmp_path / "doc.json")
    assert recording.camera == scene.camera and recording.frames[3].depth.dtype == np.float32
    chain = perceive(recording)
    sources = {r.source for e in chain.events for r in e.relations}
    assert sources == {"depth"}
    rel = {(r.type, r.subject, r.object): r.value for r in chain.events[0].relations}
    assert rel[("ssr", "cup", "table")] == "on" and rel[("contact", "cup", "table")] == "T"


@pytest.mark.parametrize(("path", "value", "loc", "fragment"), [
    ("camera", KeyError, "frames[0].depth", "depth needs a camera"),
    ("camera.fx", KeyError, "camera.fx", "Field required"),
    ("camera.fy", -1, "camera.fy", "greater than 0"),
    ("camera.up", [0, 0, 0], "camera.up", "not all zero"),
    ("frames.0.depth", "/etc/passwd", "frames[0].depth", "relative"),
    ("frames.0.depth", "../doc.json", "frames[0].depth", "leaves the document's folder"),
    ("frames.1.depth", "depth/missing.png", "frames[1].depth", "no such file"),
    ("frames.2.depth", "depth/rgb.png", "frames[2].depth", "16-bit"),
    ("frames.2.depth", "depth/small.png", "frames[2].depth", "is 4x3, the image is 320x240"),
    ("frames.2.depth", "depth/ints.npy", "frames[2].depth", "float metres"),
    ("frames.2.depth", "depth/junk.npy", "frames[2].depth", "not a readable .npy"),
    ("frames.2.depth", "depth/000001.jpg", "frames[2].depth", "16-bit .png or a .npy"),
])
def test_bad_depth_input_names_frame_and_field(tmp_path, scene, path, value, loc, fragment):
    doc = _write(tmp_path, scene, frames=3)
    cv2.imwrite(str(tmp_path / "depth" / "rgb.png"), np.zeros((240, 320, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "depth" / "small.png"), np.zeros((3, 4), np.uint16))
    np.save(tmp_path / "depth" / "ints.npy", np.zeros((240, 320), np.int32))
    (tmp_path / "depth" / "junk.npy").write_bytes(b"not numpy")
    (tmp_path / "depth" / "000001.jpg").write_bytes(b"")
    (tmp_path / "bad.json").write_text(json.dumps(edited(doc, path, value)))
    with pytest.raises(ChainError) as caught:
        read_detections(tmp_path / "bad.json")
    assert any(p.loc == loc and fragment in p.msg for p in caught.value.problems), caught.value.problems


def test_depth_in_a_document_without_a_folder_is_refused(tmp_path, scene):
    doc = _write(tmp_path, scene, frames=2)
    with pytest.raises(ChainError, match="document's folder"):
        read_detections(doc)


def test_npy_depth_in_metres(tmp_path, scene):
    doc = _write(tmp_path, scene, frames=4)
    for t, frame in enumerate(doc["frames"]):
        depth, _ = scene.render(_boxes(t, 4))
        np.save(tmp_path / "depth" / f"{t}.npy", depth)
        frame["depth"] = f"depth/{t}.npy"
    (tmp_path / "npy.json").write_text(json.dumps(doc))
    png, npy = read_detections(tmp_path / "doc.json"), read_detections(tmp_path / "npy.json")
    assert np.nanmax(np.abs(png.frames[2].depth - npy.frames[2].depth)) <= 0.0006  # millimetre PNG


# ---- 3D boxes ------------------------------------------------------------------------------------

BOX_DOC = {"format": "detections/1", "domain": "kitchen", "fps": 10, "up": [0, 1, 0], "frames": [
    {"frame": t, "detections": [
        {"track": "bowl", "category": "bowl", "box3d": [-0.1, 0.0, 0.4, 0.1, 0.08, 0.6], "score": 0.95},
        {"track": "table", "category": "table", "box3d": [-0.8, -0.05, 0.0, 0.8, 0.0, 1.0], "score": 0.99},
        {"track": "right_hand", "category": "hand",
         "box3d": [-0.05, 0.4 - 0.04 * t, 0.45, 0.05, 0.5 - 0.04 * t, 0.55], "score": 0.9}]}
    for t in range(10)]}


def test_box3d_relations_from_geometry_and_motion():
    recording = read_detections(BOX_DOC)
    assert recording.up == (0.0, 1.0, 0.0) and recording.frames[0].detections.box3d.shape == (3, 6)
    tracks = build_tracks(recording)
    rel = with_3d(tracks, extract(tracks))
    ids = tracks.ids
    assert _value(rel, "contact", 0, ids, "bowl", "table") == "T"
    assert _value(rel, "ssr", 0, ids, "bowl", "table") == "on"
    assert _value(rel, "ssr", 0, ids, "right_hand", "bowl") == "above"
    assert _value(rel, "dsr", 5, ids, "right_hand", "bowl") == "getting_close"   # 0.4 m/s down
    assert _value(rel, "contact", 8, ids, "right_hand", "bowl") == "T"            # reaches the rim at t = 8
    assert np.all(rel.ssr_from[:, 0, 1] == BOX3D)
    chain = perceive(recording)
    assert {r.source for e in chain.events for r in e.relations} == {"box3d"}


@pytest.mark.parametrize(("path", "value", "loc", "fragment"), [
    ("up", KeyError, "frames[0].detections[0].box3d", "up direction"),
    ("frames.0.detections.0.box3d", [0.1, 0, 0, 0.0, 1, 1], "frames[0].detections[0].box3d", "x0 <= x1"),
    ("frames.0.detections.0.box3d", [0, 0, 0, 1], "frames[0].detections[0].box3d", "6 numbers"),
    ("frames.0.detections.0.box", [0, 0, 1, 1], "frames[0].detections[0].box", "width"),
    ("frames.1.detections.1.box3d", KeyError, "frames[1].detections[1]", "a box (pixels) or a box3d"),
    ("width", 640, "height", "Field required"),
])
def test_bad_box3d_input(path, value, loc, fragment):
    with pytest.raises(ChainError) as caught:
        read_detections(edited(BOX_DOC, path, value))
    assert any(p.loc == loc and fragment in p.msg for p in caught.value.problems), caught.value.problems
