"""A time column as elapsed seconds: numbers, Unix times, ISO timestamps, ``h:mm:ss`` text.

- Numbers in a unit (``Time [min]``) are scaled to seconds and kept as they are
  (a record may start at any time).
- Unix times are recognised by their size, whatever the column is called: seconds
  between 2000 and 2100 (``9.5e8`` to ``4.1e9``; no test lasts 30 years), or
  milliseconds, microseconds or nanoseconds in the same span. They become seconds
  since the first sample, and the first sample's time is the record's wall-clock
  start.
  Excel's serial dates (days since 1899-12-30) in a column of days (``--time-unit d``)
  are absolute times too.
  A finer Unix time under a column that states a coarser unit (``Time [s]``
  holding ``1.7e12``: milliseconds) is an error that names the fix
  (``--time-unit ms``), not a guess.
- Date-time and duration columns (Parquet keeps them typed) are read as such.
- Text: ``h:mm:ss[.fff]`` durations (Neware's ``Total Time``; hours may exceed 24,
  a day prefix ``1-02:03:04``, ``1 day, 02:03:04`` or Maccor's (.NET's)
  ``1.02:03:04.5`` is read), else date-times
  (ISO 8601, ``2024-01-02 03:04:05``, with or without a zone; read as UTC when
  they carry none), converted to seconds since the first sample. Dates written with
  the day and month in front: ``dd.mm.yyyy`` is day first (the dotted form is
  European); ``a/b/yyyy`` is day first when a value of ``a`` exceeds 12, month first
  when one of ``b`` does, and otherwise the order under which the samples' intervals
  are regular (a log does not jump by a month at midnight); where both orders give the
  same intervals (a record within one day) month first, as US cyclers write, with a
  notice that the start date is uncertain. In chunks, the order of the first rows is
  kept, or settled further down where they lie within one day (:func:`settle_order`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from socbounds.errors import InputError
from socbounds.signals.notices import notice
from socbounds.signals.units import CLOCK, unit_factor

#: Unix seconds of 2000-01-01 and 2100-01-01: the span read as absolute times
UNIX_SPAN = (946684800.0, 4102444800.0)
#: Excel's serial dates (days since 1899-12-30) of 1970-01-01 and 2100-01-01: read as
#: absolute times in a column of days (``--time-unit d``)
EXCEL_SPAN = (25569.0, 73051.0)
_DURATION = re.compile(
    r"^\s*(?:(?P<days>\d+)\s*(?:-|\.|\s+days?,?\s*|d\s*))?(?P<h>\d+):(?P<m>\d{1,2}):(?P<s>\d{1,2}"
    r"(?:[.,]\d*)?)\s*$")

_NUMBER = re.compile(r"[-+]?(\d+([.,]\d*)?|[.,]\d+)([eE][-+]?\d+)?")
_HMS = r"\d+:\d{1,2}:\d{1,2}(?:[.,]\d*)?"
#: minutes and seconds with a fraction (Excel's ``mm:ss.0`` of an elapsed time): no
#: clock shows a fraction of a minute
_MMSS = r"\s*\d+:[0-5]\d[.,]\d+\s*"


@dataclass(frozen=True)
class TimeAxis:
    """Elapsed seconds of each sample, and what they were read from.

    Attributes
    ----------
    seconds : ndarray
        Sample times [s].
    start_time : float or None
        Wall-clock time of the first sample (POSIX seconds), when the column held
        absolute times.
    kind : str
        ``"elapsed"``, ``"unix s"``, ``"unix ms"``, ``"h:mm:ss"``, ``"date-time"`` (ISO
        or unambiguous), ``"date-time d/m/y"`` or ``"date-time m/d/y"`` (the day and
        month order chosen, see the module notes).
    """

    seconds: np.ndarray
    start_time: float | None
    kind: str
    #: False where the day and month order was a default the rows could not decide
    #: (a record within one day): chunked reading settles it further down
    settled: bool = True

    @property
    def order(self) -> str | None:
        """The day and month order its dates were read in (``"d/m/y"``, ``"m/d/y"``)."""
        return self.kind.removeprefix("date-time ") if self.kind.startswith("date-time ") \
            else None


#: a date-time's own zone or UTC offset at its end (``Z``, ``+02:00``, ``UTC``)
_ZONED = re.compile(r"(?:Z|[+-]\d{2}:?\d{2}|UTC|GMT)\s*$", re.IGNORECASE)


def is_a_step_beside(excess: np.ndarray, steps: np.ndarray, atol: float) -> np.ndarray:
    """Whether each of ``excess`` (what a step has beyond a jump of the clock) is the step
    before or after it, to 1 % or ``atol`` [s]: the record's own sampling went on across
    the jump."""
    near = np.full((2, steps.size), np.inf)
    near[0, 1:], near[1, :-1] = steps[:-1], steps[1:]
    beside = np.isfinite(near) & (np.abs(excess - near) <= np.maximum(atol, 0.01 * near))
    return np.asarray(beside.any(axis=0))


def _first_unreadable(text: pd.Series, durations: pd.DataFrame) -> int:
    """The first sample that is neither a number, an h:mm:ss duration nor a date-time (the
    first that is no date-time if each is one of them: the kinds are mixed)."""
    import pandas as pd

    if not len(text):
        return 0
    dated = pd.to_datetime(text, errors="coerce", format="mixed", utc=True).notna()
    readable = pd.to_numeric(text.str.strip(), errors="coerce").notna() \
        | durations["h"].notna() | dated
    unread = np.flatnonzero(~readable.to_numpy(dtype=bool))
    if unread.size:
        return int(unread[0])
    undated = np.flatnonzero(~dated.to_numpy(dtype=bool))
    return int(undated[0]) if undated.size else 0


def _check_spring_forward(moments: pd.Series, where: str,
                          text: pd.Series | None = None) -> None:
    """Refuse local date-times without a zone that jump an hour forward across the small
    hours of a spring Sunday or Friday: a clock's change to daylight saving (01:xx to
    03:xx in Europe, North America, Australia, Israel; 00:xx to 02:xx in the UK; 23:xx to
    01:xx in Chile, Paraguay, Cuba, Egypt), where the hour that never passed would be read
    as a gap and every time after it an hour late. Times in a column named as UTC or GMT
    (``Time (UTC)``, ``timestamp_utc``, ``DateTimeUTC``) have no such change. ``text``:
    the times as written (None: date-times without a zone)."""
    if len(moments) < 3 or _UTC_NAME.search(where.rsplit(": column ", 1)[-1]) \
            or (text is not None and text.str.contains(_ZONED).any()):
        return
    steps = moments.diff().dt.total_seconds().to_numpy(dtype=float)[1:]
    usual = float(np.median(steps))
    excess = steps - 3600.0  # an hour's gap plus the usual step, or plus a step beside it
    beside = is_a_step_beside(excess, steps, 1.0)  # (in a stretch sampled more slowly)
    gaps = 1 + np.flatnonzero((np.abs(excess - usual) <= max(1.0, 0.1 * usual)) | beside)
    before, after = moments.iloc[gaps - 1].dt, moments.iloc[gaps].dt  # an hour's gap: few
    hour, next_hour = before.hour.to_numpy(), after.hour.to_numpy()
    spring = np.isin(hour, (23, 0, 1)) & ((next_hour - hour) % 24 == 2) \
        & np.isin(after.day_of_week.to_numpy(), (4, 6)) \
        & np.isin(after.month.to_numpy(), _SPRING_MONTHS)
    if spring.any():
        k = int(gaps[np.flatnonzero(spring)[0]])
        shown = (text.iloc[k - 1], text.iloc[k]) if text is not None else (
            str(moments.iloc[k - 1].tz_localize(None)), str(moments.iloc[k].tz_localize(None)))
        raise InputError(
            f"{where}: the local clock jumps an hour forward at sample {k} "
            f"({shown[0]!r} then {shown[1]!r}): daylight saving's spring change? the "
            "hour did not pass; export the times in UTC or with their UTC offset")


#: a column's name that says its times are UTC
_UTC_NAME = re.compile(r"UTC|GMT|Utc|Gmt|Zulu|(?<![a-z])(?:utc|gmt|zulu)(?![a-z])")
#: the months daylight saving starts in, north (March, April) and south (September,
#: October) of the equator
_SPRING_MONTHS = (3, 4, 9, 10)


def _since_first(moments: pd.Series, kind: str) -> TimeAxis:
    """Date-times as seconds since the first, which is the wall-clock start."""
    elapsed = (moments - moments.iloc[0]).dt.total_seconds().to_numpy(dtype=float)
    return TimeAxis(elapsed, float(moments.iloc[0].timestamp()), kind)


def _in_span(value: float, scale: float) -> bool:
    return UNIX_SPAN[0] <= value * scale <= UNIX_SPAN[1]


def time_axis(values: pd.Series, column: str, unit: str | None, path: str | Path, *,
              order: str | None = None) -> TimeAxis:
    """Read a time column (see the module notes); every failure is an :class:`InputError`.

    Parameters
    ----------
    values : pandas.Series
        The column as read.
    column : str
        Its name, for messages.
    unit : str or None
        The unit stated by the name or an option (None: seconds, or a Unix time).
    path : str or Path
        The file, for messages.
    order : {"d/m/y", "m/d/y"}, optional
        The day and month order of ``a/b/y`` dates, as chosen on a file's first rows
        (chunks); None: chosen from ``values``.
    """
    where = f"{path}: column {column!r}"
    if pd.api.types.is_datetime64_any_dtype(values.dtype):
        moments = pd.to_datetime(values, utc=True)
        if moments.isna().any():
            k = int(np.flatnonzero(moments.isna())[0])
            raise InputError(f"{where} is not a date-time at sample {k}")
        if getattr(values.dtype, "tz", None) is None:  # local wall-clock times, zone-less
            _check_spring_forward(moments, where)
        return _since_first(moments, "date-time")
    if pd.api.types.is_timedelta64_dtype(values.dtype):
        seconds = values.dt.total_seconds().to_numpy(dtype=float)
        _first_bad(seconds, values, where)
        return TimeAxis(seconds, None, "h:mm:ss")
    if values.dtype == object or pd.api.types.is_string_dtype(values.dtype):
        text = values.astype(str).str.strip()
        if _NUMBER.fullmatch(str(text.iloc[0])):
            numbers = pd.to_numeric(text.str.replace(",", ".", regex=False), errors="coerce")
            values = numbers if not numbers.isna().any() else values
        if values.dtype == object or pd.api.types.is_string_dtype(values.dtype):
            return _text_axis(text, where, order)
    numeric = pd.to_numeric(values, errors="coerce").to_numpy(dtype=float)
    _first_bad(numeric, values, where)
    if unit == CLOCK:
        raise InputError(f"{where} holds numbers, not h:mm:ss times (as its name or "
                         "--time-unit says): give the numbers' unit with --time-unit (s, "
                         "min, h)")
    first = float(numeric[0])
    scale = 1.0 if unit is None else unit_factor(unit, "time", where)
    if scale == 86400.0 and EXCEL_SPAN[0] <= first <= EXCEL_SPAN[1]:  # Excel's serial dates
        micro = np.round((numeric - EXCEL_SPAN[0]) * 86400e6).astype(np.int64)
        return _since_first(pd.Series(pd.to_datetime(micro, unit="us", utc=True)), "excel date")
    if _in_span(first, scale):  # (Unix hours or days under [h], [d] too)
        kind = _EPOCH_KINDS.get(scale, "unix")
        return TimeAxis((numeric - first) * scale, first * scale, kind)
    for finer, name in _EPOCH_KINDS.items():
        if finer < scale and _in_span(first, finer):
            if unit is None:
                return TimeAxis((numeric - first) * finer, first * finer, name)
            raise InputError(
                f"{where} says {unit} but starts at {first:.6g}, a Unix time in "
                f"{name[5:]} (in {unit} it would be after the year 2100): state the unit, "
                f"--time-unit {name[5:]} (or name the column 'Time [{name[5:]}]')"
            )
    return TimeAxis(numeric * scale, None, "elapsed")


#: factor to seconds -> the kind of Unix time it makes
_EPOCH_KINDS = {1.0: "unix s", 1e-3: "unix ms", 1e-6: "unix us", 1e-9: "unix ns"}


def _first_bad(numeric: np.ndarray, values: pd.Series, where: str) -> None:
    bad = np.flatnonzero(~np.isfinite(numeric))
    if bad.size:
        k = int(bad[0])
        from socbounds.signals.io import shown

        raise InputError(f"{where} is not a number at sample {k} ({shown(values.iloc[k])})")


def _mostly_numbers(text: pd.Series, where: str) -> None:
    """A column of numbers with a few text rows: name the first of them."""
    numeric = pd.to_numeric(text, errors="coerce")
    if numeric.notna().mean() > 0.5:
        k = int(np.flatnonzero(numeric.isna())[0])
        from socbounds.signals.io import number_hint, shown

        hint = " (a comment line inside the data?)" if str(text.iloc[k]).lstrip().startswith(
            "#") else number_hint(text.iloc[k])
        raise InputError(f"{where} is not a number at sample {k} ({shown(text.iloc[k])}){hint}")


#: ``a/b/y`` or ``a.b.y`` (and ``-``) dates at the start of a text
_DMY = re.compile(r"^\s*(\d{1,2})([./-])(\d{1,2})\2(\d{2,4})(?!\d)")


def _day_month(text: pd.Series, where: str, order: str | None) -> TimeAxis | None:
    """Dates with the day and month in front (``dd.mm.yyyy``, ``a/b/yyyy``), read in the
    right order (module notes); None for other texts."""
    parts = text.str.extract(_DMY)
    if parts[0].isna().any():
        return None
    if order is None:
        order = "d/m/y" if (parts[1] == ".").all() else _field_order(parts)
    if order is not None:
        return _dates(text, where, order)
    day_first, month_first = _dates(text, where, "d/m/y"), _dates(text, where, "m/d/y")
    # (both orders are valid: no field above 12)
    jumps = [float(np.max(np.diff(a.seconds), initial=0.0)) for a in (day_first,
                                                                       month_first)]
    if np.array_equal(day_first.seconds, month_first.seconds):
        notice(f"{where}: the dates ({text.iloc[0]!r}) do not tell the day from the month; "
               "read month first (the elapsed times do not depend on it; the start date "
               "may be wrong): export ISO 8601 dates to be sure")
        return replace(month_first, settled=False)
    increasing = [bool(np.all(np.diff(a.seconds) > 0)) for a in (day_first, month_first)]
    if increasing[0] != increasing[1]:
        return day_first if increasing[0] else month_first
    return day_first if jumps[0] < jumps[1] else month_first


def _field_order(parts: pd.DataFrame) -> str | None:
    """The order a field above 12 forces on ``a/b/y`` dates (``parts``: their fields)."""
    if (parts[0].astype(int) > 12).any():
        return "d/m/y"
    if (parts[2].astype(int) > 12).any():
        return "m/d/y"
    return None


def settle_order(text: pd.Series, where: str) -> str | None:
    """The day and month order of ``a/b/y`` dates from further rows: a field above 12,
    or the first change of date, read in the order that makes it one day (a log's
    midnight); None if these rows do not tell."""
    parts = text.str.extract(_DMY)
    if parts[0].isna().any():
        return None
    forced = _field_order(parts)
    if forced is not None:
        return forced
    date = parts[0] + "/" + parts[2] + "/" + parts[3]
    changes = np.flatnonzero(date.to_numpy()[1:] != date.to_numpy()[:-1])
    if changes.size == 0:
        return None
    pair = text.iloc[changes[0]:changes[0] + 2]
    jumps = {order: abs(float(_dates(pair, where, order).seconds[1]))
             for order in ("d/m/y", "m/d/y")}
    if jumps["d/m/y"] == jumps["m/d/y"]:
        return None
    return min(jumps, key=jumps.__getitem__)


def _dates(text: pd.Series, where: str, order: str) -> TimeAxis:
    """``a/b/y`` dates in the given order, rewritten as ISO 8601 and read strictly."""
    parts = text.str.extract(_DMY)
    day, month = (parts[0], parts[2]) if order == "d/m/y" else (parts[2], parts[0])
    year = parts[3].where(parts[3].str.len() == 4, "20" + parts[3].str[-2:])
    rest = text.str.replace(_DMY, "", regex=True).str.strip()
    iso = (year + "-" + month.str.zfill(2) + "-" + day.str.zfill(2)
           + rest.where(rest == "", " " + rest))
    valid = (month.astype(int) <= 12) & (day.astype(int) <= 31)
    moments = pd.to_datetime(iso.where(valid), format="mixed", utc=True, errors="coerce")
    if moments.isna().any():
        bad = int(np.flatnonzero(moments.isna())[0])
        raise InputError(f"{where} is not a date-time ({order}) at sample {bad} "
                         f"({text.iloc[bad]!r})")
    _check_spring_forward(moments, where, text)
    return _since_first(moments, f"date-time {order}")


#: a time-zone abbreviation after a time (``10:00:00 CEST``), which pandas does not read
_ZONE_NAME = re.compile(r"\d\s*([A-Z]{3,5})\s*$")


def _text_axis(text: pd.Series, where: str, order: str | None = None) -> TimeAxis:
    if text.str.fullmatch(_HMS).all():  # the common h:mm:ss[.f]: split, not a regex per row
        fields = [row.replace(",", ".").split(":") for row in text.to_numpy(dtype=object)]
        clock = np.asarray(fields, dtype=float) @ np.array([3600.0, 60.0, 1.0])
        return TimeAxis(clock, None, "h:mm:ss")
    if text.str.fullmatch(_MMSS).all():
        fields = [row.strip().replace(",", ".").split(":")
                  for row in text.to_numpy(dtype=object)]
        seconds = np.asarray(fields, dtype=float) @ np.array([60.0, 1.0])
        wraps = np.flatnonzero(np.diff(seconds) < -3000.0)
        if wraps.size:  # 59:59.9 then 00:00.0: Excel's mm:ss.0 drops the hours
            k = int(wraps[0]) + 1
            raise InputError(
                f"{where}: minutes:seconds go from {text.iloc[k - 1].strip()!r} back to "
                f"{text.iloc[k].strip()!r} at sample {k}: they wrap at 60 minutes and the "
                "hours are lost; export the elapsed time with its hours ([h]:mm:ss) or in "
                "seconds")
        notice(f"{where}: read as minutes:seconds ({text.iloc[0].strip()!r}: Excel's mm:ss.0 "
               "of an elapsed time)")
        return TimeAxis(seconds, None, "mm:ss")
    durations = text.str.extract(_DURATION)
    if not durations["h"].isna().any():
        days = pd.to_numeric(durations["days"], errors="coerce").fillna(0.0)
        seconds = (days * 86400.0 + durations["h"].astype(float) * 3600.0
                   + durations["m"].astype(float) * 60.0
                   + durations["s"].str.replace(",", ".", regex=False).astype(float))
        return TimeAxis(seconds.to_numpy(dtype=float), None, "h:mm:ss")
    dated = _day_month(text, where, order)
    if dated is not None:
        return dated
    try:
        moments = pd.to_datetime(text, format="ISO8601", utc=True)
    except (ValueError, TypeError):
        try:
            moments = pd.to_datetime(text, format="mixed", utc=True)
        except (ValueError, TypeError, OverflowError):
            _mostly_numbers(text, where)
            bad = _first_unreadable(text, durations)
            zone = _ZONE_NAME.search(str(text.iloc[bad]))
            from socbounds.signals.io import number_hint, shown

            hint = number_hint(text.iloc[bad]) if zone is None else (
                f": a time-zone name ({zone.group(1)!r}) is ambiguous; write the times in UTC "
                "or with their UTC offset (+02:00)")
            raise InputError(
                f"{where} is neither a number, an h:mm:ss duration nor a date-time at "
                f"sample {bad} ({shown(text.iloc[bad])}){hint}"
            ) from None
    if moments.isna().any():
        from socbounds.signals.io import shown

        k = int(np.flatnonzero(moments.isna())[0])
        raise InputError(f"{where} is not a date-time at sample {k} ({shown(text.iloc[k])})")
    _check_spring_forward(moments, where, text)
    return _since_first(moments, "date-time")
