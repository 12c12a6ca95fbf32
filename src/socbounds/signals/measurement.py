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

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from socbounds.errors import InputError
from socbounds.signals.io import read_extras, read_signals, sign_factor
from socbounds.signals.profile import as_float_array, check_time_and_values

if TYPE_CHECKING:
    import pandas as pd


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
        what = f"measurement {self.name!r}"
        values = {
            "current": as_float_array(self.current, "current", what),
            "voltage": as_float_array(self.voltage, "voltage", what),
        }
        for extra in ("temperature", "discharge_capacity"):
            if getattr(self, extra) is not None:
                values[extra] = as_float_array(getattr(self, extra), extra, what)
        time = as_float_array(self.time, "time", what)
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
        sign: str = "discharge",
        time_column: str | None = None,
        current_column: str | None = None,
        voltage_column: str | None = None,
        name: str | None = None,
        check_sign: bool = True,
    ) -> Measurement:
        """Load telemetry from a CSV, Parquet (``.parquet``) or MATLAB (``.mat``) file.

        Parameters
        ----------
        path : str or Path
            The file; the reader follows the suffix.
        sign : {"discharge", "charge"}
            What a positive current in the file means.
        time_column, current_column, voltage_column : str, optional
            Column names of a table (CSV/Parquet); found by name when not given.
        name : str, optional
            Label; default the file name without suffix.
        check_sign : bool
            Refuse a record whose voltage answers current steps with the opposite
            sign (:func:`socbounds.signals.sign.check_current_sign`).

        Notes
        -----
        A ``.mat`` file is read by :func:`socbounds.signals.matlab.read_mat` (fields
        found by name, temperature and the charge counter kept, repeated time rows
        dropped); a table may carry ``Temperature [K]`` and ``Discharge capacity
        [A.h]`` columns, which are kept too.
        """
        from socbounds.signals.sign import check_current_sign

        path = Path(path)
        label = name or path.stem
        start = None
        if path.suffix.lower() == ".mat":
            from socbounds.signals.matlab import read_mat

            frame, start = read_mat(path, sign=sign)
            signals = {key: frame[col].to_numpy() for key, col in (
                ("time", "Time [s]"), ("current", "Current [A]"), ("voltage", "Voltage [V]"))}
            extras = {key: frame[col].to_numpy() if col in frame else None for key, col in (
                ("temperature", "Temperature [K]"),
                ("discharge_capacity", "Discharge capacity [A.h]"))}
        else:
            columns = {"time": time_column, "current": current_column, "voltage": voltage_column}
            signals = read_signals(path, columns, sign)
            extras = read_extras(path, {"temperature": "Temperature [K]",
                                        "discharge_capacity": "Discharge capacity [A.h]"})
            if extras["discharge_capacity"] is not None:
                extras["discharge_capacity"] = sign_factor(sign) * extras["discharge_capacity"]
        meas = cls(signals["time"], signals["current"], signals["voltage"], label,
                   start_time=start, **extras)
        if check_sign:
            check_current_sign(meas.current, meas.voltage, sign, str(path))
        return meas

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        time_column: str | None = None,
        current_column: str | None = None,
        voltage_column: str | None = None,
        sign: str = "discharge",
        name: str | None = None,
    ) -> Measurement:
        """Load telemetry from a CSV file with a header row.

        Parameters
        ----------
        path : str or Path
            The file.
        time_column, current_column, voltage_column : str, optional
            Column names; found by name (``Time [s]``, ``t_s``, ``Current [A]``,
            ``I_A...``, ``Voltage [V]``, ``V_V``...) when not given.
        sign : {"discharge", "charge"}
            What a positive current in the file means.
        """
        from socbounds.signals.sign import check_current_sign

        columns = {"time": time_column, "current": current_column, "voltage": voltage_column}
        signals = read_signals(path, columns, sign)
        meas = cls(signals["time"], signals["current"], signals["voltage"],
                   name or Path(path).stem)
        check_current_sign(meas.current, meas.voltage, sign, str(path))
        return meas
