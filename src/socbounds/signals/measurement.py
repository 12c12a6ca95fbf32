"""What the estimator sees: sampled current and terminal voltage."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from socbounds.signals.io import read_signals
from socbounds.signals.profile import as_float_array, check_time_and_values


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
    """

    time: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    name: str = "measurement"

    def __post_init__(self) -> None:
        what = f"measurement {self.name!r}"
        values = {
            "current": as_float_array(self.current, "current", what),
            "voltage": as_float_array(self.voltage, "voltage", what),
        }
        time = as_float_array(self.time, "time", what)
        check_time_and_values(time, values, what)
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "current", values["current"])
        object.__setattr__(self, "voltage", values["voltage"])

    def __len__(self) -> int:
        return self.time.size

    def to_frame(self) -> pd.DataFrame:
        """Columns ``Time [s]``, ``Current [A]``, ``Voltage [V]``."""
        return pd.DataFrame(
            {"Time [s]": self.time, "Current [A]": self.current, "Voltage [V]": self.voltage}
        )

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
        columns = {"time": time_column, "current": current_column, "voltage": voltage_column}
        signals = read_signals(path, columns, sign)
        return cls(signals["time"], signals["current"], signals["voltage"],
                   name or Path(path).stem)
