"""Experiment 0: predicate accuracy, perception's relations against the simulator's.

For every frame and ordered pair of entities of an episode, the contact / SSR / DSR value
that perception extracts from the ground-truth detections (boxes and masks from MuJoCo's
segmentation, so detection is perfect and only the reading of relations is measured) against
evaluation.truth's values from MuJoCo's contacts and 3D positions. Two paths: ``masks`` (the
2D rules on the image alone) and ``rgbd`` (the same detections with MuJoCo's metric depth and
the camera's intrinsics: perception.relations3d). Cells where
perception says UNK are counted apart (coverage), not as errors. Per relation type:
accuracy, macro-F1 over the values that occur, and the confusion counts.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from evaluation.datasets.metaworld import RENDERED_DEPTH, Episode
from evaluation.truth import ground_truth
from kb.vocabulary import RELATION_TYPES, RELATION_VALUES
from perception.relations import Relations, extract
from perception.relations3d import with_3d
from perception.tracking import build_tracks

PATHS = ("masks", "rgbd")


def relations(episode: Episode, path: str = "masks") -> tuple[list[str], Relations, Relations]:
    """The episode's track ids, the simulator's relations and perception's on ``path``."""
    if path not in PATHS:
        raise ValueError(f"unknown path {path!r}; experiment 0 paths: {', '.join(PATHS)}")
    tracks = build_tracks(episode.rgbd_recording if path == "rgbd" else episode.recording, config3d=RENDERED_DEPTH)
    return (list(tracks.ids), ground_truth(episode, tracks),
            with_3d(tracks, extract(tracks), config3d=RENDERED_DEPTH))


def confusions(episode: Episode, path: str = "masks") -> dict[str, np.ndarray]:
    """Per relation type, the (values, values) counts: rows the simulator's value, columns perception's."""
    _, truth, seen = relations(episode, path)
    out = {}
    for kind in RELATION_TYPES:
        n = len(RELATION_VALUES[kind])
        gold, guess = truth.of(kind)[0].ravel(), seen.of(kind)[0].ravel()
        keep = gold != n - 1                       # the diagonal (a track with itself) is UNK in both
        out[kind] = np.bincount(gold[keep].astype(int) * n + guess[keep].astype(int), minlength=n * n).reshape(n, n)
    return out


def summarise(counts: dict[str, np.ndarray]) -> dict[str, Any]:
    """Accuracy, macro-F1 and coverage per relation type, from summed confusion counts."""
    out = {}
    for kind, c in counts.items():
        values = RELATION_VALUES[kind]
        known = c[:-1, :-1]                        # perception's UNK column apart
        total, decided = int(c.sum()), int(known.sum())
        f1s = []
        for i in range(len(values) - 1):
            tp, gold, guess = known[i, i], known[i].sum(), known[:, i].sum()
            if gold:
                f1s.append(2 * tp / (gold + guess) if gold + guess else 0.0)
        out[kind] = {"cells": total, "coverage": decided / total if total else 0.0,
                     "accuracy": float(np.trace(known) / decided) if decided else 0.0,
                     "macro_f1": float(np.mean(f1s)) if f1s else 0.0,
                     "values": list(values), "confusion": c.tolist()}
    return out
