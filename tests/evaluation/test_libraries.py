"""evaluation.libraries: the scenario table is read from the checkout even where only the declared
packages are on the path (the `esec-lam` command of an editable install)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from evaluation import libraries

_SCRIPT = """
import importlib.util, json, sys
sys.path[:] = [p for p in sys.path if p not in ("", {root!r})]
import evaluation.libraries as libraries
assert importlib.util.find_spec("tests") is None, "the checkout's tests are importable: nothing to show"
print(json.dumps(libraries.scenario_table({rules!r}, ("clean",))))
"""


def test_the_scenario_table_is_read_without_the_checkout_on_the_path(tmp_path):
    """A fresh interpreter started elsewhere, the checkout off its path, as `esec-lam eval` runs: the
    table still decides (its report said "not measured: No module named 'tests'" before)."""
    root = libraries.SCENARIOS_FILE.parents[2]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    rules = root / "kb" / "domains" / "tabletop" / "learned" / "metaworld.lp"
    script = _SCRIPT.format(root=str(root), rules=str(rules))
    out = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    table = json.loads(out.stdout.strip().splitlines()[-1])["tabletop"]
    assert table["cases"] == 16 and table["hand-written"] == 16, table
