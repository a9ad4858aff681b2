"""perception.formats.coco: COCO detection results (with or without images and categories) as a Recording."""

from __future__ import annotations

import numpy as np
import pytest

from kb.errors import ChainError
from perception.formats import (
    read_coco_results,
    read_detections,
)
from perception.formats.masks import (
    rle_encode,
)

# --- COCO results -------------------------------------------------------------------------------

RESULTS = [
    {"image_id": 7, "category_id": 1, "bbox": [10, 20, 30, 40], "score": 0.8},
    {"image_id": 9, "category_id": 2, "bbox": [0, 0, 4, 4], "score": 0.6,
     "segmentation": rle_encode(np.zeros((8, 8), bool))},
    {"image_id": 7, "category_id": 2, "bbox": [2, 2, 3, 3], "score": 0.5,
     "segmentation": [[2, 2, 5, 2, 5, 5, 2, 5]], "id": 3, "area": 16, "iscrowd": 0},
]
IMAGES = [{"id": 9, "file_name": "0001.jpg"}, {"id": 7, "file_name": "0002.jpg"}, {"id": 8, "file_name": "0003.jpg"}]
CATEGORIES = [{"id": 1, "name": "hand"}, {"id": 2, "name": "cup"}]


def test_coco_results_with_images_and_categories():
    rec = read_coco_results(RESULTS, width=8, height=8, images=IMAGES, categories=CATEGORIES, fps=10)
    assert [f.index for f in rec] == [0, 1, 2] and [len(f.detections) for f in rec] == [1, 2, 0]
    second = rec.frames[1].detections
    assert second.category.tolist() == ["hand", "cup"]
    assert second.xyxy.tolist() == [[10, 20, 40, 60], [2, 2, 5, 5]]  # [x, y, w, h] -> [x1, y1, x2, y2]
    assert second.mask.sum(axis=(1, 2)).tolist() == [0, 16]
    assert rec.frames[0].detections.mask.shape == (1, 8, 8) and rec.frames[1].time == 0.1


def test_coco_results_alone():
    rec = read_detections(RESULTS + [{"image_id": 9, "category_id": 5, "bbox": [1, 1, 1, 1], "track_id": 4}],
                          width=8, height=8)
    assert [f.index for f in rec] == [7, 9]  # the image ids are the frames
    assert rec.frames[1].detections.category.tolist() == ["2", "5"]
    assert rec.frames[1].detections.track.tolist() == ["", "4"]
    assert rec.frames[1].detections.confidence.tolist()[1] == 1.0


@pytest.mark.parametrize(("row", "loc", "fragment"), [
    ({"bbox": [1, 2, 3]}, "results[0].bbox", "4 numbers [x, y, width, height]"),
    ({"bbox": [1, 2, -3, 4]}, "results[0].bbox", "width and height must be >= 0"),
    ({"score": -0.1}, "results[0].score", "greater than or equal to 0"),
    ({"image_id": 99}, "results[0].image_id", "99 is not the id of an image"),
    ({"category_id": 99}, "results[0].category_id", "99 is not a category id"),
    ({"segmentation": {"size": [4, 4], "counts": "0"}}, "results[0].segmentation.size", "size must equal"),
    ({"segmentation": [[1, 2, 3]]}, "results[0].segmentation[0]", "at least 3 points"),
    ({"segmentation": "x"}, "results[0].segmentation", "valid list"),
])
def test_bad_coco_results(row, loc, fragment):
    with pytest.raises(ChainError) as caught:
        read_coco_results([{**RESULTS[0], **row}], width=8, height=8, images=IMAGES, categories=CATEGORIES)
    assert any(p.loc == loc and fragment in p.msg for p in caught.value.problems), caught.value.problems


def test_coco_results_need_a_size():
    with pytest.raises(ChainError, match="pass width= and height="):
        read_detections(RESULTS)


