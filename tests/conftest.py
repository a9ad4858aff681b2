from __future__ import annotations

import copy
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from kb import KnowledgeBase, Reasoner

REPO = Path(__file__).resolve().parent.parent
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(scope="session", autouse=True)
def data_home(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The tests' own XDG data home: servers and installs they start never write into the user's
    (and checkouts run side by side never relink each other's served rules)."""
    with pytest.MonkeyPatch.context() as patch:
        home = tmp_path_factory.mktemp("data-home")
        patch.setenv("XDG_DATA_HOME", str(home))
        yield home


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
