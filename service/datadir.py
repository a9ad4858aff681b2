"""Where the service keeps the knowledge base it serves when ``ESEC_LAM_KB_DIR`` is not set:
``$XDG_DATA_HOME/esec-lam/kb`` (``~/.local/share/esec-lam/kb``), outside the package.

The bundled core rules and domains are linked in (symbolic links, refreshed at every start, so
an upgraded package is served as it is); a domain installed over HTTP is a real folder there
and takes the place of a bundled one of the same name. Nothing is ever written into the
package.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path

from kb.knowledge import DEFAULT_ROOT


def data_home() -> Path:
    return Path(os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share") / "esec-lam"


def _link(link: Path, target: Path) -> None:
    if link.is_symlink():
        if link.readlink() == target:
            return
        link.unlink()
    elif link.exists():  # an installed domain of that name: it stays
        return
    with contextlib.suppress(FileExistsError):  # another server starting at the same moment made it
        link.symlink_to(target, target_is_directory=True)


def data_root(bundled: Path = DEFAULT_ROOT) -> Path:
    """The served KB root under the data home, the bundled rules and domains linked in."""
    root = data_home() / "kb"
    (root / "domains").mkdir(parents=True, exist_ok=True)
    _link(root / "rules", bundled / "rules")
    for domain in sorted((bundled / "domains").iterdir()):
        if domain.is_dir():
            _link(root / "domains" / domain.name, domain)
    return root


def remove(path: Path) -> None:
    """Remove a folder, or only the link where it is a linked bundled one."""
    if path.is_symlink():
        path.unlink()
    else:
        shutil.rmtree(path, ignore_errors=True)
