"""The voltage-jump rule: a wrong but plausible voltage is caught, a legit step is not.

``docs/faults.md`` (rule "voltage jump"): a voltage farther from the last accepted one
than the cell can move (the current step, the charge moved and the relaxation since) is
rejected and flagged ``VOLTAGE_JUMP``.
"""

from __future__ import annotations

import json
from functools import lru_cache

import numpy as np
import pytest

import socbounds as sb
from socbounds.estimation.observer import ObserverModel
from socbounds.estimation.screening import Screener, Screening, ScreenState

CELL = sb.CellParameters.perez2015()
F = sb.Flag
SAMPLES = 420
#: the fault: 14 samples of 1.9 V (a nearly empty cell's voltage) at mid SOC under 1 C
LENGTH = 14
WRONG = 1.9
#: the rule switched off (for the checks that the tests can fail)
OFF = Screening(jump_margin=10.0)


@lru_cache(maxsize=1)
def record() -> tuple[sb.Measurement, np.ndarray, int]:
    """The fault study's clean record (``socbounds.studies.faults``: the pulse cycle three
    times at 1 Hz, 2 mV noise), its true cell SOC, and the fault's first row: the first
    1 C run after the observer's start-up that lasts the fault."""
    from socbounds.studies.faults import START, _record, _steady_run

    meas, truth = _record(CELL)
    return meas, truth, _steady_run(meas, START, CELL.Q_nom, LENGTH)


def faulty() -> sb.Measurement:
    m, _, k = record()
    v = m.voltage.copy()
    v[k:k + LENGTH] = WRONG
    return sb.Measurement(m.time, m.current, v)


@lru_cache(maxsize=4)
def run(mode: str, fault: bool, off: bool = False) -> sb.Estimate:
    meas = faulty() if fault else record()[0]
    return sb.estimate(CELL, meas, mode=mode, screening=OFF if off else None)


@pytest.mark.slow
def test_the_fault_is_plausible_and_mid_soc() -> None:
    m, truth, k = record()
    scr = Screener(ObserverModel(CELL), 1.0, Screening())
    assert scr.v_low < WRONG < scr.v_high  # the range rule does not see it
    assert 0.3 < truth[k] < 0.7 and m.voltage[k] - WRONG > 1.0


@pytest.mark.slow
def test_paper_mode_flags_holds_and_recovers() -> None:
    _, _, k = record()
    ref, est = run("paper", False), run("paper", True)
    during, after = slice(k, k + LENGTH), slice(k + LENGTH, None)
    assert np.all(est.flags[during] & F.VOLTAGE_JUMP)
    assert not np.any(ref.flags & F.VOLTAGE_JUMP)
    assert not np.any(np.delete(est.flags, np.arange(k, k + LENGTH)) & F.VOLTAGE_JUMP)
    dev = np.abs(est.cell_soc - ref.cell_soc)
    assert dev[during].max() < 0.01
    assert np.all(dev[after][30:] < 0.01) and dev[after].max() < 0.01
    # without the rule the fault drives the estimate (the test can fail)
    free = run("paper", True, off=True)
    assert not np.any(free.flags[during] & F.VOLTAGE_JUMP)
    assert np.abs(free.cell_soc - ref.cell_soc)[during].max() > 0.05


@pytest.mark.slow
def test_certified_mode_flags_and_keeps_the_truth() -> None:
    _, truth, k = record()
    est = run("certified", True)
    assert np.all(est.flags[k:k + LENGTH] & F.VOLTAGE_JUMP)
    assert not np.any(est.flags & F.INCONSISTENT)
    assert np.all((est.soc_lower <= truth) & (truth <= est.soc_upper))
    # without the rule the fault reaches the certified set: no admissible state is
    # consistent with it (the test can fail)
    free = run("certified", True, off=True)
    assert not np.any(free.flags[k:k + LENGTH] & F.VOLTAGE_JUMP)
    assert np.any(free.flags[k:k + LENGTH + 1] & F.INCONSISTENT)


@pytest.mark.slow
def test_batch_equals_streaming_and_resume_through_the_fault() -> None:
    _, _, k = record()
    m = faulty()
    rows = slice(k - 20, k + LENGTH + 20)
    m = sb.Measurement(m.time[rows], m.current[rows], m.voltage[rows])
    est = sb.estimate(CELL, m, soc0=0.45)
    assert np.count_nonzero(est.flags & F.VOLTAGE_JUMP) == LENGTH

    def feed(obs, ks):
        return [obs.update(m.current[j], m.voltage[j], None if j == 0 else 1.0) for j in ks]

    got = feed(sb.IntervalObserver(CELL, soc0=0.45), range(len(m)))
    np.testing.assert_allclose([g.soc for g in got], est.soc, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal([int(g.flags) for g in got], est.flags)
    # stopped inside the fault (the held reference is in the state) and resumed
    part = sb.IntervalObserver(CELL, soc0=0.45)
    again = feed(part, range(25))
    state = json.loads(json.dumps(part.state_dict()))
    again += feed(sb.IntervalObserver.from_state_dict(state, CELL), range(25, len(m)))
    assert [int(g.flags) for g in again] == [int(g.flags) for g in got]
    assert [g.soc for g in again] == [g.soc for g in got]


def _screen(current, voltage, dts, screening=None, chunk=None):
    scr = Screener(ObserverModel(CELL), 1.0, screening or Screening())
    state = ScreenState.initial(current.shape[1])
    if chunk is None:
        return scr.screen(current, voltage, dts, state).flags
    return np.concatenate([scr.screen(current[a:a + chunk], voltage[a:a + chunk],
                                      dts[a:a + chunk], state).flags
                           for a in range(0, current.shape[0], chunk)])


@pytest.mark.slow
def test_chunks_and_cells_give_the_same_decisions() -> None:
    """Faults of many lengths, levels and gaps, in two cells: whole, in chunks of 7
    rows, and one row at a time give the same flags; a cell's decisions do not depend
    on the other cell."""
    rng = np.random.default_rng(1)
    T = 3000
    current = np.repeat(rng.choice([-1.15, 0.0, 2.3, 6.9], T // 20), 20)[:T]
    voltage = 3.25 - 0.03 * current + rng.normal(0, 2e-3, T)
    for start in rng.integers(10, T - 60, 25):
        voltage[start:start + rng.integers(1, 40)] = rng.uniform(1.7, 2.4)
    dts = np.ones(T)
    dts[0] = np.nan
    dts[[800, 1900]] = [400.0, 3600.0]  # gaps reset the reference
    i2 = np.stack([current, current[::-1]], axis=1)
    v2 = np.stack([voltage, voltage[::-1]], axis=1)
    whole = _screen(i2, v2, dts)
    assert np.count_nonzero(whole & F.VOLTAGE_JUMP) > 100
    np.testing.assert_array_equal(_screen(i2, v2, dts, chunk=7), whole)
    np.testing.assert_array_equal(_screen(i2[:400], v2[:400], dts[:400], chunk=1),
                                  whole[:400])
    np.testing.assert_array_equal(_screen(i2[:, :1], v2[:, :1], dts), whole[:, :1])


@pytest.mark.slow
def test_a_10c_pulse_from_rest_is_not_a_jump() -> None:
    """A legit large step: 10 C (the current limit) from rest, and back, at three SOC."""
    for soc0 in (0.2, 0.5, 0.9):
        current = np.r_[np.zeros(60), np.full(20, 10 * CELL.Q_nom), np.zeros(120)]
        run = sb.simulate(CELL, sb.Profile(np.arange(current.size, dtype=float), current),
                          soc0)
        meas = run.measure(noise_std=2e-3, seed=0)
        assert np.ptp(meas.voltage) > 0.2  # a big voltage step with the big current step
        flags = sb.estimate(CELL, meas, soc0=soc0).flags
        assert not np.any(flags & F.VOLTAGE_JUMP), soc0


def test_a_gap_resets_the_reference_and_a_reachable_level_is_accepted() -> None:
    """After a gap the next voltage is the new reference, whatever it is; a shifted level
    under load is accepted once the charge moved since could have brought the cell
    there."""
    T = 2400
    current = np.full((T, 1), CELL.Q_nom)
    voltage = np.full((T, 1), 3.2)
    voltage[100:] = 2.3  # a level the cell reaches only after moving much charge
    dts = np.ones(T)
    dts[0] = np.nan
    flags = _screen(current, voltage, dts)[:, 0]
    jumped = np.flatnonzero(flags & F.VOLTAGE_JUMP)
    assert jumped[0] == 100 and np.all(np.diff(jumped) == 1)
    assert 100 + 30 < jumped[-1] < T - 1  # rejected for a while, then accepted
    dts[100] = 3600.0
    flags = _screen(current, voltage, dts)[:, 0]
    assert not np.any(flags & F.VOLTAGE_JUMP)


def test_screening_jump_margin_is_validated() -> None:
    with pytest.raises(sb.ParameterError, match="jump_margin"):
        Screening(jump_margin=0.0)
