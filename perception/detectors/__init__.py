"""Detector backends behind one small interface.

A detector is anything with ``detect(frame_bgr, timestamp_ms=None) -> Detections``; the frame
is a BGR uint8 image as OpenCV decodes it; the timestamp, where given, increases over a video
(the hand landmarker follows hands from frame to frame and needs it). Backends:

* ``hands.HandDetector``: MediaPipe's hand landmarker (21 keypoints), offline, on the CPU;
* ``objects.ObjectSegmenter``: classical segmentation (colour profiles, else motion);
* ``torchscript.TorchDetector``: a detector a user exported with TorchScript / torch.export;
* ``Stack``: several of them on the same frame, detections merged.

Replayed detections (files of what an external detector or a dataset produced) do not go
through a detector at all: see ``perception.formats``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from perception.detections import Detections


@runtime_checkable
class Detector(Protocol):
    def detect(self, frame_bgr: np.ndarray, timestamp_ms: int | None = None) -> Detections: ...


class Stack:
    """Several detectors on the same frame (hands and objects), their detections merged."""

    def __init__(self, detectors: Sequence[Detector]):
        self.detectors = list(detectors)

    def detect(self, frame_bgr: np.ndarray, timestamp_ms: int | None = None) -> Detections:
        return Detections.merge([d.detect(frame_bgr, timestamp_ms) for d in self.detectors])

    def close(self) -> None:
        for d in self.detectors:
            close = getattr(d, "close", None)
            if close is not None:
                close()
