from __future__ import annotations

import copy
import shutil
from pathlib import Path
from typing import Any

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


def edited(document: dict, path: str, value: Any) -> dict:
    """A deep copy of ``document`` with the field at dotted ``path`` ("frames.0.box") set to
    ``value``, or removed where ``value`` is KeyError: table-driven bad-input cases."""
    doc = copy.deepcopy(document)
    *parents, last = path.split(".")
    node = doc
    for key in parents:
        node = node[int(key)] if key.isdigit() else node[key]
    if value is KeyError:
        del node[last]
    elif last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return doc


def copy_kb(folder: Path) -> Path:
    """A writable copy of the bundled knowledge base (rules and domains) as ``folder/kb``."""
    root = folder / "kb"
    shutil.copytree(REPO / "kb" / "rules", root / "rules")
    shutil.copytree(REPO / "kb" / "domains", root / "domains")
    return root
