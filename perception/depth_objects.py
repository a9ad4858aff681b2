"""One object's own 3D measures from its points (perception.depth_points): bounds, motion centre
and whether its foot or top is hidden.

Bounds are those of the visible points, deepened away from the camera to the object's width
(``hidden_depth``: the camera sees only an object's near side), and the centre is theirs:
steadier than the mean of the visible points, which moves as a hand covers part of a table.
``motion_centre``: the same centre on a lattice whose step is a power of two (``steady_step``:
the lattice of the other measures follows the pixel count, and a table's extremes jump as it
changes), the centre whose motion DSR reads. ``hidden_ends``: whether the object's silhouette
ends at its foot or top against something nearer (perception.relations3d completes such a rigid
object to its own height). The measures between two objects are in perception.depth_pairs.
"""

from __future__ import annotations

import math

import numpy as np

from perception.camera import Camera
from perception.config3d import Config3D
from perception.depth_points import Cloud, gravity_points, lattice

#: Geometry.hidden bits: the object's lower / upper silhouette in the image is an occlusion edge
HIDDEN_FOOT, HIDDEN_TOP = 1, 2
#: a reading this much nearer than an object's edge, just past its silhouette, hides its continuation
OCCLUDER_STEP = 0.02


def hidden_depth(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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


def steady_step(mask: np.ndarray, config: Config3D) -> int:
    """The lattice step of ``mask``'s motion centre: the least power of two giving at most
    max_points. ``lattice``'s step follows the pixel count closely, so an object whose count
    hovers about a step's bound (a table as a hand passes over it) is sampled on one lattice and
    then another, and its bounds, extremes of the points, jump by up to a step (centimetres on a
    table at a metre): a motion that is not there. Powers of two change only where the count
    changes fourfold, and their lattices nest."""
    ideal = np.sqrt(np.count_nonzero(mask) / config.max_points)
    return 1 if ideal <= 1 else 2 ** math.ceil(math.log2(ideal))


def motion_centre(cloud: Cloud, flat: np.ndarray, camera: Camera, rotation: np.ndarray, width: int,
                  config: Config3D, centre: np.ndarray) -> np.ndarray:
    """The centre of the bounds (``hidden_depth``) of ``cloud``'s mask's points on the lattice of
    ``steady_step``, trimmed to the cloud's depth ``spread`` (``centre``, of the cloud's own
    points, stands where the two lattices are the same): the centre whose motion DSR reads."""
    steady = steady_step(cloud.mask, config)
    if steady == cloud.step:
        return centre
    index, _ = lattice(cloud.mask, cloud.v0, cloud.u0, width, config, steady)
    z = flat[index]
    keep = (z >= cloud.spread[0]) & (z <= cloud.spread[1])          # NaN (no reading) compares False
    if np.count_nonzero(keep) < config.min_points:
        return centre
    index, z = index[keep], z[keep]
    lo, hi = hidden_depth(gravity_points(index, z, width, camera, rotation))
    return (lo + hi) / 2


def hidden_ends(mask: np.ndarray, v0: int, u0: int, depth: np.ndarray) -> int:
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
