"""Contact of stacked objects in 3D: one's bottom level with the other's top (perception.relations3d),
the top read off a face in view or off an edge (perception.depth_pairs.tops, Geometry.top_face)."""

from __future__ import annotations

import numpy as np
import pytest

from kb.vocabulary import RELATION_VALUES
from perception.config3d import DEFAULT_3D
from perception.depth import depth_geometry
from perception.detections import Frame, Recording
from perception.relations import extract
from perception.relations3d import with_3d
from perception.synthetic import TABLE, RgbdScene
from perception.tracking import build_tracks

CUP = ([-0.04, -0.04, 0.0], [0.04, 0.04, 0.1])
HAND_ON_CUP = ([-0.05, -0.05, 0.1], [0.05, 0.05, 0.18])


@pytest.fixture(scope="module")
def scene() -> RgbdScene:
    return RgbdScene.tabletop(320, 240)


def _geometry(scene, boxes, names):
    depth, labels = scene.render(boxes)
    detections = scene.detections(labels, names, names)
    return list(detections.track), depth_geometry(detections, depth, scene.camera, np.asarray(scene.camera.up)), depth


def test_a_top_in_view_is_a_face_a_top_under_a_hand_is_not(scene):
    ids, g, _ = _geometry(scene, {"cup": CUP, "hand": HAND_ON_CUP}, ["cup", "hand"])
    cup, hand, table = ids.index("cup"), ids.index("hand"), ids.index("table")
    assert g.top_face[cup, table]          # the table round the cup, in view
    assert not g.top_face[hand, cup]       # the cup's top is under the hand: its rim, seen from the side


def test_a_level_off_a_face_takes_no_spacing_tolerance(scene):
    # a block 4 cm over the table, its bottom then read 8 mm over the table's face (past
    # contact_gap, within contact_gap plus the points' spacing): apart where the table's top is a
    # face in view, touching where the same level came off an edge
    frames = []
    for t in range(5):
        depth, labels = scene.render({"block": ([-0.05, -0.05, 0.04], [0.05, 0.05, 0.1])})
        frames.append(Frame(t, scene.detections(labels, ["block"], ["block"]), t / 30, depth))
    tracks = build_tracks(Recording(scene.width, scene.height, frames, 30.0, "kitchen", scene.camera))
    space, (i, j) = tracks.space, (tracks.ids.index("block"), tracks.ids.index("table"))
    assert space.top_face[:, i, j].all()
    space.lo[:, i, 2] = space.top[:, i, j] + space.noise[:, i, j] + DEFAULT_3D.contact_gap + 0.003
    assert np.all(space.tolerance[:, i, j] > 0.003)
    assert np.all(space.gap[:, i, j] > DEFAULT_3D.contact_gap + space.tolerance[:, i, j])

    def contact() -> set[str]:
        return {RELATION_VALUES["contact"][v] for v in with_3d(tracks, extract(tracks)).contact[:, i, j]}
    assert contact() == {"N"}
    space.top_face[:, i, j] = False
    assert contact() == {"T"}


def test_the_level_under_a_hidden_footprint_is_read_near_it(scene):
    # a hand 3 cm over the table behind a 10 cm rail: the table under it and in front of it is
    # hidden; the table's bounds reach 20 cm up (its back), the level beside the rail is its top
    boxes = {"hand": ([-0.015, 0.0, 0.03], [0.015, 0.02, 0.12]), "rail": ([-0.03, -0.03, 0.0], [0.03, -0.02, 0.1]),
             "back": ([-0.5, 0.3, 0.0], [0.5, 0.32, 0.2])}
    frames = []
    for t in range(5):
        depth, labels = scene.render(boxes)
        labels[labels == list(boxes).index("back")] = TABLE
        frames.append(Frame(t, scene.detections(labels, ["hand", "rail"], ["hand", "rail"]), t / 30, depth))
    tracks = build_tracks(Recording(scene.width, scene.height, frames, 30.0, "kitchen", scene.camera))
    rel = with_3d(tracks, extract(tracks))
    i, j = tracks.ids.index("hand"), tracks.ids.index("table")
    assert tracks.space.hi[2, j, 2] - tracks.space.top[2, i, j] > 0.15      # the level, not the bounds
    assert RELATION_VALUES["ssr"][rel.ssr[2, i, j]] == "above"
    assert RELATION_VALUES["contact"][rel.contact[2, i, j]] == "N"
