"""Meta-World episodes as event chains, through the three input paths of the evaluation.

    chain = event_chain_of(episode, "masks", noise="medium", seed=3)
    labels = event_labels(chain, episode)        # the expert's primitive at every event

Paths (the paper's "ground-truth masks" and "video" paths, and the simulator's own relations):

* ``truth``  the simulator's relations (evaluation.truth) of the ground-truth tracks: isolates
             the reasoning from perception (except ``inside``, which it does not derive);
* ``masks``  perception's 2D relations from the ground-truth detections (MuJoCo's segmentation:
             perfect boxes and masks, confidence 1);
* ``video``  perception on the rendered RGB frames: the colour-profile segmenter with a profile
             fitted on the ground-truth masks of *other* episodes (``fit_profile``).

Noise (experiment 3) is perception.noise's, applied to the detections of the masks and video
paths with its own seed. Every chain is in the ``tabletop`` domain (grippers, pucks, drawers).

An event's label is the expert's phase at the event's first frame: the change an event
records happens while that phase runs. Event 0 has no previous state (its `current` compares
the state with itself) and is left out of every score.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from evaluation.datasets.metaworld import Episode
from evaluation.truth import ground_truth
from perception.config import DEFAULT_CONFIG
from perception.detections import Frame, Recording
from perception.detectors.objects import ColourRange, ObjectSegmenter, Profile
from perception.events import event_chain
from perception.noise import degrade
from perception.pipeline import perceive
from perception.tracking import build_tracks

PATHS = ("truth", "masks", "video")
DOMAIN = "tabletop"
#: the simulator's relations change exactly when the physics does: nothing to debounce
TRUTH_CONFIG = replace(DEFAULT_CONFIG, merge_window=0.1)


def event_chain_of(episode: Episode, path: str, *, noise: str = "clean", seed: int = 0,
                   profile: Profile | None = None) -> dict[str, Any]:
    """The esec/1 document of ``episode`` through ``path`` (module doc)."""
    if path not in PATHS:
        raise ValueError(f"unknown path {path!r}; paths: {', '.join(PATHS)}")
    recording = episode.recording
    if path == "video":
        if profile is None:
            raise ValueError("the video path needs a colour profile (fit_profile on other episodes)")
        recording = detect_frames(episode, profile)
    recording = Recording(recording.width, recording.height, recording.frames, recording.fps, DOMAIN)
    if noise != "clean":
        recording = degrade(recording, noise, seed)
    if path == "truth":
        tracks = build_tracks(recording)
        return event_chain(tracks, ground_truth(episode, tracks), TRUTH_CONFIG, domain=DOMAIN)
    return perceive(recording)


def event_labels(chain: dict[str, Any], episode: Episode) -> list[str]:
    """The expert's phase at each event's first frame."""
    return [episode.phases[min(int(e["frame"]), len(episode.phases) - 1)] for e in chain["events"]]


# ---- the video path -------------------------------------------------------------------------------

#: HSV percentiles a category's range spans (a few outlying pixels of a mask, e.g. its
#: shaded rim, would otherwise widen the range over the background)
SPAN = (5, 95)


def fit_profile(episodes: list[Episode], every: int = 5) -> Profile:
    """A colour profile per category, from the HSV of the pixels of its ground-truth masks."""
    import cv2

    pixels: dict[str, list[np.ndarray]] = {}
    for episode in episodes:
        for image, frame in list(zip(episode.frames, episode.recording.frames))[::every]:
            hsv = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2HSV)
            d = frame.detections
            for category, mask in zip(d.category, d.mask):
                pixels.setdefault(str(category), []).append(hsv[mask])
    ranges = {}
    for category, chunks in sorted(pixels.items()):
        values = np.concatenate(chunks)
        low, high = np.percentile(values, SPAN[0], axis=0), np.percentile(values, SPAN[1], axis=0)
        ranges[category] = (ColourRange(tuple(int(v) for v in np.floor(low)), tuple(int(v) for v in np.ceil(high))),)
    return Profile(ranges, {c: 1 for c in ranges})


def detect_frames(episode: Episode, profile: Profile) -> Recording:
    """The episode's RGB frames through the colour-profile segmenter."""
    segmenter = ObjectSegmenter(profile)
    frames = []
    for image, frame in zip(episode.frames, episode.recording.frames):
        found = segmenter.detect(np.ascontiguousarray(image[..., ::-1]), int(frame.time * 1000))
        frames.append(Frame(frame.index, found, frame.time))
    return Recording(episode.recording.width, episode.recording.height, frames, episode.recording.fps, DOMAIN)
