"""Uploaded archives (zip, tar, tar.gz) of inputs that are more than one file: a TUM RGB-D folder,
a KIT Bimanual take, or a detections/1 document with its depth files.

    root = unpack(upload, into, limit)        # the folder or JSON file inside to read

Extraction is checked member by member before anything is written: absolute names, names
that leave the folder (``..``), links and devices are refused, and so is an archive whose
members add up to more than ``limit`` bytes (the upload limit again: a small archive cannot
expand into a large disk). The input is the archive's root or its single top-level folder
when that is a TUM or KIT folder, else the one JSON file there.
"""

from __future__ import annotations

import tarfile
import zipfile
from pathlib import Path, PurePosixPath

from kb.errors import ChainError, Problem
from perception.formats.kit import is_kit_take
from perception.formats.rgbd import is_rgbd

SUFFIXES = (".zip", ".tar", ".tar.gz", ".tgz")
MEDIA = {"application/zip": ".zip", "application/x-zip-compressed": ".zip", "application/x-tar": ".tar",
         "application/gzip": ".tar.gz", "application/x-gzip": ".tar.gz"}
MAX_MEMBERS = 100_000


def is_archive(name: str) -> bool:
    return name.lower().endswith(SUFFIXES)


def _safe(name: str) -> PurePosixPath:
    path = PurePosixPath(name.replace("\\", "/"))
    if path.is_absolute() or ".." in path.parts or (path.parts and ":" in path.parts[0]):
        raise ChainError([Problem("file", f"archive member {name!r} is absolute or leaves the archive's folder")])
    return path


def unpack(archive: Path, folder: Path, limit: int) -> Path:
    """Extract ``archive`` into ``folder`` (module doc) and return the input inside it."""
    folder.mkdir(parents=True, exist_ok=True)
    try:
        if archive.name.lower().endswith(".zip"):
            with zipfile.ZipFile(archive) as z:
                members = z.infolist()
                _check([(m.filename, m.file_size, not m.is_dir() and (m.external_attr >> 28) == 0o12)
                        for m in members], limit)
                for m in members:
                    _safe(m.filename)
                z.extractall(folder)
        else:
            with tarfile.open(archive) as t:
                members = t.getmembers()
                _check([(m.name, m.size, not (m.isfile() or m.isdir())) for m in members], limit)
                t.extractall(folder, filter="data")
    except (zipfile.BadZipFile, tarfile.TarError, EOFError, OSError) as exc:
        raise ChainError([Problem("file", f"not a readable archive: {exc}")]) from exc
    return _input(folder)


def _check(members: list[tuple[str, int, bool]], limit: int) -> None:
    if len(members) > MAX_MEMBERS:
        raise ChainError([Problem("file", f"the archive holds more than {MAX_MEMBERS} members")])
    total = 0
    for name, size, special in members:
        _safe(name)
        if special:
            raise ChainError([Problem("file", f"archive member {name!r} is a link or device; only files and "
                                              "folders are accepted")])
        total += size
        if total > limit:
            raise ChainError([Problem("file", f"the archive expands past the upload limit of {limit / 1e6:g} MB")])


def _input(folder: Path) -> Path:
    entries = [p for p in folder.iterdir() if not p.name.startswith(".") and p.name != "__MACOSX"]
    root = entries[0] if len(entries) == 1 and entries[0].is_dir() else folder
    if is_rgbd(root) or is_kit_take(root):
        return root
    documents = sorted(root.glob("*.json"))
    if len(documents) == 1:
        return documents[0]
    raise ChainError([Problem("file", "the archive must hold a TUM RGB-D folder (rgb.txt, depth.txt, camera.json), "
                                      "a rosbag2 folder (metadata.yaml), a KIT Bimanual take (3d_objects/) or one "
                                      f"detections/1 JSON file with its depth files; found {len(documents)} JSON files "
                                      "at its top")])
