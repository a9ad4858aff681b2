"""A pinhole camera registered to a depth image, and the gravity frame relations are read in.

Camera coordinates are OpenCV's: x right, y down, z forward, metres. A pixel (u, v) (column,
row, integer indices of pixel centres) with depth z lies at ((u - cx) z / fx, (v - cy) z / fy, z).
``up`` is the world's up direction in these coordinates; without it the support plane of the
scene decides (perception.support_plane).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def unit(vector: object, name: str = "up") -> np.ndarray:
    """``vector`` as a finite unit 3-vector, or a ValueError naming it."""
    v = np.asarray(vector, np.float64).reshape(-1)
    norm = float(np.linalg.norm(v)) if v.shape == (3,) and np.all(np.isfinite(v)) else 0.0
    if norm < 1e-9:
        raise ValueError(f"{name} must be three finite numbers, not all zero, got {np.asarray(vector).tolist()}")
    return v / norm


@dataclass(frozen=True)
class Camera:
    fx: float
    fy: float
    cx: float
    cy: float
    #: depth image units per metre (16-bit PNG): 1000 for millimetres, 5000 in TUM RGB-D
    depth_scale: float = 1000.0
    up: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "depth_scale"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"Camera.{name} must be a positive number, got {value!r}")
        if not (np.isfinite(self.cx) and np.isfinite(self.cy)):
            raise ValueError(f"Camera.cx and cy must be finite, got {self.cx!r}, {self.cy!r}")
        if self.up is not None:
            object.__setattr__(self, "up", tuple(float(x) for x in unit(self.up)))

    def backproject(self, u: np.ndarray, v: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(n, 3) camera-frame points of pixels (u, v) at depths z (metres)."""
        return np.stack([(u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z], axis=-1)

    def as_json(self) -> dict[str, object]:
        out: dict[str, object] = {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                                  "depth_scale": self.depth_scale}
        return out | ({"up": list(self.up)} if self.up is not None else {})


def gravity_basis(up: np.ndarray) -> np.ndarray:
    """(3, 3) rotation whose rows are two horizontal axes and ``up``: ``points @ R.T`` gives
    coordinates whose last one is the height."""
    up = unit(up)
    seed = np.eye(3)[int(np.argmin(np.abs(up)))]      # the axis least aligned with up
    e1 = seed - (seed @ up) * up
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(up, e1), up])
