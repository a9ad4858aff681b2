"""Video files in and out, with OpenCV: decoding with frame sampling, and writing.

    with Video.open("clip.mp4") as video:
        for index, time, frame in video.frames(fps=15):    # or stride=2; BGR uint8 frames
            ...

Sampling: `stride=n` keeps every n-th frame; `fps=f` keeps the frames nearest to a grid
of f per second (never more than the video has). A file that cannot be opened, that has
no decodable frame, or that stops decoding part-way raises `MediaError` naming the file
and the reason: nothing half-read is passed on as if it were the whole video.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np

from kb.errors import MediaError

SUFFIXES = (".mp4", ".avi", ".webm", ".mkv")
#: a codec each container can be written with by OpenCV's bundled FFmpeg
FOURCC = {".mp4": "mp4v", ".avi": "MJPG", ".mkv": "MJPG", ".webm": "VP80"}


class Video:
    def __init__(self, capture: cv2.VideoCapture, source: str):
        self.capture = capture
        self.source = source
        self.width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = capture.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and np.isfinite(fps) and 0 < fps < 1000 else 30.0
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        self.frame_count = count if count > 0 else None  # some containers do not say

    @classmethod
    def open(cls, path: str | Path) -> Video:
        path = Path(path)
        if path.suffix.lower() not in SUFFIXES:
            raise MediaError(str(path), f"unsupported video type {path.suffix or '(none)'}; "
                                        f"supported: {', '.join(SUFFIXES)}")
        if not path.is_file():
            raise MediaError(str(path), "no such file")
        try:
            capture = cv2.VideoCapture(str(path))
        except cv2.error as exc:
            raise MediaError(str(path), f"OpenCV cannot open it: {exc}") from exc
        if not capture.isOpened():
            raise MediaError(str(path), "not a decodable video (OpenCV could not open it)")
        video = cls(capture, str(path))
        if video.width <= 0 or video.height <= 0:
            capture.release()
            raise MediaError(str(path), "the video reports no frame size")
        return video

    def __enter__(self) -> Video:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def close(self) -> None:
        self.capture.release()

    def frames(self, stride: int | None = None, fps: float | None = None) -> Iterator[tuple[int, float, np.ndarray]]:
        """(index, seconds, BGR frame) for the sampled frames, in order."""
        if stride is not None and fps is not None:
            raise ValueError("give stride or fps, not both")
        if stride is not None and stride < 1:
            raise ValueError(f"stride must be >= 1, got {stride}")
        if fps is not None and fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        step = stride or 1
        period = None if fps is None or fps >= self.fps else self.fps / fps
        next_pick = 0.0
        index = 0
        decoded = 0
        while True:
            try:
                ok, frame = self.capture.read()
            except cv2.error as exc:
                raise MediaError(self.source, f"decoding failed at frame {index}: {exc}") from exc
            if not ok:
                break
            decoded += 1
            if frame is None or frame.ndim != 3:
                raise MediaError(self.source, f"frame {index} did not decode to an image")
            take = index >= next_pick if period is not None else index % step == 0
            if take:
                if period is not None:
                    next_pick += period
                yield index, index / self.fps, frame
            index += 1
        if decoded == 0:
            raise MediaError(self.source, "no frame could be decoded")
        if self.frame_count is not None and decoded < 0.9 * self.frame_count - 1:
            raise MediaError(self.source, f"decoding stopped at frame {decoded} of {self.frame_count} "
                                          "(truncated or corrupt)")


def write_video(path: str | Path, frames: list[np.ndarray] | Iterator[np.ndarray], fps: float) -> Path:
    """Write BGR frames to ``path`` (container from the suffix), atomically."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FOURCC:
        raise MediaError(str(path), f"cannot write {suffix or '(no suffix)'}; supported: {', '.join(FOURCC)}")
    tmp = path.with_name(f".{path.stem}.tmp{suffix}")
    writer = None
    try:
        for frame in frames:
            if writer is None:
                h, w = frame.shape[:2]
                writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*FOURCC[suffix]), fps, (w, h))
                if not writer.isOpened():
                    raise MediaError(str(path), f"OpenCV cannot write {suffix} here")
            writer.write(frame)
    finally:
        if writer is not None:
            writer.release()
    if writer is None:
        raise MediaError(str(path), "no frames to write")
    tmp.replace(path)
    return path
