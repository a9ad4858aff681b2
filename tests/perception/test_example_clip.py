"""The committed example clip and profile (made by scripts/make_example_clip.py), against Scene()'s ground truth.

The clip is what the README's default pipeline runs on, so these tests hold it to what it is for: the
colour-profile segmenter finds the cup and the table, MediaPipe finds the hand (photo sprite, not a
cartoon), and the whole pipeline reads a pick-and-place from it. A clip that no longer matches the
scene (its geometry changed, say) fails here: rerun the script. Hand tests skip without mediapipe or the
model bundle (``python -m perception.detectors.hand_model`` builds it).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

import kb
from perception.detections import Recording
from perception.detectors import Stack
from perception.detectors.hand_model import default_bundle_path
from perception.detectors.objects import ObjectSegmenter, Profile
from perception.perceive import detect_video, perceive
from perception.scenes import Scene, hand_sprite
from perception.tracking import iou_matrix
from perception.video import Video

EXAMPLES = Path(__file__).resolve().parents[2] / "perception" / "examples"
CLIP = EXAMPLES / "pick_and_place.mp4"
PROFILE = EXAMPLES / "pick_and_place.profile.json"
HAND_PHOTO = Path("/usr/share/doc/opencv-doc/opencv4/html/handSrc.jpg")
SCENE = Scene()


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float(iou_matrix(a[None], b[None])[0, 0])


def test_clip_has_the_scenes_frames():
    with Video.open(CLIP) as video:
        assert (video.width, video.height, video.fps, video.frame_count) == (640, 480, 30.0, SCENE.frame_count)
        frames = [(index, frame.shape) for index, _, frame in video.frames()]
    assert [i for i, _ in frames] == list(range(SCENE.frame_count))
    assert {shape for _, shape in frames} == {(480, 640, 3)}
    assert CLIP.stat().st_size < 1_500_000  # it is committed


def test_clip_is_what_the_scene_renders():
    """The encoded frames are the scene's, so ground truth and pixels agree; a stale clip fails here."""
    if not HAND_PHOTO.is_file():
        pytest.skip(f"{HAND_PHOTO} is not installed (apt-get install opencv-doc)")
    scene = Scene(hand_sprite=hand_sprite(cv2.imread(str(HAND_PHOTO))))
    with Video.open(CLIP) as video:
        for index, time, frame in video.frames():
            psnr = cv2.PSNR(frame, scene.render(time))
            assert psnr > 30, f"frame {index}: PSNR {psnr:.1f} dB against the rendered scene"


def test_profile_finds_one_cup_and_one_table_in_every_frame():
    segmenter = ObjectSegmenter(Profile.read(PROFILE))
    with Video.open(CLIP) as video:
        for index, time, frame in video.frames():
            found = segmenter.detect(frame)
            assert sorted(found.category) == ["cup", "table"], f"frame {index}: {list(found.category)}"
            truth = SCENE.state(time)
            for name in ("cup", "table"):
                overlap = iou(found.xyxy[found.category == name][0], truth[name])
                assert overlap >= 0.7, f"frame {index}: {name} IoU {overlap:.2f}"


@pytest.fixture(scope="module")
def recording() -> Recording:
    """The clip through the default detectors, MediaPipe hands and the colour profile, as the pipeline runs it."""
    pytest.importorskip("mediapipe.tasks.python.vision", reason="mediapipe is not installed")
    if not default_bundle_path().is_file():
        pytest.skip(f"no hand landmarker bundle at {default_bundle_path()} "
                    "(python -m perception.detectors.hand_model builds it)")
    from perception.detectors.hands import HandDetector

    stack = Stack([HandDetector(), ObjectSegmenter(Profile.read(PROFILE))])
    try:
        return detect_video(CLIP, stack)
    finally:
        stack.close()


def test_mediapipe_finds_the_hand_where_the_scene_has_it(recording: Recording):
    overlaps = []
    for frame in recording.frames:
        hands = frame.detections.xyxy[frame.detections.category == "hand"]
        assert len(hands) <= 1, f"frame {frame.index}: {len(hands)} hands"
        if len(hands):
            overlaps.append(iou(hands[0], SCENE.state(frame.time)["hand"]))
    assert len(overlaps) >= 0.9 * SCENE.frame_count
    assert min(overlaps) >= 0.5


def test_pipeline_reads_a_pick_and_place(recording: Recording, reasoner):
    chain = perceive(recording)
    assert sorted((o["id"], o["category"]) for o in chain["objects"]) == [
        ("cup_1", "cup"), ("hand_1", "hand"), ("table_1", "table")]
    segments = reasoner.decide(kb.parse_chain(chain), kb.Options(horizon=1)).segments
    assert [s.primitive for s in segments if s.primitive != "idle"] == [
        "approach", "grasp", "lift", "move", "place", "release", "retreat"]
