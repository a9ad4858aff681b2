"""Train/test primitive sequences for the next-primitive experiment (paper, experiment 2).

The annotations are the ones kb/priors.py learns psi from: EPIC-KITCHENS-100's full
train labels (``rulstm_ek100/training.csv``) and Assembly101's ``validation_dev.csv``.
Neither ships a test split we may use here (both held-out splits are kept aside on
purpose), so each is split *by video* (Assembly101: by recording), never by action:
consecutive actions of one video are strongly correlated, and an action-level split
would let the test transitions leak into the counts.

Split rule (the "seed" is the salt below, so the split is stable across runs, machines
and Python versions; ``hash()`` is salted per process and is not used): every video id
gets the key ``sha256(SALT + ":" + video_id)``; videos are sorted by that key and the
first ``round(TEST_FRACTION * n)`` form the test split. Sorting (rather than a threshold
on the key) gives exactly 20% test on Assembly101's 31 recordings as well.

The primitive sequences themselves come from kb/priors.py: its verb -> primitive
mappings and its ``epic_100_sequences`` / ``assembly101_sequences`` readers (given the
split's video ids). To score "verb boundaries only" we additionally need to know which
step starts a new annotated action, which those readers flatten away; the per-action
verbs are therefore read once more here (video, start, verb only) and expanded with the
same mapping tables, and the result is checked step by step against kb/priors.py's
sequences, so the two can never drift apart.
"""

from __future__ import annotations

import csv
import hashlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from kb.priors import (
    ASSEMBLY101_VERBS,
    EPIC_100_VERBS,
    DataMissing,
    assembly101_sequences,
    epic_100_sequences,
)

__all__ = ["DEFAULT_DATA", "SALT", "TEST_FRACTION", "DataMissing", "Split", "VideoSequence",
           "assembly101_split", "epic_100_split", "split_key", "split_videos"]

#: ../shared/data next to the repository (the CLI's default).
DEFAULT_DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"
#: the fixed "seed" of the split: changing it changes which videos are held out.
SALT = "esec-lam/next-primitive/v1"
TEST_FRACTION = 0.2


@dataclass(frozen=True)
class VideoSequence:
    """One video's primitives in time order; ``starts[t]``: step t is the first primitive
    of an annotated action (False: it continues a multi-primitive verb, e.g. take -> grasp, lift)."""

    video: str
    primitives: tuple[str, ...]
    starts: tuple[bool, ...]
    actions: int  # annotated actions of the video, including verbs that map to no primitive


@dataclass(frozen=True)
class Split:
    dataset: str
    domain: str  # the knowledge-base domain whose primitives (and psi) the dataset feeds
    train: tuple[VideoSequence, ...]
    test: tuple[VideoSequence, ...]

    def sizes(self) -> dict[str, dict[str, int]]:
        """Videos, annotated actions, primitive steps and predicted positions (t >= 1) per part."""

        def size(part: tuple[VideoSequence, ...]) -> dict[str, int]:
            return {
                "videos": len(part),
                "actions": sum(s.actions for s in part),
                "steps": sum(len(s.primitives) for s in part),
                "positions": sum(max(len(s.primitives) - 1, 0) for s in part),
                "boundary_positions": sum(sum(s.starts[1:]) for s in part),
            }

        return {"train": size(self.train), "test": size(self.test)}


def split_key(video: str) -> str:
    return hashlib.sha256(f"{SALT}:{video}".encode()).hexdigest()


def split_videos(videos: set[str] | list[str], fraction: float = TEST_FRACTION) -> tuple[list[str], list[str]]:
    """(train, test) video ids, each sorted by id: the ``round(fraction * n)`` videos with the
    smallest salted hash are the test split. Depends only on the ids, not on their order."""
    ranked = sorted(set(videos), key=lambda v: (split_key(v), v))
    n_test = round(fraction * len(ranked))
    return sorted(ranked[n_test:]), sorted(ranked[:n_test])


def _sequences(actions: dict[str, list[tuple[int, str]]], mapping: dict[str, tuple[str, ...]],
               videos: list[str]) -> Iterator[VideoSequence]:
    for video in videos:
        primitives: list[str] = []
        starts: list[bool] = []
        # the same order as kb/priors.py: by start frame, then by verb
        verbs = [verb for _, verb in sorted(actions[video])]
        for verb in verbs:
            steps = mapping[verb]  # kb/priors.py raises on an unmapped verb before we get here
            primitives.extend(steps)
            starts.extend(i == 0 for i in range(len(steps)))
        yield VideoSequence(video, tuple(primitives), tuple(starts), len(verbs))


def _build(dataset: str, domain: str, actions: dict[str, list[tuple[int, str]]],
           mapping: dict[str, tuple[str, ...]], reader: Callable[..., Iterator[list[str]]], data: Path) -> Split:
    train_ids, test_ids = split_videos(actions)
    parts = []
    for ids in (train_ids, test_ids):
        ours = tuple(_sequences(actions, mapping, ids))
        theirs = list(reader(data, set(ids)))  # kb/priors.py's sequences: the source of truth
        if [list(s.primitives) for s in ours] != theirs:
            raise RuntimeError(f"{dataset}: the per-action expansion disagrees with kb/priors.py")
        parts.append(ours)
    return Split(dataset, domain, parts[0], parts[1])


def _require(path: Path) -> Path:
    if not path.is_file():
        raise DataMissing(f"{path} is missing; point --data at the shared data folder")
    return path


def epic_100_split(data: Path = DEFAULT_DATA) -> Split:
    """EPIC-KITCHENS-100 train (RULSTM labels, 495 videos), split 80/20 by video; domain kitchen."""
    root = data / "epic-kitchens-100"
    with _require(root / "EPIC_100_verb_classes.csv").open() as f:
        verbs = {int(row["id"]): row["key"] for row in csv.DictReader(f)}
    actions: dict[str, list[tuple[int, str]]] = {}
    with _require(root / "rulstm_ek100" / "training.csv").open() as f:
        for _, video, start, _, verb, *_ in csv.reader(f):
            actions.setdefault(video, []).append((int(start), verbs[int(verb)]))
    return _build("EPIC-100", "kitchen", actions, EPIC_100_VERBS, epic_100_sequences, data)


def assembly101_split(data: Path = DEFAULT_DATA) -> Split:
    """Assembly101 fine-grained validation_dev (31 recordings), split 80/20 by recording; domain assembly."""
    actions: dict[str, list[tuple[int, str]]] = {}
    with _require(data / "assembly101" / "fine-grained" / "validation_dev.csv").open() as f:
        for row in csv.DictReader(f):
            actions.setdefault(row["video"], []).append((int(row["start_frame"]), row["verb_cls"]))
    return _build("Assembly101", "assembly", actions, ASSEMBLY101_VERBS, assembly101_sequences, data)
