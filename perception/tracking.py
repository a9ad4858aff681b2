"""Stable track ids across frames: IoU association solved as an optimal assignment.

Per frame, every live track is predicted at constant velocity and matched to the frame's
detections of the same category by scipy's `linear_sum_assignment` on 1 - IoU (box IoU;
mask IoU where both sides have a mask). A pair with IoU below `match_iou` is still matched
when the centres are closer than `match_distance` of its size (a small object that moves fast
overlaps little with its own past box); anything else is not a match. Unmatched
detections start tracks (`cup_1`, `cup_2`, ...; `object_1` for the classical segmenter).
A track that misses frames keeps its id for up to `max_gap` seconds; the frames it missed
get the linearly interpolated box with `gap_score` of the score, so motion windows stay intact and
the relations there carry less confidence. Detections that arrive with track ids (replayed
detectors, datasets) keep them: association is skipped.

Why not OpenCV's trackers: opencv-python-headless 5.x has no CSRT or KCF (they live in
contrib); MIL remains, but it follows one object per instance at several ms a frame and
drifts without re-detection; Nano, Vit and DaSiamRPN need model files from a download.
Every frame is detected anyway, so tracking by detection with an optimal assignment is
both cheaper and exact where detections are.
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from perception.config import DEFAULT_CONFIG, PerceptionConfig
from perception.config3d import DEFAULT_3D, Config3D
from perception.depth import Space, frame_geometry
from perception.detections import Detections, Recording
from perception.tracks import Tracks, mask_measures

INFEASIBLE = 1e6
MASK_STEP = 4  # mask IoU on every 4th pixel each way: 16 times cheaper, the same matches


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, m) IoU of boxes a (n, 4) against b (m, 4)."""
    iw = np.clip(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    ih = np.clip(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = iw * ih
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    return inter / np.maximum(area_a[:, None] + area_b[None, :] - inter, 1e-9)


@dataclass
class _Track:
    id: str
    category: str
    box: np.ndarray
    frame: int                       # position (in the recording) where last seen
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(4, np.float32))
    mask: np.ndarray | None = None

    def predict(self, position: int) -> np.ndarray:
        return self.box + self.velocity * (position - self.frame)


def _cost(tracks: list[_Track], dets: Detections, position: int, config: PerceptionConfig) -> np.ndarray:
    predicted = np.array([t.predict(position) for t in tracks], np.float32).reshape(-1, 4)
    overlap = iou_matrix(predicted, dets.xyxy)
    if dets.mask is not None:
        # every track's mask against every detection's at once, as packed bits (exact pixel counts)
        rows = [i for i, t in enumerate(tracks) if t.mask is not None and t.mask.shape == dets.mask.shape[1:]]
        if rows:
            coarse = np.packbits(dets.mask[:, ::MASK_STEP, ::MASK_STEP].reshape(len(dets), -1), axis=1)
            own = np.stack([tracks[i].mask[::MASK_STEP, ::MASK_STEP] for i in rows])
            mine = np.packbits(own.reshape(len(rows), -1), axis=1)
            inter = np.bitwise_count(mine[:, None] & coarse[None]).sum(-1, dtype=np.int64)
            union = np.bitwise_count(mine[:, None] | coarse[None]).sum(-1, dtype=np.int64)
            overlap[rows] = np.where(union > 0, inter / np.maximum(union, 1), overlap[rows])
    centre_a = (predicted[:, :2] + predicted[:, 2:]) / 2
    centre_b = (dets.xyxy[:, :2] + dets.xyxy[:, 2:]) / 2
    size = np.sqrt(np.maximum((predicted[:, 2] - predicted[:, 0]) * (predicted[:, 3] - predicted[:, 1]), 1e-6))
    near = np.linalg.norm(centre_a[:, None] - centre_b[None], axis=2) <= config.match_distance * size[:, None]
    same = np.array([t.category for t in tracks])[:, None] == dets.category[None, :]
    ok = same & ((overlap >= config.match_iou) | near)
    return np.where(ok, 1.0 - overlap, INFEASIBLE)


def assign_ids(recording: Recording, config: PerceptionConfig = DEFAULT_CONFIG) -> list[np.ndarray]:
    """Per frame, the track id of each detection."""
    fps = recording.fps or config.default_fps
    max_gap = config.frames(config.max_gap, fps)
    live: list[_Track] = []
    counters: dict[str, int] = defaultdict(int)
    out = []
    for position, frame in enumerate(recording.frames):
        dets = frame.detections
        ids = np.array(["" for _ in range(len(dets))], dtype=object)
        live = [t for t in live if position - t.frame <= max_gap + 1]
        if live and len(dets):
            cost = _cost(live, dets, position, config)
            rows, cols = linear_sum_assignment(cost)
            for r, c in zip(rows, cols):
                if cost[r, c] < INFEASIBLE:
                    t = live[r]
                    t.velocity = (dets.xyxy[c] - t.box) / max(1, position - t.frame)
                    t.box, t.frame = dets.xyxy[c].copy(), position
                    t.mask = None if dets.mask is None else dets.mask[c]
                    ids[c] = t.id
        for c in np.flatnonzero(ids == ""):
            category = str(dets.category[c])
            counters[category] += 1
            track = _Track(f"{category}_{counters[category]}", category, dets.xyxy[c].copy(), position,
                           mask=None if dets.mask is None else dets.mask[c])
            live.append(track)
            ids[c] = track.id
        out.append(ids.astype(str))
    return out


def build_tracks(recording: Recording, config: PerceptionConfig = DEFAULT_CONFIG,
                 config3d: Config3D = DEFAULT_3D) -> Tracks:
    """Dense (T, M) track arrays for predicate extraction, gaps of up to max_gap interpolated;
    with depth or 3D boxes, the tracks' 3D geometry per frame (perception.depth)."""
    given = all(np.all(f.detections.track != "") for f in recording.frames)
    per_frame = [f.detections.track for f in recording.frames] if given else assign_ids(recording, config)
    order: dict[str, int] = {}
    category: dict[str, str] = {}
    for frame, ids in zip(recording.frames, per_frame):
        for tid, cat in zip(ids, frame.detections.category):
            order.setdefault(str(tid), len(order))
            category.setdefault(str(tid), str(cat))
    t, m = len(recording.frames), len(order)
    xyxy = np.full((t, m, 4), np.nan, np.float32)
    score = np.zeros((t, m), np.float32)
    with_masks = any(f.detections.mask is not None for f in recording.frames)
    inside = np.full((t, m, m), np.nan, np.float32) if with_masks else None
    touch = np.full((t, m, m), np.nan, np.float32) if with_masks else None
    with_3d = any(f.depth is not None or f.detections.box3d is not None for f in recording.frames)
    space = Space.empty(t, m) if with_3d else None
    box_up = None if recording.up is None else np.asarray(recording.up)
    for row, (frame, ids) in enumerate(zip(recording.frames, per_frame)):
        cols = np.array([order[str(i)] for i in ids], dtype=int)
        if not len(cols):
            continue
        xyxy[row, cols] = frame.detections.xyxy
        score[row, cols] = frame.detections.confidence
        if with_masks and frame.detections.mask is not None:
            share, touching = mask_measures(frame.detections, config.contact_gap)
            inside[row][np.ix_(cols, cols)] = share
            touch[row][np.ix_(cols, cols)] = touching
        if space is not None:
            space.put(row, cols, frame_geometry(frame.detections, frame.depth, recording.camera, box_up, config3d))
    fps = recording.fps or config.default_fps
    level = score_level(score[~np.isnan(xyxy[..., 0])], config.level_quantile)
    _interpolate_gaps(xyxy, score, config.frames(config.max_gap, fps), config.gap_score)
    frames = np.array([f.index for f in recording.frames], dtype=int)
    times = np.array([f.time if f.time is not None else f.index / fps for f in recording.frames], dtype=float)
    return Tracks(list(order), np.array([category[i] for i in order], dtype=str), frames, times, xyxy, score,
                  recording.width, recording.height, inside, touch, space, level)


def score_level(scores: np.ndarray, quantile: float) -> float:
    """The level the score thresholds are read against: the ``quantile`` of the detections' scores,
    at most 1 (1 with ``quantile`` 0 or no positive score)."""
    scores = scores[scores > 0]
    if quantile <= 0 or not len(scores):
        return 1.0
    return float(min(1.0, np.quantile(scores, quantile)))


def _interpolate_gaps(xyxy: np.ndarray, score: np.ndarray, max_gap: int, share: float) -> None:
    """Fill interior gaps of at most max_gap frames in place (``share`` of the lesser neighbour's score)."""
    seen = ~np.isnan(xyxy[..., 0])
    for j in range(xyxy.shape[1]):
        rows = np.flatnonzero(seen[:, j])
        for a, b in itertools.pairwise(rows):
            if 1 < b - a <= max_gap + 1:
                steps = np.arange(1, b - a)[:, None] / (b - a)
                xyxy[a + 1:b, j] = xyxy[a, j] + steps * (xyxy[b, j] - xyxy[a, j])
                score[a + 1:b, j] = share * min(score[a, j], score[b, j])
