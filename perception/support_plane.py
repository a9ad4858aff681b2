"""The scene's up direction where none is given: the normal of its dominant plane (RANSAC).

    up = scene_up(depth, camera)        # unit 3-vector in camera coordinates, or None

On a tabletop the plane with the most points is the table, and its normal, oriented towards the
camera (the side the sensor sees it from), is up. Apart from the per-object geometry
(perception.depth) because it reads the whole image, once a frame, rather than an object's points;
and it is the one randomised step there, with a fixed seed, so the same image gives the same up.
"""

from __future__ import annotations

import numpy as np

from perception.camera import Camera
from perception.config3d import DEFAULT_3D, Config3D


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


def scene_up(depth: np.ndarray, camera: Camera, config: Config3D = DEFAULT_3D) -> np.ndarray | None:
    """The support plane's normal of a depth image: its readings on a lattice of about
    ransac_points pixels (every stride-th row and column: the whole view, at a bounded cost)
    back-projected, or None where they hold no plane."""
    height, width = depth.shape
    stride = max(1, int(np.sqrt(depth.size / config.ransac_points)))
    v, u = np.mgrid[0:height:stride, 0:width:stride]
    z = depth[v, u].ravel()
    return support_plane(camera.backproject(u.ravel(), v.ravel(), z), config)
