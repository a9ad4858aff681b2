"""What is computed from rule files alone, once per process for the same contents.

Checking a domain's files (kb.lint), reading back their library, partially evaluating them
(kb.compile) and preparing their proofs (kb.explain) each cost seconds for a large library (the
learned tabletop library: 3.7, 0.5, 2.7 and 3.4 s on the project's 2-core machine), and one process loads the
same files many times: every hot reload of an unchanged domain, every reasoner an evaluation job
builds, every test that loads a domain. Each result here is keyed by the files' paths (findings
and proofs name them) and a digest of their bytes, so a file edited in place is never answered
from a stale entry. At most :data:`ENTRIES` results of each kind are kept, the least recently used
dropped first, so memory stays bounded (the largest entry, the learned tabletop library's
proofs, holds about 30 MB); failures are not kept (the next call reports them afresh).
The results are shared: they are immutable, or (the look-ahead's steps, the proofs' rewritings)
filled deterministically on first use.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Generic, TypeVar

T = TypeVar("T")
Key = tuple[tuple[str, bytes], ...]

#: results of each kind kept per process
ENTRIES = 8


def contents_key(files: Sequence[Path]) -> Key | None:
    """The files' paths with the digests of their bytes; None where one cannot be read (the
    computation itself then reports it)."""
    try:
        return tuple((str(p), hashlib.blake2b(p.read_bytes(), digest_size=16).digest()) for p in files)
    except OSError:
        return None


class ByContents(Generic[T]):
    """``compute`` of a list of files, remembered by the files' contents (module doc). A result is
    kept only where the files read the same after it was computed as before (a file replaced
    meanwhile, as an install does, would otherwise file the new contents' result under the old)."""

    def __init__(self, compute: Callable[[list[Path]], T], entries: int = ENTRIES) -> None:
        self.compute, self.entries = compute, entries
        self.results: OrderedDict[Key, T] = OrderedDict()
        self.lock = threading.Lock()

    def __call__(self, files: Sequence[Path]) -> T:
        key = contents_key(files)
        if key is None:
            return self.compute(list(files))
        with self.lock:
            if key in self.results:
                self.results.move_to_end(key)
                return self.results[key]
        result = self.compute(list(files))
        if contents_key(files) == key:
            with self.lock:
                self.results[key] = result
                while len(self.results) > self.entries:
                    self.results.popitem(last=False)
        return result
