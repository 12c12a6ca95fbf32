"""Vehicle speed schedules (:class:`SpeedTrace`): read, measured, repeated.

Speeds are in m/s; a CSV's speed unit is read from its column name (``speed_mph``,
``Speed [km/h]``...) or given explicitly.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from socbounds.checks import whole_number
from socbounds.errors import InputError
from socbounds.signals.io import find_column, numeric_column, read_csv
from socbounds.signals.profile import check_time_and_values

#: one mile per hour [m/s]
MPH = 0.44704
#: one kilometre per hour [m/s]
KMH = 1.0 / 3.6
#: one mile [m]
MILE = 1609.344

#: speed units accepted by :meth:`SpeedTrace.from_csv`, as factors to m/s
SPEED_UNITS = {"mph": MPH, "km/h": KMH, "m/s": 1.0}
_UNIT_ALIASES = {
    "mph": "mph",
    "mi/h": "mph",
    "km/h": "km/h",
    "kmh": "km/h",
    "kph": "km/h",
    "kmph": "km/h",
    "m/s": "m/s",
    "mps": "m/s",
    "ms": "m/s",
}
# unit inference from a column name: km/h first ("kmph" contains "mph"), then mph, m/s
_UNIT_PATTERNS = (
    ("km/h", re.compile(r"km\s*/\s*h|kmh|kph|km_h|kmph|km\s+h|kilomet")),
    ("mph", re.compile(r"mph|mi\s*/\s*h|mi_h|miles?\s*per\s*hour")),
    (
        "m/s",
        re.compile(r"m\s*/\s*s|mps|(?:^|[_\s\[(])m_s(?:$|[_\s\])])|met(?:er|re)s?\s*per\s*sec"),
    ),
)

_TIME_KEYS = ("time", "t_s", "t", "cycsecs", "secs", "seconds")
_SPEED_KEYS = ("speed", "velocity", "cycmps", "mph", "kph", "kmh", "mps", "v")


def _unit_factor(unit: str) -> tuple[str, float]:
    key = _UNIT_ALIASES.get(str(unit).strip().lower().replace(" ", ""))
    if key is None:
        raise InputError(f"unknown speed unit {unit!r}; use 'mph', 'km/h' or 'm/s'")
    return key, SPEED_UNITS[key]


def infer_speed_unit(column: str) -> str | None:
    """The speed unit a column name states (``"speed_mph"`` -> ``"mph"``), or None."""
    low = str(column).strip().lower()
    for unit, pattern in _UNIT_PATTERNS:
        if pattern.search(low):
            return unit
    return None


@dataclass(frozen=True)
class SpeedTrace:
    """A vehicle speed schedule.

    Parameters
    ----------
    time : array_like
        Sample times [s], strictly increasing, at least two samples.
    speed : array_like
        Vehicle speed [m/s] at each sample, >= 0.
    name : str
        Label, used to name the current profiles made from the trace.
    """

    time: np.ndarray
    speed: np.ndarray
    name: str = "trace"

    def __post_init__(self) -> None:
        time = np.asarray(self.time, dtype=float)
        speed = np.asarray(self.speed, dtype=float)
        what = f"speed trace {self.name!r}"
        check_time_and_values(time, {"speed": speed}, what)
        if time.size < 2:
            raise InputError(f"{what}: needs at least two samples, got {time.size}")
        bad = np.flatnonzero(speed < 0)
        if bad.size:
            k = int(bad[0])
            raise InputError(f"{what}: speed is negative at sample {k} ({speed[k]!r} m/s)")
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "speed", speed)

    def __len__(self) -> int:
        return self.time.size

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.time[-1] - self.time[0])

    @property
    def distance(self) -> float:
        """Distance driven [m], the trapezoid rule (mean speed per step).

        This is the distance the vehicle model drives. For a schedule that starts
        and ends at rest, as EPA schedules do, it equals the rectangle sum of the
        1 Hz speeds, which is how EPA quotes its distances.
        """
        return float(np.sum(0.5 * (self.speed[1:] + self.speed[:-1]) * np.diff(self.time)))

    @property
    def max_speed(self) -> float:
        """Maximum speed [m/s]."""
        return float(np.max(self.speed))

    @property
    def distance_mi(self) -> float:
        """Distance driven [mi]."""
        return self.distance / MILE

    @property
    def max_speed_mph(self) -> float:
        """Maximum speed [mph]."""
        return self.max_speed / MPH

    def repeat(self, n: int) -> SpeedTrace:
        """The trace driven ``n`` times back to back, named e.g. ``"UDDSx2"``.

        The copies are chained: the first sample of each later copy coincides with
        the last sample of the one before and is dropped, so the result lasts
        exactly ``n`` durations. For a trace that ends at the speed it starts with
        (every EPA schedule starts and ends at rest) the distance is exactly ``n``
        times the distance; otherwise the joining step runs from the final speed
        to the second speed of the trace.
        """
        n = whole_number(n, "repeats")
        if n == 1:
            return self
        t = self.time - self.time[0]
        times = [self.time]
        speeds = [self.speed]
        for i in range(1, n):
            times.append(self.time[0] + i * self.duration + t[1:])
            speeds.append(self.speed[1:])
        return SpeedTrace(np.concatenate(times), np.concatenate(speeds), f"{self.name}x{n}")

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        speed_column: str | None = None,
        unit: str | None = None,
        time_column: str | None = None,
        name: str | None = None,
    ) -> SpeedTrace:
        """Load a speed trace from a CSV file (``#`` lines are comments).

        Parameters
        ----------
        path : str or Path
            CSV file with a header row.
        speed_column : str, optional
            Speed column; by default the first whose name starts with or contains
            ``speed`` or ``velocity`` (or is ``mph``, ``kph``, ``mps``, ``v``...).
        unit : {"mph", "km/h", "m/s"}, optional
            Unit of the speed column. By default it is read from the column name
            (``speed_mph``, ``Speed [km/h]``, ``v_mps``, ``speed (m/s)``...); a
            column name that states no unit is an error.
        time_column : str, optional
            Time column [s]; by default the first named ``time``, ``t_s``, ``t`` or
            ``cycSecs``.
        name : str, optional
            Label; by default the file stem.

        Raises
        ------
        InputError
            Unreadable file, missing or non-numeric column, time not increasing,
            negative speed, or a unit that is unknown or cannot be inferred.
        """
        frame = read_csv(path)
        t_col = time_column or find_column(frame, path, _TIME_KEYS, "time")
        v_col = speed_column or _find_speed_column(frame, path, t_col)
        if unit is None:
            inferred = infer_speed_unit(v_col)
            if inferred is None:
                raise InputError(
                    f"{path}: cannot tell the unit of speed column {v_col!r} from its name; "
                    "pass unit='mph', 'km/h' or 'm/s'"
                )
            unit = inferred
        _, factor = _unit_factor(unit)
        return cls(
            numeric_column(frame, t_col, path),
            factor * numeric_column(frame, v_col, path),
            name or Path(path).stem,
        )


def _find_speed_column(frame: pd.DataFrame, path: str | Path, time_column: str) -> str:
    others = frame.drop(columns=[time_column], errors="ignore")
    if others.empty and not len(others.columns):
        raise InputError(f"{path}: no speed column found among {list(frame.columns)}")
    return find_column(others, path, _SPEED_KEYS, "speed")


def is_speed_file(path: str | Path) -> bool:
    """Whether a CSV file holds a speed trace: a speed column and no current column."""
    frame = read_csv(path)
    for keys, wanted in ((("current", "i_a", "i"), False), (_SPEED_KEYS, True)):
        try:
            find_column(frame, path, keys, "column")
        except InputError:
            return not wanted
        if not wanted:
            return False
    return True
