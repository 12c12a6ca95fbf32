r"""The dynamic part of a fit: film resistance, kinetics and diffusion from a pulse test.

Input: a pulse test (HPPC), current positive on discharge, from a known state (by
default full: the tests start from a CC-CV charge), with the tester's charge
counter when the log has gaps (Kollmeyer's HPPC file logs only the pulses; joined
with the file of the discharges between them it is a complete record).

**Model.** The project's plant (:class:`socbounds.plant.SPM`, exact zero-order-hold
steps) simulates the whole record from rest. Fitted, on a log scale: the lumped film
resistance ``R_f`` [Ohm], the rate constants ``k_n``, ``k_p`` and one diffusion time
``tau = R_n^2/D_n = R_p^2/D_p`` shared by both particles (``tie_diffusion=True``, the
default: the observer's reduced model ties the cathode's surface to the anode's,
which is exact when both particles share one normalised dynamics; free ``tau_n``,
``tau_p`` when False). The geometry behind these (radii, areas) is not identifiable
and stays the template's.

**Residual.** Each load event (a pulse or a discharge, with the rest that follows
it) is compared against its own rests: the voltage minus the straight line, in
charge, from the last sample before the event to the last sample of the rest after
it (:func:`event_path`), model minus measured. The offset of the OCV model at each
state and its slope error across the event (hysteresis, ageing between the tests)
drop out; what remains is the overpotential and its relaxation. Each sample
weighs as much as the time it stands for (``sqrt`` of half the intervals on either
side, so that the sum of squares is a time integral): the fit does not depend on
the logger's sampling rate, and a 10 s pulse logged at 10 Hz does not outweigh a
20 min discharge logged every minute. RMS values are over time, likewise.

**Gaps.** A log that leaves out part of the test (Kollmeyer's HPPC pulse file
without the discharges between the pulse sets) is split where the charge counter
moves by more than :data:`GAP_CHARGE` without a logged current to carry it; each
segment starts from rest at the counter's SOC (the test rests before each pulse
set). Joined with the missing file, the test is one segment, simulated throughout.

**Samples.** Every sample under load and for :data:`AFTER_LOAD` seconds after it;
in the rests one sample every :data:`REST_STEP` seconds, the merged intervals
carrying their mean current (exact for a rest at zero current). The record is cut
before the first load event that takes the reference SOC below ``min_soc``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from scipy.optimize import least_squares

from socbounds import defaults
from socbounds.cell.electrochemistry import terminal_voltage
from socbounds.cell.parameters import CellParameters
from socbounds.errors import InputError
from socbounds.plant import SPM
from socbounds.signals.measurement import Measurement
from socbounds.signals.profile import Profile

#: seconds kept at full rate after each load event
AFTER_LOAD = 30.0
#: seconds between the samples kept in a rest
REST_STEP = 10.0
#: a sample is under load when |I| exceeds this fraction of the record's largest |I|
LOAD_THRESHOLD = 0.01
#: charge [Ah] the counter may move without a logged current before a gap splits the record
GAP_CHARGE = 1e-3
#: lowest reference SOC the fit uses (the last pulses reach the cut-off)
MIN_SOC = 0.1
#: log-scale search range around the starting values (factors)
SEARCH_FACTOR = 1e4
#: shells per particle of the plant during the fit
FIT_N_RADIAL = defaults.PLANT_N_RADIAL

TIED = ("R_f", "k_n", "k_p", "tau")
FREE = ("R_f", "k_n", "k_p", "tau_n", "tau_p")


@dataclass(frozen=True)
class PulseRecord:
    """A pulse test prepared for fitting.

    Attributes
    ----------
    time, current, voltage : ndarray
        The kept samples (see the module notes).
    reference : ndarray
        Per sample, :func:`event_path` of the measured voltage.
    on : ndarray of bool
        Under load.
    charge : ndarray
        Charge discharged since the record's start [Ah].
    start_soc : float
        Cell SOC at the start.
    capacity : float
        The capacity the SOC refers to [Ah].
    weight : ndarray
        Residual weight per sample: ``sqrt(dt / mean dt)`` with ``dt`` the time the
        sample stands for.
    segments : ndarray of int
        Index of the first sample of each segment (see the module notes); ``[0]``
        for a record without gaps.
    """

    time: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    reference: np.ndarray
    on: np.ndarray
    charge: np.ndarray
    start_soc: float
    capacity: float
    weight: np.ndarray
    segments: np.ndarray

    @property
    def soc(self) -> np.ndarray:
        """Reference cell SOC, ``start_soc - Q/capacity``."""
        return self.start_soc - self.charge / self.capacity

    def segment_slices(self) -> list[slice]:
        """The samples of each segment."""
        ends = [*self.segments[1:].tolist(), self.time.size]
        return [slice(int(a), int(b)) for a, b in zip(self.segments.tolist(), ends,
                                                       strict=True)]


def discharged_charge(meas: Measurement) -> np.ndarray:
    """Charge discharged since the first sample [Ah]: the tester's counter if logged,
    else the integral of the held current."""
    if meas.discharge_capacity is not None:
        return meas.discharge_capacity - meas.discharge_capacity[0]
    gaps = np.diff(meas.time)
    if gaps.size and gaps.max() > 100.0 * np.median(gaps):
        raise InputError(
            f"record {meas.name!r} has gaps of up to {gaps.max():.0f} s and no charge counter: "
            "the charge drawn in the gaps is unknown (join the files of the test, or log Ah)"
        )
    return np.cumsum(np.r_[0.0, meas.current[1:] * gaps]) / 3600.0


def event_path(voltage: np.ndarray, on: np.ndarray, charge: np.ndarray,
               segments: np.ndarray | None = None) -> np.ndarray:
    """Per sample, the line in charge between the rests around its load event.

    An event runs from its first sample under load to the last sample before the next
    event (its rest included) or the end of its segment. The line goes from the
    voltage of the sample before the event to that of the event's last sample, in
    proportion to the charge passed since the event began; before a segment's first
    event it is the voltage itself.
    """
    n = voltage.size
    path = voltage.astype(float).copy()
    bounds = [0, n] if segments is None else [*np.asarray(segments).tolist(), n]
    for lo, hi in pairwise(bounds):
        seg_on = on[lo:hi]
        starts = np.flatnonzero(seg_on & ~np.r_[False, seg_on[:-1]]) + lo
        if starts.size == 0:
            continue
        ends = np.r_[starts[1:], hi].astype(int)
        for a, b in zip(starts.astype(int).tolist(), ends.tolist(), strict=True):
            pre = a - 1 if a > lo else a
            q = charge[a:b] - charge[pre]
            total = q[-1] if b > a else 0.0
            share = q / total if abs(total) > 1e-12 else np.zeros_like(q)
            path[a:b] = voltage[pre] + (voltage[b - 1] - voltage[pre]) * share
    return path


def prepare_pulses(
    meas: Measurement,
    capacity: float,
    *,
    start_soc: float = 1.0,
    min_soc: float = MIN_SOC,
    after_load: float = AFTER_LOAD,
    rest_step: float = REST_STEP,
) -> PulseRecord:
    """Cut and thin a pulse test for fitting (see the module notes)."""
    charge = discharged_charge(meas)
    soc = start_soc - charge / capacity
    current, time, voltage = meas.current, meas.time, meas.voltage
    scale = float(np.max(np.abs(current)))
    if scale == 0:
        raise InputError(f"pulse test {meas.name!r} has no current")
    on = np.abs(current) > LOAD_THRESHOLD * scale
    below = np.flatnonzero(soc < min_soc)
    end = time.size
    if below.size:
        end = int(below[0])
        while end > 0 and on[end]:
            end -= 1
        end += 1
    if end < 10:
        raise InputError(f"pulse test {meas.name!r} starts below the lowest SOC used, {min_soc}")
    # gaps: the counter moved without a logged current to carry it
    logged = current[1:end] * np.diff(time[:end]) / 3600.0
    unlogged = np.abs(np.diff(charge[:end]) - logged) > GAP_CHARGE
    starts = np.r_[0, np.flatnonzero(unlogged) + 1]
    # which samples to keep: load, shortly after load, and a thinned rest
    keep = np.zeros(end, dtype=bool)
    last_on, next_rest = -np.inf, -np.inf
    for k in range(end):
        if on[k]:
            keep[k], last_on = True, time[k]
        elif time[k] - last_on < after_load or time[k] >= next_rest:
            keep[k] = True
            if time[k] - last_on >= after_load:
                next_rest = time[k] + rest_step
        if k + 1 < end and on[k + 1]:
            keep[k] = True
    keep[0] = keep[end - 1] = True
    keep[starts] = True
    keep[np.maximum(starts - 1, 0)] = True
    idx = np.flatnonzero(keep)
    segments = np.asarray(np.searchsorted(idx, starts), dtype=int)
    # the kept samples carry the mean current of the intervals they merge
    charge_in = np.r_[0.0, np.cumsum(current[1:end] * np.diff(time[:end]))]
    held = np.r_[current[0], np.diff(charge_in[idx]) / np.diff(time[idx])]
    on_kept = on[idx]
    t = time[idx]
    span = np.r_[t[1] - t[0], 0.5 * (t[2:] - t[:-2]), t[-1] - t[-2]]
    held[segments[1:]] = 0.0  # a segment starts at rest; its gap's current is unknown
    return PulseRecord(
        time=time[idx] - time[0], current=held, voltage=voltage[idx],
        reference=event_path(voltage[idx], on_kept, charge[idx], segments), on=on_kept,
        charge=charge[idx], start_soc=float(start_soc), capacity=float(capacity),
        weight=np.sqrt(span / span.mean()), segments=segments,
    )


def simulate_record(cell: CellParameters, record: PulseRecord,
                    n_radial: int = FIT_N_RADIAL) -> np.ndarray:
    """The plant's voltage over the record, each segment from rest at its start SOC.

    Surface stoichiometries are kept inside (0, 1) so that a poor trial parameter
    set gives a large residual instead of NaN.
    """
    model = SPM(cell, n_radial)
    edge = 1e-9
    parts = []
    for sl in record.segment_slices():
        time, current = record.time[sl], record.current[sl]
        x0 = float(model.reduced.paper_soc(np.array(record.soc[sl.start])))
        if time.size == 1:
            states = model.uniform_state(x0)[None, :]
        else:
            states = model.run(model.uniform_state(x0), Profile(time, current))
        xs_n, xs_p = model.surface_stoichiometry(states, model.shaping_current(current))
        parts.append(terminal_voltage(cell, np.clip(xs_n, edge, 1 - edge),
                                      np.clip(xs_p, edge, 1 - edge), current))
    return np.concatenate(parts)


def pulse_residual(cell: CellParameters, record: PulseRecord) -> np.ndarray:
    """Model minus measured voltage about each event's path between its rests [V], weighted.

    The weights (:attr:`PulseRecord.weight`) make ``sqrt(mean(r^2))`` the RMS over time.
    """
    v = simulate_record(cell, record)
    change = (v - event_path(v, record.on, record.charge, record.segments)) - (
        record.voltage - record.reference)
    return change * record.weight


def with_dynamics(base: CellParameters, values: dict[str, float]) -> CellParameters:
    """``base`` with the dynamic parameters (:data:`TIED` or :data:`FREE` names)."""
    tau_n = values["tau_n"] if "tau_n" in values else values["tau"]
    tau_p = values["tau_p"] if "tau_p" in values else values["tau"]
    return base.replace(
        R_f_n=values["R_f"] * base.a_n * base.L_n * base.A,
        k_n=values["k_n"], k_p=values["k_p"],
        D_n=base.R_n**2 / tau_n, D_p=base.R_p**2 / tau_p,
    )


@dataclass(frozen=True)
class PulseFit:
    """The fitted dynamics, on a log scale, and the least-squares problem behind them."""

    names: tuple[str, ...]
    values: dict[str, float]
    residual: np.ndarray
    jacobian: np.ndarray
    log_lower: np.ndarray
    log_upper: np.ndarray
    evaluations: int
    cell: CellParameters


def starting_values(base: CellParameters, record: PulseRecord,
                    names: Sequence[str]) -> dict[str, float]:
    """Film resistance from the instantaneous steps, the template's kinetics, tau 1 h."""
    starts = np.flatnonzero(record.on & ~np.r_[False, record.on[:-1]])
    starts = starts[starts > 0]
    steps = (record.voltage[starts] - record.voltage[starts - 1]) / (
        record.current[starts] - record.current[starts - 1])
    steps = -steps[np.isfinite(steps) & (steps < 0)]
    r0 = 0.5 * float(np.median(steps)) if steps.size else 0.02
    values = {"R_f": max(r0, 1e-4), "k_n": base.k_n, "k_p": base.k_p}
    for name in names:
        if name.startswith("tau"):
            values[name] = 3600.0
    return values


def fit_pulses(
    base: CellParameters,
    record: PulseRecord,
    *,
    tie_diffusion: bool = True,
    max_evaluations: int = 60,
) -> PulseFit:
    """Least squares (:func:`scipy.optimize.least_squares`) of :func:`pulse_residual`."""
    names = TIED if tie_diffusion else FREE
    start = starting_values(base, record, names)
    theta0 = np.log([start[n] for n in names])
    lo, hi = theta0 - np.log(SEARCH_FACTOR), theta0 + np.log(SEARCH_FACTOR)

    def residual(theta: np.ndarray) -> np.ndarray:
        values = dict(zip(names, np.exp(theta), strict=True))
        return pulse_residual(with_dynamics(base, values), record)

    result = least_squares(residual, theta0, bounds=(lo, hi), diff_step=np.full(len(names), 1e-3),
                           max_nfev=max_evaluations)
    values = {n: float(v) for n, v in zip(names, np.exp(result.x), strict=True)}
    return PulseFit(names, values, result.fun, np.asarray(result.jac), lo, hi, int(result.nfev),
                    with_dynamics(base, values))
