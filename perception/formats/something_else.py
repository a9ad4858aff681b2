"""Something-Else per-frame hand and object boxes (Materzynska et al., CVPR 2020) as Recordings.

    {"151201": [{"name": "151201/0001.jpg", "gt_placeholders": ["bottle"], "nr_instances": 2, "labels": [
        {"box2d": {"x1": 16.6, "y1": 95.5, "x2": 137.2, "y2": 178.6}, "category": "bottle",
         "standard_category": "0000", "gt_annotation": "object 0"},
        {"box2d": {...}, "category": "hand", "standard_category": "hand", "gt_annotation": "object hand"}]}, ...]}

One key per Something-Something v2 video, one entry per annotated frame. What is read, and why:

- frame: the number in the file name minus one (``0001.jpg`` is frame 0, the first frame the video
  decodes to); time ``index / fps`` with the 12 fps of SSv2 and of these box files.
- category: ``hand`` where ``standard_category`` is ``hand``; for an object its ``category``, the name
  the annotator gave (``wireless mouse``). ``standard_category`` (``0000``) is only the index of the
  object among the video's ``gt_placeholders`` and names nothing by itself.
- track: ``gt_annotation`` as a constant (``object 0`` -> ``object_0``), the hand ``hand``: it names
  the object's placeholder, the same in every frame. A repeat within one frame is numbered
  (``hand_2``).
- score 1: these are ground truth. No masks, no keypoints.
- image size: not in the annotations. SSv2 videos are all 240 pixels high (the box files reach
  y2 = 240 exactly) with widths that vary, so ``height`` defaults to 240 and ``width`` to the
  video's largest x2 rounded up, a lower bound of the true width: pass ``width`` where it is known.
- domain: ``tabletop``, the closest of the installed domains to SSv2's everyday object handling.

Other fields (``url``, ``split``, ``gt_placeholders``, ``nr_instances``, ``task_index``) are ignored.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any

from pydantic import Field, model_validator

from kb.errors import ChainError, Problem
from kb.vocabulary import to_constant
from perception.detections import HAND, Detections, Frame, Recording
from perception.formats.common import Coordinate, Lenient, detections_of, load, unique_tracks, validate

FPS = 12.0
HEIGHT = 240
DOMAIN = "tabletop"
_NUMBER = re.compile(r"(\d+)\.\w+$")


class Box2d(Lenient):
    x1: Coordinate
    y1: Coordinate
    x2: Coordinate
    y2: Coordinate

    @model_validator(mode="after")
    def _ordered(self) -> Box2d:
        if self.x2 < self.x1 or self.y2 < self.y1:
            raise ValueError(f"box2d must have x1 <= x2 and y1 <= y2, got {self.model_dump()}")
        return self


class Label(Lenient):
    box2d: Box2d
    category: Annotated[str, Field(min_length=1)]
    standard_category: str
    gt_annotation: Annotated[str, Field(min_length=1)]

    @property
    def is_hand(self) -> bool:
        return self.standard_category == HAND


class Entry(Lenient):
    name: str
    labels: list[Label] = Field(default_factory=list)


def _detections(labels: list[Label]) -> Detections:
    return detections_of([[b.x1, b.y1, b.x2, b.y2] for b in (label.box2d for label in labels)], [1.0] * len(labels),
                         [HAND if label.is_hand else label.category for label in labels],
                         unique_tracks(HAND if label.is_hand else to_constant(label.gt_annotation) for label in labels))


def _recording(video: str, entries: list[Entry], width: int | None, height: int, fps: float,
               domain: str) -> Recording:
    problems: list[Problem] = []
    numbered: dict[int, Entry] = {}
    for i, entry in enumerate(entries):
        match = _NUMBER.search(entry.name)
        if match is None:
            problems.append(Problem(f"{video}[{i}].name", f"expected '<video>/<number>.jpg', got {entry.name!r}"))
        elif int(match[1]) - 1 in numbered:
            problems.append(Problem(f"{video}[{i}].name", f"frame {match[1]} is annotated twice"))
        else:
            numbered[int(match[1]) - 1] = entry
    if problems:
        raise ChainError(problems)
    frames = [Frame(index, _detections(numbered[index].labels), index / fps) for index in sorted(numbered)]
    if width is None:
        right = max((label.box2d.x2 for e in entries for label in e.labels), default=1)
        width = max(1, math.ceil(round(right, 3)))  # 427.00000000000006 is 427 wide
    return Recording(width, height, frames, fps, domain)


def read_something_else(source: Any, video_id: str | int | None = None, *, width: int | None = None,
                        height: int = HEIGHT, fps: float = FPS,
                        domain: str = DOMAIN) -> dict[str, Recording] | Recording:
    """The Recording of each video of a Something-Else box file (a path or the decoded JSON), by video id.

    With ``video_id``, only that video's Recording. ``width`` applies to every video read.
    """
    videos = validate(dict[str, list[Entry]], load(source))
    if video_id is not None:
        if str(video_id) not in videos:
            shown = ", ".join(list(videos)[:10]) + (", ..." if len(videos) > 10 else "")
            raise ChainError([Problem(str(video_id), f"no such video; the file has {len(videos)}: {shown}")])
        return _recording(str(video_id), videos[str(video_id)], width, height, fps, domain)
    recordings, problems = {}, []
    for video, entries in videos.items():
        try:
            recordings[video] = _recording(video, entries, width, height, fps, domain)
        except ChainError as exc:
            problems.extend(exc.problems)
    if problems:
        raise ChainError(problems)
    return recordings
