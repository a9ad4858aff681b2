"""Depth images and 3D boxes to per-object geometry in the gravity frame, one frame at a time.

    depth = read_depth("depth/000000.png", 640, 480, scale=5000)    # metres, NaN = no reading
    geo = frame_geometry(detections, depth, camera, up=None)       # Geometry of the frame's objects

This module holds the depth file reader, the measures (Geometry of a frame, Space of a whole
recording's tracks) and their assembly; the steps live apart, each with what it decides:
perception.depth_points (an object's pixels sampled on a fixed lattice, trimmed robustly and
back-projected), perception.support_plane (the scene's up by RANSAC where none is given: the
points are rotated into the gravity frame, x, y horizontal, z up), perception.depth_objects (an
object's bounds, centre, motion centre and hidden foot or top) and perception.depth_pairs (a
pair's gap, enclosure and the top of one under the other).

Geometry per object: bounds, centre, ``motion`` (perception.depth_objects), ``quality`` (valid
share of its sampled pixels times how fully its point count measures it), ``hidden``. Per pair
``gap``: the smallest point-to-point distance for pairs whose bounds come within ``around_gap``,
each object resampled finely where it nears the other (perception.depth_points.near_part), the
gap of the bounds for the others (perception.depth_pairs). ``tolerance``: what the spacing of the
points compared can hide of that gap (the image's resolution at both ranges); ``noise``: the
pair's combined depth noise, which biases a smallest distance low rather than hiding a contact,
so it widens the confidence band and the stacked-faces test (perception.relations3d), not the
gap's threshold. ``enclosed``, ``top`` and ``top_face`` (perception.depth_pairs): where none of
j's points is over i's footprint, those within around_gap of it stand for them (hidden under i).
A 3D box's geometry is exact: bounds from its corners, gaps between boxes, tolerance and noise 0,
enclosed where one box holds the other, top its upper face, quality 1, nothing hidden.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from perception.camera import Camera, gravity_basis, unit
from perception.config3d import DEFAULT_3D, Config3D
from perception.depth_objects import HIDDEN_FOOT, hidden_depth, hidden_ends, motion_centre
from perception.depth_pairs import bounds_gap, is_enclosed, nearest, tops
from perception.depth_points import Cloud, box_owners, near_part, object_cloud, object_region
from perception.detections import Detections
from perception.support_plane import scene_up

NONE, DEPTH, BOX3D = 0, 1, 2  # Geometry.kind: where an object's 3D reading came from
PER_OBJECT = ("centre", "motion", "lo", "hi", "quality", "kind", "hidden")
PER_PAIR = ("gap", "tolerance", "noise", "enclosed", "top", "top_face")


class DepthFileError(ValueError):
    """A depth file that cannot be used (the message says why)."""


def read_depth(path: Path, width: int, height: int, scale: float) -> np.ndarray:
    """(height, width) float32 metres of a 16-bit PNG (value / scale; 0 = no reading) or a
    float ``.npy`` (metres; 0, negative or non-finite = no reading), NaN where no reading."""
    if not path.is_file():
        raise DepthFileError(f"{path.name}: no such file")
    if path.suffix.lower() == ".npy":
        try:
            raw = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise DepthFileError(f"{path.name} is not a readable .npy array: {exc}") from exc
        if raw.dtype.kind != "f":
            raise DepthFileError(f"{path.name}: a .npy depth must hold float metres, got dtype {raw.dtype}")
        metres = raw.astype(np.float32)
    elif path.suffix.lower() == ".png":
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise DepthFileError(f"{path.name} is not a readable PNG")
        if raw.dtype != np.uint16 or raw.ndim != 2:
            channels = 1 if raw.ndim == 2 else raw.shape[2]
            raise DepthFileError(f"{path.name}: a depth PNG must be 16-bit with one channel, got {raw.dtype} "
                                 f"with {channels}")
        metres = raw.astype(np.float32) / np.float32(scale)
    else:
        raise DepthFileError(f"{path.name}: depth must be a 16-bit .png or a .npy of metres")
    if metres.shape != (height, width):
        shape = "x".join(map(str, metres.shape[::-1]))
        raise DepthFileError(f"{path.name} is {shape}, the image is {width}x{height}")
    metres[~(np.isfinite(metres) & (metres > 0))] = np.nan
    return metres


@dataclass
class Geometry:
    """3D measures of one frame's n objects in the gravity frame (metres; NaN where none)."""

    centre: np.ndarray   # (n, 3)
    motion: np.ndarray   # (n, 3) the centre whose motion is the object's (depth_objects.steady_step)
    lo: np.ndarray       # (n, 3) bounds
    hi: np.ndarray       # (n, 3)
    gap: np.ndarray      # (n, n) smallest surface distance, 0 on the diagonal
    tolerance: np.ndarray  # (n, n) what the point spacing can hide of that gap
    noise: np.ndarray      # (n, n) the pair's combined depth noise (noise_sigmas standard deviations)
    enclosed: np.ndarray   # (n, n) bool: i lies within j's bounds with j's walls around it
    top: np.ndarray      # (n, n) height of j's top where i is (over i's footprint), NaN: j not there
    top_face: np.ndarray  # (n, n) bool: that top is a face of j in view (depth_pairs.tops)
    quality: np.ndarray  # (n,) in [0, 1]
    kind: np.ndarray     # (n,) int8: NONE, DEPTH, BOX3D
    hidden: np.ndarray   # (n,) int8: HIDDEN_FOOT | HIDDEN_TOP (depth_objects), where something nearer cuts it off

    @classmethod
    def empty(cls, n: int) -> Geometry:
        nan3 = np.full((n, 3), np.nan, np.float32)
        def pairs():
            return np.full((n, n), np.nan, np.float32)
        return cls(nan3, nan3.copy(), nan3.copy(), nan3.copy(), pairs(), pairs(), pairs(), np.zeros((n, n), bool),
                   pairs(), np.zeros((n, n), bool), np.zeros(n, np.float32), np.zeros(n, np.int8),
                   np.zeros(n, np.int8))


@dataclass
class Space:
    """The Geometry of every track at every frame: (T, M) and (T, M, M) arrays, NaN where none."""

    centre: np.ndarray   # (T, M, 3)
    motion: np.ndarray   # (T, M, 3)
    lo: np.ndarray       # (T, M, 3)
    hi: np.ndarray       # (T, M, 3)
    gap: np.ndarray      # (T, M, M)
    tolerance: np.ndarray  # (T, M, M)
    noise: np.ndarray      # (T, M, M)
    enclosed: np.ndarray   # (T, M, M) bool
    top: np.ndarray      # (T, M, M)
    top_face: np.ndarray  # (T, M, M) bool
    quality: np.ndarray  # (T, M)
    kind: np.ndarray     # (T, M) int8
    hidden: np.ndarray   # (T, M) int8: HIDDEN_FOOT | HIDDEN_TOP

    @classmethod
    def empty(cls, t: int, m: int) -> Space:
        g = Geometry.empty(m)
        return cls(**{name: np.repeat(getattr(g, name)[None], t, 0) for name in PER_OBJECT + PER_PAIR})

    def put(self, row: int, cols: np.ndarray, geometry: Geometry) -> None:
        """Frame ``row``'s geometry of the detections that are tracks ``cols``."""
        for name in PER_OBJECT:
            getattr(self, name)[row, cols] = getattr(geometry, name)
        for name in PER_PAIR:
            getattr(self, name)[row][np.ix_(cols, cols)] = getattr(geometry, name)


def depth_geometry(detections: Detections, depth: np.ndarray, camera: Camera, up: np.ndarray | None = None,
                   config: Config3D = DEFAULT_3D) -> Geometry:
    """The Geometry of ``detections`` from a registered depth image (module doc)."""
    n = len(detections)
    out = Geometry.empty(n)
    height, width = depth.shape
    flat = depth.reshape(-1)
    if up is None:
        up = scene_up(depth, camera, config)
        if up is None:
            return out
    rotation = gravity_basis(up)
    pixel = 1.0 / min(camera.fx, camera.fy)
    clouds: list[Cloud | None] = []
    owners: list[np.ndarray] = []

    def owner() -> np.ndarray:  # computed once, where some detection has no mask
        if not owners:
            owners.append(box_owners(detections.xyxy, width, height))
        return owners[0]
    for k in range(n):  # one pass per object (n of them); the pairs are vectorised or KD-queried below
        mask, v0, u0 = object_region(detections, k, width, height, config, owner)
        cloud, share = object_cloud(mask, v0, u0, flat, width, camera, rotation, config)
        clouds.append(cloud)
        if cloud is None:
            continue
        out.lo[k], out.hi[k] = hidden_depth(cloud.points)
        out.centre[k] = (out.lo[k] + out.hi[k]) / 2
        out.motion[k] = motion_centre(cloud, flat, camera, rotation, width, config, out.centre[k])
        out.quality[k] = share * min(1.0, len(cloud.points) / config.full_points)
        out.kind[k] = DEPTH
        out.hidden[k] = hidden_ends(mask, v0, u0, depth)
    have = out.kind == DEPTH
    gap = bounds_gap(out.lo, out.hi)
    noise = np.array([config.noise(c.depth) if c else np.nan for c in clouds])
    spacing = np.array([c.depth * pixel * c.step if c else np.nan for c in clouds])
    tolerance = (spacing[:, None] + spacing[None]) / 2
    pair_noise = config.noise_sigmas * np.hypot(noise[:, None], noise[None])
    near = np.argwhere(np.triu(have[:, None] & have[None] & (gap <= config.around_gap), 1))
    beyond = 2 * config.around_gap
    for i, j in near:  # KD queries only where the bounds come near (few pairs in a scene)
        a, b = clouds[i], clouds[j]
        pa, sa = (near_part(a, detections, j, b.depth, camera, flat, rotation, width, config) if a.step > 1
                  else (a.points, 1))
        pb, sb = (near_part(b, detections, i, a.depth, camera, flat, rotation, width, config) if b.step > 1
                  else (b.points, 1))
        closest = nearest(pa, pb, beyond)
        gap[i, j] = gap[j, i] = closest if np.isfinite(closest) else max(gap[i, j], beyond)
        tolerance[i, j] = tolerance[j, i] = (a.depth * sa + b.depth * sb) * pixel / 2
        contained = [(i, j)] if np.all(out.lo[i] >= out.lo[j]) and np.all(out.hi[i] <= out.hi[j]) else []
        contained += [(j, i)] if np.all(out.lo[j] >= out.lo[i]) and np.all(out.hi[j] <= out.hi[i]) else []
        for inner, outer in contained:
            out.enclosed[inner, outer] = is_enclosed(out.lo[inner], out.hi[inner], pb if outer == j else pa,
                                                     not out.hidden[inner] & HIDDEN_FOOT)  # its foot seen
    both = have[:, None] & have[None]
    out.gap = np.where(both, gap, np.nan).astype(np.float32)
    out.tolerance = np.where(both, tolerance, np.nan).astype(np.float32)
    out.noise = np.where(both, pair_noise, np.nan).astype(np.float32)
    np.fill_diagonal(out.gap, np.where(have, 0.0, np.nan))
    out.top, out.top_face = tops(out.lo, out.hi, clouds)
    # where none of j's points lies over i's footprint (hidden under i: a window slid behind its
    # frame over the table), the level of j's points near it, within around_gap, stands for it
    missing = np.isnan(out.top) & both & ~np.eye(n, dtype=bool)
    if missing.any():
        near_top, near_face = tops(out.lo, out.hi, clouds, config.around_gap)
        out.top = np.where(missing, near_top, out.top)
        out.top_face = np.where(missing, near_face, out.top_face)
    return out


def box_geometry(box3d: np.ndarray, up: np.ndarray) -> Geometry:
    """The Geometry of (n, 6) axis-aligned boxes [x0, y0, z0, x1, y1, z1] (NaN rows: none)."""
    n = len(box3d)
    out = Geometry.empty(n)
    have = ~np.isnan(box3d).any(1)
    if not have.any():
        return out
    rotation = gravity_basis(unit(up))
    lo, hi = box3d[:, :3].astype(np.float64), box3d[:, 3:].astype(np.float64)
    pick = np.array([[(c >> a) & 1 for a in range(3)] for c in range(8)], bool)       # the 8 corners
    corners = np.where(pick[None], hi[:, None], lo[:, None]) @ rotation.T            # (n, 8, 3)
    out.lo[have], out.hi[have] = corners.min(1)[have], corners.max(1)[have]
    out.centre[have] = ((out.lo + out.hi) / 2)[have]
    out.motion[have] = out.centre[have]
    gap = bounds_gap(lo, hi)                                   # exact, in the boxes' own frame
    out.gap = np.where(have[:, None] & have[None], gap, np.nan).astype(np.float32)
    both = have[:, None] & have[None]
    out.tolerance = np.where(both, 0.0, np.nan).astype(np.float32)
    out.noise = out.tolerance.copy()
    out.enclosed = both & np.all(lo[:, None] >= lo[None], -1) & np.all(hi[:, None] <= hi[None], -1)
    np.fill_diagonal(out.enclosed, False)
    out.top = np.where(both, out.hi[None, :, 2], np.nan).astype(np.float32)
    out.top_face = both.copy()
    out.quality[have], out.kind[have] = 1.0, BOX3D
    return out


def frame_geometry(detections: Detections, depth: np.ndarray | None, camera: Camera | None,
                   box_up: np.ndarray | None, config: Config3D = DEFAULT_3D) -> Geometry:
    """One frame's Geometry: 3D boxes where detections carry them, depth for the others.

    A box and a depth reading are in different frames (the boxes' fixed one, the camera's), so
    a pair of one of each has no 3D gap: the 2D rules decide it."""
    n = len(detections)
    boxed = np.zeros(n, bool) if detections.box3d is None else ~np.isnan(detections.box3d).any(1)
    out = box_geometry(detections.box3d, box_up) if boxed.any() else Geometry.empty(n)
    if depth is not None and camera is not None and (~boxed).any():
        rest = np.flatnonzero(~boxed)
        # all of them (the common case): no subset, whose masks would be copied
        sub = depth_geometry(detections if len(rest) == n else detections[rest], depth, camera,
                             None if camera.up is None else np.asarray(camera.up), config)
        for name in PER_OBJECT:
            getattr(out, name)[rest] = getattr(sub, name)
        for name in PER_PAIR:
            getattr(out, name)[np.ix_(rest, rest)] = getattr(sub, name)
    return out
