"""Frames per second of each perception stage at 640x480, end to end, and predicates alone.

    python benchmarks/perception_fps.py [--reps 3] [--sizes 5 20 100]

The clip is the pick-and-place scene (perception.scenes), written to a temporary mp4: the
bundled example clip (with a real hand) where it exists, the cartoon otherwise. Stages,
each timed over the whole clip: decode (OpenCV), hands (MediaPipe, where installed),
objects (the colour-profile segmenter), tracking, predicates, events; end to end is
decode + detection + the rest, with and without hands. Predicates alone: extract() on
synthetic tracks of N objects moving at random over 300 frames. Prints figures; nothing
is asserted.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from perception.detections import Detections, Frame, Recording
from perception.detectors.objects import ColourRange, ObjectSegmenter, Profile
from perception.events import event_chain
from perception.relations import extract
from perception.scenes import Scene
from perception.tracking import build_tracks
from perception.tracks import Tracks
from perception.video import Video, write_video

CARTOON = Profile({"hand": (ColourRange((5, 60, 190), (20, 130, 255)),),
                   "cup": (ColourRange((100, 180, 90), (115, 240, 200)),),
                   "table": (ColourRange((10, 135, 130), (20, 185, 190)),)}, {"hand": 1, "cup": 1, "table": 1})


def best(f, reps: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(reps):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return min(times), out


def clip() -> tuple[Path, Profile, bool]:
    example = Path(__file__).resolve().parent.parent / "perception" / "examples" / "pick_and_place.mp4"
    if example.is_file():
        return example, Profile.read(example.with_suffix(".profile.json")), True
    scene = Scene()
    path = Path(tempfile.mkdtemp()) / "scene.mp4"
    write_video(path, (scene.render(i / scene.fps) for i in range(scene.frame_count)), scene.fps)
    return path, CARTOON, False


def hand_detector():
    try:
        from perception.detectors.hands import HandDetector
        return HandDetector()
    except Exception as exc:  # mediapipe or its bundle not installed: report and go on without
        print(f"(hands: not available: {exc})")
        return None


def synthetic_tracks(n: int, frames: int = 300, seed: int = 0) -> Tracks:
    rng = np.random.default_rng(seed)
    start = rng.uniform(0, 600, (n, 2))
    velocity = rng.normal(0, 3, (n, 2))
    centre = start[None] + np.arange(frames)[:, None, None] * velocity[None]
    half = rng.uniform(10, 40, (n, 2))
    xyxy = np.concatenate([centre - half, centre + half], axis=2).astype(np.float32)
    category = np.array(["hand" if i < 2 else "object" for i in range(n)])
    return Tracks([f"o{i}" for i in range(n)], category, np.arange(frames), np.arange(frames) / 30.0, xyxy,
                  np.full((frames, n), 0.9, np.float32), 640, 480)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--sizes", type=int, nargs="+", default=[5, 20, 100])
    args = p.parse_args()

    path, profile, real = clip()
    with Video.open(path) as video:
        n_frames = sum(1 for _ in video.frames())
        size = f"{video.width}x{video.height}"
    print(f"clip: {path.name} ({'bundled, real hand' if real else 'cartoon'}), {n_frames} frames at {size}")

    def decode():
        with Video.open(path) as video:
            return [(i, t, f) for i, t, f in video.frames()]

    t_decode, decoded = best(decode, args.reps)
    hands = hand_detector()
    stages = {"decode": t_decode}

    def run(detector):
        return Recording(640, 480, [Frame(i, detector.detect(f, round(t * 1000)), t) for i, t, f in decoded], 30.0)

    stages["objects"], recording = best(lambda: run(ObjectSegmenter(profile)), args.reps)
    merged = None
    if hands is not None:
        hands.close()
        from perception.detectors.hands import HandDetector
        stages["hands"], with_hands = best(lambda: run(HandDetector()), 1)
        merged = Recording(640, 480, [Frame(o.index, Detections.merge([h.detections, o.detections]), o.time)
                                      for o, h in zip(recording.frames, with_hands.frames)], 30.0)

    def rest(rec: Recording, label: str) -> tuple[float, dict]:
        t_track, tracks = best(lambda: build_tracks(rec), args.reps)
        t_pred, relations = best(lambda: extract(tracks), args.reps)
        t_events, chain = best(lambda: event_chain(tracks, relations), args.reps)
        stages[f"tracking{label}"], stages[f"predicates{label}"], stages[f"events{label}"] = t_track, t_pred, t_events
        return t_track + t_pred + t_events, chain

    after, chain = rest(recording, "")
    if merged is not None:
        after_hands, chain = rest(merged, " (+hands)")
    print(f"{'stage':<22} {'ms/frame':>9} {'frames/s':>10}")
    for name, seconds in stages.items():
        print(f"{name:<22} {seconds / n_frames * 1000:>9.3f} {n_frames / seconds:>10.0f}")
    without = stages["decode"] + stages["objects"] + after
    print(f"{'end to end, no hands':<22} {without / n_frames * 1000:>9.3f} {n_frames / without:>10.0f}")
    if merged is not None:
        total = stages["decode"] + stages["objects"] + stages["hands"] + after_hands
        print(f"{'end to end, hands':<22} {total / n_frames * 1000:>9.3f} {n_frames / total:>10.0f}")
    print(f"(events found: {len(chain['events'])}, objects: {[o['id'] for o in chain['objects']]})")

    print(f"\npredicates alone (300 frames of N objects moving at random)\n{'N':>4} {'frames/s':>10} {'pairs':>7}")
    for n in args.sizes:
        tr = synthetic_tracks(n)
        seconds, _ = best(lambda tr=tr: extract(tr), args.reps)
        print(f"{n:>4} {300 / seconds:>10.0f} {n * (n - 1):>7}")


if __name__ == "__main__":
    main()
