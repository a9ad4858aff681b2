"""Contact, SSR and DSR on table-driven geometric cases, their priority, confidences and scale."""

from __future__ import annotations

import numpy as np
import pytest

from kb.vocabulary import RELATION_VALUES
from perception.config import PerceptionConfig
from perception.relations import extract
from perception.tracks import Tracks

W, H = 640, 480


def tracks(boxes: dict[str, list], categories: dict[str, str] | None = None, fps: float = 30.0,
           scores: dict[str, float] | None = None, size: tuple[int, int] = (W, H)) -> Tracks:
    """Tracks from per-object box lists (None = not observed at that frame)."""
    ids = list(boxes)
    t = len(next(iter(boxes.values())))
    xyxy = np.full((t, len(ids), 4), np.nan, np.float32)
    score = np.zeros((t, len(ids)), np.float32)
    for j, i in enumerate(ids):
        for f, box in enumerate(boxes[i]):
            if box is not None:
                xyxy[f, j] = box
                score[f, j] = (scores or {}).get(i, 0.9)
    cats = np.array([(categories or {}).get(i, i) for i in ids])
    return Tracks(ids, cats, np.arange(t), np.arange(t) / fps, xyxy, score, *size)


def value(rel, kind: str, t: int, i: int, j: int) -> str:
    values, _ = rel.of(kind)
    return RELATION_VALUES[kind][values[t, i, j]]


def still(box, n=1):
    return [box] * n


STATIC = [
    # name, box of a, box of b, contact, ssr(a, b)
    ("apart", [0, 0, 40, 40], [300, 300, 340, 340], "N", "none"),
    ("side by side", [100, 100, 150, 150], [151, 100, 201, 150], "T", "around"),
    ("near, not touching", [100, 100, 150, 150], [165, 100, 215, 150], "N", "around"),
    ("inside", [210, 210, 230, 230], [200, 200, 300, 300], "T", "inside"),
    ("on", [110, 60, 150, 100], [100, 100, 200, 140], "T", "on"),
    ("above", [110, 0, 150, 40], [100, 100, 200, 140], "N", "above"),
    ("below", [110, 200, 150, 240], [100, 100, 200, 140], "N", "below"),
    ("inside wins over on", [120, 110, 140, 130], [100, 100, 200, 140], "T", "inside"),
]


@pytest.mark.parametrize(("name", "a", "b", "contact", "ssr"), STATIC, ids=[c[0] for c in STATIC])
def test_static_relations(name, a, b, contact, ssr):
    rel = extract(tracks({"a": still(a, 2), "b": still(b, 2)}))
    assert value(rel, "contact", 1, 0, 1) == contact == value(rel, "contact", 1, 1, 0)
    assert value(rel, "ssr", 1, 0, 1) == ssr
    assert 0.5 * 0.9 <= rel.ssr_conf[1, 0, 1] <= 0.9  # min(s_i, s_j) * g, g in [0.5, 1]


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_scale_invariance(factor):
    for _, a, b, contact, ssr in STATIC:
        rel = extract(tracks({"a": still(np.array(a) * factor, 2), "b": still(np.array(b) * factor, 2)},
                             size=(round(W * factor), round(H * factor))))
        assert (value(rel, "contact", 1, 0, 1), value(rel, "ssr", 1, 0, 1)) == (contact, ssr)


def test_unobserved_is_unknown_with_zero_confidence():
    rel = extract(tracks({"a": [[0, 0, 10, 10], None], "b": still([20, 0, 30, 10], 2)}))
    for kind in ("contact", "ssr", "dsr"):
        assert value(rel, kind, 1, 0, 1) == "UNK"
        assert rel.of(kind)[1][1, 0, 1] == 0


def test_confidence_follows_the_detection_scores():
    rel = extract(tracks({"a": still([100, 100, 150, 150], 2), "b": still([151, 100, 201, 150], 2)},
                         scores={"a": 0.4, "b": 0.9}))
    assert rel.contact_conf[1, 0, 1] <= 0.4


def moving(start, velocity, n, size=(40, 40)):
    return [[start[0] + velocity[0] * f, start[1] + velocity[1] * f,
             start[0] + velocity[0] * f + size[0], start[1] + velocity[1] * f + size[1]] for f in range(n)]


DYNAMIC = [
    # name, a's boxes, b's boxes, categories, dsr at the last frame
    ("getting close", moving((0, 100), (4, 0), 20), still([400, 100, 440, 140], 20), {}, "getting_close"),
    ("moving apart", moving((300, 100), (4, 0), 20), still([240, 100, 280, 140], 20), {}, "moving_apart"),
    ("stable", still([0, 100, 40, 140], 20), still([400, 100, 440, 140], 20), {}, "stable"),
    ("moving together", moving((0, 100), (4, 0), 20), moving((41, 100), (4, 0), 20), {"a": "hand"},
     "moving_together"),
    ("fixed moving together", moving((0, 100), (4, 0), 20), moving((41, 100), (4, 0), 20), {},
     "fixed_moving_together"),
    ("halting together", moving((0, 100), (4, 0), 16) + still([60, 100, 100, 140], 12),
     still([101, 100, 141, 140], 28), {"a": "hand"}, "halting_together"),
]


@pytest.mark.parametrize(("name", "a", "b", "categories", "dsr"), DYNAMIC, ids=[c[0] for c in DYNAMIC])
def test_dynamic_relations(name, a, b, categories, dsr):
    rel = extract(tracks({"a": a, "b": b}, categories))
    assert value(rel, "dsr", len(a) - 1, 0, 1) == dsr == value(rel, "dsr", len(a) - 1, 1, 0)


def test_dynamic_relations_do_not_depend_on_the_frame_rate():
    for fps, step in ((15, 8), (60, 2)):
        n = int(20 * 30 / fps) if fps < 30 else 40
        rel = extract(tracks({"a": moving((0, 100), (step, 0), n), "b": still([400, 100, 440, 140], n)}, fps=fps))
        assert value(rel, "dsr", n - 1, 0, 1) == "getting_close"


SURFACE = [0, 300, 640, 480]  # a table covering 37% of the frame


def test_resting_on_a_surface_and_lifted_over_it():
    cup_rest = [300, 320, 340, 370]  # lower edge inside the table's box
    hand = [259, 320, 299, 360]       # touching the cup's left side
    up = [[300, 320 - 6 * f, 340, 370 - 6 * f] for f in range(12)]
    hand_up = [[259, 320 - 6 * f, 299, 360 - 6 * f] for f in range(12)]
    rel = extract(tracks({"hand": still(hand, 10) + hand_up, "cup": still(cup_rest, 10) + up,
                          "table": still(SURFACE, 22)}))
    assert (value(rel, "contact", 9, 1, 2), value(rel, "ssr", 9, 1, 2)) == ("T", "on")
    assert value(rel, "ssr", 9, 2, 1) == "below"
    assert (value(rel, "contact", 21, 1, 2), value(rel, "ssr", 21, 1, 2)) == ("N", "above")
    assert value(rel, "contact", 9, 0, 2) == "UNK"  # a hand over a table: boxes cannot tell
    assert value(rel, "ssr", 9, 0, 2) == "above"


@pytest.mark.parametrize("support", [0.6, 0.8, 1.0])
def test_the_fixed_supports_come_from_the_config(support):
    """A hand over a table and a cup beside it: their SSR supports are config fields, not constants."""
    boxes = {"hand": still([259, 320, 299, 360], 3), "cup": still([300, 100, 340, 150], 3), "table": still(SURFACE, 3)}
    config = PerceptionConfig(hand_over_support=support, off_surface_support=support)
    rel = extract(tracks(boxes, scores={"hand": 1.0, "cup": 1.0, "table": 1.0}), config)
    assert value(rel, "ssr", 2, 0, 2) == "above"
    assert rel.ssr_conf[2, 0, 2] == pytest.approx(support) == rel.ssr_conf[2, 2, 0]
    assert (value(rel, "contact", 2, 1, 2), rel.contact_conf[2, 1, 2]) == ("N", pytest.approx(support))


@pytest.mark.parametrize("field", ["mask_support", "off_surface_support", "hand_over_support"])
def test_a_support_below_the_least_support_is_refused(field):
    with pytest.raises(ValueError, match=field):
        PerceptionConfig(**{field: 0.4})


def test_an_unheld_object_moving_over_a_surface_still_rests_on_it():
    slide = [[100 + 5 * f, 320, 140 + 5 * f, 370] for f in range(20)]  # pushed by nothing we see
    rel = extract(tracks({"box": slide, "table": still(SURFACE, 20)}))
    assert value(rel, "contact", 19, 0, 1) == "T"
