"""Frames per second of each perception stage at 640x480, end to end, and predicates alone.

    python benchmarks/perception_fps.py [--reps 3] [--sizes 5 20 100]

The clip is the pick-and-place scene (perception.scenes), written to a temporary mp4: the
bundled example clip (with a real hand) where it exists, the cartoon otherwise. Stages,
each timed over the whole clip: decode (OpenCV), hands (MediaPipe, where installed),
objects (the colour-profile segmenter), tracking, predicates, events; end to end is
decode + detection + the rest, with and without hands. Predicates alone: extract() on
synthetic tracks of N objects moving at random over 300 frames.

With depth (``--depth``, or ``--only-depth``): a synthetic RGB-D scene at 640x480
(perception.synthetic: nine boxes on a table, one of them a hand moving over the others, so
ten objects with masks) rendered once, then timed: the 3D relations alone (per-frame
geometry from depth and masks: points, trimming, KD-tree gaps; then relations3d.with_3d
over all pairs and frames), and end to end from a TUM RGB-D folder on disk (reading colour
and 16-bit depth PNGs, the colour-profile segmenter, tracking, 2D and 3D relations, events).
Each with its wall time and its CPU time (this process, all threads: steadier on a shared
machine), the least over the reps each, and the load average. Prints figures; nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from kb.schema import EventChain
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


def best_cpu(f, reps: int) -> tuple[float, float, object]:
    """(least wall seconds, least CPU seconds of this process, all its threads, result) over reps: on a
    shared machine the CPU time is the steadier figure (it does not count waiting for a core)."""
    walls, cpus, out = [], [], None
    for _ in range(reps):
        t, c = time.perf_counter(), time.process_time()
        out = f()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return min(walls), min(cpus), out


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()) + f" on {os.cpu_count()} cores"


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


def rgbd_scene(frames: int = 60, objects: int = 9):
    """A 640x480 synthetic RGB-D recording of ``objects`` boxes (one a moving hand) and the table."""
    from perception.synthetic import RgbdScene
    scene = RgbdScene.tabletop(640, 480)
    rng = np.random.default_rng(0)
    spots = [(x, y) for x in (-0.2, 0.0, 0.2) for y in (-0.12, 0.08, 0.28)][:objects - 1]
    sizes = rng.uniform(0.04, 0.09, (len(spots), 3))
    names = [f"object_{k}" for k in range(len(spots))] + ["hand"]
    colours = [(int(h), 230, 220) for h in np.linspace(0, 170, len(names), endpoint=False)]
    out = []
    for t in range(frames):
        boxes = {n: ([x - s[0] / 2, y - s[1] / 2, 0.0], [x + s[0] / 2, y + s[1] / 2, s[2]])
                 for n, (x, y), s in zip(names, spots, sizes)}
        hx, hz = -0.25 + 0.5 * t / (frames - 1), 0.12 + 0.05 * np.sin(t / 6)
        boxes["hand"] = ([hx - 0.05, 0.03, hz], [hx + 0.05, 0.13, hz + 0.06])
        depth, labels = scene.render(boxes)
        out.append((t, depth, labels, scene.detections(labels, names, [*(["object"] * len(spots)), "hand"])))
    return scene, names, colours, out


def tum_folder(scene, names: list[str], colours: list[tuple[int, int, int]], frames) -> tuple[Path, Profile]:
    """``rgbd_scene``'s frames written as a TUM RGB-D folder (each object in its own colour, depth as
    16-bit PNGs at 5000 per metre) in a temporary directory, with the colour profile that finds them."""
    import json

    import cv2

    from perception.synthetic import TABLE
    folder = Path(tempfile.mkdtemp()) / "rgbd"
    (folder / "rgb").mkdir(parents=True)
    (folder / "depth").mkdir()
    rgb, dep = [], []
    for t, depth, labels, _ in frames:
        hsv = np.full((480, 640, 3), (0, 0, 150), np.uint8)
        hsv[labels == TABLE] = (0, 0, 90)
        for k, c in enumerate(colours):
            hsv[labels == k] = c
        stamp = 1.0 + t / 30
        cv2.imwrite(str(folder / "rgb" / f"{stamp:.6f}.png"), cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR))
        cv2.imwrite(str(folder / "depth" / f"{stamp:.6f}.png"), np.round(np.nan_to_num(depth) * 5000).astype(np.uint16))
        rgb.append(f"{stamp:.6f} rgb/{stamp:.6f}.png")
        dep.append(f"{stamp:.6f} depth/{stamp:.6f}.png")
    (folder / "rgb.txt").write_text("\n".join(rgb) + "\n")
    (folder / "depth.txt").write_text("\n".join(dep) + "\n")
    (folder / "camera.json").write_text(json.dumps({**scene.camera.as_json(), "depth_scale": 5000}))
    profile = Profile({name: (ColourRange((max(0, c[0] - 3), 200, 180), (min(179, c[0] + 3), 255, 255)),)
                       for name, c in zip(names, colours)}, {name: 1 for name in names})
    return folder, profile


def depth_figures(reps: int) -> None:
    from perception.formats.tum import read_tum
    from perception.perceive import detect_rgbd, perceive
    from perception.relations3d import with_3d

    scene, names, colours, frames = rgbd_scene()
    n = len(frames)
    recording = Recording(640, 480, [Frame(t, d, t / 30, depth) for t, depth, _, d in frames], 30.0,
                          camera=scene.camera)
    print(f"\nwith depth: {n} frames at 640x480, {len(names) + 1} objects (masks), synthetic RGB-D scene ({load()})")
    print(f"{'stage':<22} {'ms/frame':>9} {'frames/s':>10} {'CPU ms/frame':>13} {'CPU frames/s':>13}")

    def row(name: str, wall: float, cpu: float, note: str = "") -> None:
        print(f"{name:<22} {wall / n * 1000:>9.3f} {n / max(wall, 1e-9):>10.0f} {cpu / n * 1000:>13.3f} "
              f"{n / max(cpu, 1e-9):>13.0f}{note}")
    t_tracks, c_tracks, tracks = best_cpu(lambda: build_tracks(recording), reps)
    flat = extract(tracks)
    space, tracks.space = tracks.space, None
    t_2d, c_2d, _ = best_cpu(lambda: build_tracks(recording_without_depth(recording)), reps)
    tracks.space = space
    t_rel, c_rel, _ = best_cpu(lambda: with_3d(tracks, flat), reps)
    geometry, c_geometry = max(t_tracks - t_2d, 0.0), max(c_tracks - c_2d, 0.0)
    row("3D geometry", geometry, c_geometry)
    row("3D relations", t_rel, c_rel)
    row("3D, both", geometry + t_rel, c_geometry + c_rel, "   (aim: 60 frames/s)")

    folder, profile = tum_folder(scene, names, colours, frames)

    def end_to_end():
        return perceive(detect_rgbd(read_tum(folder), ObjectSegmenter(profile, min_area=0.0005)))

    t_all, c_all, chain = best_cpu(end_to_end, reps)
    row("end to end, RGB-D", t_all, c_all, "   (aim: 25 frames/s; TUM folder read, colour segmenter, tracks, "
        "2D+3D relations, events)")
    measured = sum(r.source == "depth" for e in chain.events for r in e.relations)
    print(f"(events: {len(chain.events)}, objects: {len(chain.objects)}, relations from depth: {measured}; {load()})")


def recording_without_depth(recording: Recording) -> Recording:
    return Recording(recording.width, recording.height, [Frame(f.index, f.detections, f.time) for f in recording],
                     recording.fps)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--sizes", type=int, nargs="+", default=[5, 20, 100])
    p.add_argument("--depth", action="store_true", help="also the RGB-D figures")
    p.add_argument("--only-depth", action="store_true", help="only the RGB-D figures")
    args = p.parse_args()
    if args.only_depth:
        depth_figures(args.reps)
        return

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

    def rest(rec: Recording, label: str) -> tuple[float, EventChain]:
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
    print(f"(events found: {len(chain.events)}, objects: {[o.id for o in chain.objects]})")

    print(f"\npredicates alone (300 frames of N objects moving at random)\n{'N':>4} {'frames/s':>10} {'pairs':>7}")
    for n in args.sizes:
        tr = synthetic_tracks(n)
        seconds, _ = best(lambda tr=tr: extract(tr), args.reps)
        print(f"{n:>4} {300 / seconds:>10.0f} {n * (n - 1):>7}")
    if args.depth:
        depth_figures(args.reps)


if __name__ == "__main__":
    main()
