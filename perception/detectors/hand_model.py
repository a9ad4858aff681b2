"""Builds the hand landmarker model bundle from a PyPI wheel, so that no run ever downloads from a model hub.

MediaPipe's Tasks ``HandLandmarker`` loads one ``.task`` file: an *uncompressed* zip holding
``hand_detector.tflite`` (palm detection) and ``hand_landmarks_detector.tflite`` (21 keypoints and handedness).
The runtime we use, mediapipe 1.2.x (it works with numpy 2), ships no model files, and Google publishes the
bundle only on its model hub. mediapipe==0.10.21's wheel does ship both networks, but that release needs
numpy<2, so its wheel is only downloaded (``pip download --no-deps``) and read as a zip, never installed.
The *full* palm model is the one to take: the lite one lacks the input-normalisation metadata Tasks requires.
The networks are checked against their sha256, so every bundle built here holds the same bytes.

    python -m perception.detectors.hand_model [--dest PATH] [--wheel-dir DIR]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import struct
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from kb.errors import PerceptionError

WHEEL_VERSION = "0.10.21"
# Any platform's wheel holds the same models; naming one makes the download the same on every machine.
WHEEL_PLATFORM = "manylinux_2_28_x86_64"
WHEEL_PYTHON = "3.11"

# bundle member -> (file inside the 0.10.21 wheel, its sha256)
MODELS = {
    "hand_detector.tflite": (
        "mediapipe/modules/palm_detection/palm_detection_full.tflite",
        "1b14e9422c6ad006cde6581a46c8b90dd573c07ab7f3934b5589e7cea3f89a54",
    ),
    "hand_landmarks_detector.tflite": (
        "mediapipe/modules/hand_landmark/hand_landmark_full.tflite",
        "11c272b891e1a99ab034208e23937a8008388cf11ed2a9d776ed3d01d0ba00e3",
    ),
}
BUNDLE_NAME = "hand_landmarker.task"

# Members start on a 64-byte boundary, so LiteRT maps their tensors in place instead of copying them
# (it warns "unaligned buffer ... copying to an aligned heap buffer" otherwise).
_ALIGNMENT = 64
_ALIGN_EXTRA_ID = 0xD935  # the extra-field id Android's zipalign pads with
_LOCAL_HEADER_SIZE = 30
_EPOCH = (1980, 1, 1, 0, 0, 0)  # fixed member dates: the same models give the same bundle bytes
_TFLITE_MAGIC = b"TFL3"  # a TFLite flatbuffer's identifier, at bytes 4..8


def default_bundle_path() -> Path:
    """``$ESEC_LAM_MODELS/hand_landmarker.task``, else the user cache (``$XDG_CACHE_HOME`` or ``~/.cache``)."""
    models = os.environ.get("ESEC_LAM_MODELS")
    if models:
        return Path(models).expanduser() / BUNDLE_NAME
    cache = Path(os.environ.get("XDG_CACHE_HOME") or "~/.cache").expanduser()
    return cache / "esec-lam" / BUNDLE_NAME


def download_wheel(directory: Path) -> Path:
    """Download the mediapipe 0.10.21 wheel (no dependencies, nothing installed) into ``directory``."""
    command = [sys.executable, "-m", "pip", "download", f"mediapipe=={WHEEL_VERSION}", "--no-deps",
               "--only-binary=:all:", "--python-version", WHEEL_PYTHON, "--platform", WHEEL_PLATFORM,
               "--quiet", "--dest", str(directory)]
    try:
        subprocess.run(command, check=True, capture_output=True, text=True)
    except subprocess.CalledProcessError as exc:
        detail = (exc.stderr or exc.stdout or "").strip().splitlines()[-3:]
        raise PerceptionError(f"could not download the mediapipe=={WHEEL_VERSION} wheel (is PyPI reachable, is pip "
                              f"installed?): `{' '.join(command)}` failed: {' / '.join(detail)}") from exc
    return find_wheel(directory)


def find_wheel(directory: Path) -> Path:
    """The mediapipe 0.10.21 wheel in ``directory`` (any platform's: they hold the same models)."""
    wheels = sorted(Path(directory).glob(f"mediapipe-{WHEEL_VERSION}-*.whl"))
    if not wheels:
        raise PerceptionError(f"no mediapipe-{WHEEL_VERSION}-*.whl in {directory}")
    return wheels[0]


def read_models(wheel: Path) -> dict[str, bytes]:
    """The two networks out of the wheel, keyed by their bundle member names, checked against their sha256."""
    models = {}
    try:
        with zipfile.ZipFile(wheel) as archive:
            for member, (source, sha256) in MODELS.items():
                try:
                    data = archive.read(source)
                except KeyError as exc:
                    raise PerceptionError(f"{wheel.name} lacks {source}") from exc
                digest = hashlib.sha256(data).hexdigest()
                if digest != sha256:
                    raise PerceptionError(f"{wheel.name}: {source} has sha256 {digest}, expected {sha256}")
                models[member] = data
    except (OSError, zipfile.BadZipFile) as exc:
        raise PerceptionError(f"cannot read the wheel {wheel}: {exc}") from exc
    return models


def verify_bundle(path: Path) -> None:
    """Raise PerceptionError unless ``path`` is a stored (uncompressed) zip of exactly the two TFLite networks."""
    try:
        with zipfile.ZipFile(path) as archive:
            infos = {info.filename: info for info in archive.infolist()}
            if set(infos) != set(MODELS):
                raise PerceptionError(f"{path} holds {sorted(infos)}, expected {sorted(MODELS)}")
            for name, info in infos.items():
                if info.compress_type != zipfile.ZIP_STORED:
                    raise PerceptionError(f"{path}: {name} is compressed; MediaPipe reads stored members only")
                with archive.open(info) as member:
                    head = member.read(8)
                if info.file_size == 0 or head[4:8] != _TFLITE_MAGIC:
                    raise PerceptionError(f"{path}: {name} is not a TFLite model ({info.file_size} bytes)")
    except (OSError, zipfile.BadZipFile) as exc:
        raise PerceptionError(f"{path} is not a readable model bundle: {exc}") from exc


def _write_bundle(path: Path, models: dict[str, bytes]) -> None:
    with open(path, "wb") as file, zipfile.ZipFile(file, "w", zipfile.ZIP_STORED) as archive:
        for name, data in models.items():
            info = zipfile.ZipInfo(name, date_time=_EPOCH)
            data_offset = file.tell() + _LOCAL_HEADER_SIZE + len(name.encode()) + 4
            padding = -data_offset % _ALIGNMENT
            info.extra = struct.pack("<HH", _ALIGN_EXTRA_ID, padding) + bytes(padding)
            archive.writestr(info, data)


def build_bundle(dest: Path, wheel_dir: Path | None = None) -> Path:
    """Write the hand landmarker bundle to ``dest`` and return it.

    The models come from the mediapipe 0.10.21 wheel in ``wheel_dir`` (offline) or, without one, from a
    download into a temporary folder. The bundle is written next to ``dest``, verified, then moved into place
    with os.replace, so ``dest`` is either the previous file or the complete new one, never a partial write.
    """
    dest = Path(dest)
    if wheel_dir is None:
        with tempfile.TemporaryDirectory(prefix="esec-lam-wheel-") as tmp:
            models = read_models(download_wheel(Path(tmp)))
    else:
        models = read_models(find_wheel(wheel_dir))
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".part")
        os.close(fd)
        tmp_path = Path(tmp_name)
        try:
            _write_bundle(tmp_path, models)
            verify_bundle(tmp_path)
            tmp_path.chmod(0o644)  # mkstemp's 0600 would keep the shared model private to its builder
            os.replace(tmp_path, dest)
        finally:
            tmp_path.unlink(missing_ok=True)
    except OSError as exc:
        raise PerceptionError(f"cannot write the model bundle {dest}: {exc}") from exc
    return dest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m perception.detectors.hand_model",
                                     description="Build MediaPipe's hand landmarker bundle from the mediapipe "
                                                 f"{WHEEL_VERSION} wheel on PyPI.")
    parser.add_argument("--dest", type=Path, default=default_bundle_path(),
                        help="where to write the bundle (default: %(default)s)")
    parser.add_argument("--wheel-dir", type=Path,
                        help=f"a folder holding mediapipe-{WHEEL_VERSION}-*.whl, to build without network")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        path = build_bundle(args.dest, args.wheel_dir)
    except PerceptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"{path} ({path.stat().st_size / 1e6:.1f} MB) built in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
