"""What the estimator sees: sampled current and terminal voltage (and, if logged, more).

A cycler log may also carry the cell temperature and the tester's charge counter;
:meth:`Measurement.from_file` keeps them (``temperature``, ``discharge_capacity``)
and the wall-clock time of the first sample (``start_time``), which lets records of
one test split across files be joined (:func:`socbounds.signals.join.join_records`).
Files are CSV, Parquet or MATLAB ``.mat`` (:mod:`socbounds.signals.matlab`); every
reader checks that the voltage answers the current with the sign it was told
(:mod:`socbounds.signals.sign`).
"""

from __future__ import annotations

import datetime
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from socbounds.checks import plain, real_number
from socbounds.errors import InputError, SocboundsError
from socbounds.signals.io import sign_factor
from socbounds.signals.plausibility import counted_charge
from socbounds.signals.profile import as_float_array, check_time_and_values

if TYPE_CHECKING:
    import pandas as pd


def _time_seconds(time: object, what: str) -> tuple[np.ndarray, float | None]:
    """Sample times as seconds; date-times (NumPy's, pandas' with or without a zone, or
    Python's) and durations read as a typed time column is
    (:func:`socbounds.signals.timestamps.time_axis`): date-times count from the first one,
    which is returned as the wall-clock start."""
    arr = np.asarray(time)
    kind = getattr(getattr(time, "dtype", None), "kind", arr.dtype.kind)
    dated = arr.dtype == object and arr.size > 0 and all(
        isinstance(x, datetime.datetime | np.datetime64) for x in arr.ravel())
    if arr.size and (kind in ("M", "m") or arr.dtype.kind in "Mm" or dated):
        import pandas as pd

        from socbounds.signals.timestamps import time_axis

        axis = time_axis(pd.Series(arr.ravel() if dated else time), "time", None, what)
        return axis.seconds, axis.start_time
    return as_float_array(time, "time", what), None


@dataclass(frozen=True)
class Measurement:
    """Telemetry of one cell: sample times, current and terminal voltage.

    Parameters
    ----------
    time : array_like
        Sample times [s], strictly increasing.
    current : array_like
        Current [A], positive on discharge; sample ``k``'s current flowed over the
        interval ``(t_{k-1}, t_k]``.
    voltage : array_like
        Terminal voltage [V] read at each sample time.
    name : str
        Label.
    temperature : array_like, optional
        Cell temperature [K] per sample.
    discharge_capacity : array_like, optional
        The tester's charge counter [Ah], increasing on discharge (any offset).
    start_time : float, optional
        Wall-clock time of the first sample (POSIX seconds).
    """

    time: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    name: str = "measurement"
    temperature: np.ndarray | None = None
    discharge_capacity: np.ndarray | None = None
    start_time: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise InputError(f"a measurement's name must be text, got {plain(self.name)}")
        what = f"measurement {self.name!r}"
        if self.start_time is not None:
            try:
                start_time = real_number(self.start_time, f"{what}: start_time (POSIX seconds)")
            except SocboundsError as exc:  # the record's, as its other fields' errors are
                raise InputError(str(exc)) from None
            object.__setattr__(self, "start_time", start_time)
        values = {
            "current": as_float_array(self.current, "current", what),
            "voltage": as_float_array(self.voltage, "voltage", what),
        }
        for extra in ("temperature", "discharge_capacity"):
            if getattr(self, extra) is not None:
                values[extra] = as_float_array(getattr(self, extra), extra, what)
        time, start = _time_seconds(self.time, what)
        if start is not None and self.start_time is None:
            object.__setattr__(self, "start_time", start)
        check_time_and_values(time, values, what)
        object.__setattr__(self, "time", time)
        for key, arr in values.items():
            object.__setattr__(self, key, arr)
        if self.temperature is not None and not (self.temperature > 0).all():
            k = int(np.flatnonzero(~(self.temperature > 0))[0])
            raise InputError(f"{what}: temperature must be in kelvin (> 0), got "
                             f"{float(self.temperature[k])!r} at sample {k}")

    def __len__(self) -> int:
        return self.time.size

    def counted_soc(self, start_soc: float, capacity: float) -> np.ndarray:
        """Coulomb-counted cell SOC from ``start_soc`` at the first sample.

        ``start_soc - Q(t) / capacity`` with ``Q`` the logged discharge capacity
        (the tester's charge counter) when there is one, else the current integrated
        as the plant and the observer hold it (each sample's current over the
        interval that ends at it).

        Parameters
        ----------
        start_soc : float
            Cell SOC at the first sample (1.0: the record starts full).
        capacity : float
            The capacity the SOC counts against [Ah].
        """
        start_soc = real_number(start_soc, "start_soc")
        capacity = real_number(capacity, "capacity [Ah]")
        if not 0.0 <= start_soc <= 1.0 or not capacity > 0:
            raise InputError(f"counted SOC needs a start_soc in [0, 1] and a capacity > 0 Ah, "
                             f"got {start_soc:g} and {capacity:g}")
        if self.discharge_capacity is not None:
            charge = self.discharge_capacity - self.discharge_capacity[0]
        else:
            charge = counted_charge(self.time, self.current)
        return start_soc - charge / capacity

    def to_frame(self) -> pd.DataFrame:
        """Columns ``Time [s]``, ``Current [A]``, ``Voltage [V]`` (and the logged extras)."""
        import pandas as pd

        frame = pd.DataFrame(
            {"Time [s]": self.time, "Current [A]": self.current, "Voltage [V]": self.voltage}
        )
        if self.temperature is not None:
            frame["Temperature [K]"] = self.temperature
        if self.discharge_capacity is not None:
            frame["Discharge capacity [A.h]"] = self.discharge_capacity
        return frame

    @classmethod
    def from_file(
        cls,
        path: str | Path,
        *,
        sign: str | None = None,
        time_column: str | None = None,
        current_column: str | None = None,
        voltage_column: str | None = None,
        units: dict[str, str | None] | None = None,
        name: str | None = None,
        check_sign: bool = True,
        cell: Any = None,
    ) -> Measurement:
        """Load telemetry from a table (CSV, TSV, Parquet, cycler exports) or a ``.mat`` file.

        The import rules (separators, formats, columns, units, timestamps, signs,
        plausibility) are those of :func:`socbounds.signals.reader.read_record`, listed
        in ``docs/telemetry.md``.

        Parameters
        ----------
        path : str or Path
            The file; the reader follows the suffix and the content.
        sign : {"discharge", "charge"}, optional
            What a positive current in the file means. Default: the format's
            convention (the Battery Data Format, Arbin, Neware and BioLogic are
            positive on charge, converted with a
            :class:`~socbounds.signals.notices.TelemetryWarning`; Maccor's state
            column gives the direction), else positive on discharge.
        time_column, current_column, voltage_column : str, optional
            Column names of a table; chosen by name when not given (an ambiguous
            choice is an error naming the candidates).
        units : dict, optional
            Signal (``"time"``, ``"current"``, ``"voltage"``) -> unit (``"ms"``,
            ``"h"``, ``"mA"``, ``"mV"``...), overriding the column names.
        name : str, optional
            Label; default the file name without suffix.
        check_sign : bool
            Refuse a record whose voltage answers current steps with the opposite
            sign (:func:`socbounds.signals.sign.check_current_sign`).
        cell : CellParameters, optional
            Also check the record against the cell (voltage scale, charge moved:
            :func:`socbounds.signals.plausibility.check_against_cell`).

        Notes
        -----
        A ``.mat`` file is read by :func:`socbounds.signals.matlab.read_mat` (fields
        found by name, temperature and the charge counter kept, repeated time rows
        dropped); a table may carry ``Temperature [K]`` and ``Discharge capacity
        [A.h]`` columns, which are kept too.
        """
        from socbounds.signals.plausibility import check_against_cell
        from socbounds.signals.reader import (
            check_sampling,
            read_extras,
            read_record,
            unit_options,
        )
        from socbounds.signals.sign import check_current_sign
        from socbounds.signals.units import unit_factor

        path = Path(path)
        label = name or path.stem
        start = None
        used = sign or "discharge"
        if path.suffix.lower() == ".mat":
            from socbounds.signals.matlab import read_mat

            named = [k for k, v in (("time_column", time_column),
                                    ("current_column", current_column),
                                    ("voltage_column", voltage_column)) if v]
            if named:
                raise InputError(f"{path}: {', '.join(named)} apply to tables; a .mat file's "
                                 "fields are found by name (units: SI unless stated)")
            stated = unit_options(units)  # before any work
            frame, start = read_mat(path, sign=used)
            signals = {key: frame[col].to_numpy() for key, col in (
                ("time", "Time [s]"), ("current", "Current [A]"), ("voltage", "Voltage [V]"))}
            for key, unit in stated.items():  # a .mat file is in SI unless stated
                signals[key] = unit_factor(unit, key, f"{path}: units[{key!r}]") * signals[key]
            read_in: Mapping[str, str | None] = stated
            from socbounds.signals.plausibility import check_record

            check_record(signals["time"], signals["current"], signals["voltage"], {},
                         read_in, str(path))
            if "time" not in stated:  # hours, or MATLAB's datenums, read as seconds
                check_sampling(signals["time"], frame.attrs["time field"], path)
            extras = {key: frame[col].to_numpy() if col in frame else None for key, col in (
                ("temperature", "Temperature [K]"),
                ("discharge_capacity", "Discharge capacity [A.h]"))}
        else:
            columns = {"time": time_column, "current": current_column, "voltage": voltage_column}
            record = read_record(path, columns, sign=sign, units=units)
            signals, start, used = record.signals, record.start_time, record.sign
            read_in = record.units
            extras = read_extras(record.frame, path, {
                "temperature": "Temperature [K]",
                "discharge_capacity": "Discharge capacity [A.h]"}, gaps=("temperature",))
            if extras["discharge_capacity"] is not None and used in ("discharge", "charge"):
                extras["discharge_capacity"] = sign_factor(used) * extras["discharge_capacity"]
        if extras["temperature"] is not None:
            extras["temperature"] = _filled(signals["time"], extras["temperature"], path)
        meas = cls(signals["time"], signals["current"], signals["voltage"], label,
                   start_time=start, **extras)
        if check_sign:
            check_current_sign(meas.current, meas.voltage,
                               used if used in ("discharge", "charge") else "discharge",
                               str(path))
        if cell is not None:
            check_against_cell(meas.time, meas.current, meas.voltage, cell, str(path),
                               read_in, used if used in ("discharge", "charge") else "discharge")
        return meas

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        time_column: str | None = None,
        current_column: str | None = None,
        voltage_column: str | None = None,
        sign: str | None = None,
        name: str | None = None,
    ) -> Measurement:
        """Load telemetry from a table with a header row (as :meth:`from_file`).

        Parameters
        ----------
        path : str or Path
            The file.
        time_column, current_column, voltage_column : str, optional
            Column names; chosen by name (``Time [s]``, ``t_s``, ``Current [A]``,
            ``I_A...``, ``Voltage [V]``, ``V_V``...) when not given.
        sign : {"discharge", "charge"}, optional
            What a positive current in the file means (default as in :meth:`from_file`).
        """
        return cls.from_file(path, sign=sign, time_column=time_column,
                             current_column=current_column, voltage_column=voltage_column,
                             name=name)

    @classmethod
    def from_pybamm(cls, solution: Any, *, name: str | None = None) -> Measurement:
        """The time, current and voltage of a ``pybamm.Solution`` (needs PyBaMM).

        PyBaMM's current is positive on discharge, as socbounds'. Where a solution
        repeats a time (at the boundary of two experiment steps), the first sample
        is kept: it ends the step before, whose current flowed over the interval up
        to it. The cell temperature is kept when the solution has it.
        """
        from socbounds.signals.solution import measurement_arrays

        arrays = measurement_arrays(solution)
        return cls(arrays["time"], arrays["current"], arrays["voltage"], name or "pybamm",
                   temperature=arrays.get("temperature"))


def as_measurement(data: Any, name: str = "measurement") -> Measurement:
    """``data`` as a :class:`Measurement`: itself, or a ``pybamm.Solution`` converted.

    Raises
    ------
    InputError
        For anything else, naming what was given and what is accepted.
    """
    if isinstance(data, Measurement):
        return data
    if type(data).__module__.split(".")[0] == "pybamm" and hasattr(data, "t"):
        return Measurement.from_pybamm(data)
    raise InputError(f"{name} must be a Measurement or a pybamm.Solution, got "
                     f"{type(data).__name__} (read a file with sb.Measurement.from_file, or give "
                     "the arrays to sb.Measurement)")


def _filled(time: np.ndarray, temperature: np.ndarray, path: Path) -> np.ndarray | None:
    """A temperature log with missing samples (a thermocouple's drop-out) filled between
    its neighbours, with a note (it is kept beside the estimate, not used by it); one
    with none read is left out, with a note."""
    from socbounds.signals.notices import notice

    missing = ~np.isfinite(temperature)
    if not missing.any():
        return temperature
    if missing.all():
        notice(f"{path}: the temperature holds no number: read without it")
        return None
    notice(f"{path}: {int(missing.sum())} temperature samples are missing (the first at "
           f"sample {int(np.flatnonzero(missing)[0])}): filled between their neighbours (the "
           "temperature is kept beside the estimate, not used by it)")
    return np.interp(time, time[~missing], temperature[~missing])

