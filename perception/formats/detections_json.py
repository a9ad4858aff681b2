"""The ``detections/1`` document (CONTRACT section 2) to and from a :class:`Recording`.

    {"format": "detections/1", "domain": "kitchen", "width": 640, "height": 480, "fps": 30,
     "frames": [{"frame": 0, "detections": [
        {"track": "hand_1", "category": "hand", "box": [12, 40.5, 130, 170], "score": 0.97,
         "keypoints": [[50.1, 60.2, 0.9]]},
        {"track": "cup_1", "category": "cup", "box": [200, 150, 260, 230], "score": 0.91,
         "mask": {"size": [480, 640], "counts": "<COCO RLE>"}},
        {"category": "table", "box": [0, 220, 640, 480], "score": 0.99,
         "polygon": [[0, 220], [640, 220], [640, 480], [0, 480]]}]}]}

With depth (CONTRACT section 6) the document carries ``camera`` ({fx, fy, cx, cy, depth_scale,
up}) and frames a ``depth`` file, a path relative to the document's folder and inside it (a
16-bit PNG or a ``.npy`` of metres, perception.depth.read_depth); a detection may carry
``box3d`` ``[x0, y0, z0, x1, y1, z1]`` (metres, one fixed frame whose up is the top-level ``up``).
A document whose detections all carry ``box3d`` and none a ``box`` may omit ``width`` and
``height``: its 2D boxes are then the side view of the 3D boxes (``side_view``), in millimetres.

``box`` is ``[x1, y1, x2, y2]`` in pixels; ``track``, ``mask`` (COCO RLE, its size ``[height, width]``),
``polygon`` (rasterised to a mask of the frame size) and ``keypoints`` (``[x, y, score]`` each) are
optional. Frame numbers increase but may skip (frames without detections may be left out); a
frame's time is ``frame / fps`` where ``fps`` is given. Unknown fields are refused, so a typo is
an error rather than a silently missing value.

What every format's reader shares (load, validate, detections_of) is perception.formats.common.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    NonNegativeInt,
    PositiveInt,
    field_validator,
    model_validator,
)

from kb.errors import ChainError, Problem
from kb.vocabulary import DEFAULT_DOMAIN
from perception.camera import Camera, gravity_basis, unit
from perception.depth import DepthFileError, read_depth
from perception.detections import Detections, Frame, Recording
from perception.formats.common import Coordinate, detections_of, load, validate
from perception.formats.masks import polygons_to_mask, rle_decode, rle_encode

FORMAT = "detections/1"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


Score = Annotated[float, Field(ge=0.0, le=1.0)]


class Rle(_Strict):
    """A COCO run-length encoding; ``counts`` a compressed string or a list of run lengths."""

    size: tuple[NonNegativeInt, NonNegativeInt]
    counts: Any

    @field_validator("counts")
    @classmethod
    def _counts(cls, counts: Any) -> str | list[int]:
        # checked by hand: a str | list[int] union would report one error per member
        if isinstance(counts, str) or (isinstance(counts, list) and all(
                isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in counts)):
            return counts
        raise ValueError("counts must be a COCO RLE string or a list of non-negative run lengths")


Vector3 = tuple[Coordinate, Coordinate, Coordinate]


class Detection(_Strict):
    track: str = ""
    category: Annotated[str, Field(min_length=1)]
    box: list[Coordinate] | None = None
    score: Score
    keypoints: list[tuple[Coordinate, Coordinate, Score]] | None = None
    mask: Rle | None = None
    polygon: Annotated[list[tuple[Coordinate, Coordinate]], Field(min_length=3)] | None = None
    box3d: list[Coordinate] | None = None

    @field_validator("box3d")
    @classmethod
    def _box3d(cls, box: list[float] | None) -> list[float] | None:
        if box is None:
            return None
        if len(box) != 6:
            raise ValueError(f"box3d must be 6 numbers [x0, y0, z0, x1, y1, z1] in metres, got {len(box)}")
        if any(b < a for a, b in zip(box[:3], box[3:], strict=True)):
            raise ValueError(f"box3d must have x0 <= x1, y0 <= y1 and z0 <= z1, got {box}")
        return box

    @field_validator("box")
    @classmethod
    def _box(cls, box: list[float] | None) -> list[float] | None:
        if box is None:
            return None
        if len(box) != 4:
            raise ValueError(f"box must be 4 numbers [x1, y1, x2, y2], got {len(box)}")
        if box[2] < box[0] or box[3] < box[1]:
            raise ValueError(f"box must have x1 <= x2 and y1 <= y2, got {box}")
        return box

    @model_validator(mode="after")
    def _one_shape(self) -> Detection:
        if self.mask is not None and self.polygon is not None:
            raise ValueError("give a mask or a polygon, not both")
        if self.box is None and self.box3d is None:
            raise ValueError("a detection needs a box (pixels) or a box3d (metres)")
        return self


class CameraSpec(_Strict):
    fx: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    fy: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    cx: Coordinate | None = None
    cy: Coordinate | None = None
    depth_scale: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1000.0
    up: Vector3 | None = None

    @field_validator("up")
    @classmethod
    def _up(cls, up: Vector3 | None) -> Vector3 | None:
        return None if up is None else tuple(unit(up))

    def camera(self, width: int, height: int) -> Camera:
        """cx, cy default to the image centre (pixel-centre coordinates)."""
        return Camera(self.fx, self.fy, (width - 1) / 2 if self.cx is None else self.cx,
                      (height - 1) / 2 if self.cy is None else self.cy, self.depth_scale, self.up)


class FrameEntry(_Strict):
    frame: NonNegativeInt
    depth: Annotated[str, Field(min_length=1)] | None = None
    detections: list[Detection] = []


class Document(_Strict):
    format: Literal["detections/1"]
    domain: Annotated[str, Field(pattern=r"^[a-z][a-z0-9_]*$", max_length=64)] = DEFAULT_DOMAIN
    width: PositiveInt | None = None
    height: PositiveInt | None = None
    fps: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    camera: CameraSpec | None = None
    up: Vector3 | None = None
    frames: list[FrameEntry] = []

    @field_validator("up")
    @classmethod
    def _up(cls, up: Vector3 | None) -> Vector3 | None:
        return None if up is None else tuple(unit(up))



def _inconsistencies(doc: Document) -> list[Problem]:
    """What the fields say about each other: image size, boxes, 3D boxes and their up, depth and its camera."""
    dets = [(i, j, d) for i, f in enumerate(doc.frames) for j, d in enumerate(f.detections)]
    problems = []
    if (doc.width is None) != (doc.height is None):
        missing, other = ("width", "height") if doc.width is None else ("height", "width")
        problems.append(Problem(missing, f"Field required with {other} (only a document whose detections all "
                                         "carry box3d omits both)"))
    elif doc.width is None:
        if not dets or any(d.box3d is None for _, _, d in dets):
            problems.append(Problem("width", "Field required (only a document whose detections all carry box3d "
                                             "omits width and height)"))
        problems += [Problem(f"frames[{i}].detections[{j}].box", "a box in pixels needs the document's width "
                                                                 "and height") for i, j, d in dets if d.box]
        problems += [Problem(f"frames[{i}].detections[{j}]", "without width and height every detection needs "
                                                             "a box3d") for i, j, d in dets if d.box3d is None]
        problems += [Problem(f"frames[{i}].depth", "depth needs the document's width and height")
                     for i, f in enumerate(doc.frames) if f.depth is not None]
        if doc.camera is not None:
            problems.append(Problem("camera", "a camera needs the document's width and height"))
    else:
        problems += [Problem(f"frames[{i}].detections[{j}].box", "a detection needs a box in pixels where the "
                                                                 "document gives an image size")
                     for i, j, d in dets if d.box is None]
    if doc.up is None:
        problems += [Problem(f"frames[{i}].detections[{j}].box3d", "box3d needs the document's up direction "
                                                                   "(top-level \"up\": [ux, uy, uz])")
                     for i, j, d in dets if d.box3d is not None][:1]
    if doc.camera is None:
        problems += [Problem(f"frames[{i}].depth", "depth needs a camera (fx, fy, cx, cy, depth_scale)")
                     for i, f in enumerate(doc.frames) if f.depth is not None][:1]
    return problems


def decode_mask(rle: Rle, height: int, width: int, where: str, problems: list[Problem]) -> np.ndarray | None:
    """The mask of ``rle`` for a ``height`` x ``width`` image, or None with the reason added to ``problems``."""
    if list(rle.size) != [height, width]:
        problems.append(Problem(f"{where}.size",
                                f"size must equal [height, width] = [{height}, {width}], got {list(rle.size)}"))
        return None
    try:
        return rle_decode(rle.model_dump())
    except ValueError as exc:
        problems.append(Problem(f"{where}.counts", str(exc)))
        return None


def _mask(det: Detection, height: int, width: int, where: str, problems: list[Problem]) -> np.ndarray | None:
    if det.polygon is not None:
        return polygons_to_mask([det.polygon], height, width)
    return None if det.mask is None else decode_mask(det.mask, height, width, f"{where}.mask", problems)


def depth_path(base: Path | None, name: str) -> Path:
    """The depth file ``name`` inside ``base``; a ValueError for an absolute path, one leaving the
    folder (``..``, a link out of it) or a document read without a folder."""
    if base is None:
        raise ValueError("depth files are read from the document's folder: give the document as a file "
                         "(or, over HTTP, upload it in a zip or tar archive with its depth files)")
    relative = Path(name)
    if relative.is_absolute() or name.startswith(("/", "\\")) or ":" in relative.parts[0]:
        raise ValueError(f"{name!r} must be a path relative to the document's folder, not an absolute one")
    root = base.resolve()
    path = (root / relative).resolve()
    if ".." in relative.parts or not path.is_relative_to(root):
        raise ValueError(f"{name!r} leaves the document's folder")
    return path


def side_view(boxes: list[np.ndarray], up: np.ndarray) -> tuple[list[np.ndarray], int, int]:
    """2D boxes for 3D boxes alone: each frame's (n, 6) boxes seen from the side, horizontal
    along the gravity frame's first axis, down along -up, in millimetres from the smallest
    corner of the document: what tracking and the 2D rules read where no image exists."""
    rotation = gravity_basis(up)
    pick = np.array([[(c >> a) & 1 for a in range(3)] for c in range(8)], bool)
    views = []
    for b in boxes:
        corners = np.where(pick[None], b[:, None, 3:], b[:, None, :3]) @ rotation.T        # (n, 8, 3)
        u, v = corners[..., 0] * 1000, -corners[..., 2] * 1000
        views.append(np.stack([u.min(1), v.min(1), u.max(1), v.max(1)], 1))
    rows = np.concatenate(views) if views else np.zeros((0, 4))
    if not len(rows):
        return views, 1, 1
    origin = rows[:, :2].min(0)
    views = [v - np.tile(origin, 2) for v in views]
    far = np.concatenate(views)[:, 2:].max(0)
    return views, int(np.ceil(far[0])) + 1, int(np.ceil(far[1])) + 1


def read_detections_json(source: Any, base: str | os.PathLike | None = None) -> Recording:
    """A ``detections/1`` document (a path or the decoded JSON) as a :class:`Recording`; depth files
    are read from ``base`` (default: the document's own folder where it is given as a path)."""
    if base is None and isinstance(source, str | os.PathLike):
        base = Path(source).parent
    doc = validate(Document, load(source))
    problems = _inconsistencies(doc)
    if problems:
        raise ChainError(problems)
    boxed = doc.width is None
    up = None if doc.up is None else np.asarray(doc.up)
    box3d = [np.array([d.box3d if d.box3d is not None else [np.nan] * 6 for d in f.detections], np.float64)
             .reshape(-1, 6) for f in doc.frames]
    views, width, height = side_view(box3d, up) if boxed else (None, doc.width, doc.height)
    camera = None if doc.camera is None else doc.camera.camera(width, height)
    frames = []
    for i, entry in enumerate(doc.frames):
        if i and entry.frame <= doc.frames[i - 1].frame:
            problems.append(Problem(f"frames[{i}].frame", f"frames must increase, got {entry.frame} "
                                                          f"after {doc.frames[i - 1].frame}"))
        dets = entry.detections
        masks = [_mask(d, height, width, f"frames[{i}].detections[{j}]", problems) for j, d in enumerate(dets)]
        boxes = list(views[i]) if boxed else [d.box for d in dets]
        given = box3d[i] if any(d.box3d is not None for d in dets) else None
        detections = detections_of(boxes, [d.score for d in dets], [d.category for d in dets],
                                   [d.track for d in dets], masks=masks, keypoints=[d.keypoints for d in dets],
                                   box3d=given)
        depth = None
        if entry.depth is not None:
            try:
                depth = read_depth(depth_path(None if base is None else Path(base), entry.depth), width, height,
                                   camera.depth_scale)
            except (DepthFileError, ValueError) as exc:
                problems.append(Problem(f"frames[{i}].depth", str(exc)))
        frames.append(Frame(entry.frame, detections, None if doc.fps is None else entry.frame / doc.fps, depth))
    if problems:
        raise ChainError(problems)
    return Recording(width, height, frames, doc.fps, doc.domain, camera, doc.up)


def _short(values: Any) -> Any:
    """float32 values as the shortest decimals that read back the same (0.97, not 0.9700000286102295)."""
    values = np.asarray(values, np.float32)
    decimals = [float(np.format_float_positional(v)) for v in values.ravel()]
    return np.array(decimals).reshape(values.shape).tolist()


def _entry(dets: Detections, k: int) -> dict[str, Any]:
    out: dict[str, Any] = {"track": str(dets.track[k])} if dets.track[k] else {}
    out |= {"category": str(dets.category[k]), "box": _short(dets.xyxy[k]), "score": _short(dets.confidence[k])}
    if dets.keypoints is not None:
        given = np.flatnonzero(~np.isnan(dets.keypoints[k]).all(axis=1))
        if given.size:  # trailing NaN points are the frame's padding
            out["keypoints"] = _short(dets.keypoints[k, : given[-1] + 1])
    if dets.mask is not None and dets.mask[k].any():  # an empty mask is the padding of a row without one
        out["mask"] = rle_encode(dets.mask[k])
    return out


def _frame_rate(recording: Recording) -> float | None:
    """The rate the frame numbers count at, so that ``frame / fps`` reads back each frame's time.

    A sampled video keeps the video's frame numbers and reports the sampled rate as its ``fps``
    (every 3rd frame of 30 fps: frames 0, 3, 6 at 10 fps), so the rate comes from the frames' times
    where they have them."""
    timed = [f for f in recording if f.time is not None and f.time > 0]
    if not timed:
        return recording.fps
    last = timed[-1]
    assert last.time is not None
    return round(last.index / last.time, 9)


def write_detections_json(recording: Recording) -> dict[str, Any]:
    """The ``detections/1`` document of ``recording``, masks as compressed RLE (``json.dump`` it).

    Reading it back gives the same recording; frame times are not written, they follow from ``fps``.
    """
    doc: dict[str, Any] = {"format": FORMAT, "domain": recording.domain,
                           "width": recording.width, "height": recording.height}
    rate = _frame_rate(recording)
    if rate is not None:
        doc["fps"] = rate
    doc["frames"] = [{"frame": f.index, "detections": [_entry(f.detections, k) for k in range(len(f.detections))]}
                     for f in recording]
    return doc
