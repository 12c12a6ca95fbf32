"""The observer's start from the readings (``soc0=None``; the default is the paper's 0.3).

Without a given initial state the first usable reading places the particle and the
following ones refine it (a re-anchoring with no prior, ``docs/model.md`` §7.2), and the
re-anchoring's shift is applied sensitivity by sensitivity, so the reported
sensitivities stay the exact derivatives of the estimate.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import socbounds as sb
from socbounds.cell.reduced import ReducedModel
from socbounds.drivecycles.catalogue import drive_cycle
from socbounds.estimation.observer import THETA_NAMES, ObserverModel
from socbounds.estimation.screening import observer_rate

WIDE = sb.Bounds({"eps": 1e-5, "q": 0.0, "gamma": 0.0, "delta": 0.0},
                 {"eps": 10.0, "q": 10.0, "gamma": 10.0, "delta": 10.0})


@pytest.fixture(scope="module")
def high(cell: sb.CellParameters) -> tuple[sb.Measurement, np.ndarray]:
    """UDDS from cell SOC 0.6 (far from the paper's observer start, 0.3), 2 mV noise."""
    profile = drive_cycle("UDDS", repeats=1, capacity_Ah=cell.Q_nom, net_fraction=0.5)
    truth = sb.simulate(cell, profile, cell_soc0=0.6)
    return truth.measure(noise_std=2e-3, seed=1), truth.cell_soc


def test_the_first_reading_places_the_particle(
    cell: sb.CellParameters, high: tuple[sb.Measurement, np.ndarray]
) -> None:
    meas, _ = high
    est = sb.estimate(cell, meas, soc0=None)
    phi, _ = ReducedModel(cell).phi(meas.voltage[:1], meas.current[:1])
    # the surface concentration read from the first voltage, the particle uniform at it
    np.testing.assert_allclose(est.concentration[0], phi[0], rtol=1e-12)
    assert est.sensitivity["delta"][0] == pytest.approx(0.0, abs=1e-15)


def test_a_start_from_the_readings_is_near_the_cell_at_once(
    cell: sb.CellParameters, high: tuple[sb.Measurement, np.ndarray]
) -> None:
    meas, soc = high
    given = sb.estimate(cell, meas, soc0=0.3)
    readings = sb.estimate(cell, meas, soc0=None)
    window = slice(0, 120)  # the first two minutes
    assert np.abs(given.cell_soc[window] - soc[window]).mean() > 0.1
    assert np.abs(readings.cell_soc[window] - soc[window]).max() < 0.02
    # later both are the observer's own estimate
    late = slice(600, None)
    assert np.abs(readings.cell_soc[late] - given.cell_soc[late]).max() < 1e-3


def test_rejected_first_readings_leave_the_start_to_the_first_usable_one(
    cell: sb.CellParameters, high: tuple[sb.Measurement, np.ndarray]
) -> None:
    meas, soc = high
    v = meas.voltage.copy()
    v[:5] = 0.0  # a logger's first samples before the voltage sense settled
    est = sb.estimate(cell, sb.Measurement(meas.time, meas.current, v), soc0=None)
    assert np.all(est.flags[:5] & int(sb.Flag.VOLTAGE_REJECTED))
    phi, _ = ReducedModel(cell).phi(v[5:6], meas.current[5:6])
    np.testing.assert_allclose(est.concentration[5, -1], phi[0], rtol=1e-12)
    assert abs(est.cell_soc[6] - soc[6]) < 0.02


# after a gap the held estimate's weight (the prior) comes from the residuals, which
# depend on theta; the sensitivities take it as given: first order, not exact
@pytest.mark.parametrize(("name", "step", "tol"),
                         [("q", 0.1, 1e-9), ("gamma", 0.1, 1e-9), ("eps", 1e-4, 1e-6)])
@pytest.mark.parametrize("record", ["start", "gap"])
def test_sensitivities_of_a_re_anchored_run_match_central_differences(
    cell: sb.CellParameters,
    high: tuple[sb.Measurement, np.ndarray],
    record: str,
    name: str,
    step: float,
    tol: float,
) -> None:
    meas, _ = high
    soc0: float | None = None
    if record == "gap":  # a 10-minute gap under load, re-anchored, from a given start
        soc0 = float(ReducedModel(cell).paper_soc(np.array(0.6)))
        keep = (meas.time < 700.0) | (meas.time >= 1300.0)
        meas = sb.Measurement(meas.time[keep], meas.current[keep], meas.voltage[keep])
    nominal = sb.estimate(cell, meas, soc0=soc0, bounds=WIDE)
    if record == "gap":
        assert (nominal.flags & int(sb.Flag.TIME_GAP)).any()
    plus = sb.estimate(cell, meas, soc0=soc0, theta={name: 1.0 + step}, bounds=WIDE)
    minus = sb.estimate(cell, meas, soc0=soc0, theta={name: 1.0 - step}, bounds=WIDE)
    fd = (plus.soc - minus.soc) / (2 * step)
    reported = nominal.sensitivity[name]
    bound = tol if record == "start" else 0.1
    assert np.abs(fd - reported).max() <= bound * np.abs(reported).max()


def test_a_start_from_the_readings_streams_and_resumes_as_the_batch(
    cell: sb.CellParameters, high: tuple[sb.Measurement, np.ndarray]
) -> None:
    meas, _ = high
    meas = sb.Measurement(meas.time[:400], meas.current[:400], meas.voltage[:400])
    batch = sb.estimate(cell, meas, soc0=None)
    obs = sb.IntervalObserver(cell, soc0=None)
    assert obs.soc0 is None
    out, flags = [], []
    for k in range(len(meas)):
        if k == 30:  # inside the start's re-anchoring
            state = json.loads(json.dumps(obs.state_dict()))
            assert state["settings"]["soc0"] is None
            obs = sb.IntervalObserver.from_state_dict(state, cell)
        dt = None if k == 0 else float(meas.time[k] - meas.time[k - 1])
        sample = obs.update(meas.current[k], meas.voltage[k], dt=dt)
        out.append(sample.soc)
        flags.append(sample.flags)
    np.testing.assert_allclose(out, batch.soc, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(flags, batch.flags)
    for name in THETA_NAMES:
        assert np.isfinite(batch.sensitivity[name]).all()


def test_a_start_from_the_readings_is_flagged_recovering(
    cell: sb.CellParameters, high: tuple[sb.Measurement, np.ndarray]
) -> None:
    """Readings under load may misplace the cell (a flat OCV): the start's first three
    time constants say so, as after a gap; a given start is not flagged."""
    meas, _ = high
    rate = observer_rate(ObserverModel(cell), 1.0)
    flag = int(sb.Flag.RECOVERING)
    readings = (sb.estimate(cell, meas, soc0=None).flags & flag) != 0
    given = (sb.estimate(cell, meas).flags & flag) != 0  # after rejected readings only
    window = meas.time - meas.time[0] <= 3.0 / rate
    assert window.sum() > 200 and given.sum() < window.sum()
    np.testing.assert_array_equal(readings, window | given)


def test_soc0_none_is_for_every_cell_of_a_fleet_or_none(
    cell: sb.CellParameters, high: tuple[sb.Measurement, np.ndarray]
) -> None:
    meas, _ = high
    fleet = sb.FleetMeasurement((meas, meas), ("a", "b"))
    with pytest.raises(sb.ParameterError, match="all cells or none"):
        sb.estimate(cell, fleet, soc0=[0.3, None])
    with pytest.raises(sb.ParameterError, match="must be a number"):
        sb.estimate(cell, fleet, soc0=["0.3", 0.3])
    both = sb.estimate(cell, fleet, soc0=None)
    np.testing.assert_array_equal(both.estimates[1].soc, sb.estimate(cell, meas, soc0=None).soc)


def test_a_zero_dimensional_lambda_is_a_number(
    cell: sb.CellParameters, high: tuple[sb.Measurement, np.ndarray]
) -> None:
    meas, _ = high
    np.testing.assert_array_equal(sb.estimate(cell, meas, lam=np.array(-5.0)).soc,
                                  sb.estimate(cell, meas, lam=-5.0).soc)
