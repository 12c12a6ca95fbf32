"""The fault catalogue: bad telemetry and misuse, each with its documented rule.

Every case ends in one of three documented ways (``docs/faults.md``): a one-line
:class:`~socbounds.errors.SocboundsError` raised before any work; a flagged, finite
result whose estimate was not driven by the bad samples; or the same result as the clean
record. None ends in a traceback, a NaN or a silently wrong SOC.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from decimal import Decimal
from fractions import Fraction
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import socbounds as sb
from socbounds.cell.reduced import ReducedModel
from socbounds.cli import app
from socbounds.estimation.estimate import ARRAY_FIELDS
from socbounds.estimation.flags import SCREENING
from socbounds.estimation.observer import ObserverModel
from socbounds.estimation.screening import observer_rate

CELL = sb.CellParameters.perez2015()
F = sb.Flag
#: the observer has converged from its default start by then (the faults come later)
START = 300
SAMPLES = 500
#: while a fault lasts, the estimate stays this close to the fault-free run (it is held)
HELD = 0.01


@lru_cache(maxsize=1)
def clean() -> sb.Measurement:
    """Pulse cycle at 1 Hz with 2 mV noise, observer started at the cell's state."""
    meas = sb.simulate(CELL, sb.Profile.pulse(), 0.6).measure(noise_std=2e-3, seed=0)
    return sb.Measurement(meas.time[:SAMPLES], meas.current[:SAMPLES], meas.voltage[:SAMPLES])


@lru_cache(maxsize=4)
def clean_estimate(mode: str = "paper") -> sb.Estimate:
    return sb.estimate(CELL, clean(), soc0=0.6, mode=mode)


def edited(rows: slice, voltage=None, current=None) -> sb.Measurement:
    m = clean()
    v, i = m.voltage.copy(), m.current.copy()
    if voltage is not None:
        v[rows] = voltage(v[rows]) if callable(voltage) else voltage
    if current is not None:
        i[rows] = current
    return sb.Measurement(m.time, i, v)


def without(rows: np.ndarray) -> sb.Measurement:
    m = clean()
    keep = np.ones(len(m), dtype=bool)
    keep[rows] = False
    return sb.Measurement(m.time[keep], m.current[keep], m.voltage[keep])


def shifted(k: int, by: float) -> sb.Measurement:
    m = clean()
    t = m.time.copy()
    t[k:] += by
    return sb.Measurement(t, m.current, m.voltage)


@dataclass(frozen=True)
class Fault:
    """A corrupted record: which samples must carry which flag."""

    name: str
    rule: str
    make: Callable[[], sb.Measurement]
    flag: sb.Flag
    at: Callable[[sb.Measurement], np.ndarray]  # indices of the faulty record to flag


def rows(a: int, b: int) -> Callable[[sb.Measurement], np.ndarray]:
    return lambda m: np.arange(a, b)


def at_time(t: float) -> Callable[[sb.Measurement], np.ndarray]:
    return lambda m: np.flatnonzero(m.time == t)


S = START
FAULTS = [
    Fault("one drop-out to 0 V", "voltage rejected, open loop",
          lambda: edited(slice(S, S + 1), 0.0), F.VOLTAGE_REJECTED, rows(S, S + 1)),
    Fault("30 s drop-out to 0 V", "voltage rejected, open loop",
          lambda: edited(slice(S, S + 30), 0.0), F.VOLTAGE_REJECTED, rows(S, S + 30)),
    Fault("spike to 9 V", "voltage rejected, open loop",
          lambda: edited(slice(S, S + 3), 9.0), F.VOLTAGE_REJECTED, rows(S, S + 3)),
    Fault("negative voltage", "voltage rejected, open loop",
          lambda: edited(slice(S, S + 5), -1.0), F.VOLTAGE_REJECTED, rows(S, S + 5)),
    Fault("voltage in mV (1000x)", "voltage rejected, open loop",
          lambda: edited(slice(S, S + 20), lambda v: 1000 * v), F.VOLTAGE_REJECTED,
          rows(S, S + 20)),
    Fault("voltage in kV (1/1000)", "voltage rejected, open loop",
          lambda: edited(slice(S, S + 20), lambda v: v / 1000), F.VOLTAGE_REJECTED,
          rows(S, S + 20)),
    Fault("voltage drops to 1 V under load", "voltage rejected, open loop",
          lambda: edited(slice(S, S + 10), 1.0), F.VOLTAGE_REJECTED, rows(S, S + 10)),
    Fault("voltage stuck across pulses (200 s)", "voltage stuck: rejected while stuck",
          lambda: edited(slice(S, S + 200), lambda v: np.full(v.shape, v[0])), F.VOLTAGE_STUCK,
          lambda m: np.flatnonzero((np.arange(len(m)) > S) & (np.arange(len(m)) < S + 200)
                                   & (np.abs(m.current - m.current[S]) > 0.25 * CELL.Q_nom))),
    Fault("current spike 1000 A", "current rejected: last good current held",
          lambda: edited(slice(S, S + 2), current=1000.0), F.CURRENT_REJECTED, rows(S, S + 2)),
    Fault("current spike -1000 A", "current rejected: last good current held",
          lambda: edited(slice(S, S + 2), current=-1000.0), F.CURRENT_REJECTED, rows(S, S + 2)),
    Fault("current in mA (1000x)", "current rejected: last good current held",
          lambda: edited(slice(S, S + 30), current=2300.0), F.CURRENT_REJECTED,
          rows(S, S + 30)),
    Fault("gap of 5 min", "gap: rest, no voltage correction",
          lambda: shifted(S, 300.0), F.TIME_GAP, rows(S, S + 1)),
    Fault("gap of 3 h", "gap: rest, no voltage correction",
          lambda: shifted(S, 3 * 3600.0), F.TIME_GAP, rows(S, S + 1)),
    Fault("gap of 3 days", "gap: rest, no voltage correction",
          lambda: shifted(S, 3 * 86400.0), F.TIME_GAP, rows(S, S + 1)),
    Fault("samples missing for 100 s", "gap: rest, no voltage correction",
          lambda: without(np.arange(S, S + 100)), F.TIME_GAP, at_time(float(S + 100))),
    Fault("60 s sampling", "coarse sampling: flagged",
          lambda: without(np.flatnonzero(np.arange(SAMPLES) % 60 != 0)), F.COARSE_SAMPLING,
          lambda m: np.arange(1, len(m))),
    Fault("10 s sampling", "coarse sampling: flagged",
          lambda: without(np.flatnonzero(np.arange(SAMPLES) % 10 != 0)), F.COARSE_SAMPLING,
          lambda m: np.arange(1, len(m))),
    Fault("timestamp jump of 1e15 s", "absurd interval: sample rejected, estimate held",
          lambda: shifted(S, 1e15), F.TIME_INVALID, rows(S, S + 1)),
]


@pytest.mark.slow
@pytest.mark.parametrize("fault", FAULTS, ids=[f.name for f in FAULTS])
def test_fault_is_flagged_finite_and_does_not_drive_the_estimate(fault: Fault) -> None:
    m = fault.make()
    est = sb.estimate(CELL, m, soc0=0.6)
    for name in ARRAY_FIELDS:
        assert np.isfinite(getattr(est, name)).all(), name
    idx = fault.at(m)
    assert idx.size and np.all(est.flags[idx] & fault.flag), fault.rule
    # no screening flag outside the fault (nothing else is wrong with the record)
    if fault.flag in (F.VOLTAGE_REJECTED, F.CURRENT_REJECTED, F.TIME_INVALID):
        others = np.setdiff1d(np.arange(len(m)), idx)
        assert not np.any(est.flags[others] & int(SCREENING))
    # the estimate is held near the fault-free run while the fault lasts (same times)
    ref = clean_estimate()
    if len(m) == len(ref) and fault.flag is not F.TIME_GAP:
        dev = np.abs(est.cell_soc - ref.cell_soc)
        assert dev[idx].max() < HELD


def test_update_two_volts_at_rest_is_flagged() -> None:
    # the case: the model reaches 0 V only at stoichiometry 1e-4 under load
    obs = sb.IntervalObserver(CELL)
    obs.update(0.0, 3.3)
    assert obs.update(2.0, 0.0, dt=1).flags & F.VOLTAGE_REJECTED


def test_update_with_an_absurd_dt_holds_the_estimate() -> None:
    obs = sb.IntervalObserver(CELL)
    first = obs.update(0.0, 3.3)
    held = obs.update(1.0, 3.3, dt=1e15)
    assert held.flags & F.TIME_INVALID
    assert held.soc == pytest.approx(first.soc, abs=1e-12)


def test_one_cell_of_many_drops_out() -> None:
    obs = sb.IntervalObserver(CELL)
    obs.update(np.zeros(3), np.full(3, 3.3))
    out = obs.update(np.full(3, 2.3), np.array([3.25, 0.0, 3.25]), 1.0)
    flags = np.asarray(out.flags)
    assert flags[1] & F.VOLTAGE_REJECTED and not (flags[[0, 2]] & int(SCREENING)).any()
    assert out.soc[0] == out.soc[2] and np.isfinite(out.soc).all()


@pytest.mark.slow
def test_batch_equals_streaming_through_faults() -> None:
    m = edited(slice(S, S + 5), 0.0)
    m = sb.Measurement(m.time[S - 20:S + 20], m.current[S - 20:S + 20],
                       m.voltage[S - 20:S + 20])
    est = sb.estimate(CELL, m)
    obs = sb.IntervalObserver(CELL)
    got = [obs.update(m.current[k], m.voltage[k], 1.0) for k in range(len(m))]
    np.testing.assert_allclose([g.soc for g in got], est.soc, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal([int(g.flags) for g in got], est.flags)


def test_certified_streaming_equals_batch_over_an_absurd_timestamp() -> None:
    """A timestamp jump of 1e8 s under load is rejected whole in both: the certified
    engine advances over no time at it (the stream had advanced it by the raw 1e8 s and
    widened the interval there, 0.05 off the batch's)."""
    m = sb.simulate(CELL, sb.Profile.pulse(duration=400.0), 0.6).measure(noise_std=2e-3, seed=3)
    time = m.time.copy()
    jump = int(np.flatnonzero(np.abs(m.current) > 1.0)[5])  # under load
    time[jump:] += 1e8
    est = sb.estimate(CELL, sb.Measurement(time, m.current, m.voltage), soc0=0.6,
                      mode="certified")
    obs = sb.IntervalObserver(CELL, soc0=0.6, mode="certified")
    got = [obs.update(m.current[k], m.voltage[k], dt=None if k == 0 else time[k] - time[k - 1])
           for k in range(len(m))]
    assert est.flags[jump] & F.TIME_INVALID
    for name in ("soc", "soc_lower", "soc_upper"):
        np.testing.assert_allclose([getattr(g, name) for g in got], getattr(est, name),
                                   rtol=0, atol=1e-9)


def _certified_window(mode_record: sb.Measurement) -> sb.Estimate:
    return sb.estimate(CELL, mode_record, soc0=0.6, mode="certified")


@pytest.mark.slow
def test_certified_rejected_voltage_does_not_shrink_the_set() -> None:
    ref = clean_estimate("certified")
    est = _certified_window(edited(slice(S, S + 30), 0.0))
    width, ref_width = est.soc_upper - est.soc_lower, ref.soc_upper - ref.soc_lower
    during = slice(S, S + 30)
    assert np.all(width[during] >= ref_width[during] - 1e-12)
    assert np.all(np.diff(width[during]) >= -1e-12)  # no information: the set only grows
    assert np.all((est.soc_lower <= ref.soc) & (ref.soc <= est.soc_upper))


@pytest.mark.slow
def test_certified_gap_widens_the_interval() -> None:
    ref = clean_estimate("certified")
    est = _certified_window(shifted(S, 3 * 3600.0))
    assert est.flags[S] & F.TIME_GAP
    assert (est.soc_upper - est.soc_lower)[S] > 2 * (ref.soc_upper - ref.soc_lower)[S]
    assert np.isfinite(est.soc).all()


def test_an_outage_shorter_than_the_observers_memory_is_a_gap() -> None:
    """40 s missing from a 1 Hz log (under the 89 s memory, but 40 times the interval
    before): a gap, so the current after it is not held across it (the issue's bug)."""
    m = clean()
    loaded = np.flatnonzero(np.abs(m.current[START:]) > 1.0) + START
    end = int(loaded[loaded > START + 40][0])  # the outage ends as a load starts
    est = sb.estimate(CELL, without(np.arange(end - 40, end)), soc0=0.6)
    k = int(np.searchsorted(est.time, m.time[end]))
    assert est.flags[k] & F.TIME_GAP and not est.flags[k] & F.COARSE_SAMPLING
    held = m.current[end] * 41.0 / 3600.0 / ReducedModel(CELL).capacity_window()
    # without re-anchoring (the default re-anchors after a gap under load, below)
    rest = sb.estimate(CELL, without(np.arange(end - 40, end)), soc0=0.6,
                       screening=sb.Screening(reanchor=False))
    assert abs(rest.cell_soc[k] - rest.cell_soc[k - 1]) < 0.2 * abs(held)
    # the samples after it say the estimate is re-converging, for three time constants
    recovering = (est.flags & F.RECOVERING) != 0
    assert not recovering[: k + 1].any() and recovering[k + 1: k + 260].all()
    # a regular coarse log is coarse, not a string of gaps
    coarse = sb.Measurement(m.time[::30], m.current[::30], m.voltage[::30])
    flags = sb.estimate(CELL, coarse, soc0=0.6).flags[1:]
    assert np.all(flags & F.COARSE_SAMPLING) and not np.any(flags & F.TIME_GAP)


def test_readings_after_a_long_voltage_fault_are_flagged_recovering() -> None:
    """After rejected readings the estimate lags a run that saw them by the correction it
    missed: flagged while the missed share exp-averaged at the observer's rate exceeds
    exp(-3), i.e. for about (3 + ln(1 - exp(-rate D))) time constants after D seconds."""
    rate = observer_rate(ObserverModel(CELL), 1.0)
    for length in (30, 60):
        est = sb.estimate(CELL, edited(slice(S, S + length), 0.0), soc0=0.6)
        recovering = (est.flags & F.RECOVERING) != 0
        assert not recovering[:S + length].any()
        window = (3.0 + np.log(-np.expm1(-rate * length))) / rate
        assert recovering[S + length: S + length + int(window) - 1].all()
        assert not recovering[S + length + int(window) + 2:].any()
    # one or two rejected readings leave the observer nearly all its correction
    for length in (1, 2):
        est = sb.estimate(CELL, edited(slice(S, S + length), 0.0), soc0=0.6)
        assert not (est.flags & F.RECOVERING).any()


def test_recovering_after_a_fault_is_per_cell_and_resumes() -> None:
    m = clean()
    faulty = edited(slice(S, S + 60), 0.0)
    batch = sb.estimate(CELL, faulty, soc0=0.6)
    obs = sb.IntervalObserver(CELL, soc0=0.6)
    flags = []
    for k in range(len(m)):
        if k == S + 61:  # resume just after the fault, inside the recovery
            obs = sb.IntervalObserver.from_state_dict(obs.state_dict(), CELL)
        out = obs.update(np.array([m.current[k]] * 2),
                         np.array([faulty.voltage[k], m.voltage[k]]),
                         dt=None if k == 0 else 1.0)
        flags.append(out.flags)
    flags = np.array(flags)
    np.testing.assert_array_equal(flags[:, 0], batch.flags)
    assert (flags[:, 0] & F.RECOVERING).any() and not (flags[:, 1] & F.RECOVERING).any()


# -- hypothesis: random faults of every kind -------------------------------------------------

KINDS = ("zero", "high", "stuck", "current", "gap", "jump")


@pytest.mark.slow
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(KINDS), start=st.integers(50, SAMPLES - 50),
       length=st.integers(1, 40))
def test_random_fault_injections_are_flagged_and_finite(kind: str, start: int,
                                                        length: int) -> None:
    sl = slice(start, start + length)
    m = {
        "zero": lambda: edited(sl, 0.0),
        "high": lambda: edited(sl, 5.0 + length),
        "stuck": lambda: edited(sl, lambda v: np.full(v.shape, v[0])),
        "current": lambda: edited(sl, current=50.0 * length),
        "gap": lambda: shifted(start, 100.0 * length),
        "jump": lambda: shifted(start, 1e12 * length),
    }[kind]()
    est = sb.estimate(CELL, m, soc0=0.6)
    assert all(np.isfinite(getattr(est, n)).all() for n in ARRAY_FIELDS)
    expected = {"zero": F.VOLTAGE_REJECTED, "high": F.VOLTAGE_REJECTED,
                "current": F.CURRENT_REJECTED, "gap": F.TIME_GAP, "jump": F.TIME_INVALID}
    if kind in expected:
        hit = np.arange(start, start + (length if kind in ("zero", "high", "current") else 1))
        assert np.all(est.flags[hit] & expected[kind])
    else:  # stuck: flagged from the first repeat across a current step on
        moved = np.abs(m.current[sl] - m.current[start]) > 0.25 * CELL.Q_nom
        assert np.all(est.flags[sl][moved] & F.VOLTAGE_STUCK)
    # before the fault: the clean run's estimate (to round-off)
    np.testing.assert_allclose(est.cell_soc[:start], clean_estimate().cell_soc[:start],
                               atol=1e-12)


# -- parameters at the edge: one-line errors before any work --------------------------------

ONE = sb.Measurement([0.0, 1.0], [1.0, 1.0], [3.3, 3.3])
RICH_CELL = CELL.replace(n_Li=CELL.n_Li * 3)


def _started() -> sb.IntervalObserver:
    obs = sb.IntervalObserver(CELL)
    obs.update(0.0, 3.3)
    return obs


MISUSES = [
    ("lam -200", lambda: sb.estimate(CELL, ONE, lam=-200.0), "lam = -200"),
    ("lam -1e4", lambda: sb.estimate(CELL, ONE, lam=-1e4), "lam = -10000"),
    ("lam 0", lambda: sb.estimate(CELL, ONE, lam=0.0), "lam"),
    ("lam a string", lambda: sb.estimate(CELL, ONE, lam="-5"), "lam"),
    ("lam -1e4 streaming", lambda: sb.IntervalObserver(CELL, lam=-1e4), "lam"),
    ("soc0 beyond the cell's range", lambda: sb.estimate(CELL, ONE, soc0=0.99999),
     "outside this cell's range"),
    ("soc0 boolean", lambda: sb.estimate(CELL, ONE, soc0=True), "soc0"),
    ("too much lithium", lambda: sb.estimate(RICH_CELL, ONE), "lithium inventory"),
    ("too much lithium in simulate", lambda: sb.simulate(RICH_CELL, sb.Profile.pulse(), 0.5),
     "lithium inventory"),
    ("theta outside the bounds", lambda: sb.estimate(CELL, ONE, theta={"q": 5.0}),
     "outside the bounds"),
    ("theta unknown", lambda: sb.estimate(CELL, ONE, theta={"x": 1.0}), "unknown"),
    ("update string current", lambda: sb.IntervalObserver(CELL).update("1.5", 3.3),
     "must be a number"),
    ("update boolean current", lambda: sb.IntervalObserver(CELL).update(True, 3.3),
     "must be a number"),
    ("update string voltage", lambda: sb.IntervalObserver(CELL).update(1.0, "3.3"),
     "must be a number"),
    ("update boolean array", lambda: sb.IntervalObserver(CELL).update(
        np.array([True]), np.array([3.3])), "must be numbers"),
    ("update no cells", lambda: sb.IntervalObserver(CELL).update(np.array([]), np.array([])),
     "no cells"),
    ("lam an array of two", lambda: sb.estimate(CELL, ONE, lam=np.array([-5.0, -4.0])),
     "lam must be a number"),
    ("update masked voltage", lambda: sb.IntervalObserver(CELL).update(
        np.array([2.3, 2.3]), np.ma.masked_array([3.3, 3.35], mask=[False, True])),
     "voltage is masked at entry 1"),
    ("update dt string", lambda: sb.IntervalObserver(CELL).update(1.0, 3.3, dt="1"), "dt"),
    ("update nan current", lambda: sb.IntervalObserver(CELL).update(np.float64("nan"), 3.3),
     "finite"),
    ("confidence a string", lambda: sb.estimate(CELL, ONE, mode="certified",
                                                confidence="x"), "confidence"),
    ("confidence 2", lambda: sb.estimate(CELL, ONE, mode="certified", confidence=2.0),
     "confidence"),
    ("mode unknown", lambda: sb.estimate(CELL, ONE, mode="x"), "mode"),
    ("mode not a string", lambda: sb.estimate(CELL, ONE, mode=["paper"]), "mode"),
    ("theta numpy nan", lambda: sb.estimate(CELL, ONE, theta={"q": np.float64("nan")}),
     "got nan"),
    ("numpy noise below zero", lambda: sb.estimate(CELL, ONE, mode="certified",
                                                   noise_std=np.float64(-1.0)), "got -1.0"),
    ("numpy lam above zero", lambda: sb.estimate(CELL, ONE, lam=np.float64(1.0)), "got 1.0"),
    ("screening negative", lambda: sb.Screening(max_c_rate=-1.0), "max_c_rate"),
    ("screening limits crossed", lambda: sb.Screening(coarse_limit=2.0), "coarse_limit"),
    ("lam -1e300 (its gains overflow)", lambda: sb.estimate(CELL, ONE, lam=-1e300),
     "lam = -1e[+]300"),
    ("lam -1e10", lambda: sb.estimate(CELL, ONE, lam=-1e10), "lam = -1e[+]10"),
    ("n_radial huge (terabytes)", lambda: sb.estimate(CELL, ONE, n_radial=10**6), "n_radial"),
    ("current an int beyond any float", lambda: sb.IntervalObserver(CELL).update(10**400, 3.3),
     "integer of about 401 digits"),
    ("dt an int beyond any float", lambda: _started().update(0.0, 3.3, dt=10**400),
     "integer of about 401 digits"),
    ("soc0 an int beyond any float", lambda: sb.estimate(CELL, ONE, soc0=10**400),
     "integer of about 401 digits"),
    ("time an int beyond any float", lambda: sb.Measurement([0, 1, 10**400], [0.0] * 3,
                                                            [3.3] * 3), "too large"),
    ("voltage complex", lambda: sb.IntervalObserver(CELL).update(0.0, np.complex128(3.3)),
     "got \\(3.3\\+0j\\)"),
    ("current an int of 5000 digits", lambda: sb.IntervalObserver(CELL).update(10**5000, 3.3),
     "integer of about 5001 digits"),
    ("dt a Fraction beyond any float", lambda: _started().update(0.0, 3.3,
                                                                dt=Fraction(10**400)),
     "beyond any float"),
    ("soc0 a boolean", lambda: sb.estimate(CELL, ONE, soc0=True), "got True"),
    ("n_radial boolean", lambda: sb.IntervalObserver(CELL, n_radial=True), "n_radial"),
    ("theta boolean", lambda: sb.estimate(CELL, ONE, theta={"q": True}), "theta"),
    ("theta numpy boolean", lambda: sb.estimate(CELL, ONE, theta={"q": np.bool_(True)}),
     "theta"),
    ("theta a list", lambda: sb.estimate(CELL, ONE, theta=["q"]), "mapping"),
    ("theta a string", lambda: sb.IntervalObserver(CELL, theta="q"), "mapping"),
    ("voltage a signalling-NaN Decimal", lambda: sb.IntervalObserver(CELL).update(
        0.0, Decimal("sNaN")), "must be a finite number, got sNaN"),
    ("voltage a NaN Decimal", lambda: sb.IntervalObserver(CELL).update(0.0, Decimal("NaN")),
     "finite"),
    ("dt a signalling-NaN Decimal", lambda: _started().update(0.0, 3.3, dt=Decimal("sNaN")),
     "dt must be a finite number, got sNaN"),
    ("theta a Decimal (a setting, not a reading)", lambda: sb.estimate(
        CELL, ONE, theta={"q": Decimal("1")}), "got Decimal"),
    ("a screening threshold a Decimal", lambda: sb.Screening(max_c_rate=Decimal("10")),
     "max_c_rate must be a number"),
    ("run's dt_before a negative Decimal", lambda: _started().run(ONE, Decimal("-1")),
     "dt_before must be a positive number of seconds, got -1.0"),
    ("a list of Decimals with text", lambda: sb.IntervalObserver(CELL).update(
        [Decimal("1"), Decimal("2")], [Decimal("3.3"), "x"]), "must be numbers"),
    ("confidence a float's step below 1 (infinite quantile)",
     lambda: sb.estimate(CELL, ONE, mode="certified", confidence=1 - 1e-16), "confidence"),
]


@pytest.mark.parametrize("call, message", [(c, m) for _, c, m in MISUSES],
                         ids=[n for n, _, _ in MISUSES])
def test_misuse_is_a_one_line_error(call, message: str) -> None:
    with pytest.raises(sb.SocboundsError, match=message) as info:
        call()
    text = str(info.value)
    assert "\n" not in text and "np.float64" not in text and "array(" not in text


def test_decimals_are_numbers_to_update_as_to_a_measurement() -> None:
    """A Measurement takes Decimals (and Fractions); so does the streaming update, as
    numbers, lists or the interval: the same estimate as from floats."""
    times, currents, volts = [0, 1, 2], ["1.5", "1.5", "0"], ["3.31", "3.30", "3.32"]
    batch = sb.estimate(CELL, sb.Measurement([Decimal(t) for t in times],
                                             [Decimal(c) for c in currents],
                                             [Decimal(v) for v in volts]))
    scalar, listed = sb.IntervalObserver(CELL), sb.IntervalObserver(CELL)
    for k in range(3):
        dt = None if k == 0 else Decimal(1)
        one = scalar.update(Decimal(currents[k]), Decimal(volts[k]), dt=dt)
        many = listed.update([Decimal(currents[k])], [Decimal(volts[k])],
                             dt=None if k == 0 else Fraction(1))
        assert one.cell_soc == pytest.approx(batch.cell_soc[k], abs=1e-12)
        assert many.cell_soc[0] == pytest.approx(batch.cell_soc[k], abs=1e-12)


# -- the command line: one-line errors before any work ---------------------------------


@pytest.fixture(scope="module")
def telemetry(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cat") / "log.csv"
    m = clean()
    pd.DataFrame({"Time [s]": m.time[:120], "Current [A]": m.current[:120],
                  "Voltage [V]": m.voltage[:120]}).to_csv(path, index=False)
    return path


CLI_CASES = [
    ("plot into /proc", ["--plot", "/proc/p.png"], "cannot write into /proc"),
    ("plot with an unknown suffix", ["--plot", "{d}/p.xyz"], "suffix"),
    ("out with an unknown suffix", ["--out", "{d}/o.xyz"], "suffix"),
    ("report with a wrong suffix", ["--report", "{d}/r.png"], "suffix"),
    ("lam -1e4", ["--lam", "-1e4"], "lam = -10000"),
    ("lam -200", ["--lam", "-200"], "lam = -200"),
    ("soc0 beyond range", ["--soc0", "0.99999"], "outside this cell's range"),
    ("checkpoint with a plot", ["--checkpoint", "{d}/c.json", "--plot", "{d}/p.png"],
     "not with --checkpoint"),
    ("checkpoint into parquet", ["--checkpoint", "{d}/c.json", "--out", "{d}/o.parquet"],
     "suffix"),
    ("checkpoint with a tiny chunk", ["--checkpoint", "{d}/c.json", "--chunk", "1"],
     "--chunk"),
]


@pytest.mark.slow
@pytest.mark.parametrize("args, message", [(a, m) for _, a, m in CLI_CASES],
                         ids=[n for n, _, _ in CLI_CASES])
def test_cli_errors_come_before_any_output(telemetry: Path, tmp_path: Path, args,
                                           message: str) -> None:
    args = [a.format(d=tmp_path) for a in args]
    out = tmp_path / "e.csv"
    if "--out" not in args:
        args += ["--out", str(out)]
    result = CliRunner().invoke(app, ["estimate", str(telemetry), *args])
    assert isinstance(result.exception, sb.SocboundsError), result.output
    assert message in str(result.exception)
    assert not out.exists() and not list(tmp_path.glob("o.*"))


def test_simulate_refuses_a_huge_run_at_once(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["simulate", "--repeats", "100000", "--out",
                                      str(tmp_path / "x.csv")])
    assert isinstance(result.exception, sb.SocboundsError)
    assert "GiB" in str(result.exception) and not (tmp_path / "x.csv").exists()


@pytest.mark.slow
def test_xlsx_is_a_real_workbook_or_a_clear_error(telemetry: Path, tmp_path: Path,
                                                  monkeypatch) -> None:
    import importlib.util

    out = tmp_path / "o.xlsx"
    if importlib.util.find_spec("openpyxl") is not None:
        result = CliRunner().invoke(app, ["estimate", str(telemetry), "--out", str(out)])
        assert result.exit_code == 0, result.output
        assert out.read_bytes()[:2] == b"PK"  # a zip container, not CSV text
        out.unlink()
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "openpyxl" else real(name, *a))
    result = CliRunner().invoke(app, ["estimate", str(telemetry), "--out", str(out)])
    assert isinstance(result.exception, sb.SocboundsError)
    assert "openpyxl" in str(result.exception) and not out.exists()


def test_cli_messages_keep_brackets_and_plain_numbers(capsys, monkeypatch) -> None:
    import sys

    from socbounds.cli import main

    def boom() -> None:
        raise sb.ParameterError("interval [nan, nan] at 0.5")

    monkeypatch.setattr("socbounds.cli.app", boom)
    monkeypatch.setattr(sys, "argv", ["socbounds"])
    with pytest.raises(SystemExit) as info:
        main()
    assert info.value.code == 2
    assert "[nan, nan]" in capsys.readouterr().err


def test_cell_soc0_message_shows_plain_numbers() -> None:
    with pytest.raises(sb.SocboundsError) as info:
        sb.estimate(CELL, ONE, soc0=np.float64(0.99999))
    assert "np.float64" not in str(info.value)


def test_the_clean_record_is_not_screened() -> None:
    est = clean_estimate()
    assert not np.any(est.flags & int(SCREENING))
    window = ReducedModel(CELL).soc_window
    assert window[0] < est.soc[-1] < window[1]


# -- recovery after each fault (the study of docs/faults.md) ----------------------------------


@lru_cache(maxsize=1)
def _study_cases():
    from socbounds.studies.faults import fault_cases

    return fault_cases()


@pytest.mark.slow
@pytest.mark.parametrize(("index", "mode"), [(i, "paper") for i in range(9)]
                         + [(i, "certified") for i in (5, 6)])
def test_each_fault_is_flagged_held_and_recovers(index: int, mode: str) -> None:
    from socbounds.studies.faults import RECOVERY, measure

    case = _study_cases()[index]
    result = measure(case, mode)
    assert result["finite"]
    # the corrupted samples are flagged, except a stuck voltage's first repeats before
    # the current moves (indistinguishable from a steady reading)
    assert result["flagged"] >= (0.99 if case.rule == "voltage stuck" else 1.0)
    if case.rule != "gap in time":  # a gap has no samples to deviate at
        assert result["max deviation during"] < 0.03  # held, not driven by the fault
    assert 0 <= result["recovery [samples]"] <= RECOVERY, case.name


# -- re-anchoring after a gap under load --------------------------------------------------------


def _loaded_outage(seconds: int = 120) -> tuple[sb.Measurement, int]:
    """``seconds`` missing from the clean record, ending as a load starts (its row)."""
    m = clean()
    loaded = np.flatnonzero(np.abs(m.current[START:]) > 1.0) + START
    end = int(loaded[loaded > START + seconds][0])
    return without(np.arange(end - seconds, end)), end - seconds


def test_a_gap_at_rest_is_not_re_anchored_and_one_under_load_is() -> None:
    off = sb.Screening(reanchor=False)  # the observer goes on from the held estimate
    # 20 s missing inside a rest of the pulse cycle: a rest on both sides moves no charge
    rests = np.flatnonzero(np.abs(clean().current[START:]) < 1e-9) + START
    first = int(rests[(rests + 25 <= rests.max()) & np.isin(rests + 25, rests)][0]) + 2
    resting = without(np.arange(first, first + 20))
    est = sb.estimate(CELL, resting, soc0=0.6)
    assert est.flags[first] & F.TIME_GAP
    np.testing.assert_array_equal(est.soc, sb.estimate(CELL, resting, soc0=0.6,
                                                      screening=off).soc)
    # 120 s missing while a load starts: the charge moved is not known, re-anchored
    m, k = _loaded_outage()
    est, held = sb.estimate(CELL, m, soc0=0.6), sb.estimate(CELL, m, soc0=0.6, screening=off)
    assert est.flags[k] & F.TIME_GAP and held.flags[k] & F.TIME_GAP
    np.testing.assert_array_equal(est.soc[:k], held.soc[:k])
    assert np.abs(est.soc[k:] - held.soc[k:]).max() > 1e-3
    assert np.isfinite(est.soc).all() and np.all(est.flags[k + 1:] & F.RECOVERING)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["paper", "certified"])
def test_a_gap_under_load_is_back_within_30_samples(mode: str) -> None:
    """15 minutes missing while driving: the charge moved is not known. Re-anchored on
    the voltages after it, the estimate is back within 1 % of the fault-free run (and
    as accurate as it) in 30 samples; taken as a rest (the held estimate corrected at
    the observer's rate) it is not."""
    from functools import partial

    from socbounds.studies.faults import RECOVERY, measure, other_cases

    case = next(c for c in other_cases() if c.name.startswith("gap of 15 min"))
    result = measure(case, mode)
    assert 0 <= result["recovery [samples]"] <= RECOVERY
    assert 0 <= result["recovery to accuracy [samples]"] <= RECOVERY
    if mode == "paper":
        held = measure(case, mode, partial(sb.estimate, screening=sb.Screening(reanchor=False)))
        assert held["recovery [samples]"] > RECOVERY


@pytest.mark.parametrize("mode", ["paper", "hull"])
def test_re_anchoring_batch_equals_streaming_and_resumes_bit_for_bit(mode: str) -> None:
    import json

    m, first = _loaded_outage()
    rows = slice(first - 20, first + 60)
    m = sb.Measurement(m.time[rows], m.current[rows], m.voltage[rows])
    est = sb.estimate(CELL, m, soc0=0.6, mode=mode)
    dts = np.r_[np.nan, np.diff(m.time)]

    def feed(obs, ks):
        return [obs.update(m.current[k], m.voltage[k], None if k == 0 else float(dts[k]))
                for k in ks]

    got = feed(sb.IntervalObserver(CELL, soc0=0.6, mode=mode), range(len(m)))
    np.testing.assert_allclose([g.soc for g in got], est.soc, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal([int(g.flags) for g in got], est.flags)
    # stopped inside the re-anchoring and resumed from its state
    part = sb.IntervalObserver(CELL, soc0=0.6, mode=mode)
    again = feed(part, range(25))
    state = json.loads(json.dumps(part.state_dict()))
    again += feed(sb.IntervalObserver.from_state_dict(state, CELL), range(25, len(m)))
    assert [g.soc for g in again] == [g.soc for g in got]
    assert [int(g.flags) for g in again] == [int(g.flags) for g in got]


@pytest.mark.slow
def test_a_fast_cell_sampled_at_1_hz_is_coarse_not_a_record_of_gaps() -> None:
    """A cell whose observer forgets within a second (PyBaMM's NCA_Kim2011: anode
    diffusion time 2.9 s) logged at 1 Hz: every sample was a gap by the observer's
    memory, so the certified interval was the whole range and the paper estimate was
    re-anchored at every sample. A regular log is coarse; an outage in it is a gap."""
    fast = CELL.replace(D_n=CELL.D_n * CELL.tau_n / 3.0)
    assert observer_rate(ObserverModel(fast), 1.0) > 1.0  # memory under a second
    t = np.arange(0.0, 900.0)
    run = sb.simulate(fast, sb.Profile(t, np.where((t // 150) % 2 == 0, fast.Q_nom, 0.0)),
                      soc0=0.6)
    meas = run.measure(noise_std=2e-3, seed=0)
    for mode in ("paper", "certified"):
        est = sb.estimate(fast, meas, mode=mode, soc0=0.6)
        assert not np.any(est.flags & F.TIME_GAP), mode
        assert np.all(est.flags[1:] & F.COARSE_SAMPLING), mode
        inside = (run.cell_soc >= est.cell_soc_lower) & (run.cell_soc <= est.cell_soc_upper)
        assert inside[300:].all(), mode
        assert np.abs(est.cell_soc - run.cell_soc)[300:].max() < 0.03, mode
    assert np.mean((est.cell_soc_upper - est.cell_soc_lower)[300:]) < 0.6  # was the range
    keep = np.ones(len(meas), dtype=bool)
    keep[400:700] = False  # five minutes missing
    cut = sb.Measurement(meas.time[keep], meas.current[keep], meas.voltage[keep])
    flags = sb.estimate(fast, cut, soc0=0.6).flags
    assert flags[400] & F.TIME_GAP and np.count_nonzero(flags & F.TIME_GAP) == 1


# -- a voltage frozen under a constant current (the current does not move; the cell does) ----


def _in_steps(volts: np.ndarray, step: float) -> np.ndarray:
    """Voltages as a logger writes them, in ``step`` volts."""
    return np.round(volts / step) * step


def _constant_current(noise_std: float, step: float | None = None) -> sb.Measurement:
    """15 minutes at 0.5 C on the flat part of the paper cell's curve, 1 Hz; voltages
    written in ``step`` volts if given."""
    run = sb.simulate(CELL, sb.Profile.constant(0.5 * CELL.Q_nom, 900.0), 0.7)
    m = run.measure(noise_std=noise_std, seed=5)
    volts = m.voltage if step is None else _in_steps(m.voltage, step)
    return sb.Measurement(m.time, m.current, volts)


def _frozen(m: sb.Measurement, rows: slice) -> sb.Measurement:
    v = m.voltage.copy()
    v[rows] = v[rows.start]
    return sb.Measurement(m.time, m.current, v)


def test_a_voltage_frozen_under_constant_current_is_stuck() -> None:
    m = _frozen(_constant_current(2e-3), slice(400, 600))
    est = sb.estimate(CELL, m, soc0=0.6)
    stuck = (est.flags & F.VOLTAGE_STUCK) != 0
    # a noisy reading never repeats: caught within ten repeats (once the charge moved
    # should have shown), and nothing else is
    assert stuck[410:600].all()
    assert not stuck[:400].any() and not stuck[600:].any()


@pytest.mark.parametrize("step", [1e-3, 1e-2])
def test_a_coarsely_written_log_under_constant_current_is_not_stuck(step: float) -> None:
    # noise-free and written in mV or 10 mV steps: on the flat curve the value repeats for
    # minutes while the charge moved changes the open-circuit voltage by less than the steps
    est = sb.estimate(CELL, _constant_current(0.0, step), soc0=0.6)
    assert not np.any(est.flags & F.VOLTAGE_STUCK)


def test_a_noisy_log_in_10_mv_steps_under_constant_current_is_not_stuck() -> None:
    # 0.5 mV of noise flickers across the 10 mV steps: repeats are the rule, and on the
    # flat curve a coarse reading leaves the cell anywhere along it
    run = sb.simulate(CELL, sb.Profile.constant(1.0 * CELL.Q_nom, 1800.0), 0.95)
    m = run.measure(noise_std=5e-4, seed=5)
    m = sb.Measurement(m.time, m.current, _in_steps(m.voltage, 1e-2))
    est = sb.estimate(CELL, m, soc0=0.6)
    assert not np.any(est.flags & F.VOLTAGE_STUCK)


@pytest.mark.parametrize("c_rate", [0.25, 1.0])
def test_a_constant_voltage_charge_is_not_stuck(c_rate: float) -> None:
    # CC read in 1 mV steps, then the charger holds 3.5 V while the current falls: a
    # constant reading under load, but not under a steady current; at 1 C the current
    # falls by more than the 0.25 C that marks a voltage stuck while the current moved
    # (a regulated voltage: the current's magnitude only falls, with one sign)
    q = CELL.Q_nom
    run = sb.simulate(CELL, sb.Profile.constant(-c_rate * q, 3 * 3600.0), 0.5,
                      stop_at_cutoff=True)
    k = int(np.argmax(run.voltage >= 3.5))
    assert k > 0
    rng = np.random.default_rng(3)
    cc = _in_steps(run.voltage[:k] + rng.normal(0.0, 3e-4, k), 1e-3)
    taper = -c_rate * q * np.exp(-np.arange(1, 3601) / 900.0)
    m = sb.Measurement(np.arange(k + 3600, dtype=float), np.concatenate([run.current[:k], taper]),
                       np.concatenate([cc, np.full(3600, 3.5)]))
    est = sb.estimate(CELL, m, soc0=0.5)
    assert not np.any(est.flags & F.VOLTAGE_STUCK)


@pytest.mark.parametrize(("first", "last"), [(1.0, 3.0), (4.6, 1.15), (-2.3, -0.5)],
                         ids=["ramp up", "step down", "charge step down"])
def test_a_voltage_frozen_while_the_current_ramps_or_steps_is_stuck(first: float,
                                                                     last: float) -> None:
    # a slow ramp takes no step of 2 % of its first current, and a step down leaves a
    # current that only fell: neither is a charger's regulated voltage (that holds near
    # the charge limit while a charge current falls)
    current = np.r_[np.full(300, first), np.linspace(first, last, 600), np.full(300, last)]
    time = np.arange(current.size, dtype=float)
    run = sb.simulate(CELL, sb.Profile(time, current), 0.5)
    v = run.measure(noise_std=2e-3, seed=4).voltage
    v[299:] = v[299]
    est = sb.estimate(CELL, sb.Measurement(time, current, v), soc0=0.5)
    assert np.mean((est.flags[300:] & F.VOLTAGE_STUCK) != 0) > 0.6


def test_one_rejected_coarse_reading_leaves_nothing_to_recover() -> None:
    m = clean()
    coarse = sb.Measurement(m.time[::10], m.current[::10], m.voltage[::10].copy())
    coarse.voltage[20] = 0.0
    flags = sb.estimate(CELL, coarse, soc0=0.6).flags
    assert flags[20] & F.VOLTAGE_REJECTED and not np.any(flags & F.RECOVERING)


def test_a_steady_current_after_a_drive_is_not_stuck() -> None:
    # a drive's changing current moves a 1 mV reading every sample (repeats look rare);
    # the steady 0.2 C after it legitimately leaves the reading inside one step for a while
    rng = np.random.default_rng(0)
    current = np.concatenate([rng.uniform(-1.5, 2.0, 600), np.full(1200, 0.2)]) * CELL.Q_nom
    time = np.arange(current.size, dtype=float)
    run = sb.simulate(CELL, sb.Profile(time, current), 0.7)
    m = sb.Measurement(time, current, _in_steps(run.voltage, 1e-3))
    assert not np.any(sb.estimate(CELL, m, soc0=0.7).flags & F.VOLTAGE_STUCK)


def test_a_frozen_voltage_batch_equals_streaming_and_a_resume() -> None:
    m = _frozen(_constant_current(2e-3), slice(400, 600))
    est = sb.estimate(CELL, m, soc0=0.6)
    obs = sb.IntervalObserver(CELL, soc0=0.6)
    got = [obs.update(m.current[k], m.voltage[k], None if k == 0 else 1.0)
           for k in range(len(m))]
    np.testing.assert_array_equal([int(g.flags) for g in got], est.flags)
    np.testing.assert_allclose([g.soc for g in got], est.soc, rtol=1e-12, atol=1e-14)
    # resumed from a checkpoint inside the frozen run
    first = sb.IntervalObserver(CELL, soc0=0.6)
    for k in range(450):
        first.update(m.current[k], m.voltage[k], None if k == 0 else 1.0)
    resumed = sb.IntervalObserver.from_state_dict(first.state_dict(), CELL)
    rest = [resumed.update(m.current[k], m.voltage[k], 1.0) for k in range(450, len(m))]
    np.testing.assert_array_equal([int(g.flags) for g in rest], est.flags[450:])


# -- a voltage frozen at rest ------------------------------------------------------------


def _at_rest(noise_std: float, step: float | None = None) -> sb.Measurement:
    """The pulse cycle, then 20 minutes at rest, 1 Hz; voltages in ``step`` volts if given."""
    run = sb.simulate(CELL, sb.Profile.pulse().append_rest(1200.0), 0.6)
    m = run.measure(noise_std=noise_std, seed=5) if noise_std else run.measure(noise_std=0.0)
    volts = m.voltage if step is None else _in_steps(m.voltage, step)
    return sb.Measurement(m.time, m.current, volts)


def test_a_voltage_frozen_at_rest_in_a_noisy_log_is_stuck_and_held() -> None:
    """A noisy sensor does not read one value for seconds at rest: caught once the run has
    lasted 10 s (it was not caught at all), the estimate held open loop, streaming and a
    resume inside the run equal to the batch."""
    clean = _at_rest(2e-3)
    rest = len(clean) - 1200
    rows = slice(rest + 300, rest + 400)
    m = _frozen(clean, rows)
    est = sb.estimate(CELL, m, soc0=0.6)
    stuck = (est.flags & F.VOLTAGE_STUCK) != 0
    assert stuck[rest + 310:rest + 400].all() and not stuck[rest + 400:].any()
    assert not stuck[:rest + 300].any()
    # held: the open-loop estimate at rest does not follow the frozen reading
    held = est.cell_soc[rest + 310:rest + 400]
    assert np.ptp(held) < 1e-3
    obs = sb.IntervalObserver(CELL, soc0=0.6)
    for k in range(rest + 350):
        obs.update(m.current[k], m.voltage[k], None if k == 0 else 1.0)
    resumed = sb.IntervalObserver.from_state_dict(obs.state_dict(), CELL)
    got = [resumed.update(m.current[k], m.voltage[k], 1.0) for k in range(rest + 350, len(m))]
    np.testing.assert_array_equal([int(g.flags) for g in got], est.flags[rest + 350:])
    np.testing.assert_allclose([g.soc for g in got], est.soc[rest + 350:], rtol=1e-12,
                               atol=1e-14)


@pytest.mark.parametrize(("noise_std", "step"), [(0.0, None), (0.0, 1e-4), (2e-3, 1e-3),
                                                 (5e-4, 1e-2)])
def test_a_rest_that_repeats_in_the_log_is_not_stuck(noise_std: float,
                                                     step: float | None) -> None:
    # noise-free (exact repeats once relaxed) or written in 0.1 mV to 10 mV steps: the
    # log's voltage repeats at rest, so a repeat there says nothing
    est = sb.estimate(CELL, _at_rest(noise_std, step), soc0=0.6)
    assert not np.any(est.flags & F.VOLTAGE_STUCK)


# -- a fault while the start-up converges ---------------------------------------------


@pytest.mark.parametrize(("first", "length"), [(0, 5), (10, 30), (100, 60)])
def test_a_fault_during_the_start_up_restarts_its_recovery_window(first: int,
                                                                  length: int) -> None:
    """From the default start far from the cell, a drop-out during the start-up holds up
    its convergence: the faulty run lags the fault-free one by several percent for minutes.
    Every later sample more than 1 % from the fault-free run carries RECOVERING (before,
    up to 66 of them did not: the share of the correction missed was small, the error it
    was correcting large)."""
    run = sb.simulate(CELL, sb.Profile.constant(-0.5 * CELL.Q_nom, 1500.0),
                      float(sb.ReducedModel(CELL).paper_soc(0.8)))
    clean = run.measure(noise_std=2e-3, seed=0)
    v = clean.voltage.copy()
    v[first:first + length] = 0.0
    faulty = sb.estimate(CELL, sb.Measurement(clean.time, clean.current, v))
    ref = sb.estimate(CELL, clean)
    after = np.arange(len(clean)) >= first + length
    off = np.abs(faulty.cell_soc - ref.cell_soc) > 0.01
    assert off[after].sum() > 30  # the lag is real
    assert not np.any(off & after & ((faulty.flags & F.RECOVERING) == 0))
    # and the clean run's own start is not flagged
    assert not np.any(ref.flags & F.RECOVERING)
