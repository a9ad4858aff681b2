"""Binary masks as COCO run-length encodings and as polygons.

COCO RLE (``pycocotools.mask``, ``maskApi.c``) flattens an ``(h, w)`` mask in column-major
(Fortran) order and stores the lengths of alternating runs, zeros first (so a mask whose first
pixel is set starts with a run of length 0). ``counts`` is either that list of integers
("uncompressed", used for crowd annotations) or a compact string: each count, after the first
three, is stored as the difference to the count two places before (runs of the same value
have similar lengths), and every number is written as little-endian groups of 5 bits, one
character ``48 + group`` per group, bit 0x20 meaning "more groups follow" and bit 0x10 of the
last group its sign. Both are implemented here in numpy, so reading a detector's output needs
no pycocotools.

    rle = rle_encode(mask)            # {"size": [h, w], "counts": "..."}
    assert (rle_decode(rle) == mask).all()
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import cv2
import numpy as np

_GROUPS = 13  # 5-bit groups in an int64, the most a count can need


def _string_to_numbers(counts: str) -> np.ndarray:
    """The signed numbers of a compressed ``counts`` string, decoded for all characters at once."""
    if not counts.isascii():
        raise ValueError("counts string has characters outside '0'..'o'")
    codes = np.frombuffer(counts.encode("ascii"), np.uint8).astype(np.int64) - 48
    if codes.size == 0:
        return codes
    if np.any((codes < 0) | (codes > 63)):
        raise ValueError("counts string has characters outside '0'..'o'")
    last = (codes & 0x20) == 0  # the final group of each number
    if not last[-1]:
        raise ValueError("counts string ends inside a number")
    starts = np.flatnonzero(np.r_[True, last[:-1]])
    number = np.cumsum(np.r_[0, last[:-1]])  # which number each character belongs to
    shift = 5 * (np.arange(codes.size) - starts[number])
    values = np.add.reduceat((codes & 0x1F) << shift, starts)
    # a set sign bit in the last group sign-extends: x | (-1 << bits) == x - 2**bits for 0 <= x < 2**bits
    ends = codes[last]
    return values - np.where(ends & 0x10, np.int64(1) << (shift[last] + 5), 0)


def _numbers_to_string(numbers: np.ndarray) -> str:
    """Inverse of :func:`_string_to_numbers`: each number cut into as few 5-bit groups as it needs."""
    shifts = 5 * np.arange(_GROUPS)
    groups = (numbers[:, None] >> shifts) & 0x1F
    rest = numbers[:, None] >> (shifts + 5)
    more = np.where(groups & 0x10, rest != -1, rest != 0)
    length = np.argmin(more, axis=1) + 1  # first group after which nothing is left
    used = np.arange(_GROUPS) < length[:, None]
    chars = 48 + (groups | np.where(more, 0x20, 0))
    return chars[used].astype(np.uint8).tobytes().decode("ascii")


def counts_from_string(counts: str) -> np.ndarray:
    """Run lengths of a compressed COCO ``counts`` string."""
    runs = _string_to_numbers(counts)
    # undo the differences: run i (i > 2) was stored as run[i] - run[i - 2], so each parity
    # class from index 1 (odd) and index 2 (even) on is a cumulative sum
    runs[1::2] = np.cumsum(runs[1::2])
    runs[2::2] = np.cumsum(runs[2::2])
    return runs


def counts_to_string(runs: np.ndarray) -> str:
    """The compressed COCO string of a sequence of run lengths."""
    runs = np.asarray(runs, np.int64)
    deltas = runs.copy()
    deltas[3:] -= runs[1:-2]
    return _numbers_to_string(deltas)


def mask_runs(mask: np.ndarray) -> np.ndarray:
    """Lengths of the alternating runs (zeros first) of ``mask`` in column-major order."""
    flat = np.asarray(mask, bool).ravel(order="F")
    edges = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    runs = np.diff(np.r_[0, edges, flat.size])
    return np.r_[0, runs] if flat.size and flat[0] else runs


def rle_encode(mask: np.ndarray) -> dict[str, Any]:
    """A 2-D boolean mask as a COCO RLE with compressed string ``counts``."""
    mask = np.asarray(mask, bool)
    if mask.ndim != 2:
        raise ValueError(f"a mask must be 2-D (height, width), got shape {mask.shape}")
    return {"size": list(mask.shape), "counts": counts_to_string(mask_runs(mask))}


def rle_decode(rle: Mapping[str, Any]) -> np.ndarray:
    """The ``(h, w)`` boolean mask of a COCO RLE (string or list ``counts``).

    Raises ValueError when the runs do not cover exactly ``h * w`` pixels or a run is negative.
    """
    height, width = (int(v) for v in rle["size"])
    counts = rle["counts"]
    runs = counts_from_string(counts) if isinstance(counts, str) else np.asarray(counts, np.int64).reshape(-1)
    if np.any(runs < 0):
        raise ValueError("counts has negative run lengths")
    if runs.sum() != height * width:
        raise ValueError(f"counts cover {runs.sum()} pixels, size {height}x{width} has {height * width}")
    values = np.arange(runs.size) % 2 == 1
    return np.repeat(values, runs).reshape((height, width), order="F")


def polygons_to_mask(polygons: Sequence[Any], height: int, width: int, scale: float = 1.0) -> np.ndarray:
    """The union of filled polygons (each ``[[x, y], ...]`` or COCO's flat ``[x1, y1, x2, y2, ...]``).

    Coordinates are multiplied by ``scale`` and rounded to pixels. Each polygon is filled on its
    own so that overlapping parts of one object do not cancel out as an even-odd fill would.
    Polygons of fewer than three points cover nothing and are ignored.
    """
    canvas = np.zeros((height, width), np.uint8)
    for polygon in polygons:
        points = np.asarray(polygon, np.float64).reshape(-1, 2)
        if len(points) >= 3:
            cv2.fillPoly(canvas, [np.round(points * scale).astype(np.int32)], 1)
    return canvas.astype(bool)
