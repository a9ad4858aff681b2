"""`esec-lam render`: the video annotated with what the pipeline saw and decided, and the eSEC matrix.

Two passes over the video: the first detects and tracks (track ids are fixed on the
detections, so the chain and the drawing agree), perceives and decides every event; the
second draws each sampled frame with its tracked boxes, hand keypoints, the relations of
the event in force and that event's current and next primitive.
"""

from __future__ import annotations

from pathlib import Path

import cv2

from kb import KnowledgeBase, Options, Reasoner
from kb.decision import Instance
from kb.errors import ChainError, Problem
from perception.detections import Detections
from perception.draw import annotate, matrix_image
from perception.formats.rgbd import is_rgbd, open_rgbd
from perception.perceive import Progress, perceive
from perception.tracking import assign_ids
from perception.video import SUFFIXES, Video, write_video
from service.pipeline import PerceptionOptions, detect_file


def _name(d: Instance) -> str:
    return f"{d.primitive}({', '.join(d.args)})" if d.args else d.primitive


def render_input(path: str | Path, output: Path, options: PerceptionOptions, domain: str | None, kb_root: Path,
                 matrix: Path | None = None, progress: Progress | None = None) -> list[Path]:
    video_path = Path(path)
    if video_path.suffix.lower() not in SUFFIXES and not is_rgbd(video_path):
        raise ChainError([Problem("FILE", f"render draws on a video ({', '.join(SUFFIXES)}) or an RGB-D recording "
                                          f"(TUM folder, ROS bag), got {video_path.name}")])
    recording = detect_file(video_path, options, domain, progress=progress)
    for frame, ids in zip(recording.frames, assign_ids(recording, options.config)):
        frame.detections.track = ids
    chain = perceive(recording, options.config)
    decision = Reasoner(KnowledgeBase.load(chain.domain, kb_root)).decide(chain, Options(horizon=1))
    per_event = decision.per_event
    starts = [e.frame for e in chain.events]
    by_index = {f.index: f.detections for f in recording.frames}

    def frames():
        k = 0
        with open_rgbd(video_path) if is_rgbd(video_path) else Video.open(video_path) as video:
            for index, _, image in video.frames(stride=options.stride, fps=options.fps):
                while k + 1 < len(starts) and starts[k + 1] <= index:
                    k += 1
                caption = f"k={k}  now: {_name(per_event[k].current)}  next: {_name(per_event[k].next)}"
                yield annotate(image, by_index.get(index, Detections.empty()), chain.events[k].relations,
                               caption)

    fps = recording.fps or 30.0
    written = [write_video(output, frames(), fps)]
    if matrix is not None:
        tmp = matrix.with_name(f".{matrix.stem}.tmp.png")
        if not cv2.imwrite(str(tmp), matrix_image(chain)):
            raise ChainError([Problem("--matrix", f"cannot write {matrix}")])
        tmp.replace(matrix)
        written.append(matrix)
    return written
