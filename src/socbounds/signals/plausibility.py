"""Are the numbers of a record what a single Li-ion cell can show? Unit and label mistakes.

A wrong unit is the commonest silent error in telemetry (mV under ``[V]``, mA
unlabelled, hours read as seconds). These checks catch the gross ones and name the
fix; they cost a few reductions of the signals.

Without a cell (:func:`check_record`):

- the voltage's median negative: leads reversed or the wrong column;
- the voltage's median above :data:`MAX_CELL_VOLTAGE` (a cell shows < 5 V): millivolts
  read as volts; below :data:`MIN_CELL_VOLTAGE` under a column that says mV: volts
  read as millivolts;
- the current above :data:`MAX_CELL_CURRENT` in more than :data:`PEAK_SHARE` % of the
  samples: milliamperes read as amperes (a spike in a few samples is a fault, for
  the estimator to flag).

With a cell (:func:`check_against_cell`):

- the current above :data:`MAX_C_RATE` times the capacity in more than
  :data:`PEAK_SHARE` % of the samples: milliamperes read as amperes (or another cell);
- the voltage's median beyond 10x the cell's ``V_max`` (1000x: millivolts);
- the charge moved between the record's fullest and emptiest point (the swing of
  the integrated current) above :data:`UNIT_SWING` times the cell's nominal
  capacity: the time span does not fit the charge moved (mA as A, ms as s): an
  error; above :data:`MAX_SWING` times: a warning (another cell, a current offset
  integrated over a long record, or a unit).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from socbounds.errors import InputError

#: a single cell's voltage stays below this [V]
MAX_CELL_VOLTAGE = 10.0
#: ... and, when it is not empty, above this [V] (read in a column that says mV)
MIN_CELL_VOLTAGE = 0.05
#: a single cell's current stays below this [A]
MAX_CELL_CURRENT = 2000.0
#: percentage of samples that must exceed a current limit for the unit checks
PEAK_SHARE = 10.0
#: refuse a current above this C-rate of the cell (power cells pulse at 30-50C)
MAX_C_RATE = 100.0
#: warn when a record's charge swing exceeds this many nominal capacities
MAX_SWING = 1.5
#: refuse it beyond this many (a unit mistake: mA as A, ms as s are 1000x)
UNIT_SWING = 20.0


def check_record(time: np.ndarray, current: np.ndarray, voltage: np.ndarray | None,
                 columns: dict[str, str], units: dict[str, str | None], where: str) -> None:
    """Raise :class:`InputError` naming the fix when the units cannot be right."""
    if voltage is not None and voltage.size:
        median = float(np.median(np.abs(voltage)))
        col = columns.get("voltage", "voltage")
        if float(np.median(voltage)) < 0:
            raise InputError(
                f"{where}: the voltage ({col!r}) is negative (median {np.median(voltage):.4g} "
                "V): a cell's terminal voltage is positive; leads reversed, or the wrong column "
                "(--voltage-column)?"
            )
        if median > MAX_CELL_VOLTAGE:
            raise InputError(
                f"{where}: the voltage ({col!r}) is around {median:.4g} V, not a cell's "
                f"voltage: millivolts read as volts? state the unit: --voltage-unit mV "
                f"(or name the column 'Voltage [mV]')"
            )
        if units.get("voltage") in ("mv", "uv", "µv", "μv") and 0 < median < MIN_CELL_VOLTAGE:
            raise InputError(
                f"{where}: the voltage ({col!r}) says {units['voltage']} but is then around "
                f"{median:.4g} V: volts read as millivolts? state the unit: --voltage-unit V"
            )
    if current.size:
        peak = typical_peak(current)
        if peak > MAX_CELL_CURRENT:
            col = columns.get("current", "current")
            raise InputError(
                f"{where}: the current ({col!r}) is often above {peak:.4g} A, beyond any single "
                "cell: milliamperes read as amperes? state the unit: --current-unit mA "
                "(or name the column 'Current [mA]')"
            )


def typical_peak(current: np.ndarray) -> float:
    """The current's magnitude that 10 % of the samples exceed [A].

    A wrong unit scales every sample; a fault (a spike) is a few samples, left to the
    estimator's fault flags.
    """
    return float(np.percentile(np.abs(current), 100.0 - PEAK_SHARE))


def charge_swing(time: np.ndarray, current: np.ndarray) -> float:
    """Charge [Ah] between the fullest and emptiest point (held current, sample k over
    ``(t_{k-1}, t_k]``)."""
    if time.size < 2:
        return 0.0
    moved = np.r_[0.0, np.cumsum(current[1:] * np.diff(time))] / 3600.0
    return float(np.max(moved) - np.min(moved))


def check_against_cell(time: np.ndarray, current: np.ndarray, voltage: np.ndarray,
                       cell: Any, where: str) -> None:
    """Raise :class:`InputError` when the record cannot come from ``cell`` as read.

    ``cell`` needs ``Q_nom`` [Ah] and ``V_max`` [V] (a
    :class:`~socbounds.cell.parameters.CellParameters`).
    """
    if voltage.size:
        median = float(np.median(np.abs(voltage)))
        if median > 10.0 * float(cell.V_max):
            raise InputError(
                f"{where}: the voltage is around {median:.4g} V, {median / cell.V_max:.0f}x "
                f"the cell's {cell.V_max:g} V: millivolts read as volts? state the unit: "
                "--voltage-unit mV"
            )
    capacity = float(cell.Q_nom)
    if current.size:
        peak = typical_peak(current)
        if peak > MAX_C_RATE * capacity:
            raise InputError(
                f"{where}: the current is often above {peak:.4g} A, {peak / capacity:.0f}C for the "
                f"cell's {capacity:g} Ah, beyond any cell: milliamperes read as amperes? "
                "state the unit: --current-unit mA; or the cell (--cell)"
            )
    swing = charge_swing(time, current)
    if swing > UNIT_SWING * capacity:
        raise InputError(
            f"{where}: the current moves {swing:.4g} Ah between the record's fullest and "
            f"emptiest point, {swing / capacity:.3g}x the cell's {capacity:g} Ah: the time "
            "span does not fit the charge moved; check the units (--current-unit mA? "
            "--time-unit ms?) or the cell (--cell)"
        )
    if swing > MAX_SWING * capacity:
        from socbounds.signals.notices import notice

        notice(
            f"{where}: the current moves {swing:.4g} Ah between the record's fullest and "
            f"emptiest point, {swing / capacity:.3g}x the cell's {capacity:g} Ah: another "
            "cell (--cell), a current offset over a long record, or a unit?"
        )
