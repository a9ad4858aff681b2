"""Perception noise for robustness experiments: dropout, box jitter, confidence degradation.

    noisy = degrade(recording, "medium", seed=0)

Levels (paper, section 4: clean / low / medium / high):

    level    dropout   jitter (box sizes)   confidence factor   confidence noise
    low       0.05          0.02                 0.90                0.03
    medium    0.15          0.05                 0.75                0.06
    high      0.30          0.10                 0.60                0.10

Each detection is dropped with probability `dropout`; each box corner moves by a normal
offset of `jitter` times the box's size (its boxes stay valid); each confidence is
multiplied by `factor` and perturbed by uniform noise of half-width `noise`, clipped to
[0, 1]. The same seed gives the same noise (numpy's PCG64 generator); masks follow their
dropped detections and are otherwise kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.detections import Detections, Frame, Recording


@dataclass(frozen=True)
class NoiseLevel:
    dropout: float
    jitter: float
    factor: float
    noise: float


LEVELS: dict[str, NoiseLevel] = {
    "clean": NoiseLevel(0.0, 0.0, 1.0, 0.0),
    "low": NoiseLevel(0.05, 0.02, 0.90, 0.03),
    "medium": NoiseLevel(0.15, 0.05, 0.75, 0.06),
    "high": NoiseLevel(0.30, 0.10, 0.60, 0.10),
}


def degrade_detections(dets: Detections, level: NoiseLevel, rng: np.random.Generator) -> Detections:
    n = len(dets)
    keep = rng.random(n) >= level.dropout
    size = np.sqrt(np.maximum(dets.area, 1.0))[:, None]
    xyxy = dets.xyxy + rng.normal(0.0, 1.0, (n, 4)) * level.jitter * size
    lo = np.minimum(xyxy[:, :2], xyxy[:, 2:])
    hi = np.maximum(xyxy[:, :2], xyxy[:, 2:])
    conf = np.clip(dets.confidence * level.factor + rng.uniform(-level.noise, level.noise, n), 0.0, 1.0)
    noisy = Detections(np.concatenate([lo, hi], axis=1), conf, dets.category, dets.track, dets.mask, dets.keypoints)
    return noisy[keep]


def degrade(recording: Recording, level: str, seed: int = 0) -> Recording:
    """The recording with the named level of noise applied (deterministic for a seed)."""
    if level not in LEVELS:
        raise ValueError(f"unknown noise level {level!r}; levels: {', '.join(LEVELS)}")
    rng = np.random.default_rng(seed)
    frames = [Frame(f.index, degrade_detections(f.detections, LEVELS[level], rng), f.time) for f in recording.frames]
    return Recording(recording.width, recording.height, frames, recording.fps, recording.domain)
