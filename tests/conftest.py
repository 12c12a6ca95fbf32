"""Shared fixtures.

Reference data live outside the repository, in ``../shared/data`` relative to the
project root (never copied into the repo). Tests that need them skip, with a
message, when that folder or a file in it is absent (a user's fresh clone).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import pytest

#: ``<project root>/../shared/data``
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _numba_cache_of_these_sources() -> Path:
    """A numba cache folder of the package's sources as they are now.

    numba checks a cached kernel against its own file only, not the modules whose
    functions it compiles in (the inversion calls the curves of ``cell/ocp.py``): the
    tests, and the command lines they start, never load machine code of other sources.
    """
    source = Path(__file__).resolve().parents[1] / "src" / "socbounds"
    digest = hashlib.sha256()
    for path in sorted(source.rglob("*.py")):
        digest.update(path.read_bytes())
    return Path(tempfile.gettempdir()) / f"socbounds-numba-{digest.hexdigest()[:16]}"


if "NUMBA_CACHE_DIR" not in os.environ:  # set before numba is imported
    os.environ["NUMBA_CACHE_DIR"] = str(_numba_cache_of_these_sources())


def shared_data_path(*parts: str) -> Path:
    """Path of a reference file under ``../shared/data``; skip the test if it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"reference data folder {SHARED_DATA} is absent (fresh clone): skipped")
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"reference data {path} is absent: skipped")
    return path


@pytest.fixture
def shared_data() -> Path:
    """The reference data folder ``../shared/data``; skips the test when absent."""
    return shared_data_path()


# -- the paper's pulse experiment (docs/model.md §12), shared by the estimator tests --


@pytest.fixture(scope="session")
def cell():
    import socbounds as sb

    return sb.CellParameters.perez2015()


@pytest.fixture(scope="session")
def truth(cell):
    """docs/model.md §12: nominal cell, plant at paper SOC 0.6, pulse cycle."""
    import socbounds as sb

    return sb.simulate(cell, sb.Profile.pulse(), soc0=0.6)


@pytest.fixture(scope="session")
def measurement(truth):
    """The pulse run with 2 mV noise, fixed seed."""
    return truth.measure(noise_std=2e-3, seed=0)


@pytest.fixture(scope="session")
def estimates(cell, measurement):
    """The observer from paper SOC 0.3, lambda = -5, in both first-order modes."""
    import socbounds as sb

    return {mode: sb.estimate(cell, measurement, soc0=0.3, lam=-5.0, mode=mode)
            for mode in ("paper", "hull")}


def recomputed_coverage(study: dict, mode: str) -> float:
    """The share of samples after 10 min with the reference inside the interval, anew."""
    est, time = study["results"][mode]["estimate"], study["time"]
    after = time - time[0] >= 600.0
    inside = (study["truth"] >= est.soc_lower) & (study["truth"] <= est.soc_upper)
    return float(inside[after].mean())
