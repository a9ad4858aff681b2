"""``inside`` in 3D: enclosed by walls that rise over the object's foot (perception.depth_pairs.is_enclosed),
not by the surface it stands on."""

from __future__ import annotations

import numpy as np
import pytest

from kb.vocabulary import RELATION_VALUES
from perception.depth_pairs import is_enclosed
from perception.detections import Frame, Recording
from perception.relations import extract
from perception.relations3d import with_3d
from perception.synthetic import TABLE, RgbdScene
from perception.tracking import build_tracks

CUP = ([-0.03, -0.03, 0.0], [0.03, 0.03, 0.05])
# a bin 12 cm square, 8 cm tall, its four walls 1 cm thick (one object in the image): the cup's
# foot hidden in it
WALLS = {"wall_l": ([-0.06, -0.06, 0.0], [-0.05, 0.06, 0.08]), "wall_r": ([0.05, -0.06, 0.0], [0.06, 0.06, 0.08]),
         "wall_f": ([-0.06, -0.06, 0.0], [0.06, -0.05, 0.08]), "wall_b": ([-0.06, 0.05, 0.0], [0.06, 0.06, 0.08])}
# the table's back, rising 20 cm behind the cup (the table's bounds then hold the cup, as a
# table's walls or far edge do in a recording)
BACK = {"back": ([-0.5, 0.3, 0.0], [0.5, 0.32, 0.2])}


@pytest.fixture(scope="module")
def scene() -> RgbdScene:
    return RgbdScene.tabletop(320, 240, elevation=60.0)


def _ssr(scene, boxes, names, categories, merge=()):
    """SSR of a still scene of boxes over 5 frames; the boxes named in ``merge`` are one object,
    the last of ``names``; the back is the table's."""
    frames = []
    boxes = {**boxes, **BACK}
    for t in range(5):
        depth, labels = scene.render(boxes)
        for name in merge:
            labels[labels == list(boxes).index(name)] = len(names) - 1
        labels[labels == list(boxes).index("back")] = TABLE
        frames.append(Frame(t, scene.detections(labels, names, categories), t / 30, depth))
    tracks = build_tracks(Recording(scene.width, scene.height, frames, 30.0, "kitchen", scene.camera))
    rel = with_3d(tracks, extract(tracks))
    return lambda a, b: RELATION_VALUES["ssr"][rel.ssr[2, tracks.ids.index(a), tracks.ids.index(b)]]


def _ring(z: float, half: float = 0.08, step: float = 0.005) -> np.ndarray:
    """Points of a horizontal square ring at height z round the box +-0.03 (to +-half)."""
    x, y = np.meshgrid(np.arange(-half, half, step), np.arange(-half, half, step))
    out = (np.abs(x) > 0.035) | (np.abs(y) > 0.035)
    return np.stack([x[out], y[out], np.full(out.sum(), z)], 1)


@pytest.mark.parametrize(("z", "foot_seen", "enclosed"), [
    (0.002, True, False),    # the table round a mug, read 2 mm over its foot: its support
    (0.05, True, True),      # a rim 5 cm up all round it: walls
    (0.002, False, True),    # a foot hidden: its lowest point seen is where the walls hide it
])
def test_walls_rise_over_a_seen_foot(z, foot_seen, enclosed):
    lo, hi = np.array([-0.03, -0.03, 0.0]), np.array([0.03, 0.03, 0.1])
    assert is_enclosed(lo, hi, _ring(z), foot_seen) == enclosed


def test_a_cup_in_a_bin_is_inside_it(scene):
    ssr = _ssr(scene, {"cup": CUP, **WALLS}, ["cup", "bin"], ["cup", "bin"], merge=WALLS)
    assert ssr("cup", "bin") == "inside"
