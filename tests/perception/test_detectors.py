"""The Detections type, the colour/motion segmenter and the TorchScript / torch.export adapter."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kb.errors import PerceptionError
from perception.detections import Detections
from perception.detectors import Stack
from perception.detectors.objects import ColourRange, ObjectSegmenter, Profile
from perception.scenes import Scene
from perception.tracking import iou_matrix


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"xyxy": [[0, 0, 1]], "confidence": [1], "category": ["a"]}, r"xyxy must have shape \(\*, 4\), got \(1, 3\)"),
    ({"xyxy": [[0, 0, 1, 1]], "confidence": [1, 1], "category": ["a"]}, r"confidence must have shape \(1\)"),
    ({"xyxy": [[5, 0, 1, 1]], "confidence": [1], "category": ["a"]}, r"rows \[0\] are not"),
    ({"xyxy": [[0, 0, 1, 1]], "confidence": [1.5], "category": ["a"]}, r"confidence must lie in \[0, 1\]"),
    ({"xyxy": [[0, 0, 1, np.nan]], "confidence": [1], "category": ["a"]}, "finite"),
    ({"xyxy": [[0, 0, 1, 1]], "confidence": [1], "category": ["a"], "mask": np.zeros((2, 4, 4))},
     r"mask must have shape \(1, \*, \*\)"),
])
def test_detections_are_validated_with_shapes_in_the_message(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Detections(**kwargs)


def test_detections_filter_and_merge():
    d = Detections(np.array([[0, 0, 10, 10], [5, 5, 20, 20]]), [0.9, 0.4], ["hand", "cup"])
    assert d[d.confidence > 0.5].category.tolist() == ["hand"]
    assert d.is_hand.tolist() == [True, False] and d.area.tolist() == [100, 225]
    k = Detections(np.array([[1, 1, 2, 2]]), [1.0], ["hand"], keypoints=np.ones((1, 21, 3)))
    merged = Detections.merge([d, Detections.empty(), k])
    assert len(merged) == 3 and merged.keypoints.shape == (3, 21, 3) and np.isnan(merged.keypoints[0]).all()


def test_motion_segmenter_finds_the_moving_hand():
    scene = Scene(320, 240)
    seg = ObjectSegmenter()  # no profile: MOG2 foreground, category "object"
    found = [seg.detect(scene.render(i / scene.fps)) for i in range(0, 42)]
    assert len(found[10]) == 0  # nothing has moved yet: all background
    moving = found[41]          # 1.4 s in: the hand approaches the cup
    assert len(moving) >= 1 and set(moving.category) == {"object"}
    hand = scene.state(41 / scene.fps)["hand"]
    assert iou_matrix(hand[None], moving.xyxy).max() >= 0.5


def _whole_frame(segmenter: ObjectSegmenter, frame: np.ndarray, subtractor=None) -> Detections:
    """The segmenter as it was written before it worked on windows: every step on the whole frame."""
    h, w = frame.shape[:2]
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (max(3, w // 160) | 1,) * 2)
    if subtractor is not None:
        masks = {"object": cv2.morphologyEx(subtractor.apply(frame), cv2.MORPH_OPEN, kernel) > 0}
    else:
        hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
        masks = {}
        for name, ranges in segmenter.profile.ranges.items():
            mask = np.zeros((h, w), np.uint8)
            for r in ranges:
                mask |= cv2.inRange(hsv, np.array(r.low, np.uint8), np.array(r.high, np.uint8))
            masks[name] = cv2.morphologyEx(cv2.morphologyEx(mask, cv2.MORPH_OPEN, kernel), cv2.MORPH_CLOSE, kernel) > 0
    boxes, scores, names, regions = [], [], [], []
    for name, mask in masks.items():
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
        found = sorted((i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] >= segmenter.min_area * w * h),
                       key=lambda i: -stats[i, cv2.CC_STAT_AREA])
        for i in found[:segmenter.profile.max_per_category.get(name) if segmenter.profile else None]:
            x, y, bw, bh, area = stats[i]
            boxes.append([x, y, x + bw, y + bh])
            scores.append(0.5 + 0.5 * area / max(1, bw * bh))
            names.append(name)
            regions.append(labels == i)
    if not boxes:
        return Detections.empty()
    return Detections(np.array(boxes, np.float32), np.array(scores), np.array(names), mask=np.stack(regions))


def _same(a: Detections, b: Detections) -> bool:
    return (np.array_equal(a.xyxy, b.xyxy) and np.array_equal(a.confidence, b.confidence)
            and a.category.tolist() == b.category.tolist()
            and (a.mask is None) == (b.mask is None) and (a.mask is None or np.array_equal(a.mask, b.mask)))


def test_segmenter_on_windows_finds_what_the_whole_frame_gives():
    """The segmenter labels and cleans each category's window of set pixels only (odd sizes, blobs
    touching the frame's edges and each other, several ranges a category): the same detections,
    masks pixel for pixel, as the same steps on the whole frame."""
    rng = np.random.default_rng(3)
    profile = Profile({"red": (ColourRange((0, 120, 80), (8, 255, 255)), ColourRange((172, 120, 80), (179, 255, 255))),
                       "green": (ColourRange((50, 120, 80), (70, 255, 255)),),
                       "blue": (ColourRange((105, 120, 80), (125, 255, 255)),)}, {"red": 2, "green": 1})
    hues = [0, 176, 60, 115]
    for trial in range(40):
        h, w = int(rng.integers(60, 241)), int(rng.integers(60, 321))
        hsv = np.zeros((h, w, 3), np.uint8)
        hsv[..., 1:] = rng.integers(0, 60, (h, w, 2))
        for _ in range(int(rng.integers(0, 9))):
            y, x = int(rng.integers(-10, h)), int(rng.integers(-10, w))
            hsv[max(y, 0):y + int(rng.integers(2, 50)), max(x, 0):x + int(rng.integers(2, 50))] = (
                rng.choice(hues), 200, 200)
        hsv[rng.random((h, w)) < 0.03] = (rng.choice(hues), 200, 200)      # speckle: what the opening removes
        frame = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
        segmenter = ObjectSegmenter(profile, min_area=0.001)
        assert _same(segmenter.detect(frame), _whole_frame(segmenter, frame)), trial
    scene, motion = Scene(320, 240), ObjectSegmenter()
    reference = cv2.createBackgroundSubtractorMOG2(history=60, detectShadows=False)
    for i in range(0, 60, 3):
        frame = scene.render(i / scene.fps)
        assert _same(motion.detect(frame), _whole_frame(motion, frame, reference)), i


# ---- torch --------------------------------------------------------------------------------------------


torch = pytest.importorskip("torch")


class BlueFinder(torch.nn.Module):
    """A stand-in for a trained detector, with torchvision's output convention: the box and
    mask of the blue pixels (the scene's cup), always one detection."""

    def forward(self, images: list[torch.Tensor]) -> list[dict[str, torch.Tensor]]:
        out: list[dict[str, torch.Tensor]] = []
        for img in images:
            m = (img[2] > 0.5) & (img[0] < 0.3)
            cols = m.any(dim=0).float()
            rows = m.any(dim=1).float()
            xs = torch.arange(cols.shape[0], dtype=torch.float32)
            ys = torch.arange(rows.shape[0], dtype=torch.float32)
            big = torch.tensor(1e9)
            box = torch.stack([torch.where(cols > 0, xs, big).min(), torch.where(rows > 0, ys, big).min(),
                               torch.where(cols > 0, xs, -big).max() + 1, torch.where(rows > 0, ys, -big).max() + 1])
            out.append({"boxes": box[None], "labels": torch.tensor([1]), "scores": torch.tensor([0.88]),
                        "masks": m.float()[None, None]})
        return out


@pytest.mark.parametrize("export", ["torchscript", "torch.export"])
def test_torch_adapter_runs_a_model_exported_in_the_test(tmp_path, export):
    from perception.detectors.torchscript import TorchDetector
    frame = Scene().render(0.0)
    model = BlueFinder().eval()
    if export == "torchscript":
        path = tmp_path / "finder.pt"
        torch.jit.script(model).save(str(path))
    else:
        path = tmp_path / "finder.pt2"
        image = torch.rand(3, frame.shape[0], frame.shape[1])
        torch.export.save(torch.export.export(model, ([image],)), str(path))
    detector = TorchDetector(path, categories=["background", "cup"])
    dets = detector.detect(frame)
    cup = Scene().state(0.0)["cup"]
    assert dets.category.tolist() == ["cup"] and dets.confidence[0] == pytest.approx(0.88)
    assert np.abs(dets.xyxy[0] - cup).max() <= 3  # the cup's darker outline is not blue enough
    assert dets.mask is not None and dets.mask[0].sum() > 0.8 * (cup[2] - cup[0]) * (cup[3] - cup[1])
    both = Stack([detector, ObjectSegmenter()]).detect(frame)
    assert "cup" in both.category.tolist()


def test_torch_adapter_errors_name_the_file(tmp_path):
    from perception.detectors.torchscript import TorchDetector
    with pytest.raises(PerceptionError, match="no such model file"):
        TorchDetector(tmp_path / "none.pt", ["x"])
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a model")
    with pytest.raises(PerceptionError, match=r"bad\.pt: cannot load the model"):
        TorchDetector(bad, ["x"])

    class Wrong(torch.nn.Module):
        def forward(self, images: list[torch.Tensor]) -> list[dict[str, torch.Tensor]]:
            return [{"boxes": torch.zeros(1, 4)}]

    path = tmp_path / "wrong.pt"
    torch.jit.script(Wrong()).save(str(path))
    with pytest.raises(PerceptionError, match="the output lacks labels, scores"):
        TorchDetector(path, ["x"]).detect(np.zeros((8, 8, 3), np.uint8))
