"""Run a user's own detector, exported with TorchScript or torch.export, from a local file.

The convention is torchvision's detection models' (so a torchvision Mask R-CNN, or any model
written to look like one, plugs in unchanged; torchvision itself is not needed):

    input   a list with one float32 tensor (3, H, W), RGB, values in [0, 1]
    output  a list with one dict (TorchScript may also return the tuple (losses, detections)
            that torchvision's scripted models return):
              "boxes"   (n, 4) float, [x1, y1, x2, y2] in input pixels
              "labels"  (n,)   int64, indices into `categories`
              "scores"  (n,)   float in [0, 1]
              "masks"   (n, 1, H, W) float in [0, 1], optional (thresholded at 0.5)

Files: ``*.pt`` / ``*.ts`` are loaded with ``torch.jit.load``, ``*.pt2`` with
``torch.export.load``. ``categories`` names the labels (label i -> categories[i]; a label
beyond the list is named ``object``); detections below ``min_score`` are dropped. Any
failure to load or run the model, or an output that breaks the convention, raises
``PerceptionError`` naming the file and what was wrong.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from kb.errors import PerceptionError
from perception.detections import Detections


class TorchDetector:
    def __init__(self, path: str | Path, categories: Sequence[str], min_score: float = 0.3, threads: int | None = None):
        try:
            import torch
        except ImportError as exc:  # torch is an optional extra
            raise PerceptionError("the torch backend needs PyTorch: pip install 'esec-lam[torch]'") from exc
        self.torch = torch
        self.path = Path(path)
        self.categories = list(categories)
        self.min_score = min_score
        if threads:
            torch.set_num_threads(threads)
        if not self.path.is_file():
            raise PerceptionError(f"{self.path}: no such model file")
        try:
            if self.path.suffix == ".pt2":
                self.model = torch.export.load(str(self.path)).module()
            else:
                self.model = torch.jit.load(str(self.path), map_location="cpu")
                self.model.eval()
        except Exception as exc:  # torch raises RuntimeError, ValueError, pickle errors...
            raise PerceptionError(f"{self.path}: cannot load the model: {exc}") from exc

    def detect(self, frame_bgr: np.ndarray, timestamp_ms: int | None = None) -> Detections:
        torch = self.torch
        rgb = np.ascontiguousarray(frame_bgr[:, :, ::-1])
        image = torch.from_numpy(rgb).permute(2, 0, 1).float().div_(255.0)
        try:
            with torch.inference_mode():
                out = self.model([image])
        except Exception as exc:
            raise PerceptionError(f"{self.path}: the model failed on a {rgb.shape[1]}x{rgb.shape[0]} frame: {exc}") \
                from exc
        return self._decode(out, rgb.shape[:2])

    def _decode(self, out: Any, size: tuple[int, int]) -> Detections:
        if isinstance(out, tuple) and len(out) == 2:  # torchvision's scripted (losses, detections)
            out = out[1]
        if not isinstance(out, list | tuple) or len(out) != 1 or not isinstance(out[0], dict):
            raise PerceptionError(f"{self.path}: expected a list with one dict of detections, got {type(out).__name__}")
        found = out[0]
        missing = {"boxes", "labels", "scores"} - set(found)
        if missing:
            raise PerceptionError(f"{self.path}: the output lacks {', '.join(sorted(missing))}")
        boxes = found["boxes"].detach().cpu().numpy().astype(np.float32).reshape(-1, 4)
        labels = found["labels"].detach().cpu().numpy().astype(np.int64).reshape(-1)
        scores = found["scores"].detach().cpu().numpy().astype(np.float32).reshape(-1)
        if not len(boxes) == len(labels) == len(scores):
            raise PerceptionError(f"{self.path}: boxes, labels and scores differ in length "
                                  f"({len(boxes)}, {len(labels)}, {len(scores)})")
        masks = None
        if "masks" in found and len(boxes):
            masks = found["masks"].detach().cpu().numpy()
            if masks.ndim != 4 or masks.shape[0] != len(boxes) or masks.shape[2:] != size:
                raise PerceptionError(f"{self.path}: masks must be (n, 1, {size[0]}, {size[1]}), got {masks.shape}")
            masks = masks[:, 0] >= 0.5
        h, w = size
        boxes = np.clip(boxes, 0, [w, h, w, h]).astype(np.float32)
        keep = scores >= self.min_score
        names = np.array([self.categories[i] if 0 <= i < len(self.categories) else "object" for i in labels], str)
        try:
            dets = Detections(boxes, np.clip(scores, 0, 1), names, mask=masks)
        except ValueError as exc:
            raise PerceptionError(f"{self.path}: the model's output is malformed: {exc}") from exc
        return dets[keep]
