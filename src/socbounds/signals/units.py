"""Units of the signals, as column names state them (``Time [h]``, ``I/mA``, ``V (mV)``,
``time_h``, ``current_ampere``) or as an option gives them, and their factors to SI.

The table covers what cyclers and their exports write: ``s``, ``sec``, ``second``,
``ms``, ``min``, ``h``, ``hr``, ``hour``, ``d``; ``A``, ``Amps``, ``mA``, ``uA``/``µA``,
``kA``, ``ampere``; ``V``, ``Volts``, ``mV``, ``uV``, ``volt``. A time column whose unit
is a clock pattern (``h:min:s.ms``, ``hh:mm:ss``, as Neware writes) holds
``h:mm:ss`` text, read by :mod:`socbounds.signals.timestamps`. A stated unit that is
not in the table is an error naming the units that are.
"""

from __future__ import annotations

import re
from pathlib import Path

from socbounds.errors import InputError

_TIME = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0,
         "ms": 1e-3, "msec": 1e-3, "millisecond": 1e-3, "milliseconds": 1e-3,
         "us": 1e-6, "µs": 1e-6, "μs": 1e-6, "ns": 1e-9,
         "min": 60.0, "mins": 60.0, "minute": 60.0, "minutes": 60.0,
         "h": 3600.0, "hr": 3600.0, "hrs": 3600.0, "hour": 3600.0, "hours": 3600.0,
         "d": 86400.0, "day": 86400.0, "days": 86400.0}
_CURRENT = {"a": 1.0, "amp": 1.0, "amps": 1.0, "ampere": 1.0, "amperes": 1.0,
            "ma": 1e-3, "milliampere": 1e-3, "milliamperes": 1e-3, "milliamp": 1e-3,
            "milliamps": 1e-3,
            "ua": 1e-6, "µa": 1e-6, "μa": 1e-6, "microampere": 1e-6, "microamperes": 1e-6,
            "microamp": 1e-6, "microamps": 1e-6,
            "ka": 1e3}
_VOLTAGE = {"v": 1.0, "volt": 1.0, "volts": 1.0, "mv": 1e-3, "millivolt": 1e-3,
            "millivolts": 1e-3, "uv": 1e-6, "µv": 1e-6, "μv": 1e-6, "microvolt": 1e-6,
            "microvolts": 1e-6, "kv": 1e3}

#: units a column name or an option may state, per signal, with their factor to SI
UNITS: dict[str, dict[str, float]] = {"time": _TIME, "current": _CURRENT, "voltage": _VOLTAGE}
#: the "unit" of a time column holding clock text (``1:02:03.5``)
CLOCK = "h:mm:ss"
_CLOCK_UNIT = re.compile(r"^h+:m+(in)?:s+(\.m*s*)?$")


def is_clock_unit(unit: str) -> bool:
    """Whether a stated unit is a clock pattern (``h:mm:ss.fff``, ``hh:mm:ss``)."""
    return bool(_CLOCK_UNIT.match(unit.replace(" ", "").lower()))


_BRACKETED = re.compile(r"(?:\[\s*([^\]]+?)\s*\]|\(\s*([^)]+?)\s*\)|/\s*([^/\[\]()]+?))\s*$")
_SEPARATOR = re.compile(r"[_\s]+")
#: a unit after a last hyphen or colon (``Time-min``, ``Time:min``); a name with another
#: colon before it (``h:min:s``, ``Time h:mm:ss``) is a clock pattern, not a unit
_TRAILING = re.compile(r"^(?P<base>[^:]*?\S)\s*[-:]\s*(?P<unit>[^\s:\-]+)$")


def stated_unit(column: str, signal: str) -> tuple[str, str | None]:
    """A column name split into its base name and the unit it states (lower case), if any.

    Bracketed, parenthesised and slashed units (``Time [h]``, ``Time(h)``, ``Time / h``)
    are taken as stated; a unit after a last hyphen or colon (``Time-min``, ``Time:min``)
    and a trailing word that is one of ``signal``'s units (``time_h``, ``current_mA``,
    ``test_time_second``, ``I_A_positive_discharge``) too. ``Time(h:min:s.ms)`` states
    :data:`CLOCK`.
    """
    text = str(column).strip()
    match = _BRACKETED.search(text)
    if match is not None:
        unit = next(g for g in match.groups() if g).strip().lower()
        base = text[: match.start()].strip()
        if is_clock_unit(unit):
            return base, CLOCK
        if base:
            return base, unit
    trailing = _TRAILING.match(text)
    if trailing is not None and trailing["unit"].lower() in UNITS[signal]:
        return trailing["base"].strip(), trailing["unit"].lower()
    words = [w for w in _SEPARATOR.split(text) if w]
    for k in range(1, len(words)):
        if words[k].lower() in UNITS[signal]:
            return " ".join(words[:k] + words[k + 1:]), words[k].lower()
    return text, None


def unit_factor(unit: str, signal: str, where: str) -> float:
    """Factor to SI of ``unit`` for ``signal``; an unknown unit is an :class:`InputError`."""
    key = unit.strip().lower()
    try:
        return UNITS[signal][key]
    except KeyError:
        known = ", ".join(UNITS[signal])
        raise InputError(
            f"{where} states the unit {unit!r}; a {signal} column must be in one of: {known}"
        ) from None


def unit_scale(column: str, signal: str, path: str | Path) -> float:
    """Factor to SI for the unit a column name states; a name stating none is SI."""
    _, unit = stated_unit(column, signal)
    if unit is None or unit == CLOCK:
        return 1.0
    return unit_factor(unit, signal, f"{path}: column {column!r}")
