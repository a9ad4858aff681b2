"""Meta-World episodes as event chains, through the three input paths of the evaluation.

    chain = event_chain_of(episode, "masks", noise="medium", seed=3)
    labels = event_labels(chain, episode)        # the expert's primitive at every event

Paths (the paper's "ground-truth masks" and "video" paths, and the simulator's own relations):

* ``truth``  the simulator's relations (evaluation.truth) of the ground-truth tracks: isolates
             the reasoning from perception (except ``inside``, which it does not derive);
* ``masks``  perception's 2D relations from the ground-truth detections (MuJoCo's segmentation:
             perfect boxes and masks, confidence 1);
* ``rgbd``   the same detections with MuJoCo's rendered metric depth and the camera's intrinsics
             (and its up direction, as a robot knows its camera's pose): perception's 3D relations;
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

import numpy as np

from evaluation.datasets.metaworld import RENDERED_DEPTH, Episode
from evaluation.truth import ground_truth
from kb.schema import EventChain
from perception.config import DEFAULT_CONFIG
from perception.detections import Frame, Recording
from perception.detectors.objects import ColourRange, ObjectSegmenter, Profile
from perception.events import event_chain
from perception.noise import degrade
from perception.perceive import perceive
from perception.tracking import build_tracks

PATHS = ("truth", "masks", "rgbd", "video")
DOMAIN = "tabletop"
#: the simulator's relations change exactly when the physics does: nothing to debounce
TRUTH_CONFIG = replace(DEFAULT_CONFIG, merge_window=0.1)


def event_chain_of(episode: Episode, path: str, *, noise: str = "clean", seed: int = 0,
                   profile: Profile | None = None) -> EventChain:
    """The esec/1 event chain of ``episode`` through ``path`` (module doc)."""
    if path not in PATHS:
        raise ValueError(f"unknown path {path!r}; paths: {', '.join(PATHS)}")
    recording = episode.rgbd_recording if path == "rgbd" else episode.recording
    if path == "video":
        if profile is None:
            raise ValueError("the video path needs a colour profile (fit_profile on other episodes)")
        recording = detect_frames(episode, profile)
    recording = Recording(recording.width, recording.height, recording.frames, recording.fps, DOMAIN,
                          recording.camera)
    if noise != "clean":
        recording = degrade(recording, noise, seed)
    if path == "truth":
        tracks = build_tracks(recording)
        return event_chain(tracks, ground_truth(episode, tracks), TRUTH_CONFIG, domain=DOMAIN)
    return perceive(recording, config3d=RENDERED_DEPTH)


def event_labels(chain: EventChain, episode: Episode) -> list[str]:
    """The expert's phase at each event's first frame."""
    return [episode.phases[min(e.frame or 0, len(episode.phases) - 1)] for e in chain.events]


# ---- the video path -------------------------------------------------------------------------------

#: HSV percentiles a colour cluster's range spans (outlying pixels, e.g. a shaded rim, would
#: otherwise widen it over the background)
SPAN = (5, 95)
CLUSTERS = 4     # colour clusters per category (a gripper is cyan claws, white pads, black joints)
PURITY = 0.5     # a cluster's range is kept if at least this share of the pixels it selects is the category's
COVER = 0.1      # ... and it selects at least this share of the category's pixels
HSV_MAX = (179, 255, 255)       # OpenCV's 8-bit HSV
MARGIN = np.array([4, 40, 40])  # widens a cluster's range (hue, saturation, value): shading varies by pose


def fit_profile(episodes: list[Episode], every: int = 5) -> Profile:
    """A colour profile from the ground-truth masks: per category, the HSV ranges of its colour
    clusters (k-means) that pick out mostly its own pixels in the training frames. A category
    whose every colour is shared with the scene (grey on grey) gets no range: colour cannot find it."""
    import cv2

    frames: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []
    for episode in episodes:
        for image, frame in list(zip(episode.frames, episode.recording.frames))[::every]:
            masks: dict[str, np.ndarray] = {}
            for category, mask in zip(frame.detections.category, frame.detections.mask):
                masks[str(category)] = masks.get(str(category), False) | mask
            frames.append((cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2HSV), masks))
    cv2.setRNGSeed(0)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 1.0)
    ranges: dict[str, tuple[ColourRange, ...]] = {}
    for category in sorted({c for _, masks in frames for c in masks}):
        pixels = np.concatenate([hsv[masks[category]] for hsv, masks in frames if category in masks])
        own = sum(int(masks[category].sum()) for _, masks in frames if category in masks)
        k = min(CLUSTERS, len(pixels))
        _, labels, _ = cv2.kmeans(pixels.astype(np.float32), k, None, criteria, 1, cv2.KMEANS_PP_CENTERS)
        kept = []
        for j in range(k):
            cluster = pixels[labels.ravel() == j]
            if len(cluster) < COVER * len(pixels):
                continue
            low, high = np.percentile(cluster, SPAN, axis=0)
            low = np.clip(np.floor(low) - MARGIN, 0, 255).astype(np.uint8)
            high = np.clip(np.ceil(high) + MARGIN, 0, HSV_MAX).astype(np.uint8)
            selected = inside = 0
            for hsv, masks in frames:
                hit = cv2.inRange(hsv, low, high) > 0
                selected += int(hit.sum())
                inside += int((hit & masks[category]).sum()) if category in masks else 0
            if selected and inside / selected >= PURITY and inside >= COVER * own:
                kept.append(ColourRange(tuple(int(v) for v in low), tuple(int(v) for v in high)))
        if kept:
            ranges[category] = tuple(kept)
    return Profile(ranges, {c: 1 for c in ranges})


#: smallest region the video path keeps, as a share of the frame: Meta-World's objects are small
#: (a puck covers 0.07 % of a 320x240 frame; the segmenter's default, 0.2 %, would drop it)
MIN_AREA = 0.0003


def detect_frames(episode: Episode, profile: Profile) -> Recording:
    """The episode's RGB frames through the colour-profile segmenter."""
    segmenter = ObjectSegmenter(profile, min_area=MIN_AREA)
    frames = []
    for image, frame in zip(episode.frames, episode.recording.frames):
        found = segmenter.detect(np.ascontiguousarray(image[..., ::-1]), int(frame.time * 1000))
        frames.append(Frame(frame.index, found, frame.time))
    return Recording(episode.recording.width, episode.recording.height, frames, episode.recording.fps, DOMAIN)
