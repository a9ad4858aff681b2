"""Hands with 21 keypoints each, from MediaPipe's Tasks ``HandLandmarker``, on the CPU and offline.

The model bundle is built once by ``python -m perception.detectors.hand_model`` (that module says why it is
built rather than downloaded). mediapipe is imported only when a HandDetector is made, so this module imports
without it. Install it as ``pip install --no-deps 'mediapipe>=1.2,<1.3'`` plus ``pip install certifi
matplotlib``: its wheel declares opencv-contrib-python, a second OpenCV that would shadow
opencv-python-headless, and sounddevice, absl-py and flatbuffers, which the hand landmarker never imports;
what ``mediapipe.tasks.python.vision`` does import is numpy, cv2 (the headless OpenCV), certifi and matplotlib.

The landmarker runs in VIDEO mode: a hand found in one frame is followed into the next from its landmarks
rather than searched for again, and once ``max_hands`` hands are followed the palm detector is skipped (two
hands in a 640x480 frame: 17 ms in VIDEO mode, 29 ms in IMAGE mode, on 2 Xeon cores). The price is state:
use one detector per video, frames in order, with increasing timestamps.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from kb.errors import PerceptionError
from perception.detections import HAND, Detections
from perception.detectors.hand_model import default_bundle_path


@contextlib.contextmanager
def _native_stderr_silenced() -> Iterator[None]:
    """LiteRT logs a dozen INFO lines to the process's stderr when a graph starts and stops, and
    no environment variable quiets them; the C-level stderr goes to /dev/null meanwhile."""
    try:
        saved = os.dup(2)
    except OSError:  # no usable stderr: nothing to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


KEYPOINTS = 21
BOX_PADDING = 0.1  # a box is the keypoints' extent grown by this fraction of its size on each side
INSTALL = "pip install --no-deps 'mediapipe>=1.2,<1.3' && pip install certifi matplotlib"
BUILD = "python -m perception.detectors.hand_model"


class HandDetector:
    """Finds up to ``max_hands`` hands in each BGR frame; loads the model once.

    ``min_confidence`` is used for all three MediaPipe thresholds: palm detection, hand presence in the
    landmark model, and keeping a followed hand.
    """

    def __init__(self, bundle: Path | None = None, max_hands: int = 2, min_confidence: float = 0.5):
        if max_hands < 1:
            raise ValueError(f"max_hands must be at least 1, got {max_hands}")
        if not 0.0 <= min_confidence <= 1.0:
            raise ValueError(f"min_confidence must lie in [0, 1], got {min_confidence}")
        path = Path(bundle) if bundle is not None else default_bundle_path()
        if not path.is_file():
            raise PerceptionError(f"hand landmarker bundle {path} not found; build it with: {BUILD} --dest {path}")
        try:
            import mediapipe
            from mediapipe.tasks.python import BaseOptions, vision
        except ImportError as exc:
            raise PerceptionError(f"mediapipe cannot be imported ({exc}); install it with: {INSTALL}") from exc
        options = vision.HandLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(path), delegate=BaseOptions.Delegate.CPU),
            running_mode=vision.RunningMode.VIDEO, num_hands=max_hands,
            min_hand_detection_confidence=min_confidence, min_hand_presence_confidence=min_confidence,
            min_tracking_confidence=min_confidence)
        try:
            with _native_stderr_silenced():
                self._landmarker = vision.HandLandmarker.create_from_options(options)
        except (OSError, RuntimeError, ValueError) as exc:
            raise PerceptionError(f"cannot load the hand landmarker bundle {path}: {exc}; "
                                  f"rebuild it with: {BUILD} --dest {path}") from exc
        self._image = mediapipe.Image
        self._srgb = mediapipe.ImageFormat.SRGB
        self._last_timestamp = -1

    def detect(self, frame_bgr: np.ndarray, timestamp_ms: int | None = None) -> Detections:
        """The hands in one (H, W, 3) uint8 BGR frame.

        ``timestamp_ms`` must increase from call to call; without it the previous one plus 1 ms is used, which
        suits frames given in order. Rows: xyxy the keypoints' box, padded and clipped to the image;
        confidence the handedness score (the landmarker reports no per-hand detection score); keypoints
        (n, 21, 3) as (x, y) in pixels, which may lie outside the image for a hand cut by its edge, and a
        score of 1.0 (the hand model gives its landmarks neither visibility nor presence).
        """
        if self._landmarker is None:
            raise ValueError("HandDetector is closed")
        frame = np.asarray(frame_bgr)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"frame must be an (H, W, 3) uint8 BGR image, got {frame.shape} {frame.dtype}")
        timestamp = self._last_timestamp + 1 if timestamp_ms is None else int(timestamp_ms)
        if timestamp <= self._last_timestamp:
            raise ValueError(f"timestamp_ms must increase: got {timestamp} after {self._last_timestamp}")
        # mediapipe copies from the array's data pointer, so the RGB view must be made contiguous.
        image = self._image(self._srgb, np.ascontiguousarray(frame[:, :, ::-1]))
        try:
            if self._last_timestamp < 0:  # the first frames log the graph's start-up warnings
                with _native_stderr_silenced():
                    result = self._landmarker.detect_for_video(image, timestamp)
            else:
                result = self._landmarker.detect_for_video(image, timestamp)
        except (RuntimeError, ValueError) as exc:
            raise PerceptionError(f"hand landmarker failed on a {frame.shape} frame: {exc}") from exc
        self._last_timestamp = timestamp
        return _detections(result, frame.shape[1], frame.shape[0])

    def close(self) -> None:
        """Release the MediaPipe graph; the detector cannot be used afterwards."""
        if self._landmarker is not None:
            with _native_stderr_silenced():
                self._landmarker.close()
            self._landmarker = None

    def __enter__(self) -> HandDetector:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def _score(landmark: object) -> float:
    for name in ("visibility", "presence"):
        value = getattr(landmark, name)
        if value is not None:
            return value
    return 1.0


def _detections(result: object, width: int, height: int) -> Detections:
    """A HandLandmarkerResult as Detections, in pixels."""
    hands = result.hand_landmarks
    keypoints = np.array([[(p.x * width, p.y * height, _score(p)) for p in hand] for hand in hands],
                         dtype=np.float32).reshape(len(hands), KEYPOINTS, 3)
    low, high = keypoints[:, :, :2].min(axis=1), keypoints[:, :, :2].max(axis=1)
    pad = BOX_PADDING * (high - low)
    size = np.array([width, height], dtype=np.float32)
    xyxy = np.concatenate([np.clip(low - pad, 0, size), np.clip(high + pad, 0, size)], axis=1)
    confidence = np.clip([categories[0].score for categories in result.handedness], 0.0, 1.0)
    return Detections(xyxy, confidence.reshape(len(hands)), np.full(len(hands), HAND), keypoints=keypoints)
