"""COCO-style detection *results* (what ``COCO.loadRes`` reads and detectron2 or mmdet write) as a Recording.

    [{"image_id": 42, "category_id": 1, "bbox": [x, y, width, height], "score": 0.9,
      "segmentation": {"size": [h, w], "counts": "..."}  or  [[x1, y1, x2, y2, ...], ...]}, ...]

Frames: given ``images`` (the ``images`` list of the COCO annotation file, in temporal order),
image ``images[i]["id"]`` is frame ``i`` and every listed image is a frame, with results or
without. Otherwise the image id itself is the frame number: results leave out the images where
nothing was found, so numbering the ids that do appear would shift the later frames.

Categories: ``categories`` (the annotation file's ``[{"id", "name"}, ...]``) names them, otherwise
the id is the name (``"1"``). Results carry no image size, so ``width`` and ``height`` are required.

A score defaults to 1, so the ``annotations`` of a ground-truth file read as well; other keys
(``id``, ``area``, ``iscrowd``) are ignored. A ``track_id``, as video instance segmentation
results carry, becomes the track.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any

import numpy as np
from pydantic import Field, NonNegativeInt, field_validator

from kb.errors import ChainError, Problem
from kb.vocabulary import DEFAULT_DOMAIN
from perception.detections import Frame, Recording
from perception.formats.common import Coordinate, Lenient, detections_of, load, validate
from perception.formats.detections_json import Rle, Score, decode_mask
from perception.formats.masks import polygons_to_mask


class Result(Lenient):
    image_id: NonNegativeInt
    category_id: int
    bbox: list[Coordinate]
    score: Score = 1.0
    segmentation: Any = None
    track_id: Annotated[str, Field(coerce_numbers_to_str=True)] = ""

    @field_validator("bbox")
    @classmethod
    def _bbox(cls, bbox: list[float]) -> list[float]:
        if len(bbox) != 4:
            raise ValueError(f"bbox must be 4 numbers [x, y, width, height], got {len(bbox)}")
        if bbox[2] < 0 or bbox[3] < 0:
            raise ValueError(f"bbox width and height must be >= 0, got {bbox}")
        return bbox


class Image(Lenient):
    id: int


class Category(Lenient):
    id: int
    name: Annotated[str, Field(min_length=1)]


def _segmentation(seg: Any, height: int, width: int, where: str, problems: list[Problem]) -> np.ndarray | None:
    """The mask of an RLE dict or a list of flat polygons; None (and a problem) where it is malformed."""
    if seg is None:
        return None
    try:
        if isinstance(seg, dict):
            return decode_mask(validate(Rle, seg, where), height, width, where, problems)
        polygons = validate(list[list[Coordinate]], seg, where)
    except ChainError as exc:
        problems.extend(exc.problems)
        return None
    bad = [k for k, p in enumerate(polygons) if len(p) < 6 or len(p) % 2]
    problems.extend(Problem(f"{where}[{k}]", "a polygon must be [x1, y1, x2, y2, ...] with at least 3 points")
                    for k in bad)
    return None if bad else polygons_to_mask(polygons, height, width)


def read_coco_results(results: Any, *, width: int, height: int, images: Sequence[Any] | None = None,
                      categories: Sequence[Any] | None = None, fps: float | None = None,
                      domain: str = DEFAULT_DOMAIN) -> Recording:
    """COCO results (a path or the decoded list) as a :class:`Recording` of ``width`` x ``height`` frames."""
    rows = validate(list[Result], load(results), "results")
    problems: list[Problem] = []
    if images is None:
        frame_of = {r.image_id: r.image_id for r in rows}
    else:
        frame_of = {}
        for i, image in enumerate(validate(list[Image], images, "images")):
            if image.id in frame_of:
                problems.append(Problem(f"images[{i}].id", f"duplicate image id {image.id}"))
            frame_of.setdefault(image.id, i)
    names = None if categories is None else {c.id: c.name for c in validate(list[Category], categories, "categories")}
    by_frame: dict[int, list[tuple[Result, np.ndarray | None]]] = {frame: [] for frame in frame_of.values()}
    for i, row in enumerate(rows):
        if row.image_id not in frame_of:
            problems.append(Problem(f"results[{i}].image_id", f"{row.image_id} is not the id of an image in images"))
        elif names is not None and row.category_id not in names:
            problems.append(Problem(f"results[{i}].category_id", f"{row.category_id} is not a category id"))
        else:
            mask = _segmentation(row.segmentation, height, width, f"results[{i}].segmentation", problems)
            by_frame[frame_of[row.image_id]].append((row, mask))
    frames = []
    for index in sorted(by_frame):
        entries = [row for row, _ in by_frame[index]]
        detections = detections_of(
            [[x, y, x + w, y + h] for x, y, w, h in (row.bbox for row in entries)], [row.score for row in entries],
            [str(row.category_id) if names is None else names[row.category_id] for row in entries],
            [row.track_id for row in entries], masks=[mask for _, mask in by_frame[index]])
        frames.append(Frame(index, detections, None if fps is None else index / fps))
    if problems:
        raise ChainError(problems)
    return Recording(width, height, frames, fps, domain)
