"""The coverage study, the sampled hull and the certified mode."""

from __future__ import annotations

import numpy as np
import pytest

import socbounds as sb
from socbounds.estimation.certified import parametric_envelope
from socbounds.estimation.observer import ObserverModel
from socbounds.studies import validation as va

CELL = sb.CellParameters.perez2015()
PULSE = sb.Profile.pulse(CELL.Q_nom)
BOX = sb.Bounds.paper()


@pytest.fixture(scope="module")
def study() -> va.ValidationResult:
    return va.run_validation(trials=4, profile=PULSE, samples=256, seed=3)


@pytest.mark.slow
def test_small_fixed_seed_study_certified_coverage(study: va.ValidationResult) -> None:
    summary = study.summary()
    for mode, m in summary["modes"].items():
        print(f"\n{mode}: coverage {m['coverage']:.4f} (worst trial "
              f"{m['worst_trial_coverage']:.4f}), width ratio to sampled hull "
              f"{m['width_ratio_to_sampled_hull']:.3f}, cost ratio "
              f"{m['cost_ratio_to_sampled_hull']:.4f}")
    print(summary["certified_width_breakdown"])
    certified = summary["modes"]["certified"]
    assert certified["coverage"] >= 0.99
    assert np.isfinite(certified["width_ratio_to_sampled_hull"])
    assert certified["width_ratio_to_sampled_hull"] >= 1.0
    assert summary["modes"]["sampled_hull"]["width_ratio_to_sampled_hull"] == 1.0
    assert len(study.trials) == 4


def test_study_writes_json_table_and_figure(study: va.ValidationResult, tmp_path) -> None:
    import json

    paths = va.write_validation(study, tmp_path)
    data = json.loads(paths["json"].read_text())
    assert set(data["summary"]["modes"]) == {"paper", "hull", "certified", "sampled_hull"}
    assert data["settings"]["samples"] == 256 and data["settings"]["vertices"] == 16
    assert paths["figure"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "certified" in paths["table"].read_text()


@pytest.fixture(scope="module")
def measurement() -> sb.Measurement:
    return sb.simulate(CELL, PULSE, 0.5).measure(noise_std=2e-3, seed=1)


def test_sampled_hull_runs_are_the_observer_off_nominal(measurement) -> None:
    thetas = np.vstack([BOX.vertices()[[0, 5, 15]], [[1.05, 0.95, 1.07, 2.0]]])
    runs = va.sampled_hull(CELL, measurement, thetas)
    for theta, run in zip(thetas, runs, strict=True):
        direct = sb.estimate(CELL, measurement, soc0=0.3, theta=dict(zip(
            ("eps", "q", "gamma", "delta"), theta, strict=True)))
        np.testing.assert_allclose(run, direct.soc, rtol=1e-10, atol=1e-12)


def test_sampled_hull_at_one_eps_is_spanned_by_its_corners(measurement) -> None:
    """At fixed eps the SOC is affine in (q, gamma, delta): its range over the box is
    reached at the 8 corners, so every interior draw lies between the corner runs."""
    rng = np.random.default_rng(0)
    inner = va.draw_thetas(rng, 64, BOX, (0.0, 3.3))
    inner[:, 0] = BOX.upper[0]
    corners = BOX.vertices()[BOX.vertices()[:, 0] == BOX.upper[0]]
    assert corners.shape == (8, 4)
    runs = va.sampled_hull(CELL, measurement, np.vstack([inner, corners]))
    lo, hi = runs[-8:].min(0), runs[-8:].max(0)
    assert np.all(runs[:-8] >= lo - 1e-12) and np.all(runs[:-8] <= hi + 1e-12)
    # and the corners really spread: the hull is not a point
    assert np.all(hi - lo > 0)


@pytest.mark.slow
def test_certified_envelope_contains_the_observer_family(measurement) -> None:
    """Every observer of the certified family (inversion at the scaled current q I)
    lies inside the parametric envelope; runs computed by plain ``estimate`` calls."""
    rng = np.random.default_rng(1)
    thetas = np.vstack([va.draw_thetas(rng, 12, BOX, (0.0, 3.3)), BOX.vertices()[::3]])
    runs = []
    for eps, q, gamma, delta in thetas:
        scaled = sb.Measurement(measurement.time, q * measurement.current, measurement.voltage)
        theta = {"eps": eps, "gamma": gamma, "delta": delta}
        est = sb.estimate(CELL, scaled, soc0=0.3, theta=theta)
        runs.append(est.soc)
    runs = np.array(runs)
    model = ObserverModel(CELL)
    start = model.initial_sensitivities(0.3).reshape(4, -1)[1:].T
    lo, hi = parametric_envelope(model, BOX, start, measurement.current, measurement.voltage,
                                 np.diff(measurement.time), model.soc_weights[:, None])
    assert np.all(runs >= lo[:, 0] - 1e-12) and np.all(runs <= hi[:, 0] + 1e-12)
    # and it is not loose: the family's own extremes come close to it
    print(f"\nmean slack below {np.mean(runs.min(0) - lo[:, 0]):.2e}, "
          f"above {np.mean(hi[:, 0] - runs.max(0)):.2e}")
    assert np.mean(runs.min(0) - lo[:, 0]) < 0.01 and np.mean(hi[:, 0] - runs.max(0)) < 0.01


def test_trial_realises_the_true_parameters() -> None:
    theta = np.array([1.0, 1.0, 1.05, 1.5])
    trial = va.make_trial(CELL, PULSE, theta, noise_std=0.0, seed=0)
    truth = sb.simulate(CELL, PULSE, 0.3 * 1.5)
    np.testing.assert_allclose(trial.true_soc, truth.soc, rtol=1e-12)
    red = sb.ReducedModel(CELL)
    y, _ = red.phi(trial.measurement.voltage, trial.measurement.current)
    y_true, _ = red.phi(truth.voltage, truth.current)
    np.testing.assert_allclose(y, 1.05 * y_true, rtol=1e-7)  # q = 1: I_true = I_meas
    # q scales the current the plant carries, not the measured one
    trial_q = va.make_trial(CELL, PULSE, np.array([1.0, 1.1, 1.0, 1.5]), 0.0, 0)
    np.testing.assert_allclose(trial_q.measurement.current, PULSE.current)
    charge = np.sum(PULSE.current[1:] * np.diff(PULSE.time)) * 1.1
    drop = (trial_q.true_soc[0] - trial_q.true_soc[-1]) * CELL.anode_capacity * 96487.0
    assert drop == pytest.approx(charge, rel=1e-9)


def test_delta_range_keeps_the_plant_in_the_window() -> None:
    lo, hi = va.delta_range(CELL, PULSE, BOX, 1.1)
    assert 0.0 <= lo < hi <= 3.3
    assert 0.3 * hi <= va.OBSERVABLE_WINDOW[1]
    long_discharge = sb.Profile.constant(2.3, 3.0 * 3600.0, dt=10.0)
    with pytest.raises(sb.SocboundsError, match="window"):
        va.delta_range(CELL, long_discharge, BOX, 1.1)


def test_certified_mode_is_batch_only_and_validates() -> None:
    with pytest.raises(sb.ParameterError, match="batch-only"):
        sb.IntervalObserver(CELL, mode="certified")
    meas = sb.simulate(CELL, PULSE, 0.5).measure()
    with pytest.raises(sb.ParameterError, match="noise_std"):
        sb.estimate(CELL, meas, mode="certified", noise_std=-1.0)
    est = sb.estimate(CELL, meas, mode="certified")
    assert np.all(est.soc_lower <= est.soc) and np.all(est.soc <= est.soc_upper)
    assert not np.isnan(est.to_frame().to_numpy(dtype=float)).any()
    assert est.certified is not None and np.all(est.certified.noise_width >= 0)
