from __future__ import annotations

from pathlib import Path

import pytest

from kb import KnowledgeBase, Reasoner

REPO = Path(__file__).resolve().parent.parent
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def kitchen() -> KnowledgeBase:
    return KnowledgeBase.load("kitchen")


@pytest.fixture(scope="session")
def reasoner(kitchen: KnowledgeBase) -> Reasoner:
    return Reasoner(kitchen)


def shared_data(*parts: str) -> Path:
    """A path under ../shared/data; skips the test cleanly where the data is absent."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is not available")
    return path
