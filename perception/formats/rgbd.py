"""RGB-D recordings of any supported kind: a TUM RGB-D folder or a ROS bag.

    if is_rgbd(path):
        with open_rgbd(path) as recording:
            for index, time, image in recording.frames(fps=15):
                depth = recording.depth(index)

Both readers give the same thing (``RgbdSource``): colour frames as perception.video.Video gives
them, each with the depth registered to it in metres, the camera and the frame rate.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Protocol

import numpy as np

from perception.camera import Camera
from perception.formats.rosbag import is_rosbag, read_rosbag
from perception.formats.tum import is_tum, read_tum


class RgbdSource(Protocol):
    root: Path
    camera: Camera
    width: int
    height: int
    fps: float

    @property
    def frame_count(self) -> int: ...

    def frames(self, stride: int | None = None, fps: float | None = None) -> Iterator[tuple[int, float, np.ndarray]]:
        ...

    def depth(self, index: int) -> np.ndarray: ...

    def __enter__(self) -> RgbdSource: ...

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None: ...


def is_rgbd(path: str | Path) -> bool:
    """Whether ``path`` is an RGB-D recording this package reads."""
    return is_tum(path) or is_rosbag(path)


def open_rgbd(path: str | Path) -> RgbdSource:
    """The RGB-D recording at ``path``, checked (a TUM folder or a ROS bag)."""
    return read_tum(path) if is_tum(path) else read_rosbag(path)
