"""One struct-of-arrays type for everything detected in a frame, and a sequence of frames.

    dets = Detections(xyxy=np.array([[10, 20, 50, 80]]), confidence=np.array([0.9]),
                      category=np.array(["cup"]))
    cups = dets[dets.category == "cup"]          # filtering by a boolean mask, as numpy does

Arrays, n detections:
    xyxy        (n, 4) float32, pixels, x1 <= x2 and y1 <= y2
    confidence  (n,)   float32 in [0, 1]
    category    (n,)   str (``hand`` for hands; ``object`` where nothing better is known)
    track       (n,)   str, the tracker's id ("" = not tracked yet)
    mask        (n, H, W) bool or None
    keypoints   (n, K, 3) float32 (x, y, score) or None; rows of non-hands are NaN
    box3d       (n, 6) float32 [x0, y0, z0, x1, y1, z1] metres, or None; rows without one are NaN

Everything is validated on construction with the shapes in the message, so a backend that
returns something malformed fails where it did it.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np

from kb.vocabulary import DEFAULT_DOMAIN, MANIPULATOR_CATEGORIES
from perception.camera import Camera

HAND = "hand"


def is_manipulator(categories: np.ndarray) -> np.ndarray:
    """Which of ``categories`` are a manipulator's: a hand, or a gripper (MANIPULATOR_CATEGORIES);
    perception's hand rules serve them all."""
    return np.isin(categories, list(MANIPULATOR_CATEGORIES))


def _as(name: str, value: object, dtype: type, shape: tuple[int | None, ...]) -> np.ndarray:
    array = np.asarray(value, dtype=dtype)
    if array.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, array.shape, strict=True)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"Detections.{name} must have shape {want}, got {array.shape}")
    return array


@dataclass
class Detections:
    xyxy: np.ndarray
    confidence: np.ndarray
    category: np.ndarray
    track: np.ndarray | None = None
    mask: np.ndarray | None = None
    keypoints: np.ndarray | None = None
    box3d: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.xyxy = _as("xyxy", np.reshape(self.xyxy, (-1, 4)) if np.size(self.xyxy) == 0 else self.xyxy,
                        np.float32, (None, 4))
        n = len(self.xyxy)
        self.confidence = _as("confidence", self.confidence, np.float32, (n,))
        self.category = _as("category", self.category, np.str_, (n,)) if n else np.zeros(0, dtype="<U1")
        self.track = (np.full(n, "", dtype="<U1") if self.track is None
                      else _as("track", self.track, np.str_, (n,)) if n else np.zeros(0, dtype="<U1"))
        if self.mask is not None:
            self.mask = _as("mask", self.mask, bool, (n, None, None))
        if self.keypoints is not None:
            self.keypoints = _as("keypoints", self.keypoints, np.float32, (n, None, 3))
        if self.box3d is not None:
            self.box3d = _as("box3d", self.box3d, np.float32, (n, 6))
            given = ~np.isnan(self.box3d).any(1)
            if np.any(self.box3d[given, 3:] < self.box3d[given, :3]):
                raise ValueError("Detections.box3d rows must be [x0, y0, z0, x1, y1, z1] with x0<=x1, y0<=y1, z0<=z1")
        if not np.all(np.isfinite(self.xyxy)):
            raise ValueError("Detections.xyxy must be finite")
        if np.any(self.xyxy[:, 2] < self.xyxy[:, 0]) or np.any(self.xyxy[:, 3] < self.xyxy[:, 1]):
            bad = np.flatnonzero((self.xyxy[:, 2] < self.xyxy[:, 0]) | (self.xyxy[:, 3] < self.xyxy[:, 1]))
            raise ValueError(f"Detections.xyxy rows {bad.tolist()} are not [x1, y1, x2, y2] with x1<=x2, y1<=y2")
        if np.any((self.confidence < 0) | (self.confidence > 1)) or not np.all(np.isfinite(self.confidence)):
            raise ValueError("Detections.confidence must lie in [0, 1]")

    @classmethod
    def empty(cls) -> Detections:
        return cls(np.zeros((0, 4)), np.zeros(0), np.zeros(0, dtype=str))

    def __len__(self) -> int:
        return len(self.xyxy)

    def __getitem__(self, index: np.ndarray | slice | Sequence[int]) -> Detections:
        """Rows selected by a boolean mask, an index array or a slice."""
        return Detections(self.xyxy[index], self.confidence[index], self.category[index], self.track[index],
                          None if self.mask is None else self.mask[index],
                          None if self.keypoints is None else self.keypoints[index],
                          None if self.box3d is None else self.box3d[index])

    @property
    def is_hand(self) -> np.ndarray:
        """Rows of a manipulator (is_manipulator)."""
        return is_manipulator(self.category)

    @property
    def area(self) -> np.ndarray:
        return (self.xyxy[:, 2] - self.xyxy[:, 0]) * (self.xyxy[:, 3] - self.xyxy[:, 1])

    @classmethod
    def merge(cls, parts: Sequence[Detections]) -> Detections:
        """One frame's detections from several backends (masks and keypoints padded where absent)."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        masks = [p.mask for p in parts]
        mask = None
        if any(m is not None for m in masks):
            shape = next(m.shape[1:] for m in masks if m is not None)
            mask = np.concatenate([m if m is not None else np.zeros((len(p), *shape), bool)
                                   for p, m in zip(parts, masks, strict=True)])
        points = [p.keypoints for p in parts]
        keypoints = None
        if any(k is not None for k in points):
            count = max(k.shape[1] for k in points if k is not None)
            keypoints = np.concatenate([
                np.pad(k, ((0, 0), (0, count - k.shape[1]), (0, 0)), constant_values=np.nan) if k is not None
                else np.full((len(p), count, 3), np.nan, np.float32) for p, k in zip(parts, points, strict=True)])
        box3d = None
        if any(p.box3d is not None for p in parts):
            box3d = np.concatenate([p.box3d if p.box3d is not None else np.full((len(p), 6), np.nan, np.float32)
                                    for p in parts])
        return cls(np.concatenate([p.xyxy for p in parts]), np.concatenate([p.confidence for p in parts]),
                   np.concatenate([p.category for p in parts]), np.concatenate([p.track for p in parts]),
                   mask, keypoints, box3d)


@dataclass
class Frame:
    """The detections of one video frame, and its registered depth where the input has one:
    (H, W) float32 metres, NaN where the sensor gave no reading."""

    index: int
    detections: Detections
    time: float | None = None
    depth: np.ndarray | None = None


@dataclass
class Recording:
    """The frames of one recording (a video, a detections document) and the image size they refer to.

    ``camera`` comes with depth images (perception.camera); ``up`` is the up direction of the
    frame that 3D boxes (``Detections.box3d``) are given in.
    """

    width: int
    height: int
    frames: list[Frame] = field(default_factory=list)
    fps: float | None = None
    domain: str = DEFAULT_DOMAIN
    camera: Camera | None = None
    up: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        for f in self.frames:
            if f.depth is not None and self.camera is None:
                raise ValueError(f"frame {f.index} has depth but the recording has no camera")
            if f.depth is not None and f.depth.shape != (self.height, self.width):
                raise ValueError(f"frame {f.index}: depth is {f.depth.shape[1]}x{f.depth.shape[0]}, "
                                 f"the image {self.width}x{self.height}")
        indices = [f.index for f in self.frames]
        if any(b <= a for a, b in pairwise(indices)):
            raise ValueError("frames must be in increasing order of their index")

    def __iter__(self) -> Iterator[Frame]:
        return iter(self.frames)

    def __len__(self) -> int:
        return len(self.frames)
