"""What a batch answers: the command line's INPUTs expanded into one job per recording.

An INPUT is a file, a folder (searched, sorted, hidden entries skipped), a glob (``**`` recurses)
or a manifest: ``.txt`` with one path a line (``#`` comments), ``.csv`` with a ``path`` column
and an optional ``domain`` column. A manifest's relative paths are relative to the manifest's own
folder; its entries are expanded like INPUTs (a folder or a glob in a manifest is searched too).

Which files and folders are recordings is the table ``KINDS`` (RGB-D folders in the TUM layout,
videos, JSON documents): a new kind of input is one entry whose ``matches`` recognises it. A
folder that some kind matches is an input itself and is not searched further, not even by a
glob. The same recording reached twice (listed twice, under two spellings, through a folder and
a glob) is one job, the first with its domain.
"""

from __future__ import annotations

import csv
import glob
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from kb.errors import ChainError, Problem
from perception.formats.rgbd import is_rgbd
from perception.video import SUFFIXES

MANIFESTS = (".txt", ".csv")
_GLOB = frozenset("*?[")


@dataclass(frozen=True)
class Kind:
    """A kind of recording the pipeline reads, and how to recognise one on disk."""

    name: str
    matches: Callable[[Path], bool]


def _video(path: Path) -> bool:
    return path.suffix.lower() in SUFFIXES and path.is_file()


def _json(path: Path) -> bool:
    # colour profiles live beside the videos they describe (NAME.profile.json): not recordings
    return path.suffix.lower() == ".json" and not path.name.lower().endswith(".profile.json") and path.is_file()


#: the recordings a folder is searched for, in this order
KINDS: tuple[Kind, ...] = (
    Kind("RGB-D recording (TUM folder, ROS bag)", is_rgbd),
    Kind("video", _video),
    Kind("detections or esec/1 JSON", _json),
)


@dataclass(frozen=True)
class Job:
    """One recording to answer: ``input`` as the output names it, the file, a domain override."""

    input: str
    path: Path          # absolute, so that any node of a cluster (sharing the file system) reads it
    domain: str | None = None

    @property
    def key(self) -> str:
        """What makes two jobs the same recording: the real path."""
        return os.path.realpath(self.path)


def kind_of(path: Path, kinds: Iterable[Kind] = KINDS) -> Kind | None:
    return next((k for k in kinds if k.matches(path)), None)


def _search(folder: Path, kinds: tuple[Kind, ...]) -> Iterator[Path]:
    """The recordings under ``folder``, depth first in name order."""
    for entry in sorted(folder.iterdir()):
        if entry.name.startswith("."):
            continue
        if kind_of(entry, kinds) is not None:
            yield entry
        elif entry.is_dir():
            yield from _search(entry, kinds)


def _expand(entry: str, domain: str | None, base: Path | None, kinds: tuple[Kind, ...],
            manifests: bool) -> Iterator[Job]:
    """One INPUT (or manifest entry, relative to ``base``) as jobs."""
    text = str(base / entry) if base is not None and not os.path.isabs(entry) else entry
    path = Path(text)
    if _GLOB & set(entry):
        matches = sorted(glob.glob(text, recursive=True))
        if not matches:
            raise ChainError([Problem(entry, "the pattern matches nothing")])
        for match in matches:
            if _inside_recording(Path(match), kinds):  # camera.json of an RGB-D folder, say
                continue
            if Path(match).is_dir() and kind_of(Path(match), kinds) is None:
                yield from (_job(str(p), domain) for p in _search(Path(match), kinds))
            elif kind_of(Path(match), kinds) is not None:
                yield _job(match, domain)
        return
    if manifests and path.suffix.lower() in MANIFESTS and path.is_file():
        yield from read_manifest(path, domain, kinds)
    elif path.is_dir() and kind_of(path, kinds) is None:
        yield from (_job(str(p), domain) for p in _search(path, kinds))
    else:  # a file of any name, or one that does not exist: answering says what is wrong with it
        yield _job(text, domain)


def _inside_recording(path: Path, kinds: tuple[Kind, ...]) -> bool:
    return any(kind_of(parent, kinds) is not None for parent in path.absolute().parents)


def _job(text: str, domain: str | None) -> Job:
    return Job(text, Path(text).absolute(), domain)


def read_manifest(path: Path, domain: str | None = None, kinds: tuple[Kind, ...] = KINDS) -> Iterator[Job]:
    """The jobs a ``.txt`` or ``.csv`` manifest lists; a CSV row's ``domain`` overrides ``domain``."""
    base = path.parent
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ChainError([Problem(str(path), f"cannot read the manifest: {exc}")]) from exc
    if path.suffix.lower() == ".txt":
        for line in text.splitlines():
            entry = line.split("#", 1)[0].strip()
            if entry:
                yield from _expand(entry, domain, base, kinds, manifests=False)
        return
    rows = csv.DictReader(text.splitlines())
    if rows.fieldnames is None or "path" not in rows.fieldnames:
        raise ChainError([Problem(str(path), f"a CSV manifest needs a 'path' column, its header is "
                                             f"{', '.join(rows.fieldnames or []) or 'empty'}")])
    for line, row in enumerate(rows, start=2):
        entry = (row["path"] or "").strip()
        if not entry:
            raise ChainError([Problem(f"{path}:{line}", "empty path")])
        yield from _expand(entry, (row.get("domain") or "").strip() or domain, base, kinds, manifests=False)


@dataclass(frozen=True)
class Discovered:
    jobs: list[Job]
    duplicates: int     # recordings reached more than once, answered once


def discover(inputs: Iterable[str], domain: str | None = None, kinds: tuple[Kind, ...] = KINDS) -> Discovered:
    """Every INPUT expanded, each recording once, in the order first reached; raises ChainError
    for a glob that matches nothing and an unreadable or malformed manifest."""
    jobs: dict[str, Job] = {}
    duplicates = 0
    for entry in inputs:
        for job in _expand(entry, domain, None, kinds, manifests=True):
            if job.key in jobs:
                duplicates += 1
            else:
                jobs[job.key] = job
    return Discovered(list(jobs.values()), duplicates)
