"""The hand model bundle builder and the MediaPipe hand detector, on a real photo of a hand.

The photo is ``handSrc.jpg`` (640x480, an open hand on a table, the wrist at the left edge) from OpenCV's
back-projection tutorial, as Debian's ``opencv-doc`` package installs it: ``apt-get install opencv-doc``.
Tests skip where the wheel cannot be downloaded, or mediapipe, the bundle or the photo is absent.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from kb.errors import PerceptionError
from perception.detectors import hand_model
from perception.detectors.hands import KEYPOINTS, HandDetector

HAND_PHOTO = Path("/usr/share/doc/opencv-doc/opencv4/html/handSrc.jpg")


@pytest.fixture(scope="session")
def wheel_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("wheel")
    try:
        hand_model.download_wheel(directory)
    except PerceptionError as exc:
        pytest.skip(f"the mediapipe {hand_model.WHEEL_VERSION} wheel cannot be downloaded: {exc}")
    return directory


@pytest.fixture(scope="session")
def built_bundle(wheel_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return hand_model.build_bundle(tmp_path_factory.mktemp("models") / "hand_landmarker.task", wheel_dir)


@pytest.fixture(scope="session")
def bundle(request: pytest.FixtureRequest) -> Path:
    """The installed bundle where there is one, else one built from a download."""
    installed = hand_model.default_bundle_path()
    return installed if installed.is_file() else request.getfixturevalue("built_bundle")


@pytest.fixture
def detector(bundle: Path):
    pytest.importorskip("mediapipe.tasks.python.vision", reason="mediapipe is not installed")
    with HandDetector(bundle) as detector:
        yield detector


def test_bundle_holds_the_two_stored_networks(built_bundle: Path):
    with zipfile.ZipFile(built_bundle) as archive:
        infos = archive.infolist()
        assert sorted(i.filename for i in infos) == ["hand_detector.tflite", "hand_landmarks_detector.tflite"]
        for info in infos:
            assert info.compress_type == zipfile.ZIP_STORED and info.file_size > 1_000_000
            assert archive.read(info)[4:8] == b"TFL3"
    hand_model.verify_bundle(built_bundle)


def test_rebuilding_gives_the_same_bytes(built_bundle: Path, wheel_dir: Path, tmp_path: Path):
    again = hand_model.build_bundle(tmp_path / "again.task", wheel_dir)
    assert again.read_bytes() == built_bundle.read_bytes()
    assert [p.name for p in tmp_path.iterdir()] == ["again.task"]  # no temporary file left behind


def test_a_folder_without_the_wheel_is_named(tmp_path: Path):
    with pytest.raises(PerceptionError, match=r"no mediapipe-0\.10\.21-\*\.whl in"):
        hand_model.build_bundle(tmp_path / "x.task", wheel_dir=tmp_path)
    assert not (tmp_path / "x.task").exists()


def test_verify_rejects_a_compressed_bundle(built_bundle: Path, tmp_path: Path):
    deflated = tmp_path / "deflated.task"
    with zipfile.ZipFile(built_bundle) as source, zipfile.ZipFile(deflated, "w", zipfile.ZIP_DEFLATED) as target:
        for info in source.infolist():
            target.writestr(info.filename, source.read(info))
    with pytest.raises(PerceptionError, match="compressed"):
        hand_model.verify_bundle(deflated)


def test_missing_bundle_names_the_set_up_command(tmp_path: Path):
    with pytest.raises(PerceptionError, match=r"python -m perception\.detectors\.hand_model --dest"):
        HandDetector(tmp_path / "absent.task")


def test_a_bundle_with_wrong_members_is_refused(tmp_path: Path):
    pytest.importorskip("mediapipe.tasks.python.vision", reason="mediapipe is not installed")
    wrong = tmp_path / "wrong.task"
    with zipfile.ZipFile(wrong, "w") as archive:
        archive.writestr("palm.tflite", b"not a model")
    with pytest.raises(PerceptionError, match="rebuild it with"):
        HandDetector(wrong)


def test_finds_the_hand_in_a_photo(detector: HandDetector):
    cv2 = pytest.importorskip("cv2")
    if not HAND_PHOTO.is_file():
        pytest.skip(f"{HAND_PHOTO} is absent (apt-get install opencv-doc)")
    frame = cv2.imread(str(HAND_PHOTO))
    height, width = frame.shape[:2]
    hands = detector.detect(frame)
    assert len(hands) >= 1 and set(hands.category) == {"hand"}
    assert hands.keypoints.shape == (len(hands), KEYPOINTS, 3)
    points = hands.keypoints[0, :, :2]
    # The wrist lies on the photo's left edge, so allow its estimate a margin of 2% of the image.
    margin = 0.02 * np.array([width, height])
    assert np.all(points >= -margin) and np.all(points <= np.array([width, height]) + margin)
    x1, y1, x2, y2 = hands.xyxy[0]
    inside = np.clip(points, 0, [width, height])
    assert np.all((inside[:, 0] >= x1) & (inside[:, 0] <= x2) & (inside[:, 1] >= y1) & (inside[:, 1] <= y2))
    assert (x2 - x1) * (y2 - y1) > 0.5 * width * height  # the hand fills most of the photo
    assert 0.0 < hands.confidence[0] <= 1.0


def test_a_blank_frame_has_no_hands(detector: HandDetector):
    hands = detector.detect(np.zeros((480, 640, 3), np.uint8))
    assert len(hands) == 0 and hands.keypoints.shape == (0, KEYPOINTS, 3)


def test_timestamps_must_increase(detector: HandDetector):
    blank = np.zeros((48, 64, 3), np.uint8)
    detector.detect(blank, timestamp_ms=100)
    with pytest.raises(ValueError, match="must increase"):
        detector.detect(blank, timestamp_ms=100)
