"""Worker replacement by growth: a worker that grew past ESEC_LAM_WORKER_GROWTH_MB since its first task
asks for a new pool, and the server starts one while the old pool finishes what it has."""

from __future__ import annotations

import ctypes
import ctypes.util
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from kb.testing.scenes import pick_and_place
from service import workers
from service.app import create_app
from service.settings import Settings
from tests.conftest import copy_kb


def _resident(mb: int) -> bytes:
    """``mb`` MB made resident: above glibc's largest mmap threshold (32 MB) an allocation is fresh pages,
    and filling it writes them (freed memory of earlier tests would otherwise serve a smaller one)."""
    return b"\x01" * (mb * 2**20)


def test_a_worker_that_grew_past_the_bound_sets_the_pool_event(tmp_path):
    grown = multiprocessing.get_context("spawn").Event()
    try:
        workers._init(str(tmp_path), 0, None, grown, growth_mb=16.0)
        workers._watch_growth()  # the first task sets the baseline
        held = [_resident(1)]  # within the bound
        workers._watch_growth()
        assert not grown.is_set()
        held.append(_resident(48))
        workers._watch_growth()
        assert grown.is_set() and len(held) == 2
    finally:
        workers._init(str(tmp_path))  # this process is no worker: nothing watched


def test_a_task_that_perceived_sets_a_new_baseline(tmp_path):
    grown = multiprocessing.get_context("spawn").Event()
    try:
        workers._init(str(tmp_path), 0, None, grown, growth_mb=16.0)
        workers._watch_growth()
        held = [_resident(48)]  # perception's libraries and models: loaded once, kept
        workers._perceiving()
        workers._watch_growth()
        assert not grown.is_set()
        held.append(_resident(48))  # decisions after it: counted from the new baseline
        workers._watch_growth()
        assert grown.is_set() and len(held) == 2
    finally:
        workers._init(str(tmp_path))


def test_a_warm_worker_does_not_count_its_first_requests_as_growth():
    """The baseline is taken after the first request, not after warm: that request imports the pipeline
    (about 60 MB, once); with the default bound, the first decisions, explained or not, do not ask for a
    new pool."""
    import kb

    grown = multiprocessing.get_context("spawn").Event()
    root = str(Path(kb.__file__).parent)
    try:
        workers._init(root, 0, None, grown, growth_mb=Settings().worker_growth_mb)
        workers.warm("kitchen")
        for explain in (False, True):
            workers.decide_document(pick_and_place(3), {"horizon": 3, "explain": explain})
        assert not grown.is_set()
    finally:
        workers._init(root)


def _freed_but_kept(root: str, bound_mb: float) -> tuple[float, bool, float]:
    """In a fresh worker process: 48 MB freed by the C library's own allocator, as clingo's Controls
    free theirs (blocks under the mmap threshold, each followed by a small block that is kept, so that
    the heap's top cannot shrink over the holes); returns the untrimmed growth before the watch,
    whether the watch asked for a new pool, and the growth after it."""
    grown = multiprocessing.get_context("spawn").Event()
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    libc.malloc.restype, libc.free.argtypes = ctypes.c_void_p, [ctypes.c_void_p]
    workers._init(root, 0, None, grown, growth_mb=bound_mb)
    workers._watch_growth()
    before = workers.resident_mb()
    freed, kept = [], []
    for _ in range(480):
        freed.append(libc.malloc(100_000))
        ctypes.memset(freed[-1], 1, 100_000)
        kept.append(libc.malloc(5_000))
        ctypes.memset(kept[-1], 2, 5_000)
    for block in freed:
        libc.free(block)
    untrimmed = workers.resident_mb() - before
    workers._watch_growth()
    return untrimmed, grown.is_set(), workers.resident_mb() - before


@pytest.mark.skipif(workers._MALLOC_TRIM is None, reason="no glibc malloc_trim here")
def test_memory_freed_but_kept_by_the_allocator_is_no_growth(tmp_path):
    """A freed Control's pages stay in glibc's free lists (the resident set keeps them) until
    malloc_trim hands them back: that is no growth, and replacing the pool for it would be waste.
    A fresh process, so that no earlier test's free pages serve the allocations."""
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        untrimmed, grown, after = pool.submit(_freed_but_kept, str(tmp_path), 16.0).result(timeout=120)
    assert untrimmed > 16.0, "the allocator returned the pages by itself"
    assert not grown and after < 16.0  # handed back by the watch itself


def test_without_a_bound_nothing_is_watched(tmp_path):
    grown = multiprocessing.get_context("spawn").Event()
    try:
        workers._init(str(tmp_path), 0, None, grown, growth_mb=0.0)
        workers._watch_growth()
        held = _resident(48)
        workers._watch_growth()
        assert not grown.is_set() and len(held) > 0
    finally:
        workers._init(str(tmp_path))


def test_the_server_replaces_a_pool_whose_worker_grew(tmp_path):
    settings = Settings(workers=1, kb_dir=copy_kb(tmp_path), cache_entries=0, worker_growth_mb=1e-6)
    with TestClient(create_app(settings)) as client:
        state = client.app.state.service
        first = state.generation
        # the first task warmed the worker (its baseline); any decision after it grows it past 1 byte
        for n in (3, 4):
            assert client.post("/v1/infer", params={"horizon": 1}, json=pick_and_place(n)).status_code == 200
        deadline = time.monotonic() + 120
        while client.get("/readyz").json().get("generation", first) == first and time.monotonic() < deadline:
            time.sleep(0.2)
        ready = client.get("/readyz")  # the new pool serves (its workers only warmed: nothing more to replace)
        assert ready.status_code == 200 and ready.json()["generation"] > first
