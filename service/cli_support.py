"""What the ``esec-lam`` commands share: the knowledge base root, reading an input with a progress
bar, and the perception options (service.cli, service.cli_kb)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from kb.knowledge import DEFAULT_ROOT
from service.pipeline import PerceptionOptions, read_input


def kb_root(args: argparse.Namespace) -> Path:
    return Path(args.kb) if args.kb else DEFAULT_ROOT


class Progress:
    """A progress bar for perceiving a video (as `eval` has), on standard error where it is a terminal."""

    def __init__(self, file=None, enabled: bool | None = None):
        self.file = file or sys.stderr
        self.enabled = self.file.isatty() if enabled is None else enabled
        self.bar = None

    def __call__(self, done: int, total: int | None) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm
            self.bar = tqdm(total=total, desc="perceiving", unit="frame", file=self.file, leave=False)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def perception_options(args: argparse.Namespace) -> PerceptionOptions:
    return PerceptionOptions(stride=args.stride, fps=args.fps, profile=Path(args.profile) if args.profile else None,
                             hands=args.hands)


def load_input(args: argparse.Namespace):
    progress = Progress()
    try:
        return read_input(args.file, perception_options(args), getattr(args, "domain", None), progress=progress)
    finally:
        progress.close()


def add_perception_arguments(p: argparse.ArgumentParser) -> None:
    group = p.add_argument_group("perception (video and detections input)")
    sampling = group.add_mutually_exclusive_group()
    sampling.add_argument("--stride", type=int, help="keep every n-th frame")
    sampling.add_argument("--fps", type=float, help="sample this many frames per second")
    group.add_argument("--profile", help="category profile (JSON colour ranges) for the object segmenter; without "
                                         "one, objects are found by motion (the bundled example uses its own)")
    group.add_argument("--hands", action=argparse.BooleanOptionalAction, default=True,
                       help="detect hands with MediaPipe")
