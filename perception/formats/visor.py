"""EPIC-KITCHENS VISOR sparse annotations (Darkhalil et al., NeurIPS 2022) as a Recording, and their hand contacts.

    {"video_annotations": [{
        "image": {"image_path": "P01_01/frame_0000000001.jpg", "name": "P01_01_frame_0000000001.jpg",
                  "subsequence": "P01_01_seq_00001", "video": "P01_01"},
        "annotations": [
            {"id": "<32 hex>", "name": "left hand", "class_id": 300, "exhaustive": "y",
             "in_contact_object": "<id of the mask it touches>", "segments": [[[x, y], ...], ...]},
            {"id": "<32 hex>", "name": "knife", "class_id": 4, "exhaustive": "y", "segments": [...]}]}, ...]}

One JSON per video, one entry per annotated frame (about two per action), one annotation per
mask, polygons in 1920x1080 pixels. What is read, and why:

- frame: the number after ``frame_`` minus one (``frame_0000000001`` is frame 0). VISOR numbers its
  own frames (``frame_mapping.json`` maps them to EPIC's ``rgb_frames``), so ``fps`` is not assumed.
- category: ``hand`` for hands (``class_id`` 300/301, ``left hand``/``right hand``), else the mask's
  open-vocabulary ``name``. Gloves (303/304) keep their name: a worn glove is not a hand's mask.
- track: the ``name`` as a constant (``left_hand``, ``knife``). A mask ``id`` belongs to one frame;
  the name is what stays the same for an object along a video (VISOR's video object segmentation
  keys objects by it). Repeated names in a frame are numbered in file order (``plate``, ``plate_2``),
  which can swap two same-named objects between frames.
- mask: the union of the ``segments`` polygons rasterised at ``scale`` (0.25 by default: 480x270
  instead of 1920x1080, a sixteenth of the memory); the box is the scaled extent of the polygons,
  clipped to the image, and the Recording's size is the scaled image size. A mask without any
  polygon of three or more points is left out (it has no extent). Scores are 1 (ground truth).
- contacts: :func:`visor_contacts` reads ``in_contact_object`` of hands and gloves. ``corrections``
  takes VISOR-HOS's ``correct.json``, ``{image name: {hand name: mask id}}``, the contacts its data
  preparation fixes by hand.
"""

from __future__ import annotations

import re
from typing import Annotated, Any, NamedTuple

import numpy as np
from pydantic import Field

from kb.errors import ChainError, Problem
from kb.vocabulary import DEFAULT_DOMAIN, to_constant
from perception.detections import HAND, Detections, Frame, Recording
from perception.formats.common import Coordinate, Lenient, detections_of, load, unique_tracks, validate
from perception.formats.masks import polygons_to_mask

WIDTH, HEIGHT = 1920, 1080
HAND_CLASSES = (300, 301)
HAND_NAMES = ("left hand", "right hand")
#: ``in_contact_object`` values other than a mask id: the hand (or glove) touches nothing, or it is unclear
NOT_IN_CONTACT = ("hand-not-in-contact", "glove-not-in-contact")
INCONCLUSIVE = ("none-of-the-above", "inconclusive")
_NUMBER = re.compile(r"frame_(\d+)")


class Contact(NamedTuple):
    """A hand (or glove) of a frame and the track it touches; ``object`` None: annotated as touching nothing."""

    frame: int
    hand: str
    object: str | None


class Image(Lenient):
    name: str
    video: str | None = None

    @property
    def video_name(self) -> str:
        return self.video or self.name.split("_frame_")[0]


class Mask(Lenient):
    id: str
    name: Annotated[str, Field(min_length=1)]
    class_id: int | None = None
    in_contact_object: str | None = None
    segments: list[list[tuple[Coordinate, Coordinate]]] = Field(default_factory=list)

    @property
    def is_hand(self) -> bool:
        return self.class_id in HAND_CLASSES or self.name in HAND_NAMES


class Entry(Lenient):
    image: Image
    annotations: list[Mask] = Field(default_factory=list)


class Document(Lenient):
    video_annotations: list[Entry]


Corrections = dict[str, dict[str, str]]


def _entries(source: Any, video: str | None) -> list[tuple[int, int, Entry]]:
    """The (frame index, position in the file, entry) of the video's frames, in frame order."""
    doc = validate(Document, load(source))
    names = list(dict.fromkeys(entry.image.video_name for entry in doc.video_annotations))
    if video is None and len(names) > 1:
        raise ChainError([Problem("video_annotations", f"holds {len(names)} videos ({', '.join(names)}): "
                                                       "pass video= to choose one")])
    if video is None:
        video = names[0] if names else ""
    if names and video not in names:
        raise ChainError([Problem("video_annotations", f"has no video {video!r}, only {', '.join(names)}")])
    problems, seen, out = [], set(), []
    for i, entry in enumerate(doc.video_annotations):
        if entry.image.video_name != video:
            continue
        match = _NUMBER.search(entry.image.name)
        if match is None:
            problems.append(Problem(f"video_annotations[{i}].image.name",
                                    f"expected '<video>_frame_<number>.jpg', got {entry.image.name!r}"))
        elif int(match[1]) - 1 in seen:
            problems.append(Problem(f"video_annotations[{i}].image.name", f"frame {match[1]} is annotated twice"))
        else:
            seen.add(int(match[1]) - 1)
            out.append((int(match[1]) - 1, i, entry))
    if problems:
        raise ChainError(problems)
    return sorted(out, key=lambda item: item[0])


def _tracks(entry: Entry) -> list[str]:
    return unique_tracks(to_constant(mask.name) for mask in entry.annotations)


def _detections(entry: Entry, scale: float, width: int, height: int) -> Detections:
    boxes, masks, categories, tracks = [], [], [], []
    for mask, track in zip(entry.annotations, _tracks(entry), strict=True):
        polygons = [np.asarray(p, np.float64) * scale for p in mask.segments if len(p) >= 3]
        if polygons:  # else no extent: left out
            points = np.concatenate(polygons)
            boxes.append(np.clip(np.r_[points.min(axis=0), points.max(axis=0)], 0, [width, height, width, height]))
            masks.append(polygons_to_mask(polygons, height, width))
            categories.append(HAND if mask.is_hand else mask.name)
            tracks.append(track)
    return detections_of(boxes, [1.0] * len(boxes), categories, tracks, masks=masks)


def read_visor(source: Any, video: str | None = None, *, scale: float = 0.25, width: int = WIDTH,
               height: int = HEIGHT, fps: float | None = None, domain: str = DEFAULT_DOMAIN) -> Recording:
    """The Recording of one video of a VISOR annotation file (a path or the decoded JSON).

    ``width`` and ``height`` are the size the polygons refer to; the Recording's are those times
    ``scale``. ``video`` is needed only where the file holds several.
    """
    entries = _entries(source, video)
    size = max(1, round(width * scale)), max(1, round(height * scale))
    frames = [Frame(index, _detections(entry, scale, *size), None if fps is None else index / fps)
              for index, _, entry in entries]
    return Recording(*size, frames, fps, domain)


def visor_contacts(source: Any, video: str | None = None, *, corrections: Any = None) -> list[Contact]:
    """The annotated contacts of every hand and glove of a VISOR file, with the tracks :func:`read_visor` gives.

    A hand whose ``in_contact_object`` is inconclusive (``none-of-the-above``, ``inconclusive``)
    is left out, so a hand of a frame without a Contact is of unknown contact. The object's track
    is missing from the Recording's frame where its mask has no polygon.
    """
    entries = _entries(source, video)
    fixes = {} if corrections is None else validate(Corrections, load(corrections), "corrections")
    problems, out = [], []
    for index, i, entry in entries:
        tracks = _tracks(entry)
        track_of = {mask.id: track for mask, track in zip(entry.annotations, tracks, strict=True)}
        for k, (mask, track) in enumerate(zip(entry.annotations, tracks, strict=True)):
            touched = fixes.get(entry.image.name, {}).get(mask.name, mask.in_contact_object)
            if touched is None or touched in INCONCLUSIVE:
                continue
            if touched in NOT_IN_CONTACT:
                out.append(Contact(index, track, None))
            elif touched in track_of:
                out.append(Contact(index, track, track_of[touched]))
            else:
                problems.append(Problem(f"video_annotations[{i}].annotations[{k}].in_contact_object",
                                        f"{touched!r} is not the id of a mask of this frame"))
    if problems:
        raise ChainError(problems)
    return out
