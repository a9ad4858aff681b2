"""The perception pipeline end to end: video or detections -> tracks -> relations -> esec/1.

    chain = perceive(recording)                                 # replayed detections
    recording = detect_video("clip.mp4", detector, fps=15)      # a video through detectors
    recording = detect_rgbd(read_tum("rgbd/"), detector)        # a TUM RGB-D folder, with its depth
    chain = perceive(recording)

`perceive` returns the typed esec/1 chain (`kb.schema.EventChain`, validated once as perception
builds it) whose events keep their `frame` and `time`, ready for the reasoner; `chain.document()`
is its JSON document, where one is written.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from kb.schema import EventChain
from kb.vocabulary import DEFAULT_DOMAIN
from perception.config import DEFAULT_CONFIG, PerceptionConfig
from perception.config3d import DEFAULT_3D, Config3D
from perception.detections import Frame, Recording
from perception.detectors import Detector
from perception.events import event_chain
from perception.formats.rgbd import RgbdSource
from perception.relations import extract
from perception.relations3d import with_3d
from perception.tracking import build_tracks
from perception.video import Video

Progress = Callable[[int, int | None], None]  # (frames done, frames in all or None)


def perceive(recording: Recording, config: PerceptionConfig = DEFAULT_CONFIG,
             config3d: Config3D = DEFAULT_3D) -> EventChain:
    """The esec/1 event chain of a recording of detections (``config3d``: the metric thresholds and
    the depth sensor's noise, where the recording has depth)."""
    if not recording.frames:
        from kb.errors import ChainError, Problem
        raise ChainError([Problem("frames", "no frames to perceive")])
    tracks = build_tracks(recording, config, config3d)
    if not tracks.ids:
        from kb.errors import ChainError, Problem
        raise ChainError([Problem("frames", "nothing was detected in any frame")])
    return event_chain(tracks, with_3d(tracks, extract(tracks, config), config, config3d), config,
                       recording.domain)


def detect_rgbd(folder: RgbdSource, detector: Detector, *, stride: int | None = None, fps: float | None = None,
                domain: str = "kitchen", progress: Progress | None = None) -> Recording:
    """Run ``detector`` on the sampled colour frames of an RGB-D recording (a TUM folder, a ROS bag),
    each with its depth."""
    frames = []
    for index, time, image in folder.frames(stride=stride, fps=fps):
        frames.append(Frame(index, detector.detect(image, round(time * 1000)), time, folder.depth(index)))
        if progress is not None:
            progress(index + 1, folder.frame_count)
    sampled = folder.fps if fps is None and stride is None else (fps or folder.fps / (stride or 1))
    return Recording(folder.width, folder.height, frames, min(sampled, folder.fps), domain, folder.camera)


def detect_video(path: str | Path, detector: Detector, *, stride: int | None = None, fps: float | None = None,
                 domain: str = DEFAULT_DOMAIN, progress: Progress | None = None) -> Recording:
    """Run ``detector`` on the sampled frames of a video."""
    with Video.open(path) as video:
        frames = []
        total = video.frame_count
        for index, time, image in video.frames(stride=stride, fps=fps):
            frames.append(Frame(index, detector.detect(image, round(time * 1000)), time))
            if progress is not None:
                progress(index + 1, total)
        sampled = video.fps if fps is None and stride is None else (fps or video.fps / (stride or 1))
        return Recording(video.width, video.height, frames, min(sampled, video.fps), domain)
