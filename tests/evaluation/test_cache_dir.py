"""Where the Meta-World episodes are cached: ESEC_LAM_CACHE, else the XDG user cache."""

from __future__ import annotations

from pathlib import Path

from evaluation.datasets.metaworld import cache_dir


def test_the_metaworld_cache_honours_xdg_cache_home(monkeypatch, tmp_path):
    monkeypatch.delenv("ESEC_LAM_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_dir() == tmp_path / "esec-lam" / "metaworld"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache_dir() == Path.home() / ".cache" / "esec-lam" / "metaworld"
    monkeypatch.setenv("ESEC_LAM_CACHE", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine" / "metaworld"
