"""The classical eSEC baseline (evaluation/classical.py) on the knowledge base's scenes."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from evaluation.classical import ROWS, ClassicalESEC, distance, matrix, roles_of
from kb.testing.scenes import pick_and_place
from kb.vocabulary import RELATION_VALUES, SSR_CONVERSE

LABELS = ["approach", "approach", "grasp", "lift", "move", "place", "release"]  # one per event, k = 0..6


def test_roles_are_read_off_the_chain():
    assert roles_of(pick_and_place(4)) == {"hand": "hand", "support": "table", "main": "cup", "other": "bowl_0"}


def test_the_matrix_lines_up_rows_by_role_and_converts_ssr_for_the_other_order():
    chain = pick_and_place(4)
    m = matrix(chain)
    assert m.shape == (len(ROWS), len(chain["events"]), 3)
    main_support = ROWS.index(("main", "support"))
    assert RELATION_VALUES["ssr"][m[main_support, 1, 1]] == "on"        # cup on table, as given
    flipped = copy.deepcopy(chain)
    for event in flipped["events"]:
        for r in event["relations"]:
            if {r["subject"], r["object"]} == {"cup", "table"} and r["type"] == "ssr" and r["value"] == "on":
                r["subject"], r["object"], r["value"] = "table", "cup", "below"
    # given for (table, cup), the row (cup, table) reads the converse, as kb/rules/state.lp does
    assert RELATION_VALUES["ssr"][matrix(flipped)[main_support, 1, 1]] == SSR_CONVERSE["below"] == "above"
    # `around`, written for both orders, stays around (the other order never overwrites a given cell)
    near = copy.deepcopy(chain)
    for event in near["events"]:
        event["relations"] = [r for r in event["relations"] if not (r["type"] == "ssr" and
                              {r["subject"], r["object"]} == {"cup", "table"})]
        event["relations"] += [{"type": "ssr", "subject": a, "object": b, "value": "around", "confidence": 0.9}
                               for a, b in (("cup", "table"), ("table", "cup"))]
    assert {RELATION_VALUES["ssr"][v] for v in matrix(near)[main_support, :, 1]} == {"around"}
    # a role without an object: its rows stay UNK
    assert (matrix({**chain, "objects": chain["objects"][:3]})[ROWS.index(("hand", "other"))] ==
            [len(RELATION_VALUES[t]) - 1 for t in ("contact", "ssr", "dsr")]).all()


@pytest.mark.parametrize(("a", "b", "expected"), [
    (np.zeros((2, 1, 3)), np.zeros((2, 3, 3)), 0.0),                       # padding repeats the last column
    (np.zeros((1, 2, 3)), np.ones((1, 2, 3)), 1.0),                        # every type differs
    (np.array([[[0, 0, 0], [1, 0, 0]]]), np.array([[[0, 0, 0]]]), 1 / 6),  # 1 of 6 type-cells differs
])
def test_distance_pads_the_shorter_with_its_last_column(a, b, expected):
    assert distance(a, b) == pytest.approx(expected)
    assert distance(b, a) == pytest.approx(expected)


def test_nearest_template_recognises_the_scene_it_was_fitted_on():
    chain = pick_and_place(4)
    model = ClassicalESEC().fit([(chain, LABELS)])
    assert model.recognise(chain) == [None, *LABELS[1:]]
    # another scene of the same action, with more distractors: the roles line the rows up
    assert model.recognise(pick_and_place(8)) == [None, *LABELS[1:]]


def test_an_unfitted_model_says_so():
    with pytest.raises(ValueError, match="no templates"):
        ClassicalESEC().recognise(pick_and_place(3))


def test_prediction_ranks_the_followers_of_the_nearest_templates():
    chain = pick_and_place(4)
    model = ClassicalESEC().fit([(chain, LABELS)])
    predicted = model.predict(chain)
    assert predicted[0] == []
    # at each event the nearest template is its own occurrence, whose follower is the next label;
    # the last occurrence (release) has none: the next nearest template (place's) gives its follower
    assert [p[0] for p in predicted[1:6]] == ["grasp", "lift", "move", "place", "release"]
    assert predicted[6][0] == "release"
    assert all(len(p) == len(set(p)) <= 5 for p in predicted)
