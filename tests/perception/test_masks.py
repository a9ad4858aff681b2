"""perception.formats.masks: the COCO RLE codec (compressed counts both ways) and polygon rasterisation."""

from __future__ import annotations

import numpy as np
import pytest

from perception.formats.masks import (
    counts_from_string,
    counts_to_string,
    mask_runs,
    polygons_to_mask,
    rle_decode,
    rle_encode,
)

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


