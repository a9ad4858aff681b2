"""Train/test primitive sequences for the next-primitive experiment (paper, experiment 2).

The annotations are the ones kb/priors.py learns psi from: EPIC-KITCHENS-100's full
train labels (``rulstm_ek100/training.csv``), Assembly101's ``validation_dev.csv`` and
KIT Bimanual Actions' per-hand segments (split by take, both hands together).
Neither ships a test split we may use here (both held-out splits are kept aside on
purpose), so each is split *by video* (Assembly101: by recording), never by action:
consecutive actions of one video are strongly correlated, and an action-level split
would let the test transitions leak into the counts.

Split rule (the "seed" is the salt below, so the split is stable across runs, machines
and Python versions; ``hash()`` is salted per process and is not used): every video id
gets the key ``sha256(SALT + ":" + video_id)``; videos are sorted by that key and the
first ``round(TEST_FRACTION * n)`` form the test split. Sorting (rather than a threshold
on the key) gives exactly 20% test on Assembly101's 31 recordings as well.

The primitive sequences come from kb/priors.py: its per-video verb readers
(``epic_100_actions`` / ``assembly101_actions``, the same ones its priors are learned from)
and its verb -> primitive mappings. They are expanded here, action by action, because
scoring "verb boundaries only" needs to know which step starts a new annotated action.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from kb.priors import (
    ASSEMBLY101_VERBS,
    EPIC_100_VERBS,
    KIT_BIMANUAL_ACTIONS,
    DataMissing,
    assembly101_actions,
    epic_100_actions,
    expand,
    kit_bimanual_actions,
)

__all__ = ["DEFAULT_DATA", "SALT", "TEST_FRACTION", "DataMissing", "Split", "VideoSequence",
           "assembly101_split", "epic_100_split", "kit_bimanual_split", "split_key", "split_videos"]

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


def _sequences(actions: dict[str, list[str]], mapping: dict[str, tuple[str, ...]],
               videos: list[str]) -> Iterator[VideoSequence]:
    for video in videos:
        primitives: list[str] = []
        starts: list[bool] = []
        for verb in actions[video]:
            steps = expand([verb], mapping)  # raises on an unmapped verb, as the priors do
            primitives.extend(steps)
            starts.extend(i == 0 for i in range(len(steps)))
        yield VideoSequence(video, tuple(primitives), tuple(starts), len(actions[video]))


def _build(dataset: str, domain: str, actions: dict[str, list[str]], mapping: dict[str, tuple[str, ...]],
           group: Callable[[str], str] = lambda video: video) -> Split:
    """Split by ``group`` of the video id (sequences of one group go to the same side)."""
    train_groups, _ = split_videos({group(v) for v in actions})
    train_ids = [v for v in actions if group(v) in set(train_groups)]
    test_ids = [v for v in actions if group(v) not in set(train_groups)]
    return Split(dataset, domain, tuple(_sequences(actions, mapping, train_ids)),
                 tuple(_sequences(actions, mapping, test_ids)))


def epic_100_split(data: Path = DEFAULT_DATA) -> Split:
    """EPIC-KITCHENS-100 train (RULSTM labels, 495 videos), split 80/20 by video; domain kitchen."""
    return _build("EPIC-100", "kitchen", epic_100_actions(data), EPIC_100_VERBS)


def assembly101_split(data: Path = DEFAULT_DATA) -> Split:
    """Assembly101 fine-grained validation_dev (31 recordings), split 80/20 by recording; domain assembly."""
    return _build("Assembly101", "assembly", assembly101_actions(data), ASSEMBLY101_VERBS)


def kit_bimanual_split(data: Path = DEFAULT_DATA) -> Split:
    """KIT Bimanual Actions (540 takes, one sequence per hand), split 80/20 by take (both hands of
    a take on one side); domain tabletop. ``idle`` maps to no primitive here: the next primitive
    after a pause is the next action."""
    return _build("KIT Bimanual", "tabletop", kit_bimanual_actions(data), {**KIT_BIMANUAL_ACTIONS, "idle": ()},
                  group=lambda video: video.rsplit("/", 1)[0])
