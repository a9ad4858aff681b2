"""Pictures for people who would rather look: annotated video frames and the eSEC matrix.

`annotate` draws one frame's tracked boxes and ids, hand keypoints, the relations in force
and the decided primitive; `matrix_image` draws the event chain as the paper's matrix M:
one row per pair and relation type, one column per event, each cell coloured by value and
labelled with it. Both use OpenCV only.
"""

from __future__ import annotations

import cv2
import numpy as np

from kb.schema import EventChain, Relation
from perception.detections import Detections

#: BGR colours per relation value (UNK / absent is grey)
COLOURS: dict[str, tuple[int, int, int]] = {
    "T": (60, 170, 60), "N": (200, 200, 200),
    "inside": (150, 60, 150), "on": (40, 140, 220), "above": (220, 160, 60), "below": (160, 110, 40),
    "around": (120, 200, 200), "none": (230, 230, 230),
    "getting_close": (60, 120, 230), "moving_apart": (230, 120, 60), "stable": (215, 215, 215),
    "halting_together": (120, 60, 200), "moving_together": (60, 200, 120), "fixed_moving_together": (40, 120, 40),
}
GREY = (150, 150, 150)
SHORT = {"getting_close": "GC", "moving_apart": "MA", "stable": "S", "halting_together": "HT",
         "moving_together": "MT", "fixed_moving_together": "FMT", "inside": "In", "on": "On", "above": "Ab",
         "below": "Be", "around": "Ar", "none": "-", "T": "T", "N": "N"}


def _track_colour(track: str) -> tuple[int, int, int]:
    h = sum(ord(c) * 31 ** i for i, c in enumerate(track)) % 180
    hsv = np.uint8([[[h, 200, 230]]])
    return tuple(int(v) for v in cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0, 0])


def annotate(frame: np.ndarray, dets: Detections, relations: list[Relation], caption: str) -> np.ndarray:
    """A copy of ``frame`` with boxes, track ids, keypoints, the given relations and a caption."""
    out = frame.copy()
    scale = max(1, frame.shape[1] // 640)
    for i in range(len(dets)):
        x1, y1, x2, y2 = np.round(dets.xyxy[i]).astype(int)
        colour = _track_colour(str(dets.track[i]))
        cv2.rectangle(out, (x1, y1), (x2, y2), colour, 2 * scale)
        label = f"{dets.track[i] or dets.category[i]} {dets.confidence[i]:.2f}"
        cv2.putText(out, label, (x1, max(12, y1 - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.45 * scale, colour, scale)
        if dets.keypoints is not None and not np.isnan(dets.keypoints[i, 0, 0]):
            for x, y, _ in dets.keypoints[i]:
                cv2.circle(out, (int(x), int(y)), 2 * scale, (0, 255, 255), -1)
    y = 18 * scale
    cv2.putText(out, caption, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.6 * scale, (20, 20, 20), 2 * scale)
    for rel in relations[:12]:
        y += 16 * scale
        text = f"{rel.type}({rel.subject},{rel.object})={rel.value} {rel.confidence:.2f}"
        cv2.putText(out, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.42 * scale, (40, 40, 40), scale)
    return out


def matrix_image(chain: EventChain, cell: int = 34) -> np.ndarray:
    """The eSEC matrix of an event chain as a BGR image: pairs x types as rows, events as columns."""
    rows: dict[tuple[str, str, str], dict[int, Relation]] = {}
    for event in chain.events:
        for rel in event.relations:
            rows.setdefault((rel.type, rel.subject, rel.object), {})[event.k] = rel
    order = sorted(rows, key=lambda r: (r[1], r[2], ("contact", "ssr", "dsr").index(r[0])))
    label_w, head_h = 230, 26
    k_count = len(chain.events)
    img = np.full((head_h + cell * max(1, len(order)) + 4, label_w + cell * max(1, k_count) + 4, 3), 255, np.uint8)
    for k in range(k_count):
        cv2.putText(img, str(k), (label_w + k * cell + 6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1)
    for r, key in enumerate(order):
        y = head_h + r * cell
        cv2.putText(img, f"{key[0]}({key[1]},{key[2]})", (4, y + cell // 2 + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (0, 0, 0), 1)
        for k in range(k_count):
            rel = rows[key].get(k)
            x = label_w + k * cell
            colour = COLOURS.get(rel.value, GREY) if rel else GREY
            if rel:  # paler where less confident
                colour = tuple(int(255 - (255 - c) * (0.35 + 0.65 * rel.confidence)) for c in colour)
            cv2.rectangle(img, (x, y), (x + cell - 2, y + cell - 2), colour, -1)
            text = SHORT.get(rel.value, "?") if rel else "?"
            cv2.putText(img, text, (x + 3, y + cell // 2 + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.36, (0, 0, 0), 1)
    return img
