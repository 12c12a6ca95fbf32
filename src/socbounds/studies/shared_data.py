"""Where the reference data lives (``shared/data`` beside the checkout), if anywhere.

Studies and tests that use reference data call :func:`find_shared_data` and skip, with a
message, when it returns None: the data is not part of the repository.
"""

from __future__ import annotations

import os
from pathlib import Path

#: environment variable naming the reference-data folder (``shared/data``)
SHARED_DATA_ENV = "SOCBOUNDS_SHARED_DATA"


def find_shared_data() -> Path | None:
    """The reference-data folder ``shared/data`` if it can be found, else None.

    Looked for in ``$SOCBOUNDS_SHARED_DATA``, then ``../shared/data`` from the
    working directory and from the project checkout this package was installed from.
    """
    candidates = []
    if os.environ.get(SHARED_DATA_ENV):
        candidates.append(Path(os.environ[SHARED_DATA_ENV]))
    candidates.append(Path.cwd().parent / "shared" / "data")
    candidates.append(Path(__file__).resolve().parents[4] / "shared" / "data")
    for path in candidates:
        if path.is_dir():
            return path.resolve()
    return None
