"""3D relations where the camera does not see everything: a foot hidden behind a rim, a support
whose rim rises beside the object over it (perception.depth_objects.hidden_ends,
perception.depth_pairs.tops;
perception.relations3d._completed, _rests)."""

from __future__ import annotations

import numpy as np
import pytest

from kb.vocabulary import RELATION_VALUES
from perception.depth import depth_geometry
from perception.depth_objects import HIDDEN_FOOT
from perception.depth_pairs import LEVEL
from perception.detections import Frame, Recording
from perception.relations import extract
from perception.relations3d import with_3d
from perception.synthetic import TABLE, RgbdScene
from perception.tracking import build_tracks


@pytest.fixture(scope="module")
def scene() -> RgbdScene:
    return RgbdScene.tabletop(320, 240)


def _relations(scene, boxes_at, names, categories, frames=20, table_parts=()):
    """Relations of a recording of boxes_at(t); the boxes named in table_parts are the table's."""
    out = []
    for t in range(frames):
        boxes = boxes_at(t)
        depth, labels = scene.render(boxes)
        for name in table_parts:
            labels[labels == list(boxes).index(name)] = TABLE
        out.append(Frame(t, scene.detections(labels, names, categories), t / 30, depth))
    tracks = build_tracks(Recording(scene.width, scene.height, out, 30.0, "kitchen", scene.camera))
    return tracks, with_3d(tracks, extract(tracks)), out


def _value(tracks, rel, kind, t, a, b):
    return RELATION_VALUES[kind][rel.of(kind)[0][t, tracks.ids.index(a), tracks.ids.index(b)]]


def _post(z0):
    # a 10 cm wide post 30 cm tall standing (z0 = 0) or hanging (z0 > 0) behind a 15 cm rim
    return lambda t: {"post": ([-0.05, 0.1, z0], [0.05, 0.2, z0 + 0.3]), "rim": ([-0.3, -0.1, 0.0], [0.3, -0.05, 0.15])}


def test_a_fixture_whose_foot_is_hidden_stands_on_what_is_under_it(scene):
    tracks, rel, frames = _relations(scene, _post(0.0), ["post", "rim"], ["object", "object"])
    d = frames[0].detections
    geometry = depth_geometry(d, frames[0].depth, scene.camera, np.asarray(scene.camera.up))
    assert geometry.hidden[list(d.track).index("post")] & HIDDEN_FOOT     # the rim cuts its silhouette off
    assert not geometry.hidden[list(d.track).index("rim")] & HIDDEN_FOOT  # the rim's own foot is in view
    for t in (0, 10, 19):
        assert _value(tracks, rel, "contact", t, "post", "table") == "T"
        assert _value(tracks, rel, "ssr", t, "post", "table") == "on"


def test_an_object_in_full_view_keeps_its_measured_clearance(scene):
    # the same post 4 cm up in front of the rim (its foot in view): apart from the table
    tracks, rel, _ = _relations(scene, lambda t: {"post": ([-0.05, -0.3, 0.04], [0.05, -0.2, 0.34]),
                                                  "rim": ([-0.3, -0.1, 0.0], [0.3, -0.05, 0.15])},
                                ["post", "rim"], ["object", "object"])
    for t in (0, 19):
        assert _value(tracks, rel, "contact", t, "post", "table") == "N"
        assert _value(tracks, rel, "ssr", t, "post", "table") == "above"


def test_a_rim_beside_a_hand_is_not_the_level_under_it(scene):
    # a hand 5 cm over the table top, a 12 cm wall of the table 2 cm beside it (within its margin)
    boxes = lambda t: {"hand": ([-0.05, 0.0, 0.05], [0.05, 0.1, 0.11]),  # noqa: E731
                       "wall": ([0.07, -0.2, 0.0], [0.09, 0.3, 0.12])}
    tracks, rel, _ = _relations(scene, boxes, ["hand", "wall"], ["hand", "object"], frames=5, table_parts=("wall",))
    assert "wall" not in tracks.ids
    assert tracks.space.top[0, tracks.ids.index("hand"), tracks.ids.index("table")] < 2 * LEVEL
    for t in (0, 4):
        assert _value(tracks, rel, "ssr", t, "hand", "table") == "above"
        assert _value(tracks, rel, "contact", t, "hand", "table") == "N"


def test_around_is_nearness_of_the_centres(scene):
    # a hand 5 cm from a long box's end (the centres 45 cm apart), and a cup 3 cm beside the hand
    # on its other side (the centres 9.5 cm apart)
    boxes = lambda t: {"hand": ([-0.05, 0.0, 0.02], [0.05, 0.1, 0.08]),  # noqa: E731
                       "box": ([0.10, -0.05, 0.0], [0.90, 0.15, 0.06]),
                       "cup": ([-0.15, 0.01, 0.0], [-0.08, 0.09, 0.1])}
    tracks, rel, _ = _relations(scene, boxes, ["hand", "box", "cup"], ["hand", "box", "cup"], frames=5)
    assert _value(tracks, rel, "ssr", 2, "hand", "box") == "none"
    assert _value(tracks, rel, "ssr", 2, "hand", "cup") == "around"
