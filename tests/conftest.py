"""Shared fixtures.

Reference data live outside the repository, in ``../shared/data`` relative to the
project root (never copied into the repo). Tests that need them skip, with a
message, when that folder or a file in it is absent (a user's fresh clone).
"""

from __future__ import annotations

from pathlib import Path

import pytest

#: ``<project root>/../shared/data``
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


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
