"""A synthetic RGB-D scene with known geometry: axis-aligned boxes on a table plane, seen by a pinhole camera.

    scene = RgbdScene.tabletop(640, 480)
    depth, labels = scene.render({"cup": ([0.0, 0.0, 0.0], [0.08, 0.08, 0.1]), ...})

The world has z up and the table at z = 0; every object is an axis-aligned box (lo, hi in
metres). Rendering casts one ray per pixel and intersects it with every box (slab method)
and the plane, vectorised over pixels: the depth (camera z, metres) and the label of what each
pixel sees (-1 the table, -2 nothing, k the k-th box). The tests' TUM and detections/1
fixtures and the perception benchmark are made from it, so their true relations are known.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.camera import Camera
from perception.detections import Detections

TABLE, SKY = -1, -2


@dataclass(frozen=True)
class RgbdScene:
    width: int
    height: int
    camera: Camera
    position: np.ndarray       # (3,) camera centre, world frame
    rotation: np.ndarray       # (3, 3) world -> camera (rows: camera x, y, z in world coordinates)

    @classmethod
    def tabletop(cls, width: int = 640, height: int = 480, distance: float = 1.0, elevation: float = 40.0,
                 focal: float | None = None) -> RgbdScene:
        """A camera ``distance`` m from the table's origin, looking down at it ``elevation`` degrees."""
        e = np.radians(elevation)
        position = np.array([0.0, -distance * np.cos(e), distance * np.sin(e)])
        forward = -position / np.linalg.norm(position)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        rotation = np.stack([right, down, forward])
        f = focal or 0.9 * width
        up = tuple(rotation @ [0.0, 0.0, 1.0])
        return cls(width, height, Camera(f, f, (width - 1) / 2, (height - 1) / 2, 1000.0, up), position, rotation)

    def render(self, boxes: dict[str, tuple[object, object]]) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) float32 depth in metres (NaN: nothing) and (H, W) int16 labels (module doc)."""
        cam = self.camera
        v, u = np.mgrid[0:self.height, 0:self.width]
        ray = np.stack([(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, np.ones_like(u, float)], -1).reshape(-1, 3)
        d = ray @ self.rotation                       # world directions; t along them is camera depth
        o = self.position
        best = np.full(len(d), np.inf)
        label = np.full(len(d), SKY, np.int16)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_plane = np.where(d[:, 2] < 0, -o[2] / d[:, 2], np.inf)
            best, label = np.where(t_plane < best, t_plane, best), np.where(t_plane < best, TABLE, label)
            for k, (lo, hi) in enumerate(boxes.values()):  # one pass per object, vectorised over pixels
                t1, t2 = (np.asarray(lo) - o) / d, (np.asarray(hi) - o) / d
                near, far = np.nanmax(np.minimum(t1, t2), 1), np.nanmin(np.maximum(t1, t2), 1)
                hit = (near <= far) & (far > 0) & (near < best)
                best, label = np.where(hit, near, best), np.where(hit, k, label)
        depth = np.where(np.isfinite(best), best, np.nan).astype(np.float32).reshape(self.height, self.width)
        return depth, label.reshape(self.height, self.width)

    def detections(self, labels: np.ndarray, names: list[str], categories: list[str],
                   table: str | None = "table") -> Detections:
        """Detections with masks and boxes of what is visible (the table as ``table`` unless None)."""
        ids = list(range(len(names))) + ([TABLE] if table else [])
        masks = np.stack([labels == k for k in ids])
        present = masks.any((1, 2))
        rows, cols = masks.any(2), masks.any(1)
        x1, x2 = cols.argmax(1), self.width - cols[:, ::-1].argmax(1)
        y1, y2 = rows.argmax(1), self.height - rows[:, ::-1].argmax(1)
        tracks = np.array([*names, *([table] if table else [])])
        cats = np.array([*categories, *(["table"] if table else [])])
        return Detections(np.stack([x1, y1, x2, y2], 1)[present], np.ones(int(present.sum())), cats[present],
                          tracks[present], mask=masks[present])
