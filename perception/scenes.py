"""A deterministic pick-and-place scene: a hand takes a cup off a table, carries it and puts it back.

Used for the bundled example clip (scripts/make_example_clip.py renders it), the tests and
the benchmarks. Geometry is given at 640x480 and scaled to any size, so the same scene
can be made at 320x240 or 1280x960; `detections()` gives the ground-truth boxes (and
masks) that a perfect detector would return, `render()` draws a frame of it.

The hand is drawn as a cartoon (a skin-coloured ellipse), or, given a `hand_sprite` (a real
photo of a hand cut out by `hand_sprite()`), as that photo: a real hand detector finds no hand
in an ellipse, so the clip that is run through the whole pipeline uses the photo.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from kb.vocabulary import DEFAULT_DOMAIN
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
#: The hand sprite's width in hand-box widths. MediaPipe's box (the 21 keypoints' extent padded by 10%) comes
#: out ~1.2 sprite widths wide, reaching left past the wrist (the wrist keypoint lies at the cut), so a
#: narrower sprite would match the box better (0.9: IoU 0.88 against 0.84 at 1.0); but below ~0.97 the palm
#: detector does not find the hand at rest on the wall (a 60 px hand in 640 px), and the first 0.7 s are lost.
SPRITE_SCALE = 1.0
PHASES = [("idle", 0.0), ("approach", 0.6), ("grasp", 1.8), ("lift", 2.4), ("move", 3.2), ("place", 4.4),
          ("release", 5.6), ("retreat", 6.0), ("idle", 7.2)]


@dataclass(frozen=True)
class Scene:
    width: int = BASE_W
    height: int = BASE_H
    fps: float = 30.0
    #: BGRA photo of a hand, fingers pointing right (see `hand_sprite`); None draws the cartoon hand
    hand_sprite: np.ndarray | None = field(default=None, compare=False, repr=False)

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

    def recording(self, masks: bool = False, domain: str = DEFAULT_DOMAIN) -> Recording:
        frames = [Frame(i, self.detections(i / self.fps, masks), round(i / self.fps, 6))
                  for i in range(self.frame_count)]
        return Recording(self.width, self.height, frames, self.fps, domain)

    def render(self, t: float) -> np.ndarray:
        """A BGR frame: a wooden table, a blue cup, and a skin-coloured cartoon hand or the hand sprite."""
        img = np.full((self.height, self.width, 3), (235, 232, 228), np.uint8)  # a pale wall
        boxes = self.state(t)
        x1, y1, x2, y2 = np.round(boxes["table"]).astype(int)
        img[y1:y2, x1:x2] = (60, 110, 160)
        x1, y1, x2, y2 = np.round(boxes["cup"]).astype(int)
        img[y1:y2, x1:x2] = (170, 90, 30)
        cv2.rectangle(img, (x1, y1), (x2 - 1, y2 - 1), (120, 60, 20), max(1, self.width // 320))
        if self.hand_sprite is not None:
            _paste_hand(img, self.hand_sprite, boxes["hand"])
            return img
        x1, y1, x2, y2 = np.round(boxes["hand"]).astype(int)
        skin = (140, 170, 225)
        cv2.ellipse(img, ((x1 + x2) // 2, (y1 + y2) // 2), ((x2 - x1) // 2, (y2 - y1) // 2), 0, 0, 360, skin, -1)
        return img


def hand_sprite(photo_bgr: np.ndarray, min_saturation: int = 30) -> np.ndarray:
    """The hand in a photo of a hand on a pale, unsaturated surface, cut out as a BGRA image cropped to it.

    Skin is told from a grey or white table by its saturation and reddish hue, which needs no model and
    gives the same mask on every machine (GrabCut would depend on OpenCV's random state). The largest
    skin region is the hand; its holes (pale spots on the palm) are filled. The mask is eroded a
    little so that no rim of the table's colour is carried along the outline onto another background.
    The sprite must show the fingers pointing right, the hand cut at the wrist on the left.
    """
    hsv = cv2.cvtColor(photo_bgr, cv2.COLOR_BGR2HSV)
    hue, sat, val = (hsv[..., i] for i in range(3))
    skin = ((sat > min_saturation) & ((hue < 25) | (hue > 170)) & (val > 90)).astype(np.uint8)
    size = max(3, round(min(photo_bgr.shape[:2]) / 70)) | 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    skin = cv2.morphologyEx(cv2.morphologyEx(skin, cv2.MORPH_OPEN, kernel), cv2.MORPH_CLOSE, kernel)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(skin, connectivity=8)
    if count < 2:
        raise ValueError("no skin-coloured region in the photo: not a hand on a pale surface")
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    contours, _ = cv2.findContours((labels == largest).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    mask = cv2.drawContours(np.zeros(skin.shape, np.uint8), contours, -1, 255, cv2.FILLED)
    mask = cv2.erode(mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3)))
    x, y, w, h = cv2.boundingRect(mask)
    return np.dstack([photo_bgr, mask])[y:y + h, x:x + w].copy()


def _paste_hand(img: np.ndarray, sprite: np.ndarray, box: np.ndarray) -> None:
    """Blend the sprite into img (in place): SPRITE_SCALE box widths wide, fingertips at the box's right edge.

    Aligning the fingertips with the box's right edge makes the fingers touch the cup exactly when the
    scene's hand box touches the cup's box (the cup is always on the hand's right); the sprite is centred
    on the box vertically. Colour is premultiplied by alpha before shrinking, so the anti-aliased outline
    blends with the frame's background rather than with the photo's.
    """
    box_w = float(box[2] - box[0])
    sw = max(1, round(box_w * SPRITE_SCALE))
    sh = max(1, round(sw * sprite.shape[0] / sprite.shape[1]))
    alpha = sprite[..., 3:].astype(np.float32) / 255.0
    premultiplied = np.dstack([sprite[..., :3].astype(np.float32) * alpha, alpha])
    small = cv2.resize(premultiplied, (sw, sh), interpolation=cv2.INTER_AREA)
    x1 = round(float(box[2])) - sw
    y1 = round(float(box[1] + box[3]) / 2 - sh / 2)
    h, w = img.shape[:2]
    xa, ya, xb, yb = max(x1, 0), max(y1, 0), min(x1 + sw, w), min(y1 + sh, h)
    if xb <= xa or yb <= ya:
        return
    part = small[ya - y1:yb - y1, xa - x1:xb - x1]
    under = img[ya:yb, xa:xb].astype(np.float32)
    img[ya:yb, xa:xb] = np.clip(np.round(under * (1.0 - part[..., 3:]) + part[..., :3]), 0, 255).astype(np.uint8)
