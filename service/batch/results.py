"""The batch's output: a JSON Lines file (CONTRACT section 7) and its optional Parquet summary.

Each result is one line, written whole and flushed as it arrives, so an interrupted run leaves
a valid file of the inputs answered so far. ``--resume`` reads it back: the lines kept are the
answers and the inputs rejected for what they are (any error but a dead worker's, which says
nothing about the input); a line cut short by a killed process and the dead workers' lines are
dropped (the file is rewritten without them, atomically) and those inputs answered again.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from kb.errors import ChainError, Problem

#: error kinds that say something went wrong around the input, not with it: answered again on --resume
RETRIED_ON_RESUME = frozenset({"worker"})


@dataclass(frozen=True)
class Line:
    """One result line, encoded where it was answered: its JSON text (without the newline) and what
    the writer counts it by. A worker sends this back rather than the line's objects: a string
    crosses processes as one copy, where an explained response's nested dicts (tens of kB) are
    pickled in the worker and rebuilt in the driver only to be encoded again."""

    input: str
    ok: bool
    text: str

    @classmethod
    def of(cls, line: dict[str, Any]) -> Line:
        return cls(line["input"], bool(line["ok"]), json.dumps(line))


def input_key(text: str) -> str:
    """The recording an output line's ``input`` names (relative to the working folder)."""
    return os.path.realpath(text)


def _kept(raw: str) -> dict[str, Any] | None:
    try:
        line = json.loads(raw)
    except json.JSONDecodeError:
        return None
    if not isinstance(line, dict) or not isinstance(line.get("input"), str):
        return None
    if not line.get("ok") and (line.get("error") or {}).get("kind") in RETRIED_ON_RESUME:
        return None
    return line


@dataclass
class Results:
    """The ``--out`` file, open for appending; ``answered`` holds the inputs it already answers."""

    path: Path
    answered: set[str] = field(default_factory=set)
    dropped: int = 0                  # lines of an earlier run that --resume answers again
    _file: IO[str] | None = None

    @classmethod
    def open(cls, path: Path, resume: bool = False) -> Results:
        """Raises ChainError for an existing non-empty file without ``resume`` (it is never overwritten)."""
        results = cls(path)
        if path.exists() and path.stat().st_size and not resume:
            raise ChainError([Problem(str(path), "exists: --resume answers only the inputs it lacks; "
                                                 "remove it to start again")])
        if resume and path.exists():
            text = path.read_text()
            raw = text.splitlines()
            kept = [line for line in map(_kept, raw) if line is not None]
            results.dropped = len(raw) - len(kept)
            results.answered = {input_key(line["input"]) for line in kept}
            if results.dropped or (text and not text.endswith("\n")):
                tmp = path.with_name(f".{path.name}.tmp")
                tmp.write_text("".join(json.dumps(line) + "\n" for line in kept))
                tmp.replace(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        results._file = path.open("a")
        return results

    def write(self, line: Line) -> None:
        assert self._file is not None, "write after close"
        self._file.write(line.text + "\n")
        self._file.flush()
        self.answered.add(input_key(line.input))

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> Results:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_lines(path: Path) -> list[dict[str, Any]]:
    """The whole result lines of a batch output (a line cut short is skipped)."""
    lines = []
    for raw in path.read_text().splitlines():
        try:
            line = json.loads(raw)
        except json.JSONDecodeError:
            continue
        if isinstance(line, dict):
            lines.append(line)
    return lines


# ---- the Parquet summary -----------------------------------------------------------------

SEGMENT_COLUMNS = ("input", "primitive", "args", "from_k", "to_k", "from_frame", "to_frame", "score")


def _frames(line: dict[str, Any]) -> dict[int, int]:
    """Event index -> frame: from the perceived chain, or from the esec/1 document that was the input."""
    chain = line["response"].get("chain")
    if chain is None:
        try:
            chain = json.loads(Path(line["input"]).read_text())
        except (OSError, ValueError):
            return {}
    events = chain.get("events", []) if isinstance(chain, dict) else []
    return {e["k"]: e["frame"] for e in events if isinstance(e, dict) and "k" in e and "frame" in e}


def segment_rows(lines: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per segment of every answered input. ``score`` is the mean of the current decision's
    score over the segment's events."""
    rows = []
    for line in lines:
        if not line.get("ok"):
            continue
        response = line["response"]
        scores = {e["k"]: e["current"]["score"] for e in response["per_event"]}
        frames = _frames(line)
        for s in response["segments"]:
            ks = range(s["from_k"], s["to_k"] + 1)
            known = [scores[k] for k in ks if k in scores]
            rows.append({"input": line["input"], "primitive": s["primitive"], "args": list(s["args"]),
                         "from_k": s["from_k"], "to_k": s["to_k"], "from_frame": frames.get(s["from_k"]),
                         "to_frame": frames.get(s["to_k"]),
                         "score": round(sum(known) / len(known), 4) if known else None})
    return rows


def write_table(out: Path, table: Path) -> int:
    """The segments of every answer in ``out`` as a Parquet file (written whole, then moved into
    place); the number of rows."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise ChainError([Problem("--table", "needs pyarrow: pip install -e '.[ray]'")]) from exc
    rows = segment_rows(read_lines(out))
    schema = pa.schema([("input", pa.string()), ("primitive", pa.string()), ("args", pa.list_(pa.string())),
                        ("from_k", pa.int32()), ("to_k", pa.int32()), ("from_frame", pa.int64()),
                        ("to_frame", pa.int64()), ("score", pa.float64())])
    data = pa.Table.from_pylist(rows, schema=schema)
    table.parent.mkdir(parents=True, exist_ok=True)
    tmp = table.with_name(f".{table.name}.tmp")
    pq.write_table(data, tmp)
    tmp.replace(table)
    return len(rows)
