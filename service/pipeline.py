"""The whole pipeline composed: any input (video, detections, event chain) -> esec/1 -> decision.

The CLI and the HTTP service both call this; neither holds pipeline logic of its own.

    source = read_input("clip.mp4", PerceptionOptions(fps=15))
    decision = Reasoner(kb).decide(source.chain, Options(explain=True))
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from kb import EventChain, parse_chain
from kb.errors import ChainError, Problem
from kb.vocabulary import DEFAULT_DOMAIN
from perception.config import DEFAULT_CONFIG, PerceptionConfig
from perception.detections import Frame, Recording
from perception.detectors import Detector, Stack
from perception.detectors.objects import ObjectSegmenter, Profile
from perception.formats import read_detections
from perception.formats.detections_json import write_detections_json
from perception.formats.kit import is_kit_take, read_kit_take
from perception.formats.rgbd import is_rgbd, open_rgbd
from perception.perceive import Progress, detect_rgbd, detect_video, perceive
from perception.tracking import assign_ids
from perception.video import SUFFIXES, Video

EXAMPLE_CHAIN = "pick_and_place.json"
EXAMPLE_CLIP = "pick_and_place.mp4"


@dataclass(frozen=True)
class PerceptionOptions:
    stride: int | None = None
    fps: float | None = None
    profile: Path | None = None       # a category profile for the object segmenter
    hands: bool = True                # the MediaPipe hand landmarker
    config: PerceptionConfig = field(default=DEFAULT_CONFIG)
    #: options for replayed formats (width/height for COCO results, video_id for Something-Else)
    replay: dict[str, Any] = field(default_factory=dict)


@dataclass
class Source:
    """An input read to the point of an event chain."""

    chain: EventChain
    name: str
    recording: Recording | None = None      # the detections, for video and detections inputs
    perceived: bool = False

    @property
    def document(self) -> dict[str, Any]:
        """The chain's esec/1 document (`chain` in responses, `esec-lam perceive`'s output)."""
        return self.chain.document()

    def detections(self, config: PerceptionConfig = DEFAULT_CONFIG) -> dict[str, Any] | None:
        """What perception saw (`detections` in responses): the recording's detections/1 document,
        every detection with the track id that names its object in the chain (the tracker's, where
        the input gave none), masks and depth left out (an overlay draws boxes and keypoints)."""
        if self.recording is None:
            return None
        frames = self.recording.frames
        given = all(np.all(f.detections.track != "") for f in frames)
        ids = [f.detections.track for f in frames] if given else assign_ids(self.recording, config)
        seen = [Frame(f.index, replace(f.detections, track=np.asarray(i, dtype=str), mask=None), f.time)
                for f, i in zip(frames, ids)]
        return write_detections_json(replace(self.recording, frames=seen, camera=None))


DEFAULT_OPTIONS = PerceptionOptions()


def example_clip() -> Path:
    return Path(str(resources.files("perception").joinpath("examples", EXAMPLE_CLIP)))


def example_profile() -> Path:
    return example_clip().with_suffix(".profile.json")


def default_detector(options: PerceptionOptions, video: Path) -> Detector:
    """Hands (MediaPipe) and objects: by the colour profile given, else by motion. Only the profile
    the caller passes counts (CLI --profile, the HTTP form field ``profile``), never a file found
    beside the video, so the CLI and the service decide the same video the same."""
    detectors: list[Detector] = []
    if options.hands:
        from perception.detectors.hands import HandDetector
        detectors.append(HandDetector())
    detectors.append(ObjectSegmenter(Profile.read(options.profile) if options.profile else None))
    return Stack(detectors)


def example_chain() -> Source:
    """The bundled example event chain (kb/examples), for use without perception."""
    text = resources.files("kb").joinpath("examples", EXAMPLE_CHAIN).read_text()
    return _from_document(json.loads(text), f"(bundled example {EXAMPLE_CHAIN})", None)


def detect_file(file: Path, options: PerceptionOptions, domain: str | None = None, detector: Detector | None = None,
                progress: Progress | None = None) -> Recording:
    """The detections of a video file or an RGB-D recording (a TUM folder, a ROS bag; the default
    detectors unless one is given, closed after)."""
    folder = open_rgbd(file) if is_rgbd(file) else None  # a bad input is the client's error, before any model loads
    if folder is None:
        Video.open(file).close()
    detector = detector or default_detector(options, file)
    try:
        if folder is not None:
            return detect_rgbd(folder, detector, stride=options.stride, fps=options.fps,
                               domain=domain or DEFAULT_DOMAIN, progress=progress)
        return detect_video(file, detector, stride=options.stride, fps=options.fps, domain=domain or DEFAULT_DOMAIN,
                            progress=progress)
    finally:
        close = getattr(detector, "close", None)
        if close is not None:
            close()


def read_input(path: str | Path | None, options: PerceptionOptions = DEFAULT_OPTIONS, domain: str | None = None,
               detector: Detector | None = None, progress: Progress | None = None) -> Source:
    """Read a file of any supported kind, or a TUM RGB-D folder (None: the bundled example clip)."""
    file = example_clip() if path is None else Path(path)
    name = f"(bundled example {EXAMPLE_CLIP})" if path is None else str(path)
    if path is None and options.profile is None:  # the bundled example runs with the profile it ships with
        options = replace(options, profile=example_profile())
    if is_kit_take(file):  # replayed 3D boxes: no detector runs
        return _perceived(read_kit_take(file, options.fps or 30.0), name, options, domain)
    if file.is_dir() and not is_rgbd(file):
        raise ChainError([Problem("FILE", f"{path}: a folder must be in the TUM RGB-D layout (rgb.txt, depth.txt, "
                                          "rgb/, depth/, camera.json), a rosbag2 folder (metadata.yaml) or a KIT "
                                          "Bimanual take (3d_objects/)")])
    if not file.is_file() and not file.is_dir():
        raise ChainError([Problem("FILE", f"{path}: no such file")])
    if is_rgbd(file) or file.suffix.lower() in SUFFIXES:
        return _perceived(detect_file(file, options, domain, detector, progress), name, options, domain)
    try:
        document = json.loads(file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ChainError([Problem("FILE", f"{path} is not JSON: {exc}")]) from exc
    return read_document(document, str(path), options, domain, base=file.parent)


INPUTS = ('an esec/1 event chain ({"format": "esec/1", "objects": [...], "events": [...]}), detections '
          '({"format": "detections/1", "width", "height", "fps", "frames": [...]}), or a Something-Else or VISOR '
          'annotation file')


def _recognised(document: Any, options: PerceptionOptions) -> None:
    """Inputs no reader takes, named with what would be taken (the readers only know detections)."""
    if isinstance(document, dict) and "format" in document and document["format"] not in ("esec/1", "detections/1"):
        raise ChainError([Problem("format", f"unknown format {document['format']!r}; expected \"esec/1\" (an event "
                                            f"chain) or \"detections/1\" (detections)")])
    if isinstance(document, dict) and not document:
        raise ChainError([Problem("body", f"an empty object; send {INPUTS}")])
    if isinstance(document, list) and "width" not in options.replay:
        what = "an empty list" if not document else "a list (COCO results?), whose image size this path cannot take"
        raise ChainError([Problem("body", f"{what}; send {INPUTS}")])
    if not isinstance(document, dict | list):
        raise ChainError([Problem("body", f"a JSON {type(document).__name__}; send {INPUTS}")])


def read_document(document: Any, name: str, options: PerceptionOptions = DEFAULT_OPTIONS,
                  domain: str | None = None, base: Path | None = None) -> Source:
    """An already decoded JSON input: an esec/1 chain, or detections in any replayed format
    (depth files named by a detections/1 document are read from ``base``; without it, refused)."""
    if isinstance(document, dict) and document.get("format") == "esec/1":
        return _from_document(document, name, domain)
    _recognised(document, options)
    recording = read_detections(document, base=base, **options.replay)
    return _perceived(recording, name, options, domain)


def _perceived(recording: Recording, name: str, options: PerceptionOptions, domain: str | None) -> Source:
    if domain is not None:
        recording.domain = domain
    return Source(perceive(recording, options.config), name, recording, perceived=True)


def _from_document(document: Any, name: str, domain: str | None) -> Source:
    if domain is not None and isinstance(document, dict):
        document = {**document, "domain": domain}
    return Source(parse_chain(document), name)
