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
- the voltage's median beyond 10x the cell's ``V_max`` (1000x: millivolts), or beyond
  :data:`MODULE_FACTOR` times it: a module of cells in series;
- the charge moved between the record's fullest and emptiest point (the swing of
  the integrated current) above :data:`UNIT_SWING` times the cell's nominal
  capacity: the time span does not fit the charge moved (mA as A, ms as s): an
  error; above :data:`MAX_SWING` times: a warning (another cell, a current offset
  integrated over a long record, or a unit). Intervals longer than
  :data:`UNCOUNTED_INTERVAL` and :data:`UNCOUNTED_FACTOR` times the record's usual one
  are not counted (gaps);
- the voltage swinging up and down (:data:`MIN_TURNS` turns of at least
  :data:`SWING_VOLTAGE` and of its own wander) while the current stays within
  :data:`REST_C_RATE` C of its rest level (:func:`unanswered_swings`): at rest a cell's
  voltage only relaxes, so the current is dead, 1000x too small (amperes under
  ``[mA]``), or the record is another cell's;
- the voltage answering the current's steps as a resistance :data:`RESISTANCE_FACTOR`
  times the cell's instantaneous one or more (:func:`step_resistance`): the current
  1000x too small where no rest swings (a steady discharge between rests);
- the voltage at two rests (:data:`REST_BLOCKS` medians at rest in a row, with no gap
  between them) apart by more than the cell's open-circuit voltage can change over
  :data:`CHARGE_SLACK` times the charge counted between them, plus what the rests may
  still relax (:func:`unexplained_rest_change`): the time axis is too short for the
  charge moved (minutes or hours read as seconds), the current too small, or tests
  joined without a time gap.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from socbounds.errors import InputError

#: a single cell's voltage stays below this [V]
MAX_CELL_VOLTAGE = 10.0
#: above this a voltage is more likely a cell in millivolts than a pack in volts [V]
PACK_VOLTAGE = 1000.0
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
#: the swing does not count the current over intervals longer than this [s]: every
#: cell's observer takes them as gaps (an outage, a corrupted timestamp), over which the
#: current at their end did not flow (a 3-day outage under load had been refused as a
#: unit mistake)
UNCOUNTED_INTERVAL = 3600.0
#: ... nor over intervals this many times the record's usual (median) one: a log whose
#: every interval is long (milliseconds read as seconds make 10 s intervals 10000 s) has
#: its current counted
UNCOUNTED_FACTOR = 10.0
#: a current below this C-rate is at rest for the swing check
REST_C_RATE = 0.01
#: the swing check's voltage: medians of this many samples, turns of at least this [V]
BLOCK = 5
SWING_VOLTAGE = 0.02
#: refuse when the voltage turns this often at rest
MIN_TURNS = 10
#: the swing check measures the voltage's own wander over windows of this many medians
CALM_BLOCKS = 12
#: an interval this many times the record's median one breaks a stretch at rest
GAP_FACTOR = 5.0
#: a median voltage this many times the cell's V_max is a module (2 in series, or more)
MODULE_FACTOR = 1.3
#: a rest for the time-span check: this many medians at rest in a row (its last one is
#: taken as the relaxed voltage)
REST_BLOCKS = 12
#: the charge counted between two rests may be this many times too small (another
#: capacity, a faded cell) before the time-span check speaks
CHARGE_SLACK = 3.0
#: polarisation left at two rests, and the OCV's error, allowed for [V]
RELAX_MARGIN = 0.1
#: rests compared pairwise, at most (the first ones)
MAX_RESTS = 400
#: a record whose steps cannot tell the current's sign is judged by the charge counted
#: when it moves at least this share of the capacity: refused when the other sign leaves
#: at most INVERTED_RATIO of the RMS the sign as read leaves, and at most COURSE_RATIO of
#: the voltage's own spread (it explains the voltage's course, not only its level)
SIGN_CHARGE = 0.05
INVERTED_RATIO = 0.35
COURSE_RATIO = 0.75
#: a record whose voltage lies outside the cell's cut-offs, by more than WINDOW_MARGIN [V]
#: (a charge pulse's overshoot, a sensor's offset), on more than OUTSIDE_SHARE of its
#: samples is another cell's (a 4.2 V NCA record read with the 3.6 V LiFePO4 default had
#: been estimated at cell SOC 0.97 for 0.14)
WINDOW_MARGIN = 0.1
OUTSIDE_SHARE = 0.25
#: current steps smaller than this share of the current's range are no steps to judge
#: its sign by: the charge counted judges it (a smooth constant-voltage decay)
TRUE_STEP = 0.05
#: ... or within this [V] of the curve (a flat open-circuit voltage, LiFePO4's plateau,
#: spreads the voltage less than its noise and ohmic steps do)
COURSE_FLOOR = 0.010
#: the voltage's answers to the current's steps (:func:`step_resistance`) count where at
#: least ANSWERED of them move it against the current, each by ANSWER_NOISE times the
#: voltage's own sample-to-sample change and by ANSWER_FLOOR [V] or more (a true answer,
#: not a quantised sensor's step); a resistance they show above RESISTANCE_FACTOR times
#: the cell's instantaneous one is a current 1000x too small
ANSWERED = 0.8
ANSWER_NOISE = 6.0
ANSWER_FLOOR = 0.005
RESISTANCE_FACTOR = 100.0
#: ... and above this factor its message names the unit first, below it another cell
UNIT_SLIP = 300.0


def check_record(time: np.ndarray, current: np.ndarray, voltage: np.ndarray | None,
                 columns: dict[str, str], units: Mapping[str, str | None], where: str) -> None:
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
            raise InputError(f"{where}: the voltage ({col!r}) is around {median:.4g} V, not a "
                             f"cell's voltage: {_too_high(median)}")
        if units.get("voltage") in ("mv", "uv", "µv", "μv") and 0 < median < MIN_CELL_VOLTAGE:
            raise InputError(
                f"{where}: the voltage ({col!r}) says {units['voltage']} but is then around "
                f"{median:.4g} V: volts read as millivolts? state the unit: --voltage-unit V"
            )
    if current.size:
        peak = typical_peak(current)
        if peak > MAX_CELL_CURRENT:
            col = columns.get("current", "current")
            raise InputError(f"{where}: the current ({col!r}) is often above {peak:.4g} A, "
                             f"beyond any single cell: {_current_too_high(units)}")


def _too_high(median: float) -> str:
    """The likely causes of a voltage far above a cell's, and their fixes."""
    if median >= PACK_VOLTAGE:  # thousands: a cell in millivolts
        return ("millivolts read as volts? state the unit: --voltage-unit mV (or name the "
                "column 'Voltage [mV]')")
    return ("a module or pack? socbounds estimates one cell: give a cell's voltage (the pack's "
            "divided by its cells in series, with the current of one string); or millivolts "
            "read as volts: --voltage-unit mV")


def _current_too_high(units: Mapping[str, str | None]) -> str:
    """The fix for a current far above a cell's: a unit to state (mA, unless the column
    named one: then the one it really holds)."""
    if units.get("current") in (None, "a"):
        return ("milliamperes read as amperes? state the unit: --current-unit mA (or name "
                "the column 'Current [mA]')")
    return "the column names its unit: state the unit it really holds: --current-unit A (or mA)"


def typical_peak(current: np.ndarray) -> float:
    """The current's magnitude that 10 % of the samples exceed [A].

    A wrong unit scales every sample; a fault (a spike) is a few samples, left to the
    estimator's fault flags.
    """
    return float(np.percentile(np.abs(current), 100.0 - PEAK_SHARE))


def counted_charge(time: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Charge [Ah] counted from the first sample to each (held current: sample k's over
    ``(t_{k-1}, t_k]``), positive on discharge."""
    return np.r_[0.0, np.cumsum(current[1:] * np.diff(time))] / 3600.0


def usual_interval(time: np.ndarray) -> float:
    """The record's usual (median) sampling interval [s], 0 for fewer than two samples."""
    return float(np.median(np.diff(time))) if time.size > 1 else 0.0


def _counted_steps(steps: np.ndarray, usual: float) -> np.ndarray:
    """The intervals the swing counts the current over: none longer than both
    :data:`UNCOUNTED_INTERVAL` and :data:`UNCOUNTED_FACTOR` times ``usual`` (a gap,
    over which the estimator holds no current)."""
    return np.where(steps > max(UNCOUNTED_INTERVAL, UNCOUNTED_FACTOR * usual), 0.0, steps)


def charge_swing(time: np.ndarray, current: np.ndarray) -> float:
    """Charge [Ah] between the fullest and emptiest point, counted as
    :func:`counted_charge` does but over no gap (:func:`_counted_steps`)."""
    if time.size < 2:
        return 0.0
    steps = _counted_steps(np.diff(time), usual_interval(time))
    moved = np.r_[0.0, np.cumsum(current[1:] * steps)]
    return float(np.max(moved) - np.min(moved)) / 3600.0


def check_swing(swing: float, capacity: float, where: str) -> None:
    """Refuse a charge swing [Ah] beyond :data:`UNIT_SWING` capacities: units, not a cell."""
    if swing > UNIT_SWING * capacity:
        raise InputError(
            f"{where}: the current moves {swing:.4g} Ah between the record's fullest and "
            f"emptiest point, {swing / capacity:.3g}x the cell's {capacity:g} Ah: the time "
            "span does not fit the charge moved; check the units (--current-unit mA? "
            "--time-unit ms?) or the cell (--cell)"
        )


def counted_range(time: np.ndarray, current: np.ndarray, before: tuple[float, float, float],
                  dt_before: float | None, usual: float) -> tuple[float, float, float]:
    """``(counted, low, high)`` [Ah] after a chunk: the charge counted to its last sample
    and the least and most so far, from ``before`` (the same after the chunks before;
    ``dt_before``: the interval from the last of them, None for the first chunk;
    ``usual``: the record's usual interval, from its first rows)."""
    steps = _counted_steps(np.diff(time) if dt_before is None
                           else np.diff(time, prepend=time[0] - dt_before), usual)
    held = current[1:] if dt_before is None else current
    moved = before[0] + np.cumsum(held * steps) / 3600.0
    if moved.size == 0:
        return before
    return (float(moved[-1]), min(before[1], float(moved.min())),
            max(before[2], float(moved.max())))


def check_against_cell(time: np.ndarray, current: np.ndarray, voltage: np.ndarray,
                       cell: Any, where: str, units: Mapping[str, str | None] | None = None,
                       sign: str = "discharge") -> None:
    """Raise :class:`InputError` when the record cannot come from ``cell`` as read.

    ``cell`` needs ``Q_nom`` [Ah], ``V_min`` and ``V_max`` [V] and, for the time span
    against the rests, ``open_circuit_curve()`` (a
    :class:`~socbounds.cell.parameters.CellParameters`); ``units`` the units the signals
    were read in (for the messages: a column that named its unit is told so), ``sign``
    the convention the current was read in (for the messages).
    """
    if voltage.size:
        median = float(np.median(np.abs(voltage)))
        if median > 10.0 * float(cell.V_max):
            raise InputError(
                f"{where}: the voltage is around {median:.4g} V, {median / cell.V_max:.0f}x "
                f"the cell's {cell.V_max:g} V: {_too_high(median)}"
            )
        if median > MODULE_FACTOR * float(cell.V_max):
            series = max(2, round(median / (0.5 * (float(cell.V_min) + float(cell.V_max)))))
            raise InputError(
                f"{where}: the voltage is around {median:.4g} V, {median / cell.V_max:.2g}x "
                f"the cell's {cell.V_max:g} V: a module of about {series} cells in series? "
                f"socbounds estimates one cell: give a cell's voltage (the module's divided "
                f"by its cells in series, with the current of one string); or the cell (--cell)"
            )
        if 0.0 < median < 0.01 * float(cell.V_min):
            raise InputError(
                f"{where}: the voltage is around {median:.4g} V, 1/{cell.V_min / median:.0f} "
                f"of the cell's {cell.V_min:g} V cut-off: kilovolts read as volts? state "
                "its unit (--voltage-unit kV); or the cell (--cell)"
            )
        outside = (voltage < float(cell.V_min) - WINDOW_MARGIN) \
            | (voltage > float(cell.V_max) + WINDOW_MARGIN)
        if outside.mean() > OUTSIDE_SHARE:
            raise InputError(
                f"{where}: the voltage lies outside the cell's window {cell.V_min:g}-"
                f"{cell.V_max:g} V (by more than {WINDOW_MARGIN * 1e3:.0f} mV) on "
                f"{100 * outside.mean():.0f} % of the samples (median {median:.4g} V): "
                "another cell's record? give its cell (--cell cell.json; socbounds fit "
                "makes one from its tests)"
            )
    capacity = float(cell.Q_nom)
    if current.size:
        peak = typical_peak(current)
        if peak > MAX_C_RATE * capacity:
            raise InputError(
                f"{where}: the current is often above {peak:.4g} A, {peak / capacity:.0f}C for the "
                f"cell's {capacity:g} Ah, beyond any cell: {_current_too_high(units or {})}; or "
                "the cell (--cell)"
            )
    check_current_answers(time, current, voltage, cell, where)
    check_step_resistance(current, voltage, cell, where)
    swing = charge_swing(time, current)
    check_swing(swing, capacity, where)
    change = unexplained_rest_change(time, current, voltage, cell)
    if change is not None:
        (t1, v1), (t2, v2), moved, margin, needed = change
        need = ("more than the cell's whole window" if needed is None else
                f"{needed:.3g} Ah or more of its {capacity:g} Ah")
        raise InputError(
            f"{where}: between the rests at {t1:.6g} s ({v1:.4g} V) and {t2:.6g} s "
            f"({v2:.4g} V) the current moves {moved:.3g} Ah, too little for their "
            f"{abs(v2 - v1) * 1e3:.0f} mV: less {margin * 1e3:.0f} mV for relaxation, the "
            f"open-circuit voltage's change needs {need}; the time span is too short for "
            "the charge moved: minutes or hours read as seconds (--time-unit min, or h)? "
            "the current too small (--current-unit)? tests joined without a time gap "
            "between them, or another cell (--cell)?"
        )
    explained = explained_either_way(time, current, voltage, cell)
    if explained is not None and explained[1] <= INVERTED_RATIO * explained[0] \
            and explained[1] <= max(COURSE_RATIO * float(np.std(voltage)), COURSE_FLOOR):
        other = "charge" if sign == "discharge" else "discharge"
        raise InputError(
            f"{where}: the current looks inverted: read as positive on {sign}, the voltage "
            f"follows the cell's open-circuit voltage along the charge counted the other "
            f"way round ({explained[1] * 1e3:.0f} mV RMS, against {explained[0] * 1e3:.0f} mV "
            f"as read); this record's current is probably positive on {other}: use "
            f"sign='{other}' (--sign {other}); or the cell (--cell)")
    if swing > MAX_SWING * capacity:
        from socbounds.signals.notices import notice

        notice(
            f"{where}: the current moves {swing:.4g} Ah between the record's fullest and "
            f"emptiest point, {swing / capacity:.3g}x the cell's {capacity:g} Ah: another "
            "cell (--cell), a current offset over a long record, or a unit?"
        )


def step_resistance(current: np.ndarray, voltage: np.ndarray) -> tuple[float, int] | None:
    """The resistance the voltage's answers to the current's steps show [ohm], and the
    steps; ``None`` where they do not answer clearly.

    The steps are the sign check's (:func:`socbounds.signals.sign.current_sign_evidence`:
    at least a fifth of the largest). They answer where :data:`ANSWERED` of them move the
    voltage against the current (positive on discharge) by :data:`ANSWER_NOISE` times the
    voltage's median change between samples and :data:`ANSWER_FLOOR` or more; the
    resistance is the median of ``-dV / dI`` over them. Scale-free in the current: a
    current read 1000x too small shows a resistance 1000x the cell's.
    """
    from socbounds.signals.sign import current_sign_evidence

    found = current_sign_evidence(current, voltage)
    if found.steps == 0:
        return None
    di = np.diff(np.asarray(current, dtype=float))[found.at]
    change = np.diff(np.asarray(voltage, dtype=float))
    # the answer on the step's sample, or on the next where it is larger (a logger that
    # reads the voltage a sample late)
    now, late = change[found.at], np.r_[change[1:], 0.0][found.at]
    dv = np.where(np.abs(late) > np.abs(now), late, now)
    noise = float(np.median(np.abs(change)))
    clear = (dv * di < 0) & (np.abs(dv) >= max(ANSWER_NOISE * noise, ANSWER_FLOOR))
    if clear.mean() < ANSWERED:
        return None
    return float(np.median(-dv / di)), int(found.steps)


def check_step_resistance(current: np.ndarray, voltage: np.ndarray, cell: Any,
                          where: str) -> None:
    """Raise :class:`InputError` when the voltage answers the current's steps as a
    resistance :data:`RESISTANCE_FACTOR` times the cell's instantaneous one or more
    (:func:`step_resistance`): a current 1000x too small (amperes under ``[mA]``), which
    on a flat open-circuit voltage no other check sees."""
    found = step_resistance(current, voltage)
    if found is None:
        return
    shown, steps = found
    own = float(cell.instantaneous_resistance())
    if shown > RESISTANCE_FACTOR * own:
        unit = "is the current 1000x too small (amperes read as milliamperes: --current-unit A)"
        other = "is the record another cell's (--cell: a smaller or colder one)"
        # (a unit slip shows about 1000x; a cell unlike the default one, tens to hundreds)
        first, then = (unit, other) if shown > UNIT_SLIP * own else (other, unit)
        raise InputError(
            f"{where}: the voltage answers the current's steps as a resistance of "
            f"{shown:.4g} ohm (the median of {steps} steps), {shown / own:.0f}x the cell's "
            f"{own * 1e3:.3g} mohm: {first}? or {then}?"
        )


def _wander(v: np.ndarray, level: np.ndarray, resting: np.ndarray) -> float:
    """How far the medians of a quiet voltage may move without a current [V].

    Measured where the record is calmest, so that a voltage that moves with a current
    the record does not show (which a dead channel's record is throughout) does not
    count as its noise: over windows of :data:`CALM_BLOCKS` medians at rest, the
    spread of the medians about a straight line (a relaxation's slope is not noise)
    and the noise of one-sample changes; of each, the tenth percentile over the
    windows. The wander is the larger of 6 such spreads and 8 noise deviations of a
    median, and at least 3 steps of the sensor's resolution.
    """
    dv = np.diff(v)
    steps = np.abs(dv[np.abs(dv) > 1e-9])
    resolution = float(np.percentile(steps, 5)) if steps.size else 0.0
    windows = level.size // CALM_BLOCKS
    if windows == 0:
        return 3.0 * resolution
    calm = resting[:windows * CALM_BLOCKS].reshape(windows, CALM_BLOCKS).all(axis=1)
    if calm.sum() < 3:
        return 3.0 * resolution
    levels = level[:windows * CALM_BLOCKS].reshape(windows, CALM_BLOCKS)[calm]
    x = np.arange(CALM_BLOCKS) - (CALM_BLOCKS - 1) / 2.0
    slope = levels @ x / float(x @ x)
    spread = np.std(levels - levels.mean(axis=1, keepdims=True) - slope[:, None] * x, axis=1)
    n = CALM_BLOCKS * BLOCK
    samples = np.diff(v[:windows * n].reshape(windows, n)[calm], axis=1)
    noise = 1.4826 * np.median(np.abs(samples - np.median(samples, axis=1, keepdims=True)),
                               axis=1) / np.sqrt(BLOCK)
    return max(6.0 * float(np.percentile(spread, 10)), 8.0 * float(np.percentile(noise, 10)),
               3.0 * resolution)


def check_current_answers(time: np.ndarray, current: np.ndarray, voltage: np.ndarray,
                          cell: Any, where: str, earlier: int = 0) -> int:
    """Raise :class:`InputError` when the voltage swings while the current rests
    (:func:`unanswered_swings`: a dead current channel, a current 1000x too small).

    ``earlier``: such turns in the record's earlier chunks. Returns the turns so far.
    """
    turns = earlier + unanswered_swings(time, current, voltage, cell)
    if turns >= MIN_TURNS:
        raise InputError(
            f"{where}: the voltage swings up and down ({turns} turns of {SWING_VOLTAGE * 1e3:g} "
            f"mV or more) while the current stays below {REST_C_RATE:g}C of the cell's "
            f"{float(cell.Q_nom):g} Ah; at rest a cell's voltage only relaxes: is the current "
            "channel dead, or its unit 1000x too small (amperes read as milliamperes: "
            "--current-unit A)? or is the record another cell's (--cell), or is the "
            "voltage reading wandering by itself (a faulty or noisy channel)?"
        )
    return turns


def unanswered_swings(time: np.ndarray, current: np.ndarray, voltage: np.ndarray,
                      cell: Any) -> int:
    """How often the voltage turns back by a swing while the current rests.

    At rest a cell's voltage relaxes one way, towards its open-circuit value; it swings
    up and down only when a current drives it. The voltage is taken as medians of
    :data:`BLOCK` samples (noise and one-sample spikes drop out). A median is at rest
    where the current, over its samples and two either side (a lagging logger), stays
    within :data:`REST_C_RATE` times ``Q_nom`` of its rest level (the median of the small
    currents: a sensor's offset) but for one sample (a noisy sensor's), its readings lie
    within the cell's window (``V_min`` to ``V_max`` widened by half a volt: drop-outs
    and spikes are the estimator's faults) and no interval in it is longer than
    :data:`GAP_FACTOR` times the record's median one (over a gap the current is not in
    the record). Over each stretch at rest the turns are counted (:func:`_turns`): moves
    of at least :data:`SWING_VOLTAGE` and of the voltage's own wander (:func:`_wander`)
    against the way of the last such move.
    """
    v = np.asarray(voltage, dtype=float)
    if v.size < 4 * BLOCK:
        return 0
    level, whole, _ = _rest_blocks(time, current, v, cell)
    return _turns(level, whole, max(SWING_VOLTAGE, _wander(v, level, whole)))


def _rest_blocks(time: np.ndarray, current: np.ndarray, v: np.ndarray,
                 cell: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Medians of :data:`BLOCK` samples of the voltage, whether each is at rest (see
    :func:`unanswered_swings`), and the gaps before the samples (bool per sample)."""
    from numpy.lib.stride_tricks import sliding_window_view

    i = np.asarray(current, dtype=float)
    limit = REST_C_RATE * float(cell.Q_nom)
    small = np.abs(i) < 5.0 * limit
    rest = float(np.median(i[small])) if small.any() else 0.0  # a sensor's offset at rest
    dt = np.diff(np.asarray(time, dtype=float))
    after_gap = np.r_[False, dt > GAP_FACTOR * float(np.median(dt))]
    inside = (v >= float(cell.V_min) - 0.5) & (v <= float(cell.V_max) + 0.5) & ~after_gap
    blocks = v.size // BLOCK
    n = blocks * BLOCK
    # a block is at rest where its samples, and two either side (a lagging logger's
    # step), are, but for one (a noisy or quantised current sensor's odd sample)
    off = np.abs(np.r_[i[:1], i[:1], i[:n], i[n - 1:n], i[n - 1:n]] - rest)
    around = np.sort(sliding_window_view(off, BLOCK + 4)[::BLOCK][:blocks], axis=1)
    whole = (around[:, -2] < limit) \
        & inside[:n].reshape(blocks, BLOCK).all(axis=1)
    level = np.median(v[:n].reshape(blocks, BLOCK), axis=1)
    return level, whole, after_gap


def explained_either_way(time: np.ndarray, current: np.ndarray, voltage: np.ndarray,
                         cell: Any) -> tuple[float, float] | None:
    """How well the voltage follows the cell's open-circuit voltage along the charge
    counted as read, and counted the other way round: RMS [V] of each, or None where the
    current's steps already tell its sign (:mod:`socbounds.signals.sign`) or the record
    moves too little charge (less than :data:`SIGN_CHARGE` of the capacity) to tell.

    Under either sign the voltage is taken as ``OCV(SOC) - R I`` along the counted charge,
    with the start's SOC and ``R >= 0`` (the ohmic and kinetic drop) chosen for the best
    fit: a constant-current discharge logged positive on charge climbs the curve where
    the voltage falls (a record with a few steps only: the steps cannot tell).
    """
    from socbounds.signals.sign import MIN_STEPS, current_sign_evidence

    if not hasattr(cell, "open_circuit_curve") or current.size < 10:
        return None
    t, i, v = (np.asarray(a, dtype=float) for a in (time, current, voltage))
    # steps tell the sign when they are steps: a smooth current (a constant-voltage
    # charge's decay) has "steps" of a fraction of a percent of its range, which the
    # voltage's own drift answers either way
    steps = float(np.max(np.abs(np.diff(i)))) >= TRUE_STEP * float(np.ptp(i))
    if steps and current_sign_evidence(i, v).steps >= MIN_STEPS:
        return None
    counted = counted_charge(t, i) / float(cell.Q_nom)
    if np.ptp(counted) < SIGN_CHARGE:
        return None
    soc, ocv = cell.open_circuit_curve()
    starts = np.linspace(0.0, 1.0, 101)
    rms = []
    for s in (1.0, -1.0):
        path = np.clip(starts[:, None] - s * counted[None, :], 0.0, 1.0)  # (starts, T)
        rest = v[None, :] - np.interp(path, soc, ocv)
        drop = s * i
        power = float(drop @ drop)
        r = np.maximum(-(rest @ drop) / power, 0.0) if power > 0 else np.zeros(starts.size)
        fit = rest + r[:, None] * drop[None, :]
        rms.append(float(np.sqrt(np.mean(fit**2, axis=1)).min()))
    return rms[0], rms[1]


def unexplained_rest_change(time: np.ndarray, current: np.ndarray, voltage: np.ndarray,
                            cell: Any) -> tuple | None:
    """Two rests whose voltages differ by more than the charge between them explains.

    A rest is :data:`REST_BLOCKS` medians at rest in a row (:func:`unanswered_swings`'
    rule); its last median is taken as its relaxed voltage. Between two rests of one
    stretch without a gap, the open-circuit voltage can change at most by its largest
    change over :data:`CHARGE_SLACK` times the counted charge (anywhere in the cell's
    window: ``cell.open_circuit_curve()``); with :data:`RELAX_MARGIN` for the polarisation the
    rests still hold (each rest's move since the load before it, as much again to come),
    a larger change says the counted charge is too small. Returns ``((t1, v1), (t2,
    v2), counted [Ah], margin [V], needed [Ah] or None)`` for the pair that exceeds the
    bound by the most (needed: the least charge over which the open-circuit voltage
    changes by the change less the margin; None: not even over the whole window), or
    None.
    """
    v = np.asarray(voltage, dtype=float)
    t = np.asarray(time, dtype=float)
    if v.size < REST_BLOCKS * BLOCK or not hasattr(cell, "open_circuit_curve"):
        return None
    level, whole, after_gap = _rest_blocks(t, current, v, cell)
    # the last median of each run of REST_BLOCKS or more at rest
    padded = np.r_[False, whole, False].astype(np.int8)
    starts, ends = np.flatnonzero(np.diff(padded) == 1), np.flatnonzero(np.diff(padded) == -1)
    long = ends - starts >= REST_BLOCKS
    starts, ends = starts[long][:MAX_RESTS], ends[long][:MAX_RESTS] - 1
    if ends.size < 2:
        return None
    rows = (ends + 1) * BLOCK - 1
    # what a rest's voltage may still relax: as much as it has moved since the load
    # before it (a record that starts at rest: twice its move within the rest)
    settled = np.where(starts > 0, np.abs(level[ends] - level[np.maximum(starts - 1, 0)]),
                       2.0 * np.abs(level[ends] - level[starts]))
    i = np.asarray(current, dtype=float)
    counted = counted_charge(t, i)[rows]
    stretch = np.cumsum(after_gap)[rows]
    a, b = np.triu_indices(rows.size, k=1)
    same = stretch[a] == stretch[b]
    a, b = a[same], b[same]
    if a.size == 0:
        return None
    capacity = float(cell.Q_nom)
    moved = np.abs(counted[b] - counted[a])
    margin = RELAX_MARGIN + settled[a] + settled[b]
    widths, reach = _ocv_reach(cell)
    excess = np.abs(level[ends[b]] - level[ends[a]]) - margin \
        - np.interp(np.minimum(CHARGE_SLACK * moved / capacity, 1.0), widths, reach)
    worst = int(np.argmax(excess))
    if excess[worst] <= 0:
        return None
    p, q = ends[a[worst]], ends[b[worst]]
    # the least cell-SOC interval over which the OCV changes by the rest of the change
    k = int(np.searchsorted(reach, abs(level[q] - level[p]) - margin[worst]))
    return ((float(t[rows[a[worst]]]), float(level[p])), (float(t[rows[b[worst]]]),
            float(level[q])), float(moved[worst]), float(margin[worst]),
            None if k >= widths.size else float(widths[k]) * capacity)


def _ocv_reach(cell: Any) -> tuple[np.ndarray, np.ndarray]:
    """Cell-SOC widths (0 to 1) and, for each, the largest change of the open-circuit
    voltage over any interval of that width in the window [V] (nondecreasing)."""
    soc, ocv = cell.open_circuit_curve()
    largest = np.array([np.max(np.abs(ocv[k:] - ocv[:soc.size - k])) for k in range(soc.size)])
    return soc, np.maximum.accumulate(largest)


def _turns(level: np.ndarray, resting: np.ndarray, threshold: float) -> int:
    """Turns of a hysteresis zigzag over ``level`` within its ``resting`` stretches: a
    move of ``threshold`` sets the way, a move back by as much from the extreme since is
    a turn."""
    turns, direction = 0, 0
    high = low = extreme = float("nan")
    for value, ok in zip(level.tolist(), resting.tolist(), strict=True):
        if not ok:  # a stretch ends: the next one starts afresh
            direction, high, low = 0, float("nan"), float("nan")
        elif direction == 0:  # no swing yet in this stretch: its first one sets the way
            high, low = max(high, value) if high == high else value, \
                min(low, value) if low == low else value
            if value - low >= threshold or high - value >= threshold:
                direction, extreme = (1 if value - low >= threshold else -1), value
        elif direction * (value - extreme) > 0:
            extreme = value  # further the same way
        elif abs(value - extreme) >= threshold:  # back by a swing: a turn
            turns += 1
            direction, extreme = -direction, value
    return turns
