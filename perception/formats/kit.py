"""KIT Bimanual Actions derived data replayed: a take's per-frame 3D object boxes.

    recording = read_kit_take("subject_1/task_4_k_wiping/take_3/", fps=30)

A take's folder holds ``3d_objects/frame_<K>.json``, each a list of objects::

    {"bounding_box": {"x0": -160, "x1": -110, "y0": 50, "y1": 250, "z0": 482, "z1": 532},
     "class_name": "whisk", "instance_name": "whisk_2", "certainty": 0.99, "past_bounding_box": {...}}

in millimetres, in the camera's frame with y up (Dreher, Waechter and Asfour, RA-L 2020). Each
frame becomes detections with ``box3d`` in metres (Recording.up = (0, 1, 0)), the track its
instance name, the category its class name (``LeftHand`` / ``RightHand``: ``hand``), the score its
certainty. ``past_bounding_box`` is not read: motion comes from consecutive frames. The frame
rate is a parameter (30 Hz in the original recordings; 83 of them ran at 15 Hz). Every bad file
or field is a ChainError naming the file and the object.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
from pydantic import Field, model_validator

from kb.errors import ChainError, Problem
from perception.detections import Frame, Recording
from perception.formats.common import Lenient, detections_of, validate
from perception.formats.detections_json import side_view

UP = (0.0, 1.0, 0.0)
FRAME_FILE = re.compile(r"^frame_(\d+)\.json$")


class Box(Lenient):
    x0: float
    x1: float
    y0: float
    y1: float
    z0: float
    z1: float

    @model_validator(mode="after")
    def _ordered(self) -> Box:
        for axis in "xyz":
            if getattr(self, f"{axis}1") < getattr(self, f"{axis}0"):
                raise ValueError(f"{axis}1 < {axis}0 ({getattr(self, f'{axis}1')} < {getattr(self, f'{axis}0')})")
        return self


class KitObject(Lenient):
    bounding_box: Box
    class_name: str = Field(min_length=1)
    instance_name: str = ""
    certainty: float = Field(1.0, ge=0.0, le=1.0)


def is_kit_take(path: str | Path) -> bool:
    return Path(path).is_dir() and (Path(path) / "3d_objects").is_dir()


def category_of(class_name: str) -> str:
    return "hand" if class_name.lower().endswith("hand") else class_name.lower()


def read_kit_take(folder: str | Path, fps: float = 30.0, domain: str = "tabletop") -> Recording:
    """The Recording of a KIT Bimanual take's 3d_objects (module doc)."""
    root = Path(folder) / "3d_objects"
    if not root.is_dir():
        raise ChainError([Problem(str(folder), "not a KIT Bimanual take: it has no 3d_objects folder")])
    files = sorted((int(m.group(1)), p) for p in root.iterdir() if (m := FRAME_FILE.match(p.name)))
    if not files:
        raise ChainError([Problem("3d_objects", "holds no frame_<K>.json")])
    problems: list[Problem] = []
    entries = []
    for index, path in files:
        where = f"3d_objects/{path.name}"
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            objects = validate(list[KitObject], data, where)
        except (OSError, ValueError) as exc:
            problems.append(Problem(where, f"is not a readable JSON list of objects: {exc}"))
            continue
        except ChainError as exc:
            problems += exc.problems
            continue
        entries.append((index, objects))
    if problems:
        raise ChainError(problems)
    boxes = [np.array([[o.bounding_box.x0, o.bounding_box.y0, o.bounding_box.z0, o.bounding_box.x1,
                        o.bounding_box.y1, o.bounding_box.z1] for o in objects], np.float64).reshape(-1, 6) / 1000
             for _, objects in entries]
    views, width, height = side_view(boxes, np.asarray(UP))
    frames = []
    for (index, objects), box3d, view in zip(entries, boxes, views, strict=True):
        tracks = [o.instance_name or o.class_name for o in objects]
        detections = detections_of(list(view), [o.certainty for o in objects],
                                   [category_of(o.class_name) for o in objects], tracks,
                                   box3d=box3d if len(objects) else None)
        frames.append(Frame(index, detections, index / fps))
    return Recording(width, height, frames, fps, domain, up=UP)
