"""Motion in 3D (DSR): what moves is the object, not the sampling of its points or the part of it
in view (perception.depth_objects.steady_step, perception.relations3d's together test)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from kb.vocabulary import RELATION_VALUES
from perception.config3d import DEFAULT_3D
from perception.depth_points import lattice
from perception.detections import Frame, Recording
from perception.formats import read_detections
from perception.relations import extract
from perception.relations3d import _trend, with_3d
from perception.synthetic import TABLE, RgbdScene
from perception.tracking import build_tracks


@pytest.fixture(scope="module")
def scene() -> RgbdScene:
    return RgbdScene.tabletop(320, 240)


def _dsr(tracks, rel, a, b) -> list[str]:
    return [RELATION_VALUES["dsr"][v] for v in rel.dsr[:, tracks.ids.index(a), tracks.ids.index(b)]]


def test_a_still_table_does_not_move_as_a_hand_passes_over_it(scene):
    # a hand sweeps 15 cm over the table past a cup standing on it: the table's visible pixels
    # change by a few dozen, and with max_points set so that the lattice for that count is
    # 14 pixels on some frames and 15 on others, the table's bounds (its extremes on that lattice)
    # would jump by centimetres from frame to frame. Its motion is read on a power-of-two lattice,
    # the same at every frame, so the table and the cup stay still.
    frames, counts = [], []
    for t in range(16):
        x = -0.3 + 0.04 * t
        depth, labels = scene.render({"cup": ([0.15, 0.0, 0.0], [0.22, 0.07, 0.1]),
                                      "hand": ([x, -0.05, 0.15], [x + 0.1, 0.05, 0.21])})
        counts.append(np.count_nonzero(labels == TABLE))
        frames.append(Frame(t, scene.detections(labels, ["cup", "hand"], ["cup", "hand"]), t / 30, depth))
    config = replace(DEFAULT_3D, max_points=int(np.median(counts) / 14 ** 2))
    steps = {lattice(np.ones(c, bool)[None], 0, 0, c, config)[1] for c in counts}
    assert steps == {14, 15}                                    # the sampling changes within the recording
    tracks = build_tracks(Recording(scene.width, scene.height, frames, 30.0, "kitchen", scene.camera),
                          config3d=config)
    rel = with_3d(tracks, extract(tracks), config3d=config)
    table = tracks.ids.index("table")
    speed = np.linalg.norm(_trend(tracks.space.motion[:, table], 7, 30.0), axis=-1)
    assert speed.max() < 1e-6
    assert set(_dsr(tracks, rel, "cup", "table")) == {"stable"}
    assert np.ptp(tracks.space.centre[:, table, 1]) > 0.005      # what the bounds of each frame's lattice give


def _held(speed_ratio: float) -> dict:
    # a hand carrying a puck 0.5 m/s sideways, the puck's box (as a perception stack gives it)
    # moving at speed_ratio of that: a box drifts with what is seen of the object
    frames = []
    for t in range(20):
        x = 0.05 * t
        frames.append({"frame": t, "detections": [
            {"track": "hand", "category": "hand", "box3d": [x, 0.1, 0.0, x + 0.08, 0.18, 0.08], "score": 0.9},
            {"track": "puck", "category": "puck", "score": 0.9,
             "box3d": [speed_ratio * x, 0.0, 0.0, speed_ratio * x + 0.08, 0.1, 0.08]}]})
    return {"format": "detections/1", "domain": "kitchen", "fps": 10, "up": [0, 0, 1], "frames": frames}


@pytest.mark.parametrize(("ratio", "together"), [(0.92, True), (1.0, True), (0.6, False)])
def test_a_held_object_moves_together_within_a_share_of_its_speed(ratio, together):
    # 0.92: a relative speed of 0.04 m/s at 0.5 m/s, what a hand's pads covering the puck do to
    # its seen centre: together. 0.6: 0.2 m/s apart, not together (the pair separates)
    tracks = build_tracks(read_detections(_held(ratio)))
    rel = with_3d(tracks, extract(tracks))
    values = _dsr(tracks, rel, "hand", "puck")[5:15]
    assert (set(values) == {"moving_together"}) == together, values


def _over(width: float, dx: float, dz: float) -> dict:
    # a hand 20 cm over the middle of a box `width` metres wide, moving dx sideways and dz up per frame
    frames = []
    for t in range(20):
        x, z = dx * t, 0.25 + dz * t
        frames.append({"frame": t, "detections": [
            {"track": "hand", "category": "hand", "score": 0.9,
             "box3d": [x - 0.04, -0.04, z, x + 0.04, 0.04, z + 0.08]},
            {"track": "table", "category": "table", "score": 0.9,
             "box3d": [-width / 2, -width / 2, 0.0, width / 2, width / 2, 0.05]}]})
    return {"format": "detections/1", "domain": "kitchen", "fps": 10, "up": [0, 0, 1], "frames": frames}


@pytest.mark.parametrize(("width", "dx", "dz", "expected"), [
    (1.2, 0.05, 0.0, "stable"),            # sideways over a surface: its height over it stays
    (1.2, 0.0, -0.01, "getting_close"),    # coming down onto it
    (1.2, 0.0, 0.01, "moving_apart"),      # rising from it
    (0.3, 0.05, 0.0, "moving_apart"),      # sideways away from an object narrower than surface_width
])
def test_dsr_with_a_surface_is_the_height_over_it(width, dx, dz, expected):
    tracks = build_tracks(read_detections(_over(width, dx, dz)))
    rel = with_3d(tracks, extract(tracks))
    assert set(_dsr(tracks, rel, "hand", "table")[5:15]) == {expected}
