"""Current profiles: what the cell is asked to do.

A :class:`Profile` is a sequence of sample times [s] and currents [A], current
positive on discharge. As in a cycler log, the current of sample ``k`` is the
current that flowed (constant) over the interval ``(t_{k-1}, t_k]`` ending at that
sample, and the voltage of sample ``k`` is read at ``t_k``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from socbounds.dataio import read_signals
from socbounds.errors import InputError


def as_float_array(values: object, name: str, what: str) -> np.ndarray:
    """``values`` as a float array, or an :class:`InputError` naming what is wrong."""
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what}: {name} must be numbers, got {values!r:.60}") from None


def check_time_and_values(time: np.ndarray, values: dict[str, np.ndarray], what: str) -> None:
    """Raise :class:`InputError` naming the first bad sample of a time series."""
    if time.ndim != 1 or time.size < 1:
        raise InputError(f"{what}: time must be a non-empty 1-D array")
    for name, arr in {"time": time, **values}.items():
        if arr.shape != time.shape:
            raise InputError(f"{what}: {name} has {arr.size} samples, time has {time.size}")
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            k = int(bad[0])
            raise InputError(
                f"{what}: {name} is not a finite number at sample {k} ({float(arr[k])!r})"
            )
    bad = np.flatnonzero(np.diff(time) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(
            f"{what}: time is not increasing at sample {k} "
            f"(t = {float(time[k])!r} s after {float(time[k - 1])!r} s)"
        )


@dataclass(frozen=True)
class Profile:
    """A current profile.

    Parameters
    ----------
    time : array_like
        Sample times [s], strictly increasing.
    current : array_like
        Current [A] at each sample, positive on discharge, held over the interval
        that ends at the sample.
    name : str
        Label used in figures and tables.
    """

    time: np.ndarray
    current: np.ndarray
    name: str = "profile"

    def __post_init__(self) -> None:
        what = f"profile {self.name!r}"
        time = as_float_array(self.time, "time", what)
        current = as_float_array(self.current, "current", what)
        check_time_and_values(time, {"current": current}, what)
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "current", current)

    def __len__(self) -> int:
        return self.time.size

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.time[-1] - self.time[0])

    def charge_throughput(self) -> float:
        """Net charge drawn over the profile [Ah] (held current, positive = discharge)."""
        return float(np.sum(self.current[1:] * np.diff(self.time)) / 3600.0)

    def to_frame(self) -> pd.DataFrame:
        """The profile as a DataFrame with columns ``Time [s]`` and ``Current [A]``."""
        return pd.DataFrame({"Time [s]": self.time, "Current [A]": self.current})

    # -- builders ----------------------------------------------------------------

    @classmethod
    def constant(
        cls, current: float, duration: float, dt: float = 1.0, name: str | None = None
    ) -> Profile:
        """Constant current [A] for ``duration`` seconds, sampled every ``dt``."""
        if not duration > 0 or not dt > 0:
            raise InputError(f"duration and dt must be positive, got {duration!r} and {dt!r}")
        time = np.arange(0.0, duration + 0.5 * dt, dt)
        return cls(time, np.full(time.shape, float(current)), name or f"constant {current:g} A")

    @classmethod
    def pulse(
        cls,
        capacity: float = 2.3,
        duration: float = 1800.0,
        dt: float = 1.0,
        discharge_c_rate: float = 1.0,
        charge_c_rate: float = 0.5,
    ) -> Profile:
        """The pulse cycle of ``spec/MODEL.md`` §8 (the paper's Fig. 3 reading).

        Period 180 s: 60 s discharge at 1C, 30 s rest, 60 s charge at 0.5C, 30 s
        rest, repeated for ``duration`` (30 min) seconds.

        Parameters
        ----------
        capacity : float
            Nominal capacity [Ah]; 1C is ``capacity`` amperes.
        """
        if not duration > 0 or not dt > 0:
            raise InputError(f"duration and dt must be positive, got {duration!r} and {dt!r}")
        time = np.arange(0.0, duration + 0.5 * dt, dt)
        # sample k's current flows over (t_{k-1}, t_k]: take the phase of that
        # interval's midpoint, so discharge covers (0, 60], charge (90, 150], and
        # sample 0 (before the start) is at rest
        phase = np.mod(time - 0.5 * dt, 180.0)
        current = np.zeros_like(time)
        current[phase < 60.0] = discharge_c_rate * capacity
        current[(phase >= 90.0) & (phase < 150.0)] = -charge_c_rate * capacity
        return cls(time, current, "pulse")

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        time_column: str | None = None,
        current_column: str | None = None,
        sign: str = "discharge",
        name: str | None = None,
    ) -> Profile:
        """Load a current profile from a CSV file.

        Parameters
        ----------
        path : str or Path
            CSV with a header row.
        time_column, current_column : str, optional
            Column names; by default the first column whose name starts with ``t``
            or contains ``time``, and the first containing ``I_`` or ``current``.
        sign : {"discharge", "charge"}
            What a positive current in the file means. Cycler logs are often
            positive on charge: pass ``sign="charge"`` for those.
        """
        signals = read_signals(path, {"time": time_column, "current": current_column}, sign)
        return cls(signals["time"], signals["current"], name or Path(path).stem)
