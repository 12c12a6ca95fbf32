"""Current profiles: what the cell is asked to do.

A :class:`Profile` is a sequence of sample times [s] and currents [A], current
positive on discharge. As in a cycler log, the current of sample ``k`` is the
current that flowed (constant) over the interval ``(t_{k-1}, t_k]`` ending at that
sample, and the voltage of sample ``k`` is read at ``t_k``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from socbounds import defaults
from socbounds.checks import not_numbers, real_number, whole_number
from socbounds.errors import InputError, ParameterError

if TYPE_CHECKING:
    import pandas as pd


def as_float_array(values: object, name: str, what: str) -> np.ndarray:
    """``values`` as a float array, or an :class:`InputError` naming what is wrong.

    Text, booleans, date-times and masked samples are not numbers here.
    """
    if np.ma.isMaskedArray(values) and np.ma.getmaskarray(values).any():
        k = int(np.flatnonzero(np.ma.getmaskarray(values).ravel())[0])
        raise InputError(f"{what}: {name} is masked at sample {k}: drop or fill the masked "
                         "samples first")
    try:
        raw = np.asarray(values)
    except ValueError:  # rows of different lengths (numpy refuses a ragged array)
        raise InputError(f"{what}: {name} has rows of different lengths: give rows of "
                         "equal length (cells sampled at the same times), or one record "
                         "per cell") from None
    if raw.dtype == object and (got := not_numbers(raw)) is not None:
        raise InputError(f"{what}: {name} must be numbers, got {got}")
    if raw.dtype.kind not in "iuf":
        kinds = {"b": "booleans", "c": "complex numbers", "U": "text", "S": "text",
                 "M": "date-times", "m": "durations"}
        got = kinds.get(raw.dtype.kind)
        if got is not None:
            raise InputError(f"{what}: {name} must be numbers, got {got}")
    try:
        return np.asarray(values, dtype=float)
    except OverflowError:  # a Python int beyond any float
        raise InputError(f"{what}: {name} holds an integer too large for a float") from None
    except (TypeError, ValueError):
        raise InputError(f"{what}: {name} must be numbers, got {values!r:.60}") from None


#: the most samples a profile built here may hold (8 bytes each, per signal: 800 MB)
MAX_PROFILE_SAMPLES = 100_000_000


def _check_samples(count: float, what: str) -> None:
    if count > MAX_PROFILE_SAMPLES:
        raise InputError(f"{what} would take {count:.3g} samples, more than "
                         f"{MAX_PROFILE_SAMPLES:.0e}: sample it less often, or shorten it")


def _span(duration: object, dt: object) -> tuple[float, float]:
    """A builder's duration and sample interval [s], checked (numbers, positive, a
    number of samples that fits in memory)."""
    duration, dt = real_number(duration, "duration [s]"), real_number(dt, "dt [s]")
    if not duration > 0 or not dt > 0:
        raise InputError(f"duration and dt must be positive, got {duration:g} and {dt:g}")
    _check_samples(duration / dt, f"{duration:g} s every {dt:g} s")
    return duration, dt


def check_time_and_values(time: np.ndarray, values: dict[str, np.ndarray], what: str) -> None:
    """Raise :class:`InputError` naming the first bad sample of a time series."""
    if time.ndim != 1 or time.size < 1:
        raise InputError(f"{what}: time must be a non-empty 1-D array")
    for name, arr in {"time": time, **values}.items():
        if arr.shape != time.shape:
            raise InputError(f"{what}: {name} has shape {arr.shape}, time has {time.shape}"
                             if arr.size == time.size else
                             f"{what}: {name} has {arr.size} samples, time has {time.size}")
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
        import pandas as pd

        return pd.DataFrame({"Time [s]": self.time, "Current [A]": self.current})

    # -- operations ------------------------------------------------------------

    def repeat(self, n: int) -> Profile:
        """The profile run ``n`` times back to back, named e.g. ``"pulsex2"``.

        As :meth:`~socbounds.drivecycles.speed.SpeedTrace.repeat`: the copies are
        chained, the first sample of each later copy (which carries no charge: its
        current flowed before the profile starts) coincides with the last sample of the
        one before and is dropped, so the result lasts exactly ``n`` durations and
        draws exactly ``n`` times the charge.
        """
        n = whole_number(n, "repeats")
        _check_samples(n * (self.time.size - 1) + 1, f"{n} repeats of profile {self.name!r}")
        if n == 1:
            return self
        t = self.time - self.time[0]
        times = [self.time] + [self.time[0] + i * self.duration + t[1:] for i in range(1, n)]
        currents = [self.current] + [self.current[1:]] * (n - 1)
        return Profile(np.concatenate(times), np.concatenate(currents), f"{self.name}x{n}")

    def scale_to_net_fraction(self, fraction: float, capacity_Ah: float) -> Profile:
        """Scale a profile's current so that it removes ``fraction`` of capacity net.

        The paper's authors rescaled every drive-cycle profile to remove 40 % of the
        cell capacity net. The current is multiplied by one constant factor, so the
        shape, and the ratio of charge to discharge peaks, is kept.

        The profile's net charge (:meth:`charge_throughput`) must be of the sign of
        ``fraction`` and not close to zero.

        Parameters
        ----------
        fraction : float
            Net fraction of capacity to remove, in [-1, 1], not 0 (negative = the
            profile charges the cell net).
        capacity_Ah : float
            Cell capacity [Ah].

        Returns
        -------
        Profile
            Same times and name, scaled current; ``charge_throughput()`` equals
            ``fraction * capacity_Ah``.

        Raises
        ------
        ParameterError
            ``fraction`` or ``capacity_Ah`` out of range.
        InputError
            The profile's net charge is about zero or of the opposite sign.
        """
        fraction = real_number(fraction, "net fraction")
        if not 0 < abs(fraction) <= 1:
            raise ParameterError(f"net fraction must be in [-1, 0) or (0, 1], got {fraction!r}")
        capacity_Ah = real_number(capacity_Ah, "capacity_Ah")
        if not capacity_Ah > 0:
            raise ParameterError(f"capacity_Ah must be > 0, got {capacity_Ah!r}")
        net = self.charge_throughput()
        gross = float(np.sum(np.abs(self.current[1:]) * np.diff(self.time)) / 3600.0)
        if gross == 0 or abs(net) <= 1e-6 * gross:
            raise InputError(
                f"profile {self.name!r}: net charge is about zero ({net:.3g} Ah), "
                "it cannot be scaled to a net fraction of capacity"
            )
        if net * fraction < 0:
            direction = "discharges" if net > 0 else "charges"
            raise InputError(
                f"profile {self.name!r} {direction} the cell net ({net:.4g} Ah); "
                f"it cannot be scaled to a net fraction of {fraction:g}"
            )
        factor = fraction * capacity_Ah / net
        return Profile(self.time, self.current * factor, self.name)

    def append_rest(self, seconds: float, dt: float = 1.0) -> Profile:
        """Append ``seconds`` of zero current after the last sample, every ``dt`` s.

        The last rest step is shorter when ``seconds`` is not a multiple of ``dt``.
        The name is unchanged.
        """
        seconds = real_number(seconds, "rest")
        dt = real_number(dt, "rest time step")
        if seconds < 0:
            raise ParameterError(f"rest must be >= 0 s, got {seconds!r}")
        if not dt > 0:
            raise ParameterError(f"rest time step must be > 0 s, got {dt!r}")
        if seconds == 0:
            return self
        _check_samples(seconds / dt, f"a rest of {seconds:g} s every {dt:g} s")
        steps = np.arange(dt, seconds, dt)
        steps = steps[steps < seconds - 1e-9 * max(dt, seconds)]
        extra = self.time[-1] + np.append(steps, float(seconds))
        return Profile(
            np.concatenate([self.time, extra]),
            np.concatenate([self.current, np.zeros(extra.size)]),
            self.name,
        )

    # -- builders ----------------------------------------------------------------

    @classmethod
    def constant(
        cls, current: float, duration: float, dt: float = 1.0, name: str | None = None
    ) -> Profile:
        """Constant current [A] for ``duration`` seconds, sampled every ``dt``."""
        current = real_number(current, "current [A]")
        duration, dt = _span(duration, dt)
        time = np.arange(0.0, duration + 0.5 * dt, dt)
        return cls(time, np.full(time.shape, float(current)), name or f"constant {current:g} A")

    @classmethod
    def pulse(
        cls,
        capacity: float = defaults.PAPER_CAPACITY_AH,
        duration: float = 1800.0,
        dt: float = 1.0,
        discharge_c_rate: float = 1.0,
        charge_c_rate: float = 0.5,
    ) -> Profile:
        """The pulse cycle of the paper's Fig. 3, as read in ``docs/model.md``.

        Period 180 s: 60 s discharge at 1C, 30 s rest, 60 s charge at 0.5C, 30 s
        rest, repeated for ``duration`` (30 min) seconds.

        Parameters
        ----------
        capacity : float
            Nominal capacity [Ah]; 1C is ``capacity`` amperes.
        """
        capacity = real_number(capacity, "capacity [Ah]")
        discharge_c_rate = real_number(discharge_c_rate, "discharge_c_rate")
        charge_c_rate = real_number(charge_c_rate, "charge_c_rate")
        duration, dt = _span(duration, dt)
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
        sign: str | None = None,
        name: str | None = None,
    ) -> Profile:
        """Load a current profile from a table (CSV, TSV, Parquet, cycler exports).

        Parameters
        ----------
        path : str or Path
            CSV with a header row.
        time_column, current_column : str, optional
            Column names; by default the first column whose name starts with ``t``
            or contains ``time``, and the first containing ``I_`` or ``current``.
        sign : {"discharge", "charge"}, optional
            What a positive current in the file means. Default: the format's
            convention, stated in a warning (the Battery Data Format, Arbin, Neware,
            BioLogic are positive on charge), else discharge. Other cycler logs are
            often positive on charge: pass ``sign="charge"`` for those.

        Notes
        -----
        The import rules are those of :func:`socbounds.signals.reader.read_record`
        (``docs/telemetry.md``); a header-less two-column file (PyBaMM's drive
        cycles) is time and current.
        """
        from socbounds.signals.reader import read_signals  # pandas: not at import

        signals = read_signals(path, {"time": time_column, "current": current_column}, sign)
        return cls(signals["time"], signals["current"], name or Path(path).stem)

    @classmethod
    def from_experiment(
        cls, experiment: object, *, dt: float = 1.0, capacity: float | None = None,
        name: str | None = None,
    ) -> Profile:
        """The current profile of a ``pybamm.Experiment`` of constant-current and rest steps.

        Parameters
        ----------
        experiment : pybamm.Experiment
            Steps such as ``"Discharge at 1 A for 10 minutes"``, ``"Rest for 5
            minutes"``, ``"Charge at C/2 for 1 hour"``.
        dt : float
            Sampling period [s] of a step that states none (the step's ``period``, else
            the experiment's, wins).
        capacity : float, optional
            Capacity [Ah] that turns C-rates into amperes (e.g. ``cell.Q_nom``).
        name : str, optional
            Label; default ``"experiment"``.

        Raises
        ------
        InputError
            A step a profile cannot represent (voltage or power control, a
            termination such as ``until 3 V``, no duration), named.
        """
        from socbounds.signals.experiment import experiment_arrays

        time, current = experiment_arrays(experiment, dt=dt, capacity=capacity)
        return cls(time, current, name or "experiment")

