"""Telemetry of many cells: one :class:`~socbounds.Measurement` per cell, by cell id.

A fleet is M cells, each with its own sample times (or one grid shared by all) and
its own current and voltage. It is built from arrays (``M x T``) or from a
long-format table with the columns ``cell_id``, ``Time [s]``, ``Current [A]`` and
``Voltage [V]`` (one row per cell and sample, the rows of each cell in time order),
and turned back into that table by :meth:`FleetMeasurement.to_frame`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from socbounds.errors import InputError
from socbounds.signals.measurement import Measurement
from socbounds.signals.profile import as_float_array

if TYPE_CHECKING:
    import pandas as pd

#: the columns of a long-format fleet table
CELL_COLUMN = "cell_id"
SIGNAL_COLUMNS = ("Time [s]", "Current [A]", "Voltage [V]")


@dataclass(frozen=True)
class FleetMeasurement:
    """Telemetry of many cells, each a :class:`~socbounds.Measurement` named by its id.

    Parameters
    ----------
    measurements : sequence of Measurement
        One per cell, in fleet order; each may have its own sample times.
    cell_ids : sequence of str, optional
        Distinct ids, one per cell; default the measurements' names.
    """

    measurements: tuple[Measurement, ...]
    cell_ids: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.measurements, Measurement | str) or not hasattr(
                self.measurements, "__iter__"):
            raise InputError(f"a fleet is a sequence of Measurements, got "
                             f"{type(self.measurements).__name__}")
        meas = tuple(self.measurements)
        if not meas:
            raise InputError("a fleet needs at least one cell")
        for k, m in enumerate(meas):
            if not isinstance(m, Measurement):
                raise InputError(f"fleet entry {k} must be a Measurement, got {type(m).__name__}")
        ids = tuple(str(c) for c in self.cell_ids) or tuple(m.name for m in meas)
        if len(ids) != len(meas):
            raise InputError(f"{len(ids)} cell ids for {len(meas)} cells")
        seen: set[str] = set()
        for cid in ids:
            if cid in seen:
                raise InputError(f"cell id {cid!r} appears twice in the fleet")
            seen.add(cid)
        object.__setattr__(self, "measurements", meas)
        object.__setattr__(self, "cell_ids", ids)

    def __len__(self) -> int:
        """Number of cells."""
        return len(self.measurements)

    def __iter__(self) -> Iterator[tuple[str, Measurement]]:
        return iter(zip(self.cell_ids, self.measurements, strict=True))

    def __getitem__(self, cell_id: str) -> Measurement:
        try:
            return self.measurements[self.cell_ids.index(str(cell_id))]
        except ValueError:
            raise InputError(f"no cell {cell_id!r} in the fleet") from None

    @property
    def samples(self) -> int:
        """Cell-samples in all (the sum of the cells' lengths)."""
        return sum(len(m) for m in self.measurements)

    @property
    def shared_time(self) -> bool:
        """Whether every cell is sampled at the same times."""
        first = self.measurements[0].time
        return all(m.time.shape == first.shape and np.array_equal(m.time, first)
                   for m in self.measurements[1:])

    @classmethod
    def from_arrays(
        cls,
        time: np.ndarray | Sequence[float],
        current: np.ndarray | Sequence[Sequence[float]],
        voltage: np.ndarray | Sequence[Sequence[float]],
        *,
        cell_ids: Sequence[str] | None = None,
    ) -> FleetMeasurement:
        """A fleet from ``M x T`` arrays of current and voltage.

        Parameters
        ----------
        time : array_like, shape (T,) or (M, T)
            Sample times [s], shared by all cells or one row per cell.
        current, voltage : array_like, shape (M, T)
            Current [A] (positive on discharge) and voltage [V], one row per cell.
        cell_ids : sequence of str, optional
            Default ``"cell-0"``, ``"cell-1"``, ...
        """
        # text, booleans and complex numbers are not numbers here (as in a Measurement)
        t, i, v = (as_float_array(values, name, "fleet") for values, name in
                   ((time, "time"), (current, "current"), (voltage, "voltage")))
        if i.ndim != 2 or v.shape != i.shape:
            raise InputError(f"fleet current and voltage must be equal M x T arrays, got "
                             f"shapes {i.shape} and {v.shape}")
        if t.shape not in ((i.shape[1],), i.shape):
            raise InputError(f"fleet time must have shape ({i.shape[1]},) or {i.shape}, "
                             f"got {t.shape}")
        ids = [str(c) for c in cell_ids] if cell_ids is not None else \
            [f"cell-{k}" for k in range(i.shape[0])]
        if len(ids) != i.shape[0]:
            raise InputError(f"{len(ids)} cell ids for {i.shape[0]} cells")
        times = np.broadcast_to(t, i.shape)
        return cls(tuple(Measurement(times[k], i[k], v[k], ids[k]) for k in range(len(ids))),
                   tuple(ids))

    @classmethod
    def from_frame(cls, frame: pd.DataFrame, *, what: str = "fleet table") -> FleetMeasurement:
        """A fleet from a long-format table (one row per cell and sample).

        Parameters
        ----------
        frame : DataFrame
            Columns ``cell_id``, ``Time [s]``, ``Current [A]``, ``Voltage [V]``; each
            cell's rows in increasing time. Cells keep their order of first appearance.
            A time column of date-times or durations is read as for a
            :class:`~socbounds.Measurement`: seconds from each cell's first sample.
        what : str
            What the table is, for the error messages (e.g. its file).

        Raises
        ------
        InputError
            For a missing column, an empty table, a row without a cell id, a non-number
            or times not increasing within a cell (the message names the cell and the
            sample).
        """
        if frame.empty:
            raise InputError(f"{what}: has no data rows")
        missing = [c for c in (CELL_COLUMN, *SIGNAL_COLUMNS) if c not in frame.columns]
        if missing:
            raise InputError(f"{what}: missing column(s) {missing} (columns: "
                             f"{[str(c) for c in frame.columns]})")
        ids = cell_ids_of(frame[CELL_COLUMN], what)
        order = np.argsort(ids, kind="stable")
        sorted_ids = ids[order]
        starts = np.flatnonzero(np.r_[True, sorted_ids[1:] != sorted_ids[:-1]])
        bounds = np.r_[starts, ids.size]
        first_row = order[starts]
        time = _times(frame, what)
        current, voltage = (_numeric(frame, col, what) for col in SIGNAL_COLUMNS[1:])
        measurements = []
        names = []
        for k in np.argsort(first_row, kind="stable"):
            rows = order[bounds[k]:bounds[k + 1]]
            cid = str(sorted_ids[bounds[k]])
            t, i, v = time[rows], current[rows], voltage[rows]
            try:
                measurements.append(Measurement(t, i, v, cid))
            except InputError as exc:
                reason = str(exc).removeprefix(f"measurement {cid!r}: ")
                raise InputError(f"{what}: cell {cid!r}: {reason}") from None
            names.append(cid)
        return cls(tuple(measurements), tuple(names))

    def to_frame(self) -> pd.DataFrame:
        """The long-format table: ``cell_id``, ``Time [s]``, ``Current [A]``, ``Voltage [V]``."""
        import pandas as pd

        lengths = [len(m) for m in self.measurements]
        return pd.DataFrame({
            CELL_COLUMN: np.repeat(np.array(self.cell_ids, dtype=object), lengths),
            "Time [s]": np.concatenate([m.time for m in self.measurements]),
            "Current [A]": np.concatenate([m.current for m in self.measurements]),
            "Voltage [V]": np.concatenate([m.voltage for m in self.measurements]),
        })


def cell_ids_of(column: pd.Series, what: str) -> np.ndarray:
    """A table's cell ids as text; a row without one (None, NaN, NA) is an
    :class:`InputError` naming the first such row (it would be read as a cell ``nan``)."""
    missing = np.flatnonzero(column.isna().to_numpy())
    if missing.size:
        raise InputError(f"{what}: row {int(missing[0])} has no cell id (column "
                         f"{CELL_COLUMN!r} is empty there): give every row its cell's id")
    return column.astype(str).to_numpy()


def _times(frame: pd.DataFrame, what: str) -> np.ndarray:
    """The time column: floats, or date-times and durations as they are (with or without a
    zone), for each cell's :class:`~socbounds.Measurement` to read as seconds from its
    first sample (as numbers they would be nanoseconds)."""
    import pandas as pd

    time = frame[SIGNAL_COLUMNS[0]]
    dated = time.dtype == object and pd.api.types.infer_dtype(time, skipna=False) in (
        "datetime", "datetime64")  # Python's or NumPy's date-times, as a Measurement reads
    if time.dtype.kind in "Mm" or dated:
        return time.to_numpy()  # (zoned date-times as Timestamps: their instants kept)
    return _numeric(frame, SIGNAL_COLUMNS[0], what)


def _numeric(frame: pd.DataFrame, column: str, what: str) -> np.ndarray:
    """A column as floats; a non-number is an :class:`InputError` naming cell and row."""
    import pandas as pd

    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(np.isnan(values))
    if bad.size:
        k = int(bad[0])
        value = frame[column].iloc[k]
        shown = repr(float(value)) if isinstance(value, float | np.floating) else repr(value)
        raise InputError(f"{what}: column {column!r} is not a number at row {k} (cell "
                         f"{frame[CELL_COLUMN].iloc[k]!r}: {shown})")
    return values
