"""``import socbounds`` is cheap: the heavy libraries load where they are used."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
HEAVY = ("scipy", "scipy.stats", "scipy.signal", "pandas", "matplotlib", "pybamm", "dask",
         "numba")


def _loaded_after_import() -> dict[str, bool]:
    code = ("import json, sys; import socbounds; "
            f"print(json.dumps({{m: m in sys.modules for m in {list(HEAVY)!r}}}))")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(SRC), os.environ.get("PYTHONPATH")) if p)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def loaded() -> dict[str, bool]:
    return _loaded_after_import()


@pytest.mark.slow
@pytest.mark.parametrize("module", HEAVY)
def test_import_socbounds_defers(loaded, module):
    """Only numpy loads with socbounds; scipy, pandas and the rest where they are used."""
    assert not loaded[module], f"`import socbounds` imports {module}"
