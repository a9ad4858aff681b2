"""A deterministic pick-and-place scene: a hand takes a cup off a table, carries it and puts it back.

Used for the bundled example clip (scripts/make_example_clip.py renders it), the tests and
the benchmarks. Geometry is given at 640x480 and scaled to any size, so the same scene
can be made at 320x240 or 1280x960; `detections()` gives the ground-truth boxes (and
masks) that a perfect detector would return, `render()` draws a frame of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from perception.detections import Detections, Frame, Recording

BASE_W, BASE_H = 640, 480
TABLE = (0.0, 300.0, 640.0, 480.0)
CUP_SIZE = (50.0, 70.0)          # width, height
HAND_SIZE = (70.0, 60.0)
CUP_REST = (422.0, 350.0)        # the cup's centre resting on the table (against the hand's right side)
#: (seconds, phase) of the script; the hand's centre moves between these key points
KEYS: list[tuple[float, tuple[float, float], bool]] = [
    # time, hand centre, cup attached to the hand
    (0.0, (110.0, 150.0), False),
    (0.6, (110.0, 150.0), False),   # rest
    (1.8, (362.0, 340.0), False),   # approach: ends touching the cup's left side
    (2.4, (362.0, 340.0), True),    # grasp: hand at rest on the cup
    (3.2, (362.0, 240.0), True),    # lift
    (4.4, (202.0, 240.0), True),    # move
    (5.2, (202.0, 340.0), True),    # place
    (5.6, (202.0, 340.0), False),   # the hand rests on the placed cup
    (6.0, (190.0, 340.0), False),   # release: the fingers open, contact ends
    (7.2, (60.0, 150.0), False),    # retreat
    (7.8, (60.0, 150.0), False),
]
PHASES = [("idle", 0.0), ("approach", 0.6), ("grasp", 1.8), ("lift", 2.4), ("move", 3.2), ("place", 4.4),
          ("release", 5.6), ("retreat", 6.0), ("idle", 7.2)]


@dataclass(frozen=True)
class Scene:
    width: int = BASE_W
    height: int = BASE_H
    fps: float = 30.0

    @property
    def duration(self) -> float:
        return KEYS[-1][0]

    @property
    def frame_count(self) -> int:
        return round(self.duration * self.fps) + 1

    def _scale(self, box: tuple[float, float, float, float]) -> np.ndarray:
        sx, sy = self.width / BASE_W, self.height / BASE_H
        return np.array([box[0] * sx, box[1] * sy, box[2] * sx, box[3] * sy], np.float32)

    def state(self, t: float) -> dict[str, np.ndarray]:
        """The boxes (at this scene's size) of hand, cup and table at time t."""
        times = [k[0] for k in KEYS]
        i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(KEYS) - 2))
        (t0, a, held_from), (t1, b, held_to) = KEYS[i], KEYS[i + 1]
        u = 0.0 if t1 == t0 else float(np.clip((t - t0) / (t1 - t0), 0, 1))
        u = u * u * (3 - 2 * u)  # smooth start and stop, as a hand moves
        hx, hy = a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])
        hw, hh = HAND_SIZE
        hand = (hx - hw / 2, hy - hh / 2, hx + hw / 2, hy + hh / 2)
        cw, ch = CUP_SIZE
        # the cup follows the hand between two key points that both hold it, touching its right side
        if held_from and held_to:
            cx, cy = hx + hw / 2 + cw / 2, hy + (CUP_REST[1] - 340.0)
        else:
            cx, cy = self._cup_rest(t)
        cup = (cx - cw / 2, cy - ch / 2, cx + cw / 2, cy + ch / 2)
        return {"hand": self._scale(hand), "cup": self._scale(cup), "table": self._scale(TABLE)}

    def _cup_rest(self, t: float) -> tuple[float, float]:
        # before the grasp the cup rests where it started; after the release, where it was put
        if t < KEYS[3][0]:
            return CUP_REST
        hx, hy = KEYS[6][1]
        return hx + HAND_SIZE[0] / 2 + CUP_SIZE[0] / 2, hy + (CUP_REST[1] - 340.0)

    def phase(self, t: float) -> str:
        return [name for name, start in PHASES if start <= t][-1]

    def detections(self, t: float, masks: bool = False) -> Detections:
        boxes = self.state(t)
        names = ["hand", "cup", "table"]
        xyxy = np.stack([boxes[n] for n in names])
        mask = None
        if masks:
            mask = np.zeros((3, self.height, self.width), bool)
            for i, box in enumerate(xyxy):
                x1, y1, x2, y2 = np.round(box).astype(int)
                mask[i, y1:y2, x1:x2] = True
            mask[2] &= ~(mask[0] | mask[1])  # the table is hidden where hand and cup are in front
        return Detections(xyxy, np.array([0.95, 0.9, 0.99]), np.array(names), np.array(names), mask)

    def recording(self, masks: bool = False, domain: str = "kitchen") -> Recording:
        frames = [Frame(i, self.detections(i / self.fps, masks), round(i / self.fps, 6))
                  for i in range(self.frame_count)]
        return Recording(self.width, self.height, frames, self.fps, domain)

    def render(self, t: float) -> np.ndarray:
        """A BGR frame: a wooden table, a blue cup, a skin-coloured hand (with fingers)."""
        img = np.full((self.height, self.width, 3), (235, 232, 228), np.uint8)  # a pale wall
        boxes = self.state(t)
        x1, y1, x2, y2 = np.round(boxes["table"]).astype(int)
        img[y1:y2, x1:x2] = (60, 110, 160)
        x1, y1, x2, y2 = np.round(boxes["cup"]).astype(int)
        img[y1:y2, x1:x2] = (170, 90, 30)
        cv2.rectangle(img, (x1, y1), (x2 - 1, y2 - 1), (120, 60, 20), max(1, self.width // 320))
        x1, y1, x2, y2 = np.round(boxes["hand"]).astype(int)
        skin = (140, 170, 225)
        cv2.ellipse(img, ((x1 + x2) // 2, (y1 + y2) // 2), ((x2 - x1) // 2, (y2 - y1) // 2), 0, 0, 360, skin, -1)
        return img
