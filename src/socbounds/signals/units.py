"""Units stated in column names (``Time [h]``, ``I/mA``, ``V (mV)``) and their factors to SI."""

from __future__ import annotations

import re
from pathlib import Path

from socbounds.errors import InputError

#: units a column name may state, per signal, with their factor to SI
UNITS = {
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0},
    "current": {"a": 1.0, "ma": 1e-3},
    "voltage": {"v": 1.0, "mv": 1e-3},
}
_UNIT = re.compile(r"(?:\[\s*([^\]]+?)\s*\]|\(\s*([^)]+?)\s*\)|/\s*([A-Za-z]+))\s*$")


def unit_scale(column: str, signal: str, path: str | Path) -> float:
    """Factor to SI for the unit a column name states (``Time [h]``, ``I/mA``, ``V (mV)``).

    A name without a bracketed, parenthesised or slashed unit is taken as SI.
    """
    match = _UNIT.search(str(column))
    if match is None:
        return 1.0
    unit = next(g for g in match.groups() if g).strip().lower()
    try:
        return UNITS[signal][unit]
    except KeyError:
        known = ", ".join(UNITS[signal])
        raise InputError(
            f"{path}: column {column!r} states the unit {unit!r}; a {signal} column must "
            f"be in one of: {known}"
        ) from None
