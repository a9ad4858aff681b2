"""The TUM RGB-D folder reader, on a folder the test renders itself (perception.synthetic: known geometry)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from kb.errors import ChainError
from perception.detectors.objects import ColourRange, ObjectSegmenter, Profile
from perception.formats.tum import associate, is_tum, read_tum
from perception.perceive import detect_rgbd, perceive
from perception.synthetic import TABLE, RgbdScene

COLOURS = {"cup": (0, 0, 220), "hand": (220, 120, 0)}   # BGR: a red cup, a blue hand
FRAMES = 24


def _boxes(t: int) -> dict[str, tuple[list[float], list[float]]]:
    z = max(0.0, 0.25 - 0.35 * t / (FRAMES - 1))  # the hand comes down onto the cup
    return {"cup": ([-0.04, -0.04, 0.0], [0.04, 0.04, 0.1]), "hand": ([-0.05, -0.05, 0.1 + z], [0.05, 0.05, 0.16 + z])}


def frame_at(scene: RgbdScene, t: int) -> tuple[np.ndarray, np.ndarray]:
    """(BGR image, depth in metres) of frame t: a grey table, a red cup, a blue hand coming down."""
    d, labels = scene.render(_boxes(t))
    image = np.full((scene.height, scene.width, 3), 40, np.uint8)
    image[labels == TABLE] = (150, 150, 150)
    for k, name in enumerate(_boxes(t)):
        image[labels == k] = COLOURS[name]
    return image, d


def make_tum(folder, scene: RgbdScene, frames: int = FRAMES, offset: float = 0.004):
    """A TUM RGB-D folder of the scene: colour and 16-bit depth (5000 per metre, as TUM), depth
    stamped ``offset`` s after colour, as a real sensor's two streams are."""
    (folder / "rgb").mkdir(parents=True)
    (folder / "depth").mkdir()
    rgb, depth = ["# timestamp filename"], ["# timestamp filename"]
    for t in range(frames):
        image, d = frame_at(scene, t)
        stamp = 1305031102.0 + t / 30
        cv2.imwrite(str(folder / "rgb" / f"{stamp:.6f}.png"), image)
        cv2.imwrite(str(folder / "depth" / f"{stamp + offset:.6f}.png"), np.round(np.nan_to_num(d) * 5000)
                    .astype(np.uint16))
        rgb.append(f"{stamp:.6f} rgb/{stamp:.6f}.png")
        depth.append(f"{stamp + offset:.6f} depth/{stamp + offset:.6f}.png")
    (folder / "rgb.txt").write_text("\n".join(rgb) + "\n")
    (folder / "depth.txt").write_text("\n".join(depth) + "\n")
    (folder / "camera.json").write_text(json.dumps({**scene.camera.as_json(), "depth_scale": 5000}))
    return folder


@pytest.fixture(scope="module")
def scene() -> RgbdScene:
    return RgbdScene.tabletop(320, 240)


@pytest.fixture(scope="module")
def tum(tmp_path_factory, scene):
    return make_tum(tmp_path_factory.mktemp("tum") / "rgbd", scene)


def _segmenter() -> ObjectSegmenter:
    hsv = {name: cv2.cvtColor(np.uint8([[bgr]]), cv2.COLOR_BGR2HSV)[0, 0].astype(int) for name, bgr in COLOURS.items()}
    ranges = {name: (ColourRange(tuple(np.maximum(c - 10, 0).tolist()), tuple(np.minimum(c + 10, 255).tolist())),)
              for name, c in hsv.items()}
    return ObjectSegmenter(Profile(ranges, {name: 1 for name in ranges}), min_area=0.0005)


def test_a_tum_folder_reads_with_its_depth_and_camera(tum, scene):
    assert is_tum(tum)
    folder = read_tum(tum)
    assert folder.frame_count == FRAMES and (folder.width, folder.height) == (320, 240)
    assert folder.camera.depth_scale == 5000 and np.allclose(folder.camera.up, scene.camera.up)
    assert abs(folder.fps - 30) < 0.1
    truth, _ = scene.render(_boxes(5))
    assert np.nanmax(np.abs(folder.depth(5) - truth)) < 2e-4  # 0.2 mm steps at 5000 per metre


def test_perception_on_a_tum_folder_uses_depth(tum):
    recording = detect_rgbd(read_tum(tum), _segmenter(), domain="kitchen")
    assert recording.camera is not None and all(f.depth is not None for f in recording.frames)
    chain = perceive(recording)
    measured = [r for e in chain.events for r in e.relations if r.source == "depth"]
    assert measured, chain
    last = {(r.type, r.subject, r.object): r.value for r in chain.events[-1].relations}
    hand, cup = (o.id for o in sorted(chain.objects, key=lambda o: o.category != "hand")[:2])
    assert last.get(("contact", *sorted((hand, cup)))) == "T", last


def test_association_pairs_nearest_times_once():
    rgb = np.array([0.0, 0.033, 0.066, 0.1])
    depth = np.array([0.002, 0.034, 0.2])
    assert associate(rgb, depth).tolist() == [0, 1, -1, -1]


@pytest.mark.parametrize(("edit", "loc", "fragment"), [
    (lambda f: (f / "camera.json").unlink(), "camera.json", "cannot be read"),
    (lambda f: (f / "camera.json").write_text('{"fy": 1, "cx": 0, "cy": 0}'), "camera.json: camera.fx",
     "Field required"),
    (lambda f: (f / "depth.txt").unlink(), "depth.txt", "cannot be read"),
    (lambda f: next((f / "depth").iterdir()).unlink(), "depth.txt:", "no such file"),
    (lambda f: (f / "rgb.txt").write_text((f / "rgb.txt").read_text() + "1305031109.0 rgb/x.png extra\n"), "rgb.txt:",
     "timestamp filename"),
    (lambda f: (f / "rgb.txt").write_text((f / "rgb.txt").read_text() + "1305031109.0 ../escape.png\n"), "rgb.txt:",
     "leaves"),
    (lambda f: (f / "depth.txt").write_text("\n".join((f / "depth.txt").read_text().splitlines()[:-3])), "rgb.txt:",
     "no depth within"),
    (lambda f: cv2.imwrite(str(next((f / "depth").iterdir())), np.zeros((240, 320, 3), np.uint8)), "frame",
     "16-bit"),
])
def test_bad_tum_folders_are_named(tmp_path, scene, edit, loc, fragment):
    folder = make_tum(tmp_path / "rgbd", scene, frames=6)
    edit(folder)
    with pytest.raises(ChainError) as caught:
        reader = read_tum(folder)
        for index, _, _ in reader.frames():
            reader.depth(index)
    assert any(p.loc.startswith(loc) and fragment in p.msg for p in caught.value.problems), caught.value.problems
