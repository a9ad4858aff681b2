"""RGB-D recordings in the TUM RGB-D layout: a folder of colour and depth images with their time stamps.

    folder/
      rgb.txt       "timestamp filename" per line (``#`` comments), e.g. ``1305031102.175304 rgb/1305031102.175304.png``
      depth.txt     the same for the depth images
      rgb/, depth/  the images: colour (any OpenCV-readable), depth 16-bit PNG at camera.depth_scale per metre
      camera.json   {"fx", "fy", "cx", "cy", "depth_scale", "up"?} (CONTRACT section 6; TUM's own is 5000)

    with read_tum("rgbd_dataset/") as folder:
        for index, time, image in folder.frames(fps=15):     # BGR, as perception.video.Video gives
            depth = folder.depth(index)                       # metres, NaN = no reading

Each colour frame is paired with the depth image nearest in time, within ``max_difference``
seconds (0.02 s, as TUM's associate.py), each depth image used once, the closest pairs first.
A colour frame left without depth is an error naming its line, never a frame silently perceived
without depth; so is a list that names a missing file or a line that is not "time file". Times
are seconds from the first associated frame.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np

from kb.errors import ChainError, Problem
from perception.camera import Camera
from perception.depth import DepthFileError, read_depth
from perception.formats.common import validate
from perception.formats.detections_json import CameraSpec, depth_path

MAX_DIFFERENCE = 0.02


def is_tum(path: str | Path) -> bool:
    """Whether ``path`` is a folder in the TUM RGB-D layout (it holds rgb.txt)."""
    return Path(path).is_dir() and (Path(path) / "rgb.txt").is_file()


def _listing(root: Path, name: str, problems: list[Problem]) -> list[tuple[float, Path, int]]:
    """(time, file, line number) of a TUM list file; problems added for bad lines and missing files."""
    try:
        text = (root / name).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        problems.append(Problem(name, f"cannot be read: {exc}"))
        return []
    out = []
    for number, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        where = f"{name}:{number}"
        try:
            time = float(parts[0])
            if len(parts) != 2 or not np.isfinite(time):
                raise ValueError
        except ValueError:
            problems.append(Problem(where, f"expected 'timestamp filename', got {line[:80]!r}"))
            continue
        try:
            path = depth_path(root, parts[1])
        except ValueError as exc:
            problems.append(Problem(where, str(exc)))
            continue
        if not path.is_file():
            problems.append(Problem(where, f"{parts[1]}: no such file"))
            continue
        out.append((time, path, number))
    if not out and not any(p.loc.startswith(name) for p in problems):
        problems.append(Problem(name, "lists no frames"))
    return out


def sampled(times: np.ndarray, native_fps: float, stride: int | None = None, fps: float | None = None) -> list[int]:
    """The indices of the frames at ``times`` (seconds) that ``stride`` or ``fps`` samples, as
    Video.frames does: every stride-th frame, or the first frame at or after each period."""
    if stride is not None and fps is not None:
        raise ValueError("give stride or fps, not both")
    if fps is None or fps >= native_fps:
        return list(range(0, len(times), stride or 1))
    out, next_pick = [], 0.0
    for index, time in enumerate(times):
        if time + 1e-9 >= next_pick:
            out.append(index)
            next_pick = time + 1.0 / fps
    return out


def associate(rgb: np.ndarray, depth: np.ndarray, max_difference: float = MAX_DIFFERENCE) -> np.ndarray:
    """(len(rgb),) index of each colour time's depth time (-1: none within max_difference), each
    depth used once, the closest pairs first (TUM's associate.py), vectorised over the candidates."""
    diff = np.abs(rgb[:, None] - depth[None, :])
    rows, cols = np.nonzero(diff <= max_difference)
    order = np.argsort(diff[rows, cols], kind="stable")
    out = np.full(len(rgb), -1)
    used = np.zeros(len(depth), bool)
    for r, c in zip(rows[order], cols[order]):  # greedy over the candidate pairs within the tolerance
        if out[r] < 0 and not used[c]:
            out[r], used[c] = c, True
    return out


@dataclass
class TumFolder:
    root: Path
    times: np.ndarray          # (N,) seconds from the first frame
    rgb: list[Path]
    depth_files: list[Path]
    camera: Camera
    width: int
    height: int
    fps: float

    def __enter__(self) -> TumFolder:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        return None

    @property
    def frame_count(self) -> int:
        return len(self.rgb)

    def frames(self, stride: int | None = None, fps: float | None = None) -> Iterator[tuple[int, float, np.ndarray]]:
        """(index, seconds, BGR image) of the sampled frames (``stride`` or ``fps``, as Video.frames)."""
        for index in sampled(self.times, self.fps, stride, fps):
            time, path = self.times[index], self.rgb[index]
            image = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if image is None or image.shape[:2] != (self.height, self.width):
                got = "not a readable image" if image is None else f"{image.shape[1]}x{image.shape[0]}"
                raise ChainError([Problem(f"{path.relative_to(self.root)}", f"frame {index}: {got}, expected a "
                                                                            f"{self.width}x{self.height} image")])
            yield index, float(time), image

    def depth(self, index: int) -> np.ndarray:
        """Frame ``index``'s depth in metres (NaN: no reading)."""
        try:
            return read_depth(self.depth_files[index], self.width, self.height, self.camera.depth_scale)
        except DepthFileError as exc:
            raise ChainError([Problem(f"frame {index}.depth", str(exc))]) from exc


def read_tum(folder: str | Path, max_difference: float = MAX_DIFFERENCE) -> TumFolder:
    """The TUM RGB-D folder at ``folder``, its lists checked and its frames associated (module doc)."""
    root = Path(folder)
    problems: list[Problem] = []
    camera_spec = None
    try:
        camera_spec = validate(CameraSpec, json.loads((root / "camera.json").read_text(encoding="utf-8")), "camera")
    except OSError as exc:
        problems.append(Problem("camera.json", f"cannot be read: {exc.strerror or exc}"))
    except ChainError as exc:
        problems += [Problem(f"camera.json: {p.loc}", p.msg) for p in exc.problems]
    except ValueError as exc:
        problems.append(Problem("camera.json", f"is not JSON: {exc}"))
    rgb = _listing(root, "rgb.txt", problems)
    depth = _listing(root, "depth.txt", problems)
    if problems:
        raise ChainError(problems)
    match = associate(np.array([t for t, _, _ in rgb]), np.array([t for t, _, _ in depth]), max_difference)
    for (time, _, line), m in zip(rgb, match, strict=True):
        if m < 0:
            problems.append(Problem(f"rgb.txt:{line}", f"frame at {time:.6f} s has no depth within "
                                                       f"{max_difference} s in depth.txt"))
    if problems:
        raise ChainError(problems[:10] + ([Problem("rgb.txt", f"... and {len(problems) - 10} more frames")]
                                          if len(problems) > 10 else []))
    first = cv2.imread(str(rgb[0][1]), cv2.IMREAD_COLOR)
    if first is None:
        raise ChainError([Problem(f"rgb.txt:{rgb[0][2]}", f"{rgb[0][1].name} is not a readable image")])
    height, width = first.shape[:2]
    times = np.array([t for t, _, _ in rgb])
    if np.any(np.diff(times) <= 0):
        bad = int(np.argmax(np.diff(times) <= 0)) + 1
        raise ChainError([Problem(f"rgb.txt:{rgb[bad][2]}", "time stamps must increase")])
    times = times - times[0]
    fps = float(1.0 / np.median(np.diff(times))) if len(times) > 1 else 30.0
    return TumFolder(root, times, [p for _, p, _ in rgb], [depth[m][1] for m in match],
                     camera_spec.camera(width, height), width, height, fps)
