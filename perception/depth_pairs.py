"""The 3D measures between two objects' points (perception.depth_points): smallest gap, whether
one encloses the other, and the height of one's top under the other.

``nearest``: the smallest point-to-point distance of a pair whose bounds come within
``around_gap`` (the points compared directly or with scipy's cKDTree, which stops at twice
around_gap; perception.depth resamples each object finely where it nears the other first); for
the other pairs ``bounds_gap``, the gap of the bounds, a lower bound that decides every threshold
the same way. ``is_enclosed``: i within j's bounds with j's points rising on three sides of it
(inside; over i's foot where that is seen: the surface i stands on is level with it). ``tops``:
the height of j's points over i's footprint (what i rests on or hangs over; a table's bounds
reach up to its walls): its highest well-filled LEVEL, and whether that level is a face in view
(the stacked-faces test of perception.relations3d then takes no spacing tolerance).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from perception.depth_points import Cloud

#: point pairs up to which a smallest distance is computed directly (numpy), a KD-tree past it
BRUTE_FORCE = 4096
LEVEL = 0.01  # m: the height bins in which a support's surface is found (``tops``)
FACE_SHARE = 0.5  # of j's points over i's footprint at its top level: that top is a face in view


def bounds_gap(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(n, n) distance between axis-aligned boxes (0 where they overlap)."""
    d = np.maximum(0, np.maximum(lo[:, None] - hi[None], lo[None] - hi[:, None]))
    return np.sqrt((d ** 2).sum(-1))


def nearest(a: np.ndarray, b: np.ndarray, bound: float) -> float:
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


def is_enclosed(lo: np.ndarray, hi: np.ndarray, points: np.ndarray, foot_seen: bool) -> bool:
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


def tops(lo: np.ndarray, hi: np.ndarray, clouds: list[Cloud | None],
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
