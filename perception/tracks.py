"""Tracks: every tracked object's box and score at every sampled frame, as dense arrays.

This is what predicate extraction reads: (T frames, M tracks) arrays with NaN boxes where a
track is not observed, so every relation is computed for all pairs and frames at once.
Where the detections carried masks, the pairwise mask measures are computed here, per
frame, on masks scaled down to at most `MASK_SIDE` pixels (enough for overlap and gaps).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from perception.depth import Space
from perception.detections import Detections, is_manipulator

MASK_SIDE = 160


@dataclass
class Tracks:
    ids: list[str]            # (M,) the tracks' ids: the event chain's object ids
    category: np.ndarray      # (M,) str
    frames: np.ndarray        # (T,) int frame indices
    times: np.ndarray         # (T,) float seconds
    xyxy: np.ndarray          # (T, M, 4) float32, NaN where not observed
    score: np.ndarray         # (T, M) float32, 0 where not observed
    width: int
    height: int
    #: (T, M, M) share of i's mask inside j's mask; NaN where either has no mask
    mask_inside: np.ndarray | None = None
    #: (T, M, M) whether i's and j's masks touch (within the contact gap); NaN as above
    mask_touch: np.ndarray | None = None
    #: the tracks' 3D geometry (from depth images or 3D boxes) where the recording has any
    space: Space | None = None
    #: the recording's score level, in (0, 1]: score thresholds are read relative to it
    #: (PerceptionConfig.level_quantile; 1 reads them as given)
    level: float = 1.0

    def __post_init__(self) -> None:
        t, m = len(self.frames), len(self.ids)
        if self.xyxy.shape != (t, m, 4) or self.score.shape != (t, m) or self.category.shape != (m,):
            raise ValueError(f"Tracks arrays disagree: {t} frames, {m} tracks, xyxy {self.xyxy.shape}, "
                             f"score {self.score.shape}, category {self.category.shape}")
        if not 0 < self.level <= 1:
            raise ValueError(f"Tracks.level is a score level in (0, 1], got {self.level!r}")

    @property
    def observed(self) -> np.ndarray:
        """(T, M) whether the track has a box at the frame."""
        return ~np.isnan(self.xyxy[..., 0])

    def seen(self, min_score: float) -> np.ndarray:
        """(T, M) observed with at least ``min_score`` times the recording's score level."""
        return self.observed & (self.score >= min_score * self.level)

    @property
    def is_hand(self) -> np.ndarray:
        """(M,) tracks of a manipulator (perception.detections.is_manipulator)."""
        return is_manipulator(self.category)

    @property
    def fps(self) -> float:
        if len(self.times) < 2:
            return 30.0
        step = np.median(np.diff(self.times))
        return float(1.0 / step) if step > 0 else 30.0


def mask_measures(detections: Detections, gap: float) -> tuple[np.ndarray, np.ndarray]:
    """(n, n) share of i's mask inside j's and whether they touch, for one frame.

    Masks are scaled down so that their longer side is at most MASK_SIDE; a mask is dilated
    by ``gap`` times its own size (the square root of its area) to decide touching.
    """
    masks = detections.mask
    n = len(detections)
    h, w = masks.shape[1:]
    scale = min(1.0, MASK_SIDE / max(h, w))
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    small = np.stack([cv2.resize(m.astype(np.uint8), size, interpolation=cv2.INTER_AREA) > 0 for m in masks])
    bits = np.packbits(small.reshape(n, -1), axis=1)
    shared = _overlaps(bits, bits).astype(np.float32)
    area = shared.diagonal().copy()
    inside = shared / np.maximum(area[:, None], 1)
    grown = np.empty_like(bits)
    for i, m in enumerate(small):  # one dilation per mask (n of them), not per pair
        radius = max(1, round(gap * np.sqrt(area[i])))
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        grown[i] = np.packbits(cv2.dilate(m.astype(np.uint8), kernel).reshape(-1) > 0)
    touch = _overlaps(grown, bits) > 0
    empty = area == 0
    inside[empty, :] = np.nan
    inside[:, empty] = np.nan
    return inside, touch | touch.T


def _overlaps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, m) how many pixels masks a and b (packed bits, np.packbits rows) share: exact integers
    without BLAS, whose threads, on a loaded machine, made a (10, 19200) product take 20 ms."""
    return np.bitwise_count(a[:, None] & b[None]).sum(-1, dtype=np.int64)
