"""What the readers of every detection format share: reading JSON, validating it with errors that
name each field, numbering repeated track names, and one frame's Detections from per-detection lists.

    data = load(path)                                    # decoded JSON, or a ChainError naming the file
    doc = validate(Model, data, where="annotations")     # or a ChainError per field
    Detections = detections_of(boxes, scores, categories, tracks, masks=masks)
"""

from __future__ import annotations

import json
import os
from collections import Counter
from collections.abc import Iterable, Sequence
from functools import cache
from pathlib import Path
from typing import Annotated, Any, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from kb.errors import ChainError, Problem
from perception.detections import Detections

T = TypeVar("T")

Coordinate = Annotated[float, Field(allow_inf_nan=False)]


class Lenient(BaseModel):
    """Base of the dataset formats' models: their fields beyond those read are ignored, not refused."""

    model_config = ConfigDict(extra="ignore", frozen=True)


def load(source: Any) -> Any:
    """Decoded JSON: a ``str`` or path is read as a file, anything else is taken as decoded already."""
    if not isinstance(source, str | os.PathLike):
        return source
    try:
        return json.loads(Path(source).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ChainError([Problem(str(source), f"cannot be read: {exc.strerror or exc}")]) from exc
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError
        raise ChainError([Problem(str(source), f"is not a JSON file: {exc}")]) from exc


def _loc(parts: Iterable[Any], out: str = "") -> str:
    """``frames[3].detections[1].box`` from pydantic's ``('frames', 3, 'detections', 1, 'box')``, after ``out``."""
    for part in parts:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


@cache
def _adapter(kind: Any) -> TypeAdapter:
    return TypeAdapter(kind)


def validate(kind: type[T], data: Any, where: str = "") -> T:
    """``data`` validated as ``kind`` (a model, or a type of them), or a ChainError naming each field under ``where``.

    As in :func:`kb.schema.parse_chain`, pydantic's internal tags (``function-after[...]``) are
    dropped from the location and the ``Value error,`` prefix from the message.
    """
    try:
        return _adapter(kind).validate_python(data)
    except ValidationError as exc:
        problems = [Problem(_loc((p for p in err["loc"] if not (isinstance(p, str) and "[" in p)), where),
                            err["msg"].removeprefix("Value error, ")) for err in exc.errors()]
        raise ChainError(problems) from exc


def unique_tracks(names: Iterable[str]) -> list[str]:
    """``names`` with repeats numbered (``plate``, ``plate_2``), since track ids must differ within a frame."""
    seen: Counter[str] = Counter()
    out = []
    for name in names:
        seen[name] += 1
        out.append(name if seen[name] == 1 else f"{name}_{seen[name]}")
    return out


def detections_of(boxes: Sequence[Any], scores: Sequence[float], categories: Sequence[str], tracks: Sequence[str], *,
                  masks: Sequence[np.ndarray | None] | None = None,
                  keypoints: Sequence[Any] | None = None, box3d: np.ndarray | None = None) -> Detections:
    """One frame's :class:`Detections` from per-detection lists; a mask or keypoints may be None.

    Rows without a mask get an empty one and rows without keypoints NaN points, as long as any
    row of the frame has them; the point count is the largest given.
    """
    if not boxes:
        return Detections.empty()
    mask = None
    if masks is not None and any(m is not None for m in masks):
        shape = next(m.shape for m in masks if m is not None)
        mask = np.stack([np.zeros(shape, bool) if m is None else m for m in masks])
    points = None
    if keypoints is not None and any(k is not None and len(k) for k in keypoints):
        points = np.full((len(boxes), max(len(k) for k in keypoints if k is not None), 3), np.nan, np.float32)
        for row, given in zip(points, keypoints, strict=True):
            if given is not None and len(given):
                row[: len(given)] = given
    return Detections(np.asarray(boxes, np.float32), np.asarray(scores, np.float32), np.asarray(categories, str),
                      np.asarray(tracks, str), mask, points, box3d)
