"""Predicate streams -> event boundaries -> the esec/1 event chain (paper, section 3.4).

Raw relations on jittery boxes change on nearly every frame, so each stream (a pair's
relation of one type) is debounced first: a new value replaces the stream's current one
when it has persisted for `min_duration` with a mean confidence of at least `tau_event` (times
the recording's score level, `Tracks.level`)
(UNK, which carries no confidence, when the pair has been unobserved for `max_gap`).
An event is a frame where some debounced stream changes (the frame its new value began),
the first frame being event 0; changes less than `merge_window` apart are one event.
Event-level confidences are the median of the frames' confidences over the event's
segment, among the frames where the raw value agrees.

A relation measured in 3D at the frame its event is read (perception.relations3d) says so in
``"source": "depth"`` or ``"box3d"``; relations read from the image carry no source.

Relations are written once per unordered pair: contact and dsr (symmetric), and ssr for
the first order with the reasoner's converse completing the other; `around` (proximity,
which is its own converse here) is written for both orders, since the knowledge base reads
a lone `around` as the converse of `inside`.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from kb.schema import EventChain, parse_chain
from kb.vocabulary import DEFAULT_DOMAIN, RELATION_VALUES
from perception.config import DEFAULT_CONFIG, PerceptionConfig
from perception.depth import BOX3D, DEPTH
from perception.relations import SSR, Relations
from perception.tracks import Tracks

TYPES = ("contact", "ssr", "dsr")
SOURCES = {DEPTH: "depth", BOX3D: "box3d"}


def debounce(values: np.ndarray, conf: np.ndarray, unknown: int, min_frames: int, unk_frames: int,
             tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(T, P) raw streams -> (T, P) debounced values, and (T, P) whether frame t starts a new value.

    Vectorised over streams; the loop runs over frames.
    """
    t_count, p = values.shape
    out = np.empty_like(values)
    starts = np.zeros(values.shape, bool)
    current = values[0].copy()
    candidate = values[0].copy()
    run = np.ones(p, int)
    total = conf[0].astype(np.float64)
    begin = np.zeros(p, int)
    out[0] = current
    for t in range(1, t_count):
        same = values[t] == candidate
        run = np.where(same, run + 1, 1)
        total = np.where(same, total + conf[t], conf[t])
        begin = np.where(same, begin, t)
        candidate = np.where(same, candidate, values[t])
        need = np.where(candidate == unknown, unk_frames, min_frames)
        enough = (run >= need) & ((candidate == unknown) | (total / run >= tau))
        change = enough & (candidate != current)
        current = np.where(change, candidate, current)
        if change.any():
            cols = np.flatnonzero(change)
            starts[begin[cols], cols] = True
            for col in cols:  # the new value holds from where it began (few streams change at once)
                out[begin[col]:t + 1, col] = current[col]
        out[t] = current
    return out, starts


def _merge(boundaries: np.ndarray, within: int) -> tuple[np.ndarray, np.ndarray]:
    """Boundaries closer than ``within`` frames are one event (the parts of one transition
    rarely change on the same frame): its frame is the first, its values are read at the last.
    An event spans at most twice ``within``, so that a steady run of changes is a run of
    events, not one event that swallows them all."""
    starts, reads = [int(boundaries[0])], [int(boundaries[0])]
    for b in boundaries[1:]:
        if b - reads[-1] < within and b - starts[-1] < 2 * within and len(starts) > 1:
            reads[-1] = int(b)
        else:
            starts.append(int(b))
            reads.append(int(b))
    return np.array(starts), np.array(reads)


def event_chain(tracks: Tracks, relations: Relations, config: PerceptionConfig = DEFAULT_CONFIG,
                domain: str = DEFAULT_DOMAIN) -> EventChain:
    """The esec/1 event chain of a recording's tracks and their relations.

    Validated once, here, as it is built (a detections document's bad domain or category is a
    :class:`~kb.errors.ChainError` naming the field); ``.document()`` is its JSON document."""
    m = len(tracks.ids)
    iu, ju = np.triu_indices(m, k=1)
    fps = tracks.fps
    min_frames, unk_frames = config.frames(config.min_duration, fps), config.frames(config.max_gap, fps)
    streams: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    source = getattr(relations, "source", None)  # Relations3D: where each value came from
    boundaries = np.zeros(len(tracks.frames), bool)
    boundaries[:1] = True
    for kind in TYPES:
        values, conf = relations.of(kind)
        raw, c = values[:, iu, ju], conf[:, iu, ju]
        unknown = len(RELATION_VALUES[kind]) - 1
        clean, starts = debounce(raw, c, unknown, min_frames, unk_frames, config.tau_event * tracks.level)
        streams[kind] = (raw, c, clean)
        boundaries |= starts.any(axis=1)
    starts, reads = _merge(np.flatnonzero(boundaries), config.frames(config.merge_window, fps))
    ends = np.append(starts[1:], len(tracks.frames))
    events = []
    for k, (first, start, end) in enumerate(zip(starts, reads, ends)):
        rels: list[dict[str, Any]] = []
        for kind in TYPES:
            raw, c, clean = streams[kind]
            value = clean[start]
            agree = raw[start:end] == value[None]
            with warnings.catch_warnings():  # a stream whose raw value never agrees: NaN, left out
                warnings.simplefilter("ignore", RuntimeWarning)
                median = np.nanmedian(np.where(agree, c[start:end], np.nan), axis=0)
            measured = None if source is None else source(kind)[start, iu, ju]
            for p in np.flatnonzero((value != len(RELATION_VALUES[kind]) - 1) & ~np.isnan(median)):
                a, b = tracks.ids[iu[p]], tracks.ids[ju[p]]
                name = RELATION_VALUES[kind][value[p]]
                confidence = round(float(median[p]), 3)
                extra = {"source": SOURCES[measured[p]]} if measured is not None and measured[p] else {}
                rels.append({"type": kind, "subject": a, "object": b, "value": name, "confidence": confidence} | extra)
                if kind == "ssr" and value[p] == SSR["around"]:
                    rels.append({"type": kind, "subject": b, "object": a, "value": name, "confidence": confidence}
                                | extra)
        events.append({"k": k, "frame": int(tracks.frames[first]), "time": round(float(tracks.times[first]), 4),
                       "relations": rels})
    seen = tracks.score > 0
    objects = [{"id": tid, "category": str(tracks.category[j]),
                "score": round(float(np.median(tracks.score[seen[:, j], j])) if seen[:, j].any() else 0.0, 3)}
               for j, tid in enumerate(tracks.ids)]
    return parse_chain({"format": "esec/1", "domain": domain, "objects": objects, "events": events})
