"""From a table on disk to signals in SI, positive on discharge: the import rules in one place.

1. the table is read (:func:`socbounds.signals.io.read_csv`: separators, decimal
   commas, comment lines, preambles, Parquet, BioLogic text, header-less files);
2. its format is recognised (:mod:`socbounds.signals.cyclers`), which fixes the sign
   convention when the caller gives none;
3. each signal's column is the one named by the caller, else chosen by name
   (:mod:`socbounds.signals.columns`: an ambiguous choice is an error);
4. units: the caller's (``units={"current": "mA"}``), else the column name's, else SI
   (:mod:`socbounds.signals.units`); the time column may hold Unix times, ISO
   date-times or ``h:mm:ss`` text (:mod:`socbounds.signals.timestamps`);
5. the sign: Maccor's state column, else ``sign``, else the format's convention
   (stated in a :class:`~socbounds.signals.notices.TelemetryWarning`);
6. gross unit mistakes are refused (:mod:`socbounds.signals.plausibility`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from socbounds.errors import InputError
from socbounds.signals.columns import OPTION, choose_column
from socbounds.signals.cyclers import Format, detect_format, state_direction
from socbounds.signals.io import numeric_column, read_csv, sign_factor
from socbounds.signals.notices import notice
from socbounds.signals.timestamps import EXCEL_SPAN, TimeAxis, is_a_step_beside, time_axis
from socbounds.signals.units import CLOCK, stated_unit, unit_factor

#: signals a reader may be asked for
SIGNALS = ("time", "current", "voltage")


@dataclass(frozen=True)
class Record:
    """Signals read from a table.

    Attributes
    ----------
    signals : dict
        ``"time"`` [s], ``"current"`` [A, positive on discharge], ``"voltage"`` [V] (those asked).
    columns : dict
        Signal -> the column it was read from.
    start_time : float or None
        Wall-clock time of the first sample (POSIX s) when the time column was absolute.
    format : str
        The recognised format (``"table"`` for a plain one).
    sign : str
        What a positive current in the file was taken to mean (``"state column"`` for Maccor).
    frame : pandas.DataFrame
        The table as read (for optional columns).
    units : dict
        Signal -> the unit it was read in (lower case; None: SI).
    """

    signals: dict[str, np.ndarray]
    columns: dict[str, str]
    start_time: float | None
    format: str
    sign: str
    frame: pd.DataFrame = field(repr=False)
    #: signal -> the unit it was read in (lower case; None: SI)
    units: dict[str, str | None] = field(default_factory=dict)


def _unit_option(signal: str, given: str) -> str:
    """A unit option, checked, in lower case (``h:mm:ss`` for a clock)."""
    key = given.strip().lower()
    if signal == "time" and key in (CLOCK, "hh:mm:ss", "h:min:s"):
        return CLOCK
    unit_factor(key, signal, f"the {signal} unit option")
    return key


def unit_options(units: Mapping[str, str | None] | None) -> dict[str, str]:
    """The caller's unit options, checked and normalised (lower case; ``h:mm:ss`` for a
    clock), for the signals that have one."""
    for key in units or {}:
        if key not in SIGNALS:
            raise InputError(f"units: unknown signal {key!r} (one of {', '.join(SIGNALS)})")
    return {signal: _unit_option(signal, given) for signal, given in (units or {}).items()
            if given is not None}


@dataclass(frozen=True)
class ReadPlan:
    """What to read from a table, decided once from its column names.

    Attributes
    ----------
    format : Format
        The recognised format.
    columns : dict
        Signal -> the column it is read from.
    units : dict
        Signal -> the unit stated (by an option or the column's name), or None.
    """

    format: Format
    columns: dict[str, str]
    units: dict[str, str | None]
    #: a column of dates whose times of day are the time column's (a BMS or spreadsheet
    #: export's separate Date and Time), or None
    date_column: str | None = None


def plan_record(names: list[str], columns: dict[str, str | None],
                units: dict[str, str | None] | None, sign: str | None,
                path: str | Path) -> ReadPlan:
    """The columns and units of the signals named in ``columns`` (steps 2-4 of the rules)."""
    if sign is not None:
        sign_factor(sign)
    options = unit_options(units)
    fmt = detect_format(names, path)
    chosen: dict[str, str] = {}
    for signal, column in columns.items():
        if column is not None and column not in names:
            raise InputError(f"{path}: has no column {column!r} (columns: {names})")
        chosen[signal] = column or choose_column(names, signal, path)
        twins = [n for n in names if n.startswith(f"{chosen[signal]}.")
                 and n[len(chosen[signal]) + 1:].isdigit()]
        if twins and column is None:  # a table reader numbers a repeated header's columns
            raise InputError(
                f"{path}: the columns {', '.join(map(repr, [chosen[signal], *twins]))} look "
                f"like one header repeated: which is the {signal} is not known; pick one "
                f"with {OPTION[signal]} (its name as read), or give the columns distinct "
                "names"
            )
    _check_distinct(chosen, path)
    stated = {signal: options.get(signal) or stated_unit(column, signal)[1]
              for signal, column in chosen.items()}
    dates = [n for n in names if n.strip().lower() == "date" and n != chosen.get("time")]
    date_column = dates[0] if len(dates) == 1 and "time" in chosen \
        and not _elapsed_name(chosen["time"]) else None
    return ReadPlan(fmt, chosen, stated, date_column)


#: words of a time column's name that say it counts elapsed time (``Test Time``,
#: ``Step_Time``, ``RunTime``): never a time of day to put after a date
_ELAPSED_WORDS = {"test", "step", "elapsed", "total", "run", "relative", "rel", "cycle",
                  "duration", "since", "cumulative", "runtime", "testtime", "steptime",
                  "totaltime", "reltime"}


def _elapsed_name(column: str) -> bool:
    """Whether a time column's name (its unit left out) says it counts elapsed time."""
    words = re.findall(r"[A-Z]?[a-z]+|[A-Z]+(?![a-z])", stated_unit(column, "time")[0])
    return any(word.lower() in _ELAPSED_WORDS for word in words)


def _check_distinct(chosen: dict[str, str], path: str | Path) -> None:
    """Refuse one column read as two signals (``--current-column v --voltage-column v``)."""
    seen: dict[str, str] = {}
    for signal, column in chosen.items():
        if column in seen:
            first = seen[column]
            raise InputError(
                f"{path}: column {column!r} would be read as both the {first} and the "
                f"{signal}: give each its own column ({OPTION.get(first, first)}, "
                f"{OPTION.get(signal, signal)})"
            )
        seen[column] = signal


def read_planned(plan: ReadPlan, frame: pd.DataFrame, sign: str | None,
                 path: str | Path, *, like: TimeAxis | None = None,
                 ) -> tuple[dict[str, np.ndarray], TimeAxis | None, str]:
    """The planned signals of ``frame`` (a whole table or a chunk of one): SI, signed
    positive on discharge; with the time axis read and what a positive current meant.
    ``like``: the time axis of the file's first rows (a chunk's dates keep its day and
    month order)."""
    signals: dict[str, np.ndarray] = {}
    axis = None
    for signal, column in plan.columns.items():
        unit = plan.units[signal]
        if signal == "time":
            times, name, joined = time_text(plan, frame)
            axis = time_axis(times, name, unit, path,
                             order=None if like is None else like.order)
            if joined:
                assert plan.date_column is not None
                check_day_jumps(axis.seconds, plan.date_column, column, path)
            signals["time"] = axis.seconds
            continue
        values = numeric_column(frame, column, path)
        scale = 1.0 if unit is None else unit_factor(unit, signal, f"{path}: column {column!r}")
        signals[signal] = scale * values
    used = "discharge"
    if "current" in signals:
        used = _signed(signals, frame, plan.format, sign, path)
    return signals, axis, used


#: a time of day (hours 0-23) and a date with no time in it
_TIME_OF_DAY = r"(?:[01]?\d|2[0-3]):[0-5]\d(?::[0-5]\d(?:[.,]\d+)?)?(?:\s*[AaPp][Mm])?"
_DATE_ONLY = r"\d{1,4}[-/.]\d{1,2}[-/.]\d{1,4}"
#: a date-time at midnight written after a date (``2024-05-01 00:00:00``: a spreadsheet's
#: date cell as text): still a date alone
_MIDNIGHT = r"(?:[ T](?:0?0:00(?::00(?:[.,]0+)?)?|12:00(?::00)?\s*[Aa][Mm]))?"


def time_text(plan: ReadPlan, frame: pd.DataFrame) -> tuple[pd.Series, str, bool]:
    """The time column of ``frame`` as read, its name for messages, and whether it was
    joined to the plan's date column (times of day beside dates: one date-time)."""
    column = plan.columns["time"]
    times = frame[column]
    if plan.date_column is None or not _times_of_day(times) \
            or not _dates_only(frame[plan.date_column]):
        return times, column, False
    dates = frame[plan.date_column].astype(str).str.strip() \
        .str.replace(f"{_MIDNIGHT}$", "", regex=True)
    joined = dates + " " + times.astype(str).str.strip()
    return joined, f"{plan.date_column}' and '{column}", True


def _times_of_day(values: pd.Series) -> bool:
    """Whether a column holds times of day as text (``23:45:00``, ``11:45 PM``)."""
    return (values.dtype == object or pd.api.types.is_string_dtype(values.dtype)) \
        and bool(values.astype(str).str.strip().str.fullmatch(_TIME_OF_DAY).all())


def check_day_jumps(time: np.ndarray, date_column: str, column: str,
                    path: str | Path) -> None:
    """Refuse a date column's dates put before a time column that counts elapsed time.

    Where the date changes, such a time goes on by its step instead of starting a new day
    (``23:59:59`` then ``00:00:00``), and the date-times jump a day plus that step. A jump
    of one to two days whose excess over a day matches the step before or after it
    (to 1 %, or half a second) is taken for one: a true outage of a day ends at any time.
    """
    steps = np.diff(time)
    excess = steps - 86400.0
    jumped = np.flatnonzero((excess > 0) & (excess < 86400.0)
                            & is_a_step_beside(excess, steps, 0.5))
    if jumped.size:
        k = int(jumped[0]) + 1
        raise InputError(
            f"{path}: where {date_column!r} changes (at sample {k}) the times in "
            f"{column!r} go on instead of starting a new day, and the date-times jump "
            f"{steps[k - 1]:.0f} s forward: {column!r} looks like an elapsed time, "
            f"not the time of day; drop or rename {date_column!r} to read {column!r} alone")


def _dates_only(values: pd.Series) -> bool:
    """Whether a column holds dates with no time of day (``2024-05-01``, ``01.05.2024``,
    ``2024-05-01 00:00:00``)."""
    return bool(values.astype(str).str.strip().str.fullmatch(_DATE_ONLY + _MIDNIGHT).all())


def check_planned(plan: ReadPlan, signals: dict[str, np.ndarray], names: list[str],
                  path: str | Path, units: Mapping[str, str | None] | None = None) -> None:
    """The checks of a record's first samples (or all): increasing time, plausible units
    (``units``: those stated by an option, which the sampling check takes as said)."""
    from socbounds.signals.plausibility import check_record

    if "time" in signals:
        check_increasing(signals["time"], plan.columns["time"], names, path)
    check_record(signals.get("time", np.zeros(0)), signals.get("current", np.zeros(0)),
                 signals.get("voltage"), plan.columns, plan.units, str(path))
    if "time" in signals and not (units or {}).get("time"):
        check_sampling(signals["time"], plan.columns["time"], path, plan.units.get("time"))


def absolute_notice(axis: TimeAxis, column: str, path: str | Path) -> None:
    """Say that a time column of absolute times is read relative to the first sample."""
    if axis.kind.startswith(("unix", "date-time", "excel")):
        notice(f"{path}: column {column!r} holds absolute times ({axis.kind}); "
               "read as seconds since the first sample")


def read_record(
    path: str | Path,
    columns: dict[str, str | None],
    *,
    sign: str | None = None,
    units: dict[str, str | None] | None = None,
) -> Record:
    """Read the signals named in ``columns`` (keys from :data:`SIGNALS`) from a table.

    Parameters
    ----------
    path : str or Path
        CSV/TSV/Parquet/BioLogic text (or, with galvani, ``.mpr``).
    columns : dict
        Signal -> column name, or None to choose it by name.
    sign : {"discharge", "charge"}, optional
        What a positive current in the file means; default the format's convention.
    units : dict, optional
        Signal -> unit (``"mA"``, ``"min"``...), overriding what the column name says.
    """
    if sign is not None:
        sign_factor(sign)
    frame = read_csv(path)
    names = [str(c) for c in frame.columns]
    plan = plan_record(names, columns, units, sign, path)
    signals, axis, used = read_planned(plan, frame, sign, path)
    start = None
    if axis is not None:
        start = axis.start_time
        absolute_notice(axis, plan.columns["time"], path)
    check_planned(plan, signals, names, path, units)
    return Record(signals, plan.columns, start, plan.format.name, used, frame, plan.units)


#: a median sample interval below this [s] suggests hours or minutes read as seconds
FAST_SAMPLING = 1e-3
#: a unitless time from Excel's span of serial dates stepping by less than this is taken
#: for days (0.05 d = 72 min; as seconds it would be a logger above 20 Hz, 7-20 h into a
#: test): refused, asking for the unit
EXCEL_STEP = 0.05
#: MATLAB's datenums (days since year 0) of 1970-01-01 and 2100-01-01
DATENUM_SPAN = (719529.0, 767011.0)


def check_sampling(seconds: np.ndarray, column: str, path: str | Path,
                   named: str | None = None) -> None:
    """A time column whose samples come faster than 1 kHz: refuse (hours or minutes read
    as seconds, under no unit or under its name's; ``named``: the unit its name states).
    Without a unit, Excel's serial dates and MATLAB's datenums (days) are named."""
    if seconds.size <= 2:
        return
    step = float(np.median(np.diff(seconds)))
    if named is None and 0 < step < EXCEL_STEP:
        for (low, high), what in ((EXCEL_SPAN, "Excel's serial dates (days since "
                                   "1899-12-30)"), (DATENUM_SPAN, "MATLAB's datenums (days "
                                                    "since year 0)")):
            if low <= seconds[0] <= high:
                raise InputError(
                    f"{path}: the time column {column!r} states no unit, starts at "
                    f"{float(seconds[0]):.10g} and its median sample interval is {step:.3g}: "
                    f"{what}? state the unit: --time-unit d"
                )
    if 0 < step < FAST_SAMPLING:
        said = "states no unit" if named is None else f"says {named}"
        raise InputError(
            f"{path}: the time column {column!r} {said} and its median sample interval is "
            f"{step:.3g} s, faster than cyclers log: hours or minutes read as seconds? "
            "state the unit it holds: --time-unit h (or min, or s to keep it)"
        )


def check_increasing(seconds: np.ndarray, column: str, names: list[str],
                     path: str | Path, first: int = 0, start: float | None = None) -> None:
    """A time axis that is not increasing: an error naming the sample (``first``: the
    sample number of ``seconds[0]``, so that chunks count from the file's first;
    ``start``: the record's first time, if before ``seconds[0]``) and the likely cause:
    another time column to pick, a per-step time restarting, a local clock set back an
    hour (daylight saving), a time of day past midnight."""
    from socbounds.signals.columns import STEP_WORDS, base_name, is_clock

    back = np.flatnonzero(np.diff(seconds) <= 0)
    if not back.size:
        return
    j = int(back[0]) + 1
    k = first + j
    now, before = float(seconds[j]), float(seconds[j - 1])
    lowest = float(seconds[0]) if start is None else start  # the record's first, so far
    # (a per-step or per-cycle time is never the total time to offer)
    others = [c for c in names if c != column
              and ("time" in base_name(c, "time").split() or is_clock(c))
              and not set(base_name(c, "time").split()) & set(STEP_WORDS)]
    steps = np.diff(seconds)
    grid = float(np.min(steps[steps > 0])) if (steps > 0).any() else 0.0
    if now == before and grid == 86400.0:
        hint = ("the column holds dates without times of day: give the time of day's "
                "column (--time-column; beside a column named 'Date' the two are read as "
                "one date-time)")
    elif now == before and grid >= 60.0 and grid % 60.0 == 0 and np.all(np.mod(steps, grid) == 0):
        # a spreadsheet's re-save shows date-times to the minute
        hint = (f"the times move in whole steps of {grid / 60:g} min and repeat: date-times "
                "without their seconds (a spreadsheet's format)? export them with seconds, "
                "or pick the test's elapsed time with --time-column / time_column="
                + (f" ({', '.join(map(repr, others))})" if others else ""))
    elif now == before and grid >= 16.0 and np.all(np.mod(steps, grid) == 0):
        # float32 holds about 7 digits: a Unix time in it moves in steps of 128 s
        hint = (f"the times move in whole steps of {grid:g} s and repeat: Unix times stored "
                "as float32 (7 digits)? store them as float64 or int64")
    elif now == before:
        # a row logged twice (at a step's boundary, say), not a clock gone back
        hint = ("a time repeats: a sample logged twice? drop the repeated rows"
                + (f"; or, if another column is the test's total time "
                   f"({', '.join(map(repr, others))}), pick it with --time-column / "
                   "time_column=" if others else ""))
    elif others:
        hint = (f"if another column is the test's total time ({', '.join(map(repr, others))}), "
                "pick it with --time-column / time_column=")
    elif abs(before - now - 3600.0) <= 120.0 and (
            is_clock(column) or now > lowest):
        # (an hour back on a clock, or not back to the start: a per-step time after a
        # one-hour step starts again instead)
        hint = ("a local clock set back an hour (daylight saving)? export the times in UTC "
                "or with their UTC offset")
    elif 82800.0 <= before - now <= 86400.0:
        hint = ("a time of day without its date, past midnight? export the date with it (or "
                "the test's total time, --time-column / time_column=)")
    elif now < before and now <= lowest:
        hint = ("it starts again: a per-step time, or logs joined? the time axis must be the "
                "test's total time: name that column with --time-column / time_column=")
    else:
        hint = "each sample must come after the one before"
    raise InputError(
        f"{path}: the time column {column!r} is not increasing at sample {k} "
        f"(t = {now!r} s after {before!r} s); {hint}"
    )


def _signed(signals: dict[str, np.ndarray], frame: pd.DataFrame, fmt: Format, sign: str | None,
            path: str | Path) -> str:
    """Sign the current positive on discharge (state column, else ``sign``, else the format's);
    returns what a positive current in the file was taken to mean."""
    if fmt.state_column is not None:
        direction = state_direction(frame[fmt.state_column], signals["current"], path)
        if direction is not None:
            signals["current"] = direction * signals["current"]
            unused = f"; sign={sign!r} is not used" if sign is not None else ""
            notice(f"{path}: read as a Maccor export: the current's direction is taken from "
                   f"its state column {fmt.state_column!r} (D discharge, C charge){unused}")
            return "state column"
    if sign is None:
        sign = fmt.sign or "charge"
        if sign != "discharge":
            article = "an" if fmt.name[:1].upper() in "AEIOU" else "a"
            notice(f"{path}: read as {article} {fmt.name} file (current positive on charge): "
                   "converted to positive on discharge; pass --sign / sign= to state otherwise")
    signals["current"] = sign_factor(sign) * signals["current"]
    return sign


def read_signals(
    path: str | Path, columns: dict[str, str | None], sign: str | None = None,
    units: dict[str, str | None] | None = None,
) -> dict[str, np.ndarray]:
    """Numeric signals from a table, the current signed positive on discharge.

    The signals of :func:`read_record` (see it for the rules).
    """
    return read_record(path, columns, sign=sign, units=units).signals


def read_extras(frame: pd.DataFrame, path: str | Path, columns: dict[str, str],
                gaps: tuple[str, ...] = ()) -> dict[str, np.ndarray | None]:
    """Optional numeric columns of a table (``None`` where the column is absent; those
    named in ``gaps`` may miss values: NaN there)."""
    return {key: numeric_column(frame, col, path, missing=key in gaps)
            if col in frame.columns else None for key, col in columns.items()}
