"""Every output of the 3D perception path, saved and compared bit for bit: the check that a speed-up
changed nothing.

    PYTHONPATH=$PWD python scripts/perception_outputs.py dump before.npz     # on the old code
    PYTHONPATH=$PWD python scripts/perception_outputs.py dump after.npz      # on the new code
    python scripts/perception_outputs.py compare before.npz after.npz        # exit 1 where any differs

Dumped: the tracks' Space (perception.depth), their boxes, scores and mask measures, and the
Relations3D values, confidences and sources of with_3d, for the benchmark's synthetic RGB-D scene
(benchmarks/perception_fps.py: ten objects with masks), the same with boxes only and no given up
(the box-owner and support-plane paths), its TUM folder end to end (the colour segmenter's
detections and masks, the depth read from the PNGs, the event chain's document) and Meta-World
episodes of the cache on experiment 0's ``rgbd`` path (evaluation.predicates.relations), train
seeds only. Compared with np.array_equal (NaN equal to NaN), dtypes and shapes included.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

EPISODES = [("pick-place", 0), ("drawer-open", 0), ("basketball", 1), ("door-open", 0), ("peg-insert-side", 1),
            ("push", 0), ("coffee-push", 1), ("sweep", 0)]
RELATIONS = ("contact", "contact_conf", "ssr", "ssr_conf", "dsr", "dsr_conf", "contact_from", "ssr_from", "dsr_from")


def dump(path: Path) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from benchmarks.perception_fps import rgbd_scene, tum_folder
    from evaluation.datasets import metaworld as mw
    from perception.depth import PER_OBJECT, PER_PAIR
    from perception.detections import Detections, Frame, Recording
    from perception.detectors.objects import ObjectSegmenter
    from perception.formats.tum import read_tum
    from perception.perceive import detect_rgbd, perceive
    from perception.relations import extract
    from perception.relations3d import with_3d
    from perception.tracking import build_tracks

    out: dict[str, np.ndarray] = {}

    def put(prefix: str, recording: Recording, config3d=None) -> None:
        tracks = build_tracks(recording) if config3d is None else build_tracks(recording, config3d=config3d)
        relations = (with_3d(tracks, extract(tracks)) if config3d is None
                     else with_3d(tracks, extract(tracks), config3d=config3d))
        out[f"{prefix}/ids"] = np.array(tracks.ids)
        for name in PER_OBJECT + PER_PAIR:
            out[f"{prefix}/space.{name}"] = getattr(tracks.space, name)
        for name in ("xyxy", "score", "mask_inside", "mask_touch"):
            if getattr(tracks, name) is not None:
                out[f"{prefix}/tracks.{name}"] = getattr(tracks, name)
        for name in RELATIONS:
            out[f"{prefix}/relations.{name}"] = getattr(relations, name)

    scene, names, colours, frames = rgbd_scene()
    put("synthetic", Recording(640, 480, [Frame(t, d, t / 30, depth) for t, depth, _, d in frames], 30.0,
                               camera=scene.camera))
    put("synthetic_boxes_no_up", Recording(640, 480, [Frame(t, Detections(d.xyxy, d.confidence, d.category), t / 30,
                                                            depth) for t, depth, _, d in frames[:30]], 30.0,
                                           camera=replace(scene.camera, up=None)))
    folder, profile = tum_folder(scene, names, colours, frames)
    tum = detect_rgbd(read_tum(folder), ObjectSegmenter(profile, min_area=0.0005))
    for k, frame in enumerate(tum.frames):
        d = frame.detections
        out[f"tum/{k}.xyxy"], out[f"tum/{k}.confidence"], out[f"tum/{k}.category"] = d.xyxy, d.confidence, d.category
        out[f"tum/{k}.mask"], out[f"tum/{k}.depth"] = np.packbits(d.mask), frame.depth
    put("tum", tum)
    out["tum/chain"] = np.array(json.dumps(perceive(tum).document(), sort_keys=True))
    for task, seed in EPISODES:
        put(f"{task}_{seed}", mw.record_episode(task, seed).rgbd_recording, mw.RENDERED_DEPTH)
    np.savez_compressed(path, **out)
    print(f"{path}: {len(out)} arrays")
    return 0


def compare(a_path: Path, b_path: Path) -> int:
    with np.load(a_path) as a, np.load(b_path) as b:
        if set(a.files) != set(b.files):
            print(f"different arrays: {sorted(set(a.files) ^ set(b.files))}")
            return 1
        differ = []
        for key in sorted(a.files):
            x, y = a[key], b[key]
            same = x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind in "fc")
            if not same:
                differ.append(key)
                print(f"differs: {key} ({x.dtype}{list(x.shape)} against {y.dtype}{list(y.shape)})")
        print(f"{len(a.files)} arrays, {len(differ)} differ")
        return 1 if differ else 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("dump").add_argument("out", type=Path)
    both = sub.add_parser("compare")
    both.add_argument("a", type=Path)
    both.add_argument("b", type=Path)
    args = parser.parse_args()
    sys.exit(dump(args.out) if args.command == "dump" else compare(args.a, args.b))
