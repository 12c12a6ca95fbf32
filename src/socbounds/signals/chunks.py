"""Reading a long telemetry table in chunks (constant memory), optionally from a row on.

The command line's chunked mode (``socbounds estimate FILE --checkpoint CKPT``) reads
CSV (pandas' chunked reader) or Parquet (pyarrow's record batches) a chunk at a time;
columns are chosen (:func:`socbounds.signals.columns.choose_column`) and units converted
(:func:`socbounds.signals.units.unit_scale`) as for a whole file, once, on the first
chunk. Plain tables only: numeric elapsed time, no cycler formats or timestamps (read
those whole, or convert them first).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd

from socbounds.errors import InputError
from socbounds.signals.columns import choose_column
from socbounds.signals.io import numeric_column, sign_factor
from socbounds.signals.units import unit_scale

#: suffixes read in chunks
CHUNKED_SUFFIXES = (".csv", ".txt", ".parquet", ".pq")


def _frames(path: Path, chunk: int, skip: int) -> Iterator[pd.DataFrame]:
    if path.suffix.lower() in (".parquet", ".pq"):
        import pyarrow.parquet as pq  # type: ignore[import-untyped]

        try:
            reader = pq.ParquetFile(path)
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read {path} as Parquet: {exc}") from None
        seen = 0
        for batch in reader.iter_batches(batch_size=chunk):
            frame = batch.to_pandas()
            if seen + len(frame) <= skip:
                seen += len(frame)
                continue
            frame = frame.iloc[max(skip - seen, 0):]
            seen += len(frame) + max(skip - seen, 0)
            yield frame.reset_index(drop=True)
        return
    try:
        reader = pd.read_csv(path, chunksize=chunk,
                             skiprows=(lambda i: 0 < i <= skip) if skip else None)
        yield from reader
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path} as CSV: {exc}") from None


def read_chunks(
    path: str | Path,
    *,
    chunk: int,
    sign: str = "discharge",
    columns: dict[str, str | None] | None = None,
    skip: int = 0,
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``(time, current, voltage)`` chunks of at most ``chunk`` rows, from row ``skip`` on.

    The current is signed positive on discharge and every signal is in SI units.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such file: {path}")
    if path.suffix.lower() not in CHUNKED_SUFFIXES:
        raise InputError(
            f"{path}: chunked reading takes CSV or Parquet files, not {path.suffix or 'no suffix'}"
        )
    factor = sign_factor(sign)
    wanted = columns or {}
    picked: dict[str, tuple[str, float]] | None = None
    for frame in _frames(path, chunk, skip):
        if picked is None:
            picked = {}
            for signal in ("time", "current", "voltage"):
                column = wanted.get(signal) or choose_column(frame.columns, signal, path)
                picked[signal] = (column, unit_scale(column, signal, path))
        values = [scale * numeric_column(frame, column, path)
                  for column, scale in picked.values()]
        yield values[0], factor * values[1], values[2]
