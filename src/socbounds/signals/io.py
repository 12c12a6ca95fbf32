"""Reading and writing data files: CSV and Parquet, with clear errors.

(MATLAB ``.mat`` exports are read by :mod:`socbounds.signals.matlab`.)

Everything read from disk passes through here, so that a bad file becomes a
one-line :class:`~socbounds.errors.InputError` naming the file, the column and the
row, never a traceback or a silent NaN.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from socbounds.errors import InputError
from socbounds.signals.units import unit_scale

if TYPE_CHECKING:
    import pandas as pd

#: sign conventions accepted by the importers: what a positive value in the file means
SIGNS = {"discharge": 1.0, "charge": -1.0}
#: how the importers recognise a signal's column when it is not named
COLUMN_KEYS = {
    "time": ("time", "t_s", "t"),
    "current": ("current", "i_a", "i"),
    "voltage": ("voltage", "v_v", "v", "terminal voltage"),
}


def read_signals(
    path: str | Path, columns: dict[str, str | None], sign: str = "discharge"
) -> dict[str, np.ndarray]:
    """Numeric signals from a CSV file, the current signed positive on discharge.

    Parameters
    ----------
    path : str or Path
        CSV with a header row.
    columns : dict
        Signal (``"time"``, ``"current"``, ``"voltage"``) -> column name, or None to
        find it by :data:`COLUMN_KEYS`. A unit stated in the name (``[h]``,
        ``(mA)``, ``/mV``) is converted to SI (see :func:`unit_scale`).
    sign : {"discharge", "charge"}
        What a positive current in the file means.
    """
    factor = sign_factor(sign)
    frame = read_csv(path)
    signals = {}
    for signal, column in columns.items():
        column = column or find_column(frame, path, COLUMN_KEYS[signal], signal)
        scale = unit_scale(column, signal, path)
        signals[signal] = scale * numeric_column(frame, column, path)
    if "current" in signals:
        signals["current"] = factor * signals["current"]
    return signals


def read_extras(path: str | Path, columns: dict[str, str]) -> dict[str, np.ndarray | None]:
    """Optional numeric columns of a table (``None`` where the column is absent)."""
    frame = read_csv(path)
    return {key: numeric_column(frame, col, path) if col in frame.columns else None
            for key, col in columns.items()}


def sign_factor(sign: str) -> float:
    """+1 if positive values in a file mean discharge, -1 if they mean charge."""
    try:
        return SIGNS[sign]
    except KeyError:
        raise InputError(f"sign must be 'discharge' or 'charge', got {sign!r}") from None


def read_csv(path: str | Path) -> pd.DataFrame:
    """Read a CSV (or, by its suffix, a Parquet) file; every failure is one :class:`InputError`."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such file: {path}")
    if path.suffix.lower() in (".parquet", ".pq"):
        try:
            frame = pd.read_parquet(path)
        except (OSError, ValueError, ImportError) as exc:
            raise InputError(f"cannot read {path} as Parquet: {exc}") from None
        if frame.empty:
            raise InputError(f"{path} has no data rows")
        return frame
    try:
        frame = pd.read_csv(path, comment="#")
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path} as CSV: {exc}") from None
    if frame.empty:
        raise InputError(f"{path} has no data rows")
    return frame


def find_column(
    frame: pd.DataFrame, path: str | Path, keys: tuple[str, ...], what: str
) -> str:
    """The first column matching one of ``keys`` (exact, then prefix, then substring)."""
    lowered = {str(c).strip().lower(): str(c) for c in frame.columns}
    for match in (
        lambda c, k: c == k,
        lambda c, k: any(c.startswith(k + sep) for sep in " _[/("),
        lambda c, k: len(k) > 2 and k in c,
    ):
        for key in keys:
            for low, original in lowered.items():
                if match(low, key):
                    return original
    raise InputError(
        f"{path}: no {what} column found among {list(frame.columns)}; name it with an option"
    )


def numeric_column(frame: pd.DataFrame, column: str, path: str | Path) -> np.ndarray:
    """A column as floats; a non-numeric entry is an :class:`InputError` naming its row."""
    if column not in frame.columns:
        raise InputError(f"{path}: has no column {column!r} (columns: {list(frame.columns)})")
    import pandas as pd

    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(np.isnan(values))
    if bad.size:
        k = int(bad[0])
        raise InputError(
            f"{path}: column {column!r} is not a number at sample {k} "
            f"({frame[column].iloc[k]!r})"
        )
    return values


def write_frame(frame: pd.DataFrame, path: str | Path) -> Path:
    """Write a DataFrame as CSV, or as Parquet when the name ends in ``.parquet``."""
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    try:
        if path.suffix.lower() in (".parquet", ".pq"):
            frame.to_parquet(path, index=False)
        else:
            frame.to_csv(path, index=False)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc}") from None
    return path
