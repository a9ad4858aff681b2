"""Renders the bundled example clip and its category profile from `perception.scenes.Scene`.

    python scripts/make_example_clip.py [--photo PATH] [--out DIR]

The clip is the pick-and-place scene at 640x480 and 30 fps with a real photo of a hand in place of the
cartoon hand, so that the default pipeline (MediaPipe's hand landmarker and the colour-profile object
segmenter) perceives it: MediaPipe finds no hand in a cartoon. The photo is OpenCV's documentation image
of an open hand on a table (Debian/Ubuntu package ``opencv-doc``), cut out by skin colour.

Everything is deterministic (a fixed scene, a fixed photo, no random state), so running the script again
gives the same frames; OpenCV's MPEG-4 encoder is single-pass and also gives the same bytes.
The profile's colour ranges are checked against what is drawn before anything is written: each category's
range catches its own colour and nothing else the clip shows, the hand's skin included.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # run as a file from a checkout, with or without the package installed

from perception.detectors.objects import ColourRange, Profile  # noqa: E402
from perception.scenes import Scene, hand_sprite  # noqa: E402
from perception.video import write_video  # noqa: E402

DEFAULT_PHOTO = Path("/usr/share/doc/opencv-doc/opencv4/html/handSrc.jpg")
OUT = REPO / "perception" / "examples"
NAME = "pick_and_place"
WIDTH, HEIGHT, FPS = 640, 480, 30.0

#: OpenCV HSV (hue 0..179). The scene paints the cup (170, 90, 30) BGR, HSV (107, 210, 170), with a darker
#: rim (108, 213, 120), and the table (60, 110, 160) BGR, HSV (15, 159, 160). The ranges are wide enough for
#: the encoder's colour shifts and narrow enough to leave out the skin (hue 0..17 like the table's, but
#: saturation mostly 35..125) and the pale wall (saturation 8).
PROFILE = {
    "cup": {"hsv": [[[95, 120, 60], [120, 255, 255]]], "max": 1},
    "table": {"hsv": [[[10, 135, 120], [20, 190, 200]]], "max": 1},
}
#: the share of the hand's pixels a range may catch: a few stray ones vanish in the segmenter's opening
MAX_SKIN_SHARE = 0.01


def in_range(hsv: np.ndarray, ranges: tuple[ColourRange, ...]) -> np.ndarray:
    caught = np.zeros(hsv.shape[:-1], bool)
    for r in ranges:
        caught |= np.all((hsv >= r.low) & (hsv <= r.high), axis=-1)
    return caught


def check_profile(profile: Profile, sprite: np.ndarray) -> None:
    """Fail unless each range catches its own colours and leaves out the others, the wall and the skin."""
    colours = {"cup": [(170, 90, 30), (120, 60, 20)], "table": [(60, 110, 160)], "wall": [(235, 232, 228)]}
    skin = cv2.cvtColor(np.ascontiguousarray(sprite[..., :3]), cv2.COLOR_BGR2HSV)[sprite[..., 3] > 0]
    for name, ranges in profile.ranges.items():
        for other, bgr in colours.items():
            hsv = cv2.cvtColor(np.uint8([bgr]), cv2.COLOR_BGR2HSV)[0]
            caught = in_range(hsv, ranges)
            if other == name and not caught.all():
                raise SystemExit(f"the {name} range misses the {name}'s own colour {bgr}")
            if other != name and caught.any():
                raise SystemExit(f"the {name} range also catches the {other} colour {bgr}")
        share = float(in_range(skin, ranges).mean())
        if share > MAX_SKIN_SHARE:
            raise SystemExit(f"the {name} range catches {share:.1%} of the hand's skin")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--photo", type=Path, default=DEFAULT_PHOTO, help=f"photo of a hand (default {DEFAULT_PHOTO})")
    parser.add_argument("--out", type=Path, default=OUT, help=f"output folder (default {OUT})")
    args = parser.parse_args(argv)
    if not args.photo.is_file():
        hint = " (install it with: apt-get install opencv-doc)" if args.photo == DEFAULT_PHOTO else ""
        parser.error(f"no hand photo at {args.photo}{hint}")
    photo = cv2.imread(str(args.photo))
    if photo is None:
        parser.error(f"{args.photo} is not an image OpenCV can read")
    sprite = hand_sprite(photo)

    args.out.mkdir(parents=True, exist_ok=True)
    profile_path = args.out / f"{NAME}.profile.json"
    # written aside and read back the way users read it, so what is checked is what is committed
    tmp = profile_path.with_name(f".{profile_path.name}.tmp")
    lines = [f"  {json.dumps(name)}: {json.dumps(spec)}" for name, spec in PROFILE.items()]
    tmp.write_text("{\n" + ",\n".join(lines) + "\n}\n")
    try:
        check_profile(Profile.read(tmp), sprite)
    except BaseException:
        tmp.unlink()
        raise
    tmp.replace(profile_path)

    scene = Scene(WIDTH, HEIGHT, FPS, hand_sprite=sprite)
    clip = write_video(args.out / f"{NAME}.mp4",
                       (scene.render(i / scene.fps) for i in range(scene.frame_count)), scene.fps)
    print(f"{clip}: {scene.frame_count} frames, {clip.stat().st_size / 1e6:.2f} MB; {profile_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
