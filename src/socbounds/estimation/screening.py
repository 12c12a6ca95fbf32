"""Screening of telemetry: samples known to be bad are caught, not estimated.

One module, used identically by the batch :func:`~socbounds.estimation.estimate.estimate`
(all samples at once), the chunked command line and the streaming
:meth:`~socbounds.estimation.streaming.IntervalObserver.update` (one sample of many cells
at a time). Every rule is causal: it looks at the sample and at what came before it
(:class:`ScreenState`), so that a record screened in one go, in chunks or one sample at a
time gives the same decisions. The rules, their policies and flags (``docs/faults.md``):

=====================  ==================================================  ==================
fault                  detection                                            policy
=====================  ==================================================  ==================
voltage implausible    ``V`` outside ``[v_low, v_high]``: the open-circuit  voltage rejected
                       range over the cell-SOC window widened by the
                       overpotential at the current limit and a margin
voltage stuck          the same value ``stuck_samples`` times in a row      voltage rejected
                       while the current moved by ``stuck_c_rate`` C, or
                       under a steady current more often in a row than the
                       log's own repeats make likelier than
                       ``stuck_improbable`` while the charge moved should
                       have changed the open-circuit voltage (by
                       ``stuck_steps`` of the log's typical step unless
                       repeats are rarer than ``stuck_rare``), or at rest
                       for ``stuck_min_time`` in a log whose voltage at
                       rest repeats less often than ``stuck_rare``, more
                       often in a row than that rate makes likelier than
                       ``stuck_improbable``
current beyond limit   ``|I| > max_c_rate * Q_nom``                          last good current
                                                                            held, voltage
                                                                            rejected
gap in time            ``dt`` longer than the observer's memory             rest, open loop;
                       (``rate * dt > gap_limit``) and ``min_gap``, or      the voltage after
                       ``gap_ratio`` times the interval before it and the   it weighs as one
                       finest coarse interval (an outage)                   fine sample; under
                                                                            load: re-anchored
coarse sampling        ``rate * dt > coarse_limit``                         the voltage weighs
                                                                            as one fine sample
absurd interval        ``dt > max_interval``                                sample rejected
=====================  ==================================================  ==================

``rate`` is the observer's slowest error decay rate (the largest real part of the
discretised error system's eigenvalues, :func:`observer_rate`). *Voltage rejected*
means the observer runs open loop over the sample (the same grid without output
injection, driven by the current alone: no voltage correction); in certified mode the
voltage side then admits every surface concentration reachable from the previous
sample's set (it only grows). The certified mode's current band widens where the
current is not known (:attr:`Screened.current_band`). *Re-anchored*: after a gap whose
edges carry current, the charge it moved is not known; the estimator weighs the held
estimate against the readings that follow (:mod:`socbounds.estimation.anchoring`).

*Weighs as one fine sample*: the observer's discrete update holds the sample's voltage
(its inversion) over the interval before it. A voltage is a reading at one instant; held
over a long interval it would count as that much evidence (a 60 s interval: half the
observer's error corrected by one reading, taken in the middle of a pulse, say). Over an
interval longer than the finest coarse one, ``h = coarse_limit / rate`` (1.8 s at
``lambda = -5``), the observer runs open loop, driven by the current alone, up to ``h``
before the sample and is corrected by its voltage over that last ``h`` only
(:attr:`Screened.hold`). A log sampled coarsely throughout is still corrected, by
``coarse_limit`` of the error per sample.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from functools import cached_property, lru_cache
from typing import Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import FARADAY
from socbounds.cell.reduced import reduced_model
from socbounds.checks import plain, real_number, whole_number
from socbounds.errors import ParameterError
from socbounds.estimation.observer import ObserverModel

#: changes between consecutive voltages below this [V] are a float's round-off, not a
#: step of the log's resolution
MIN_STEP = 1e-6
#: stoichiometries at which a repeated reading is placed on the reduced model's curve
PLACES = 401


@dataclass(frozen=True)
class Screening:
    """Thresholds of the screening (defaults in :mod:`socbounds.defaults`).

    Attributes
    ----------
    max_c_rate : float
        The cell's current limit in C (times ``Q_nom``, either direction).
    voltage_margin : float
        Added on both sides of the plausible voltage range [V].
    stuck_samples : int
        A voltage repeated exactly this many times in a row ...
    stuck_c_rate : float
        ... while the current moved by more than this (in C) is stuck.
    stuck_load_c_rate : float
        A voltage repeated while the current is above this (in C) ...
    stuck_steady : float
        ... and steady, within this fraction of it from the run's first sample and from
        sample to sample (a charger's constant-voltage phase holds the voltage while the
        current falls) ...
    stuck_min_time : float
        ... for at least this long [s] (a cell's voltage can pause for a moment under a
        steady current, where its polarisation's growth meets the OCV's fall) ...
    stuck_improbable : float
        ... more times in a row than is this likely at the log's own rate of repeats
        under load so far is stuck (a constant current does not move, but a reading
        with noise or a fine resolution does; a log written in coarse steps repeats
        values often and is given as long) ...
    stuck_steps : float
        ... while the charge it moved should have changed the open-circuit voltage by
        more than this many of the log's typical voltage step so far (its resolution;
        the reduced model's OCV curve, wherever on it the repeated voltage puts the
        cell) ...
    stuck_rare : float
        ... or by this many of 1 uV, where the log repeats under a steady load less
        often than this fraction of its samples (noisy or finely resolved: a repeat
        alone says it). At rest (a current of ``stuck_load_c_rate`` or less before and
        then) a voltage repeated for ``stuck_min_time`` is stuck where the log's voltage
        at rest repeats less often than this, more times in a row than
        ``stuck_improbable`` allows at that rate (a noisy sensor does not read one
        value for seconds; a quantised or relaxed noise-free log repeats at rest and is
        not judged).
    coarse_limit : float
        A sample interval over which the observer's slowest error mode decays by more
        than this fraction (``rate * dt``) is coarse.
    gap_limit : float
        ... and by more than this (``rate * dt``; 1 = one time constant) a gap.
    min_gap : float
        An interval shorter than this [s] is never a gap by ``gap_limit`` alone (only as
        an outage, by ``gap_ratio``): on a cell whose observer forgets within a second, a
        1 Hz log is coarse sampling, not a record of gaps.
    gap_ratio : float
        An interval more than this many times the interval before it, and more than this
        many times the finest coarse interval (``coarse_limit / rate``), is a gap too (an
        outage in a regular log), whatever the observer's memory.
    recovery_time_constants : float
        After a gap the samples are flagged :attr:`Flag.RECOVERING` for this many of
        the observer's time constants (``1/rate``); after rejected readings while the
        share of the observer's correction they made it miss, ``m`` (an exponential
        average at the observer's rate of 1 where a reading was rejected, 0 where one
        was used), is more than ``exp(-recovery_time_constants)``: a gap misses all of
        it, 3 time constants, a 60 s drop-out about 2.3 of them, a reading or two
        nothing.
    reanchor : bool
        After a gap under load (one that may have moved charge the record does not
        show) re-anchor the estimate on the voltages that follow
        (:mod:`socbounds.estimation.anchoring`); False: the observer goes on from the
        held estimate.
    max_interval : float
        Longer intervals [s] are absurd (a corrupted timestamp).
    """

    max_c_rate: float = defaults.MAX_C_RATE
    voltage_margin: float = defaults.VOLTAGE_MARGIN
    stuck_samples: int = defaults.STUCK_SAMPLES
    stuck_c_rate: float = defaults.STUCK_C_RATE
    stuck_load_c_rate: float = defaults.STUCK_LOAD_C_RATE
    stuck_improbable: float = defaults.STUCK_IMPROBABLE
    stuck_steady: float = defaults.STUCK_STEADY
    stuck_min_time: float = defaults.STUCK_MIN_TIME
    stuck_steps: float = defaults.STUCK_STEPS
    stuck_rare: float = defaults.STUCK_RARE
    coarse_limit: float = defaults.COARSE_LIMIT
    gap_limit: float = defaults.GAP_LIMIT
    min_gap: float = defaults.MIN_GAP
    gap_ratio: float = defaults.GAP_RATIO
    recovery_time_constants: float = defaults.RECOVERY_TIME_CONSTANTS
    reanchor: bool = True
    max_interval: float = defaults.MAX_INTERVAL

    def __post_init__(self) -> None:
        for f in fields(self):
            # each stored as a plain int, bool or float (a checkpoint is JSON)
            if f.name == "stuck_samples":
                object.__setattr__(self, f.name,
                                   whole_number(self.stuck_samples, "stuck_samples", 2))
                continue
            if f.name == "reanchor":
                if not isinstance(self.reanchor, bool | np.bool_):
                    raise ParameterError(f"reanchor must be True or False, got "
                                         f"{plain(self.reanchor)}")
                object.__setattr__(self, f.name, bool(self.reanchor))
                continue
            value = real_number(getattr(self, f.name), f.name)
            if value <= 0:
                raise ParameterError(f"{f.name} must be > 0, got {value:g}")
            if f.name in ("stuck_improbable", "stuck_rare") and value >= 1:
                raise ParameterError(f"{f.name} is a probability: must lie in (0, 1), "
                                     f"got {value:g}")
            object.__setattr__(self, f.name, value)
        if self.max_interval <= self.min_gap:
            raise ParameterError(
                f"max_interval ({self.max_interval:g} s) must be above min_gap "
                f"({self.min_gap:g} s): an interval is absurd only beyond any gap")
        if self.gap_ratio <= 1:
            raise ParameterError(f"gap_ratio must be > 1, got {self.gap_ratio:g}")
        if self.coarse_limit >= self.gap_limit:
            raise ParameterError(
                f"coarse_limit ({self.coarse_limit:g}) must be below gap_limit "
                f"({self.gap_limit:g})"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@lru_cache(maxsize=64)  # once per observer, not per cell of a fleet
def observer_rate(model: ObserverModel, eps: float) -> float:
    """The observer's slowest error decay rate [1/s]: ``-max Re eig A(eps)``."""
    A, _ = model.observer_system(eps)
    return float(-np.linalg.eigvals(A).real.max())


@dataclass
class ScreenState:
    """What the screening carries from one sample to the next, per cell."""

    started: bool = False
    last_voltage: np.ndarray = field(default_factory=lambda: np.zeros(0))
    last_current: np.ndarray = field(default_factory=lambda: np.zeros(0))
    last_good_current: np.ndarray = field(default_factory=lambda: np.zeros(0))
    run_length: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    run_low: np.ndarray = field(default_factory=lambda: np.zeros(0))
    run_high: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the interval before the last sample [s] (nan before the second sample)
    last_dt: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: time from the last gap to the last sample [s] (inf: no gap yet)
    since_gap: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: repeats under load in the run of repeated voltages the last sample ends
    run_loaded: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: the log's rate of repeats under load when that run started
    run_rate: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: samples under load so far, and how many of them repeated the voltage before
    loaded: np.ndarray = field(default_factory=lambda: np.zeros(0))
    repeats: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: charge moved over the run of repeated voltages the last sample ends [C]
    run_charge: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the current at that run's first sample [A]
    run_first: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the changes between consecutive voltages so far (those of 1 uV or more): how many,
    #: and the sum of their logarithms (their geometric mean is the log's typical step)
    step_count: np.ndarray = field(default_factory=lambda: np.zeros(0))
    step_log_sum: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the share of the observer's correction missed over its memory (rejected readings)
    missed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: 1 where the run of repeated voltages the last sample ends has seen its current
    #: below its running maximum (a charge current's magnitude rising back), else 0
    run_rose: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: samples at rest so far (no current before nor then), how many repeated the voltage
    rested: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rest_repeats: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: repeats at rest in the run of repeated voltages the last sample ends, the log's
    #: rate of repeats at rest when that run started, and how long it has lasted [s]
    run_rested: np.ndarray = field(default_factory=lambda: np.zeros(0))
    run_rest_rate: np.ndarray = field(default_factory=lambda: np.zeros(0))
    run_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: time from the record's first sample to the last [s], and the share of the start's
    #: error the rejected readings kept the observer from correcting, decayed since
    elapsed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    start_missed: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def initial(cls, cells: int) -> ScreenState:
        return cls(False, **{name: np.full(cells, _START.get(name, 0.0), dtype=_kind(name))
                             for name in cls.arrays()})

    @classmethod
    def arrays(cls) -> tuple[str, ...]:
        """Names of the per-cell arrays (every field but ``started``)."""
        return tuple(f.name for f in fields(cls) if f.name != "started")

    def own(self) -> None:
        """Every per-cell array made this state's own copy, of the type the compiled rules
        advance in place (a restored checkpoint's or a caller's arrays are not written)."""
        for name in self.arrays():
            setattr(self, name, np.array(getattr(self, name), dtype=_kind(name)))


#: the screening's per-cell arrays of whole numbers (the others are floats)
WHOLE_ARRAYS = ("run_length", "run_loaded")
#: the per-cell arrays' values before the first sample, where not 0: the markers (no
#: interval before the first sample, no gap yet) and the repeat rates' even prior
_START = {"last_dt": np.nan, "since_gap": np.inf, "run_rate": 0.5, "run_rest_rate": 0.5}


def _kind(name: str) -> type:
    return np.int64 if name in WHOLE_ARRAYS else float


@dataclass(frozen=True)
class Screened:
    """The screening's decisions per sample, arrays of shape (samples, cells).

    Attributes
    ----------
    flags : ndarray of int
        Screening :class:`Flag` bits.
    current : ndarray
        The current the observer is driven with over the interval before the sample [A]
        (the sample's own current is what the voltage is inverted with, unless rejected).
    use_voltage : ndarray of bool
        False where the voltage must not correct the observer.
    dt : ndarray, shape (samples,)
        The interval the observer advances over [s] (0 where the sample is rejected
        whole; ``nan`` for the record's first sample).
    current_low, current_high : ndarray
        Certified mode: bounds on the true current where it is not known from the sample
        [A] (``nan`` elsewhere).
    hold : ndarray, shape (samples,)
        How long before the sample its voltage corrects the observer [s]: ``dt``, or the
        finest coarse interval after a gap or over coarse sampling (open loop before).
    """

    flags: np.ndarray
    current: np.ndarray
    use_voltage: np.ndarray
    dt: np.ndarray
    current_low: np.ndarray
    current_high: np.ndarray
    hold: np.ndarray


class Screener:
    """The screening rules of one cell model and observer (see the module docstring)."""

    def __init__(self, model: ObserverModel, eps: float, settings: Screening) -> None:
        cell = model.cell
        self.settings = settings
        self.i_max = settings.max_c_rate * cell.Q_nom
        reduced = reduced_model(cell)
        x0, x100 = reduced.soc_window
        c = np.linspace(x0, x100, 201) * cell.c_max_n
        volts = np.concatenate([reduced.h(c, i) for i in (-self.i_max, 0.0, self.i_max)])
        self.v_low = float(volts.min()) - settings.voltage_margin
        self.v_high = float(volts.max()) + settings.voltage_margin
        self.rate = observer_rate(model, eps)
        #: the longest interval over which a voltage corrects the observer [s]
        self.hold = settings.coarse_limit / self.rate
        #: charge [C] that moves the cell across its whole SOC window
        self.window_charge = reduced.capacity_window() * 3600.0
        self.stuck_current = settings.stuck_c_rate * cell.Q_nom
        self.load_current = settings.stuck_load_c_rate * cell.Q_nom
        #: a repeated reading this close to the cell's charge limit may be a charger's
        #: constant-voltage phase [V]
        self.v_regulated = float(cell.V_max) - defaults.STUCK_CV_MARGIN
        self.reduced = reduced
        #: anode stoichiometry moved per coulomb of discharge [1/C]
        self.per_coulomb = 1.0 / (cell.anode_capacity * FARADAY)
        #: the places a repeated reading may put the cell at, and their OCV
        self.places = np.linspace(*reduced.x_n_range, PLACES)
        self.places_ocv = reduced.ocv(self.places)

    def screen(
        self, current: np.ndarray, voltage: np.ndarray, dts: np.ndarray, state: ScreenState
    ) -> Screened:
        """Decisions for samples ``current, voltage`` of shape (T, cells); ``state`` advances.

        ``dts`` (shape (T,)) holds the interval before each sample, ``nan`` for the first
        sample of the record. The rules run sample after sample in compiled code
        (:func:`~socbounds.estimation.kernels.screen_time`,
        :func:`~socbounds.estimation.kernels.screen_stuck`,
        :func:`~socbounds.estimation.kernels.screen_samples`), so that a record screened
        at once, in chunks or one sample at a time gives the same decisions, bit for bit.
        """
        from socbounds.estimation.kernels import screen_samples, screen_time

        s = self.settings
        current = np.ascontiguousarray(current, dtype=float)
        voltage = np.ascontiguousarray(voltage, dtype=float)
        dts = np.ascontiguousarray(dts, dtype=float)
        last_dt = float(state.last_dt[0]) if state.last_dt.size else np.nan
        invalid, gap, coarse = screen_time(dts, last_dt, self.rate, self.hold, s.max_interval,
                                           s.gap_ratio, s.gap_limit, s.min_gap,
                                           s.coarse_limit)
        state.own()  # advanced in place
        stuck = self._stuck(current, voltage, dts, state)
        flags, used, use_voltage, lo, hi, hold = screen_samples(
            current, voltage, dts, invalid, gap, coarse, stuck, self._sample_limits,
            state.last_good_current, state.missed, state.since_gap, state.elapsed,
            state.start_missed)
        state.last_dt = np.full(current.shape[1], dts[-1])
        state.started = True
        return Screened(flags, used, use_voltage, np.where(invalid, 0.0, dts), lo, hi, hold)

    @cached_property
    def _sample_limits(self) -> tuple[float, ...]:
        return (self.i_max, self.v_low, self.v_high, self.rate, self.hold, self.window_charge,
                self.settings.recovery_time_constants, defaults.START_TOLERANCE)

    @cached_property
    def _stuck_limits(self) -> tuple[float, ...]:
        s = self.settings
        return tuple(float(value) for value in (
            s.stuck_samples, s.stuck_steady, self.stuck_current, self.load_current,
            self.v_regulated, s.stuck_improbable, s.stuck_min_time, defaults.STUCK_STEP_COUNT,
            MIN_STEP, s.stuck_rare))

    def _stuck(self, current: np.ndarray, voltage: np.ndarray, dts: np.ndarray,
               state: ScreenState) -> np.ndarray:
        """Where the voltage has repeated while the current moved, or under load more
        often in a row than the log's own repeats make likely while the charge moved
        should have changed it (:meth:`_should_have_moved`); ``state`` (its arrays its own,
        :meth:`ScreenState.own`) advances."""
        from socbounds.estimation.kernels import screen_stuck

        names = ("last_voltage", "last_current", "run_length", "run_low", "run_high",
                 "run_loaded", "run_rate", "loaded", "repeats", "run_charge", "run_first",
                 "step_count", "step_log_sum", "run_rose", "rested", "rest_repeats",
                 "run_rested", "run_rest_rate", "run_time")
        stuck, check, charge, step, rate = screen_stuck(
            current, voltage, dts, state.started, self._stuck_limits,
            *(getattr(state, name) for name in names))
        if check.any():
            at = np.nonzero(check)
            stuck[at] = self._should_have_moved(voltage[at], current[at], charge[at],
                                                step[at], rate[at])
        return stuck

    def _should_have_moved(self, voltage: np.ndarray, current: np.ndarray,
                           charge: np.ndarray, step: np.ndarray,
                           rate: np.ndarray) -> np.ndarray:
        """Whether the charge moved over a run of one repeated voltage under a steady
        current should have changed the cell's voltage by more than the log can hide.

        The reduced model places the cell at the repeated voltage and current, anywhere
        the reading allows (within one typical step of it, on every branch of the curve:
        on a flat curve a coarse reading leaves the stoichiometry open, and under load
        the curve may turn back). The run's charge moves the anode
        stoichiometry by ``-charge / (n_n F)``; a steady current keeps the
        overpotentials, so a real reading follows the open-circuit voltage's change,
        at least ``d`` over those places. It is stuck where ``d`` exceeds
        ``stuck_steps`` of the log's typical step, or of 1 uV where the log
        repeats under load less often than ``stuck_rare`` (noisy or finely resolved: a
        repeat alone says it; ``stuck_steps`` of 1 uV then, more than storing the value
        as a float may hide).
        """
        s, reduced = self.settings, self.reduced
        lo, hi = reduced.x_n_range
        c_max = reduced.cell.c_max_n
        margin = np.where(np.isfinite(step), step, 0.0)
        # every place on a grid where the curve passes within the margin of the reading
        # (under load it may turn back: all its branches count), and the ends of each
        # grid interval it crosses the reading in
        x = self.places
        off = reduced.h(x[None, :] * c_max, current[:, None]) - voltage[:, None]
        near = np.abs(off) <= margin[:, None]
        crossed = np.signbit(off[:, 1:]) != np.signbit(off[:, :-1])
        near[:, 1:] |= crossed
        near[:, :-1] |= crossed
        moved = np.clip(x[None, :] - charge[:, None] * self.per_coulomb, lo, hi)
        change = np.abs(reduced.ocv(moved) - self.places_ocv[None, :])
        least = np.where(near, change, np.inf).min(axis=1)
        floor = np.where(rate < s.stuck_rare, MIN_STEP, step)  # float storage hides less
        return np.isfinite(least) & (least > s.stuck_steps * floor)
