"""Depth images and 3D boxes to per-object geometry in the gravity frame, one frame at a time.

    depth = read_depth("depth/000000.png", 640, 480, scale=5000)    # metres, NaN = no reading
    geo = frame_geometry(detections, depth, camera, up=None)       # Geometry of the frame's objects

Points of a detection: its mask's pixels (where it has no mask, the central ``inner`` part of
its box's width and its height from the top down to its lower edge, less the pixels of smaller
boxes: a box holds background and what stands in front), sampled on a fixed image lattice to about ``max_points`` before
anything else is done (bounded cost), back-projected with the intrinsics, invalid readings
dropped and trimmed robustly (median depth +- trim_sigmas robust deviations: the background
behind an object and an occluder in front of it). The points are then rotated into the
gravity frame (x, y horizontal, z up), with ``up`` given or, without it, the normal of the
dominant plane of the scene (RANSAC, oriented towards the camera): on a tabletop that is
the table.

Geometry per object: bounds in the gravity frame (of the visible points, deepened away from the
camera to the object's width: ``_hidden_depth``), centre (of the bounds: steadier than the
mean of the visible points, which moves as a hand covers part of a table), ``motion``: the same
centre on a lattice whose step is a power of two (``_steady_step``: the lattice of the other
measures follows the pixel count, and a table's extremes jump as it changes), bounds,
``quality`` (valid share of its sampled pixels times how fully its point count measures it);
per pair ``gap``: the smallest point-to-point distance, computed for pairs whose bounds come
within ``around_gap``, each object resampled finely where it nears the other (``_near_part``),
and compared directly or with scipy's cKDTree (``_nearest``, which stops at twice around_gap);
for the others the gap of the bounds, a lower bound that decides every threshold the same way.
``tolerance``: what the spacing of the points compared can hide of that gap (the image's
resolution at both ranges); ``noise``: the pair's combined depth noise,
which biases a smallest distance low rather than hiding a contact, so it widens the confidence
band and the stacked-faces test (perception.relations3d), not the gap's threshold. ``enclosed``:
i within j's bounds with j's points rising on three sides of it (inside; over i's foot where
that is seen: the surface i stands on is level with it). ``top``: the height of
j's points over i's footprint (what i rests on or hangs over; a table's bounds reach up to its
walls): its highest well-filled 1 cm level (``_tops``; where none of j's points is there, those
within around_gap of it: hidden under i), and ``top_face``, whether that level is a face in
view (the stacked-faces test then takes no spacing tolerance). ``hidden``: whether the object's silhouette
ends at its foot or top against something nearer (``_hidden_ends``; perception.relations3d
completes such a rigid object to its own height). A 3D box's geometry is exact: bounds from its
corners, gaps between boxes, tolerance and noise 0, enclosed where one box holds the other, top
its upper face, quality 1, nothing hidden.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import cKDTree

from perception.camera import Camera, gravity_basis, unit
from perception.config3d import DEFAULT_3D, Config3D
from perception.detections import Detections

NONE, DEPTH, BOX3D = 0, 1, 2  # Geometry.kind: where an object's 3D reading came from
#: point pairs up to which a smallest distance is computed directly (numpy), a KD-tree past it
BRUTE_FORCE = 4096
PER_OBJECT = ("centre", "motion", "lo", "hi", "quality", "kind", "hidden")
PER_PAIR = ("gap", "tolerance", "noise", "enclosed", "top", "top_face")
#: Geometry.hidden bits: the object's lower / upper silhouette in the image is an occlusion edge
HIDDEN_FOOT, HIDDEN_TOP = 1, 2
#: a reading this much nearer than an object's edge, just past its silhouette, hides its continuation
OCCLUDER_STEP = 0.02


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
    motion: np.ndarray   # (n, 3) the centre whose motion is the object's (``_steady_step``)
    lo: np.ndarray       # (n, 3) bounds
    hi: np.ndarray       # (n, 3)
    gap: np.ndarray      # (n, n) smallest surface distance, 0 on the diagonal
    tolerance: np.ndarray  # (n, n) what the point spacing can hide of that gap
    noise: np.ndarray      # (n, n) the pair's combined depth noise (noise_sigmas standard deviations)
    enclosed: np.ndarray   # (n, n) bool: i lies within j's bounds with j's walls around it
    top: np.ndarray      # (n, n) height of j's top where i is (over i's footprint), NaN: j not there
    top_face: np.ndarray  # (n, n) bool: that top is a face of j in view (``_tops``)
    quality: np.ndarray  # (n,) in [0, 1]
    kind: np.ndarray     # (n,) int8: NONE, DEPTH, BOX3D
    hidden: np.ndarray   # (n,) int8: HIDDEN_FOOT | HIDDEN_TOP, where something nearer cuts it off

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


def _bounds_gap(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n, n) distance between axis-aligned boxes (0 where they overlap)."""
    d = np.maximum(0, np.maximum(lo[:, None] - hi[None], lo[None] - hi[:, None]))
    return np.sqrt((d ** 2).sum(-1))


def support_plane(points: np.ndarray, config: Config3D = DEFAULT_3D, seed: int = 0) -> np.ndarray | None:
    """The unit normal of the plane with most inliers among ``points`` (camera frame), oriented
    towards the camera (the side the sensor sees it from), or None with too few points."""
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < 3:
        return None
    rng = np.random.default_rng(seed)
    if len(points) > config.ransac_points:
        points = points[rng.choice(len(points), config.ransac_points, replace=False)]
    a, b, c = (points[rng.integers(0, len(points), config.ransac_iterations)] for _ in range(3))
    normal = np.cross(b - a, c - a)
    norm = np.linalg.norm(normal, axis=1)
    ok = norm > 1e-9
    if not ok.any():
        return None
    normal, a = normal[ok] / norm[ok, None], a[ok]
    offset = (normal * a).sum(1)
    inliers = np.abs(points @ normal.T - offset) <= config.ransac_threshold      # (N, hypotheses)
    best = inliers[:, int(np.argmax(inliers.sum(0)))]
    chosen = points[best]
    centred = chosen - chosen.mean(0)
    n = np.linalg.svd(centred, full_matrices=False)[2][-1]     # least-squares refit on the inliers
    return n if n @ chosen.mean(0) < 0 else -n                 # towards the camera at the origin


def _median(z: np.ndarray) -> float:
    """np.median of a 1-D array without NaN, the same number (the middle one, or the float mean of
    the middle two in z's dtype), by one partition without np.median's checks and copies."""
    half = len(z) // 2
    if len(z) % 2:
        return float(np.partition(z, half)[half])
    part = np.partition(z, (half - 1, half))
    return float((part[half - 1] + part[half]) / 2)


def _hidden_depth(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of an object of which the camera (at the origin) sees the near side only: its
    horizontal extent away from the camera is taken to be at least its extent across the view
    (an object about as deep as it is wide), so that a hand over a cup, whose visible faces do
    not overlap seen from above, is still over it."""
    lo, hi = points.min(0), points.max(0)
    centre = (lo + hi) / 2
    away = centre[:2] / max(float(np.linalg.norm(centre[:2])), 1e-9)        # horizontal view direction
    across = np.array([-away[1], away[0]])
    along, wide = points[:, :2] @ away, points[:, :2] @ across
    extend = max(0.0, float((wide.max() - wide.min()) - (along.max() - along.min())))
    lo[:2] += np.minimum(away, 0) * extend
    hi[:2] += np.maximum(away, 0) * extend
    return lo, hi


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


def _object_region(detections: Detections, k: int, width: int, height: int, config: Config3D,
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


@dataclass
class _Cloud:
    """One object's trimmed points and what they were sampled from."""

    mask: np.ndarray     # (h, w) its pixels, a crop of the image at row v0, column u0
    v0: int
    u0: int
    points: np.ndarray   # (k, 3) gravity frame
    depth: float         # median depth, m
    spread: tuple[float, float]  # the trimming's accepted depth range
    step: int


def _lattice(mask: np.ndarray, v0: int, u0: int, width: int, config: Config3D,
             step: int = 0) -> tuple[np.ndarray, int]:
    """Flat indices (in the whole image) of the pixels of ``mask`` (a crop at row v0, column u0) on
    the image's lattice of every step-th row and column, step chosen for about max_points: a
    fixed lattice, so an object's points stay the same from frame to frame (its bounds do not
    jitter) where its pixel count varies (``step`` given: that one)."""
    step = step or max(1, int(np.ceil(np.sqrt(np.count_nonzero(mask) / config.max_points))))
    dv, du = (-v0) % step, (-u0) % step
    rows, cols = np.nonzero(mask[dv::step, du::step])
    return (v0 + dv + rows * step) * width + u0 + du + cols * step, step


def _steady_step(mask: np.ndarray, config: Config3D) -> int:
    """The lattice step of ``mask``'s motion centre: the least power of two giving at most
    max_points. ``_lattice``'s step follows the pixel count closely, so an object whose count
    hovers about a step's bound (a table as a hand passes over it) is sampled on one lattice and
    then another, and its bounds, extremes of the points, jump by up to a step (centimetres on a
    table at a metre): a motion that is not there. Powers of two change only where the count
    changes fourfold, and their lattices nest."""
    ideal = np.sqrt(np.count_nonzero(mask) / config.max_points)
    return 1 if ideal <= 1 else 2 ** math.ceil(math.log2(ideal))


def _motion_centre(mask: np.ndarray, v0: int, u0: int, step: int, spread: tuple[float, float], flat: np.ndarray,
                   camera: Camera, rotation: np.ndarray, width: int, config: Config3D,
                   centre: np.ndarray) -> np.ndarray:
    """The centre of the bounds (``_hidden_depth``) of ``mask``'s points on the lattice of
    ``_steady_step`` (a crop at row v0, column u0; ``step`` the lattice of the object's other
    measures, whose ``centre`` stands where the two are the same), trimmed to the same depth
    ``spread``: the centre whose motion DSR reads."""
    steady = _steady_step(mask, config)
    if steady == step:
        return centre
    index, _ = _lattice(mask, v0, u0, width, config, steady)
    z = flat[index]
    keep = (z >= spread[0]) & (z <= spread[1])          # NaN (no reading) compares False
    if np.count_nonzero(keep) < config.min_points:
        return centre
    index, z = index[keep], z[keep]
    lo, hi = _hidden_depth(camera.backproject(index % width, index // width, z) @ rotation.T)
    return (lo + hi) / 2


def _near_part(cloud: _Cloud, other: Detections, k: int, depth: float, camera: Camera, flat: np.ndarray,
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
    index, step = _lattice(cloud.mask[v0 - cloud.v0:v1 - cloud.v0, u0 - cloud.u0:u1 - cloud.u0], v0, u0, width,
                           config)
    z = flat[index]
    keep = (z >= cloud.spread[0]) & (z <= cloud.spread[1])
    index, z = index[keep], z[keep]
    if len(z) == 0:
        return cloud.points, cloud.step
    return camera.backproject(index % width, index // width, z) @ rotation.T, step


def _nearest(a: np.ndarray, b: np.ndarray, bound: float) -> float:
    """The smallest distance between point sets a and b, inf where it is over ``bound`` (past it a
    gap decides nothing, nor moves a confidence). Both sets come from a lattice of at most about
    max_points, so the whole sets are compared: cutting them to their facing parts first (each to
    the other's bounds grown by ``bound``) cost more than it saved. The tree is built unbalanced
    and uncompacted (sliding midpoint), which is faster to build and finds the same nearest point."""
    small, large = (a, b) if len(a) <= len(b) else (b, a)
    if len(small) * len(large) <= BRUTE_FORCE:
        d = np.sqrt(((small[:, None] - large[None]) ** 2).sum(-1).min())
        return float(d) if d <= bound else np.inf
    tree = cKDTree(large, balanced_tree=False, compact_nodes=False)
    return float(tree.query(small, k=1, distance_upper_bound=bound)[0].min())


def _enclosed(lo: np.ndarray, hi: np.ndarray, points: np.ndarray, foot_seen: bool) -> bool:
    """Whether ``points`` (a container's) rise beside the box lo..hi on at least three of its four
    horizontal sides, within its own width of it and across its own extent: walls around it, not
    just a large box around it (a table's bounds hold everything on it, its surface does not
    surround it, nor does one wall of it). A wall rises at least LEVEL over the box's foot."""
    margin = max(float(np.max(hi[:2] - lo[:2])), 0.01)
    x, y, z = points.T
    # a wall rises over the box's foot: the surface it stands on, level with its foot (a table
    # round a mug, its points within a reading's noise of the mug's bottom), surrounds it on
    # every side and is its support, not a container
    rising = z >= lo[2] + (LEVEL if foot_seen else 0.0)
    # a side's wall faces the box: it lies across the box's own extent (a wall along one side,
    # which reaches past the box's front and back, is not also its front and back wall)
    along_x = rising & (y >= lo[1]) & (y <= hi[1])
    along_y = rising & (x >= lo[0]) & (x <= hi[0])
    sides = [np.any(along_x & (x < lo[0]) & (x >= lo[0] - margin)),
             np.any(along_x & (x > hi[0]) & (x <= hi[0] + margin)),
             np.any(along_y & (y < lo[1]) & (y >= lo[1] - margin)),
             np.any(along_y & (y > hi[1]) & (y <= hi[1] + margin))]
    return sum(sides) >= 3


def _hidden_ends(mask: np.ndarray, v0: int, u0: int, depth: np.ndarray) -> int:
    """HIDDEN_FOOT where most of the columns in which ``mask`` (a crop at row v0, column u0) reaches
    lowest (within a tenth of its height, at least 2 rows, of its lowest pixel) end against a
    reading OCCLUDER_STEP nearer than their own lowest pixel in the next two image rows: there the
    object does not end, something in front hides the rest (the table's rim before a puck's foot or
    the foot of a basket's pole). HIDDEN_TOP likewise above its highest pixels. Seen from above,
    an object's foot is its image's lower edge and its top the upper one. Every column: a thin
    part (a pole) may be one column wide."""
    height = depth.shape[0]
    high = np.argmax(mask, axis=0)                         # first pixel per column (0 where none)
    cols = np.flatnonzero(mask[high, np.arange(mask.shape[1])])
    if len(cols) == 0:
        return 0
    high = high[cols]
    low = mask.shape[0] - 1 - np.argmax(mask[::-1, cols], axis=0)
    reach = max(2, int(0.1 * (low.max() - high.min() + 1)))
    # both ends at once: the lowest pixels looking down, the highest looking up, one and two rows on
    foot, top = low >= low.max() - reach, high <= high.min() + reach
    r0 = v0 + np.concatenate([low[foot], high[top]])
    c = u0 + np.concatenate([cols[foot], cols[top]])
    n_foot = np.count_nonzero(foot)
    step = np.where(np.arange(len(r0)) < n_foot, 1, -1)
    r = r0[:, None] + step[:, None] * np.array([1, 2])                                  # (k, 2)
    inside = (r >= 0) & (r < height)
    z = np.where(inside, depth[np.minimum(np.maximum(r, 0), height - 1), c[:, None]], np.nan)
    near = (z < (depth[r0, c] - OCCLUDER_STEP)[:, None]).any(1)
    feet, tops = np.count_nonzero(near[:n_foot]), np.count_nonzero(near[n_foot:])     # most of them: over half
    return (HIDDEN_FOOT if 2 * feet > n_foot else 0) | (HIDDEN_TOP if 2 * tops > len(near) - n_foot else 0)


def depth_geometry(detections: Detections, depth: np.ndarray, camera: Camera, up: np.ndarray | None = None,
                   config: Config3D = DEFAULT_3D) -> Geometry:
    """The Geometry of ``detections`` from a registered depth image (module doc)."""
    n = len(detections)
    out = Geometry.empty(n)
    height, width = depth.shape
    flat = depth.reshape(-1)
    if up is None:
        stride = max(1, int(np.sqrt(depth.size / config.ransac_points)))
        v, u = np.mgrid[0:height:stride, 0:width:stride]
        z = depth[v, u].ravel()
        up = support_plane(camera.backproject(u.ravel(), v.ravel(), z), config)
        if up is None:
            return out
    rotation = gravity_basis(up)
    pixel = 1.0 / min(camera.fx, camera.fy)
    clouds: list[_Cloud | None] = []
    owners: list[np.ndarray] = []

    def owner() -> np.ndarray:  # computed once, where some detection has no mask
        if not owners:
            owners.append(box_owners(detections.xyxy, width, height))
        return owners[0]
    for k in range(n):  # one pass per object (n of them); the pairs are vectorised or KD-queried below
        mask, v0, u0 = _object_region(detections, k, width, height, config, owner)
        index, step = _lattice(mask, v0, u0, width, config)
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
            clouds.append(None)
            continue
        points = camera.backproject(index % width, index // width, z) @ rotation.T
        clouds.append(_Cloud(mask, v0, u0, points, median, spread, step))
        out.lo[k], out.hi[k] = _hidden_depth(points)
        out.centre[k] = (out.lo[k] + out.hi[k]) / 2
        out.motion[k] = _motion_centre(mask, v0, u0, step, spread, flat, camera, rotation, width, config, out.centre[k])
        out.quality[k] = share * min(1.0, len(z) / config.full_points)
        out.kind[k] = DEPTH
        out.hidden[k] = _hidden_ends(mask, v0, u0, depth)
    have = out.kind == DEPTH
    gap = _bounds_gap(out.lo, out.hi)
    noise = np.array([config.noise(c.depth) if c else np.nan for c in clouds])
    spacing = np.array([c.depth * pixel * c.step if c else np.nan for c in clouds])
    tolerance = (spacing[:, None] + spacing[None]) / 2
    pair_noise = config.noise_sigmas * np.hypot(noise[:, None], noise[None])
    near = np.argwhere(np.triu(have[:, None] & have[None] & (gap <= config.around_gap), 1))
    beyond = 2 * config.around_gap
    for i, j in near:  # KD queries only where the bounds come near (few pairs in a scene)
        a, b = clouds[i], clouds[j]
        pa, sa = (_near_part(a, detections, j, b.depth, camera, flat, rotation, width, config) if a.step > 1
                  else (a.points, 1))
        pb, sb = (_near_part(b, detections, i, a.depth, camera, flat, rotation, width, config) if b.step > 1
                  else (b.points, 1))
        nearest = _nearest(pa, pb, beyond)
        gap[i, j] = gap[j, i] = nearest if np.isfinite(nearest) else max(gap[i, j], beyond)
        tolerance[i, j] = tolerance[j, i] = (a.depth * sa + b.depth * sb) * pixel / 2
        contained = [(i, j)] if np.all(out.lo[i] >= out.lo[j]) and np.all(out.hi[i] <= out.hi[j]) else []
        contained += [(j, i)] if np.all(out.lo[j] >= out.lo[i]) and np.all(out.hi[j] <= out.hi[i]) else []
        for inner, outer in contained:
            out.enclosed[inner, outer] = _enclosed(out.lo[inner], out.hi[inner], pb if outer == j else pa,
                                                   not out.hidden[inner] & HIDDEN_FOOT)  # its foot seen
    both = have[:, None] & have[None]
    out.gap = np.where(both, gap, np.nan).astype(np.float32)
    out.tolerance = np.where(both, tolerance, np.nan).astype(np.float32)
    out.noise = np.where(both, pair_noise, np.nan).astype(np.float32)
    np.fill_diagonal(out.gap, np.where(have, 0.0, np.nan))
    out.top, out.top_face = _tops(out.lo, out.hi, clouds)
    # where none of j's points lies over i's footprint (hidden under i: a window slid behind its
    # frame over the table), the level of j's points near it, within around_gap, stands for it
    missing = np.isnan(out.top) & both & ~np.eye(n, dtype=bool)
    if missing.any():
        near_top, near_face = _tops(out.lo, out.hi, clouds, config.around_gap)
        out.top = np.where(missing, near_top, out.top)
        out.top_face = np.where(missing, near_face, out.top_face)
    return out


LEVEL = 0.01  # m: the height bins in which a support's surface is found (``_tops``)
FACE_SHARE = 0.5  # of j's points over i's footprint at its top level: that top is a face in view


def _tops(lo: np.ndarray, hi: np.ndarray, clouds: list[_Cloud | None],
          least: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """(n, n) the height of j's surface over i's footprint (grown by half i's width, at least
    ``least`` metres),
    NaN where none of j's points is there: the height i would rest on or hang over, which j's
    bounds do not give (a table's rise to its walls). The surface is the highest LEVEL-bin of
    those points holding at least half as many as the fullest one: a horizontal face gathers its
    points at one height, a wall or a front face spreads them over many, so a rim beside i does
    not become the level under it; the height is that of the highest point in that bin or the next
    (a face's top bin is part-filled), and an object seen only from the side (no bin stands out)
    gives its highest point. Also (n, n) whether that top is a face in view (FACE_SHARE of the
    points at it): a level read off a face, not off an edge the lattice may miss by its spacing.
    Vectorised over all points."""
    n = len(lo)
    top = np.full((n, n), np.nan, np.float32)
    face = np.zeros((n, n), bool)
    owners = [k for k, c in enumerate(clouds) if c is not None]
    if not owners:
        return top, face
    points = np.concatenate([clouds[k].points for k in owners])
    owner = np.repeat(np.arange(len(owners)), [len(clouds[k].points) for k in owners])
    margin = np.maximum(0.5 * np.max(hi[:, :2] - lo[:, :2], axis=1), least)[:, None]      # (n, 1)
    over = ((points[None, :, 0] >= lo[:, None, 0] - margin) & (points[None, :, 0] <= hi[:, None, 0] + margin)
            & (points[None, :, 1] >= lo[:, None, 1] - margin) & (points[None, :, 1] <= hi[:, None, 1] + margin))
    level = np.floor(points[:, 2] / LEVEL).astype(np.int64)
    level -= level.min()
    bins = int(level.max()) + 1
    rows, cols = np.nonzero(over)                                                           # (i, point)
    counts = np.bincount((rows * len(owners) + owner[cols]) * bins + level[cols],
                         minlength=n * len(owners) * bins).reshape(n, len(owners), bins)
    full = counts >= np.maximum(counts.max(-1, keepdims=True), 1) / 2                      # (n, owners, bins)
    highest = bins - 1 - np.argmax(full[..., ::-1], axis=-1)                               # its highest such bin
    # the highest point within that bin and the next (the bin above a face's top one is part-filled:
    # its edge, which the half-full test can pass over)
    step = level[None] - highest[:, owner]
    in_bin = over & (step >= 0) & (step <= 1)                                               # (n, P)
    heights = np.where(in_bin, points[None, :, 2], -np.inf)
    starts = np.cumsum([0] + [len(clouds[k].points) for k in owners[:-1]])
    surface = np.maximum.reduceat(heights, starts, axis=1)                                  # (n, owners)
    total = counts.sum(-1)
    top[:, owners] = np.where(total > 0, surface, np.nan)
    # a face: FACE_SHARE of those points at that level (its bin and the next), a horizontal face in
    # view; a side face or an edge (the top hidden under i) spreads them over many levels
    at = np.take_along_axis(counts, highest[..., None], -1)[..., 0]
    next_up = np.take_along_axis(counts, np.minimum(highest + 1, bins - 1)[..., None], -1)[..., 0]
    at = at + np.where(highest + 1 < bins, next_up, 0)
    face[:, owners] = (total > 0) & (at >= FACE_SHARE * total)
    return top, face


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
    gap = _bounds_gap(lo, hi)                                   # exact, in the boxes' own frame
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
