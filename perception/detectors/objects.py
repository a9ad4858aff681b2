"""Objects by classical segmentation: colour profiles where configured, motion otherwise.

With a *category profile* (category -> HSV ranges), each category is found by thresholding
in HSV, cleaning the mask morphologically and taking the external contours: it finds
objects whether they move or not, and names them. Without one, the moving foreground of a
MOG2 background model (OpenCV's Gaussian-mixture subtractor, learning the background
over the first frames) gives category ``object``: objects that never move are background
and are not found; a profile is the way to name and find them.

Confidence: the share of the contour's box that the mask fills, scaled into [0.5, 1]
(a solid blob is more likely one object than a ragged one). Regions smaller than
`min_area` of the frame are dropped. All sizes are fractions of the frame, so a profile
works at any resolution.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from kb.errors import ChainError, Problem
from perception.detections import Detections

HSV = tuple[int, int, int]


@dataclass(frozen=True)
class ColourRange:
    low: HSV     # OpenCV HSV: hue 0..179, saturation and value 0..255
    high: HSV


@dataclass(frozen=True)
class Profile:
    """category -> the HSV ranges its pixels fall in (a union), plus how many to expect."""

    ranges: dict[str, tuple[ColourRange, ...]]
    max_per_category: dict[str, int] = field(default_factory=dict)

    @classmethod
    def read(cls, path: str | Path) -> Profile:
        """A JSON profile: {"cup": {"hsv": [[[100, 120, 60], [130, 255, 255]]], "max": 1}, ...}."""
        try:
            data = json.loads(Path(path).read_text())
            ranges = {name: tuple(ColourRange(tuple(lo), tuple(hi)) for lo, hi in spec["hsv"])
                      for name, spec in data.items()}
            return cls(ranges, {name: int(spec["max"]) for name, spec in data.items() if "max" in spec})
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ChainError([Problem(str(path), f"not a category profile ({exc})")]) from exc


class ObjectSegmenter:
    def __init__(self, profile: Profile | None = None, min_area: float = 0.002, history: int = 60):
        self.profile = profile
        self.min_area = min_area
        self.subtractor = None if profile else cv2.createBackgroundSubtractorMOG2(history=history,
                                                                                  detectShadows=False)

    def detect(self, frame_bgr: np.ndarray, timestamp_ms: int | None = None) -> Detections:
        h, w = frame_bgr.shape[:2]
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (max(3, w // 160) | 1,) * 2)
        # each category's mask as its window of set pixels (y0, x0 even): (crop, y0, x0)
        windows: dict[str, tuple[np.ndarray, int, int]] = {}
        if self.profile is None:
            foreground = cv2.morphologyEx(self.subtractor.apply(frame_bgr), cv2.MORPH_OPEN, kernel)
            y0, y1, x0, x1 = _window(foreground, 0)
            if y1 > y0:
                windows["object"] = (foreground[y0:y1, x0:x1], y0, x0)
        else:
            hsv = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2HSV)
            for name, ranges in self.profile.ranges.items():
                mask = np.zeros((h, w), np.uint8)
                for r in ranges:
                    mask |= cv2.inRange(hsv, np.array(r.low, np.uint8), np.array(r.high, np.uint8))
                # opening and closing on the window of the set pixels, grown by twice the kernel: an
                # opening adds nothing and a closing reaches one kernel out, so outside it stays empty
                # and at its edge both see the empty pixels the whole image has there: the same mask
                y0, y1, x0, x1 = _window(mask, 2 * kernel.shape[0])
                if y1 > y0:
                    windows[name] = (cv2.morphologyEx(cv2.morphologyEx(mask[y0:y1, x0:x1], cv2.MORPH_OPEN, kernel),
                                                      cv2.MORPH_CLOSE, kernel), y0, x0)
        boxes, scores, names, regions = [], [], [], []
        for name, (part, y0, x0) in windows.items():
            # the components of the window only: the same labels as the whole frame's (the window holds
            # every set pixel and starts on an even row and column, so the labelling's 2x2 blocks, and
            # the order it numbers them in, are the frame's), at the cost of the object's size
            count, labels, stats, _ = cv2.connectedComponentsWithStats(part, connectivity=8)
            found = [i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] >= self.min_area * w * h]
            found.sort(key=lambda i: -stats[i, cv2.CC_STAT_AREA])
            limit = self.profile.max_per_category.get(name) if self.profile else None
            for i in found[:limit]:
                x, y, bw, bh, area = stats[i]
                x, y = x + x0, y + y0
                boxes.append([x, y, x + bw, y + bh])
                scores.append(0.5 + 0.5 * area / max(1, bw * bh))
                names.append(name)
                regions.append((labels == i, y0, x0))
        if not boxes:
            return Detections.empty()
        mask = np.zeros((len(regions), h, w), bool)
        for k, (region, y0, x0) in enumerate(regions):
            mask[k, y0:y0 + region.shape[0], x0:x0 + region.shape[1]] = region
        return Detections(np.array(boxes, np.float32), np.array(scores), np.array(names), mask=mask)


def _window(mask: np.ndarray, pad: int) -> tuple[int, int, int, int]:
    """(y0, y1, x0, x1): the box of ``mask``'s nonzero pixels grown by ``pad`` and out to even
    rows and columns, clipped to the image (an empty window where nothing is set)."""
    x, y, bw, bh = cv2.boundingRect(mask.view(np.uint8) if mask.dtype == bool else mask)
    if bw == 0 or bh == 0:
        return 0, 0, 0, 0
    h, w = mask.shape[:2]
    y0, x0 = max(0, y - pad) & ~1, max(0, x - pad) & ~1
    return y0, min(h, y + bh + pad), x0, min(w, x + bw + pad)
