"""Readers ("replay") of what external detectors and datasets write, each to a :class:`Recording`.

===============  =================================================  =====================================
format           recognised by                                      module, reader
===============  =================================================  =====================================
detections/1     ``{"format": "detections/1", ...}``                detections_json: read_detections_json,
                 (the project's own, CONTRACT section 2)            write_detections_json
COCO results     ``[{"image_id", "category_id", "bbox", ...}]``     coco: read_coco_results (needs width=,
                                                                    height=; images=, categories=)
Something-Else   ``{"<video id>": [{"name", "labels"}, ...]}``      something_else: read_something_else
EPIC VISOR       ``{"video_annotations": [...]}``                   visor: read_visor, visor_contacts
===============  =================================================  =====================================

:func:`read_detections` takes a path or decoded JSON, picks the reader by content and passes
it the keyword options. masks holds the COCO RLE and polygon codecs they share. Every input
error is a :class:`~kb.errors.ChainError` naming the field (``frames[3].detections[1].box``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from kb.errors import ChainError, Problem
from perception.detections import Recording
from perception.formats.coco import read_coco_results
from perception.formats.common import load
from perception.formats.detections_json import FORMAT, read_detections_json, write_detections_json
from perception.formats.something_else import read_something_else
from perception.formats.visor import read_visor, visor_contacts

__all__ = ["read_coco_results", "read_detections", "read_detections_json", "read_something_else", "read_visor",
           "visor_contacts", "write_detections_json"]

_FORMATS = "detections/1, COCO results, Something-Else boxes or VISOR annotations"


def _is_something_else(data: dict[Any, Any]) -> bool:
    return bool(data) and all(isinstance(frames, list) and frames and all(
        isinstance(f, dict) and "labels" in f for f in frames) for frames in data.values())


def read_detections(source: Any, **options: Any) -> Recording:
    """The Recording of a detections file in any of the formats above (a path or the decoded JSON).

    ``base`` is the folder a detections/1 document's depth files are read from (default: the
    document's own where ``source`` is a path). The other ``options`` go to the format's reader:
    ``width``/``height`` (required for COCO results),
    ``video_id`` where a Something-Else file holds several videos, ``video``, ``scale`` for VISOR.
    """
    base = options.pop("base", None)
    if base is None and isinstance(source, str | os.PathLike):
        base = Path(source).parent
    data = load(source)
    if isinstance(data, dict) and "format" in data:
        if data["format"] != FORMAT:
            raise ChainError([Problem("format", f"unknown format {data['format']!r}; expected {FORMAT!r}")])
        return read_detections_json(data, base=base)
    if isinstance(data, dict) and "video_annotations" in data:
        return read_visor(data, **options)
    if isinstance(data, list) and all(isinstance(row, dict) and "image_id" in row for row in data):
        if "width" not in options or "height" not in options:
            raise ChainError([Problem("", "COCO results carry no image size: pass width= and height=")])
        return read_coco_results(data, **options)
    if isinstance(data, dict) and _is_something_else(data):
        recordings = read_something_else(data, **options)
        if isinstance(recordings, Recording):
            return recordings
        if len(recordings) != 1:
            raise ChainError([Problem("", f"a Something-Else file with {len(recordings)} videos: "
                                          "pass video_id= to choose one")])
        return next(iter(recordings.values()))
    raise ChainError([Problem("", f"not a recognised detections format; expected {_FORMATS}")])
