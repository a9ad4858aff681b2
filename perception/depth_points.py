"""An object's points in a depth image: its pixels, sampled, trimmed and back-projected.

    mask, v0, u0 = object_region(detections, k, width, height, config, owner)
    cloud, share = object_cloud(mask, v0, u0, flat_depth, width, camera, rotation, config)

Points of a detection: its mask's pixels (where it has no mask, the central ``inner`` part of
its box's width and its height from the top down to its lower edge, less the pixels of smaller
boxes, ``box_owners``: a box holds background and what stands in front), sampled on a fixed
image lattice to about ``max_points`` before anything else is done (bounded cost, ``lattice``),
back-projected with the intrinsics, invalid readings dropped and trimmed robustly (median depth
+- trim_sigmas robust deviations: the background behind an object and an occluder in front of
it), then rotated into the gravity frame (x, y horizontal, z up). ``near_part`` resamples an
object finely where it nears another, for that pair's gap. What is measured of the points is in
perception.depth_objects and perception.depth_pairs; this module only chooses and lifts them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from perception.camera import Camera
from perception.config3d import Config3D
from perception.detections import Detections


@dataclass
class Cloud:
    """One object's trimmed points and what they were sampled from."""

    mask: np.ndarray     # (h, w) its pixels, a crop of the image at row v0, column u0
    v0: int
    u0: int
    points: np.ndarray   # (k, 3) gravity frame
    depth: float         # median depth, m
    spread: tuple[float, float]  # the trimming's accepted depth range
    step: int


def box_owners(xyxy: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) index of the smallest box holding each pixel (-1: none): without masks, a pixel of
    a small box inside a large one (a cup on a table) is the small object's, which is in front."""
    owner = np.full((height, width), -1, np.int16)
    area = (xyxy[:, 2] - xyxy[:, 0]) * (xyxy[:, 3] - xyxy[:, 1])
    for k in np.argsort(-area, kind="stable"):  # largest first, smaller ones painted over it
        x1, y1 = np.floor(xyxy[k, :2]).astype(int).clip(0, [width, height])
        x2, y2 = np.ceil(xyxy[k, 2:]).astype(int).clip(0, [width, height])
        owner[y1:y2, x1:x2] = k
    return owner


def _box_window(xyxy: np.ndarray, width: int, height: int) -> tuple[int, int, int, int]:
    """A box's whole pixels (v0, v1, u0, u1), clipped to the image: a mask lies within its box.
    Plain Python on the four numbers (numpy's per-call cost was most of this function's)."""
    x1, y1 = min(max(math.floor(xyxy[0]), 0), width), min(max(math.floor(xyxy[1]), 0), height)
    x2, y2 = min(max(math.ceil(xyxy[2]), 0), width), min(max(math.ceil(xyxy[3]), 0), height)
    return y1, max(y2, y1), x1, max(x2, x1)


def object_region(detections: Detections, k: int, width: int, height: int, config: Config3D,
                  owner: Callable[[], np.ndarray]) -> tuple[np.ndarray, int, int]:
    """The pixels of detection k as a crop of the image (mask, row v0, column u0): its mask within
    its box, else its box's central part (less smaller boxes, ``owner``). Cropping to the box
    first keeps the cost to the object's size, not the image's."""
    v0, v1, u0, u1 = _box_window(detections.xyxy[k], width, height)
    if detections.mask is not None:
        crop = detections.mask[k, v0:v1, u0:u1]
        if crop.any():
            return crop, v0, u0
    x1, y1, x2, y2 = detections.xyxy[k]
    mx, my = (x2 - x1) * (1 - config.inner) / 2, (y2 - y1) * (1 - config.inner) / 2
    c0, c1 = int(np.clip(np.floor(x1 + mx), 0, width - 1)), int(np.clip(np.ceil(x2 - mx), 1, width))
    # down to the box's lower edge: where an object meets its support (the background there is the
    # support's near part, at the object's depth, which the trimming keeps and contact wants)
    r0, r1 = int(np.clip(np.floor(y1 + my), 0, height - 1)), int(np.clip(np.ceil(y2), 1, height))
    r1, c1 = max(r1, r0 + 1), max(c1, c0 + 1)
    return owner()[r0:r1, c0:c1] == k, r0, c0


def lattice(mask: np.ndarray, v0: int, u0: int, width: int, config: Config3D,
            step: int = 0) -> tuple[np.ndarray, int]:
    """Flat indices (in the whole image) of the pixels of ``mask`` (a crop at row v0, column u0) on
    the image's lattice of every step-th row and column, step chosen for about max_points: a
    fixed lattice, so an object's points stay the same from frame to frame (its bounds do not
    jitter) where its pixel count varies (``step`` given: that one)."""
    step = step or max(1, int(np.ceil(np.sqrt(np.count_nonzero(mask) / config.max_points))))
    dv, du = (-v0) % step, (-u0) % step
    rows, cols = np.nonzero(mask[dv::step, du::step])
    return (v0 + dv + rows * step) * width + u0 + du + cols * step, step


def gravity_points(index: np.ndarray, z: np.ndarray, width: int, camera: Camera,
                   rotation: np.ndarray) -> np.ndarray:
    """(k, 3) the pixels at flat image indices ``index`` with depths z, back-projected and rotated
    into the gravity frame (``rotation``: perception.camera.gravity_basis)."""
    return camera.backproject(index % width, index // width, z) @ rotation.T


def _median(z: np.ndarray) -> float:
    """np.median of a 1-D array without NaN, the same number (the middle one, or the float mean of
    the middle two in z's dtype), by one partition without np.median's checks and copies."""
    half = len(z) // 2
    if len(z) % 2:
        return float(np.partition(z, half)[half])
    part = np.partition(z, (half - 1, half))
    return float((part[half - 1] + part[half]) / 2)


def object_cloud(mask: np.ndarray, v0: int, u0: int, flat: np.ndarray, width: int, camera: Camera,
                 rotation: np.ndarray, config: Config3D) -> tuple[Cloud | None, float]:
    """The trimmed points of ``mask`` (a crop at row v0, column u0) on its lattice, of the depth
    image ``flat`` (raveled, NaN = no reading), or None where fewer than min_points remain; and
    the valid share of its sampled pixels. Trimming keeps the readings within trim_sigmas robust
    deviations (1.4826 MAD) of the median depth, never closer than trim_floor."""
    index, step = lattice(mask, v0, u0, width, config)
    z = flat[index]
    valid = ~np.isnan(z)
    share = float(valid.mean()) if len(z) else 0.0
    index, z = index[valid], z[valid]
    spread, median = (0.0, np.inf), _median(z) if len(z) else np.nan
    if len(z) >= config.min_points:
        half = max(config.trim_sigmas * 1.4826 * _median(np.abs(z - median)), config.trim_floor)
        spread = (median - half, median + half)
        keep = (z >= spread[0]) & (z <= spread[1])
        index, z = index[keep], z[keep]
    if len(z) < config.min_points:
        return None, share
    return Cloud(mask, v0, u0, gravity_points(index, z, width, camera, rotation), median, spread, step), share


def near_part(cloud: Cloud, other: Detections, k: int, depth: float, camera: Camera, flat: np.ndarray,
              rotation: np.ndarray, width: int, config: Config3D) -> tuple[np.ndarray, int]:
    """``cloud``'s object resampled, on a finer lattice, where it comes near detection k of
    ``other`` in the image (k's box grown by around_gap at k's depth): a table's 400 points are
    centimetres apart, too coarse for a gap to a cup; the table around the cup is not."""
    h, w = cloud.mask.shape
    x1, y1, x2, y2 = other.xyxy[k]
    grow = config.around_gap * camera.fx / max(depth, 1e-3)
    u0, u1 = max(cloud.u0, int(np.floor(x1 - grow))), min(cloud.u0 + w, int(np.ceil(x2 + grow)))
    v0, v1 = max(cloud.v0, int(np.floor(y1 - grow))), min(cloud.v0 + h, int(np.ceil(y2 + grow)))
    if u1 <= u0 or v1 <= v0:
        return cloud.points, cloud.step
    index, step = lattice(cloud.mask[v0 - cloud.v0:v1 - cloud.v0, u0 - cloud.u0:u1 - cloud.u0], v0, u0, width,
                          config)
    z = flat[index]
    keep = (z >= cloud.spread[0]) & (z <= cloud.spread[1])
    index, z = index[keep], z[keep]
    if len(z) == 0:
        return cloud.points, cloud.step
    return gravity_points(index, z, width, camera, rotation), step
