"""The estimator end to end: batch vs streaming, pulse acceptance, outputs, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import socbounds as sb
from socbounds.cell.reduced import ReducedModel
from socbounds.estimation.estimate import ARRAY_FIELDS
from socbounds.estimation.observer import THETA_NAMES

MODES = ("paper", "hull")


@pytest.fixture(scope="module")
def uneven(cell: sb.CellParameters) -> tuple[sb.SimulationResult, sb.Measurement]:
    """A pulse-like profile sampled at uneven intervals (0.5 .. 3 s)."""
    rng = np.random.default_rng(7)
    dts = rng.choice([0.5, 1.0, 2.0, 3.0], size=900)
    time = np.concatenate([[0.0], np.cumsum(dts)])
    phase = np.mod(time - 0.5 * np.concatenate([[0.0], dts]), 180.0)
    current = np.where(phase < 60.0, 2.3, np.where((phase >= 90) & (phase < 150), -1.15, 0.0))
    current[0] = 0.0
    profile = sb.Profile(time, current, "uneven pulse")
    truth = sb.simulate(cell, profile, soc0=0.6)
    return truth, truth.measure(noise_std=2e-3, seed=3)


def _stream(cell: sb.CellParameters, m: sb.Measurement, **kwargs) -> list[sb.EstimateSample]:
    obs = sb.IntervalObserver(cell, **kwargs)
    dts = np.concatenate([[np.nan], np.diff(m.time)])
    return [obs.update(float(i), float(v), None if k == 0 else float(dt))
            for k, (i, v, dt) in enumerate(zip(m.current, m.voltage, dts, strict=True))]


def _assert_batch_equals_stream(est: sb.Estimate, samples: list[sb.EstimateSample]) -> None:
    assert len(samples) == len(est)
    for name in ARRAY_FIELDS:
        streamed = np.array([getattr(s, name) for s in samples])
        np.testing.assert_allclose(streamed, getattr(est, name), rtol=1e-12, atol=1e-14,
                                   err_msg=name)
    for name in THETA_NAMES:
        streamed = np.array([s.sensitivity[name] for s in samples])
        scale = np.abs(est.sensitivity[name]).max()
        np.testing.assert_allclose(streamed, est.sensitivity[name], rtol=1e-12,
                                   atol=1e-12 * scale, err_msg=name)
    np.testing.assert_allclose([s.time for s in samples], est.time, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal([int(s.flags) for s in samples], est.flags)


# -- batch equals streaming ---------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("mode", MODES)
def test_batch_equals_streaming(
    cell: sb.CellParameters, measurement: sb.Measurement,
    estimates: dict[str, sb.Estimate], mode: str,
) -> None:
    _assert_batch_equals_stream(estimates[mode], _stream(cell, measurement, soc0=0.3, mode=mode))


@pytest.mark.slow
def test_batch_equals_streaming_uneven_dt_off_nominal(
    cell: sb.CellParameters, uneven: tuple[sb.SimulationResult, sb.Measurement],
) -> None:
    _, m = uneven
    kwargs = dict(soc0=0.4, mode="hull", lam=-3.0, theta={"eps": 1.05, "gamma": 0.97},
                  bounds=sb.Bounds([0.8, 0.9, 0.9, 0.2], [1.1, 1.2, 1.05, 2.0]))
    est = sb.estimate(cell, m, **kwargs)
    _assert_batch_equals_stream(est, _stream(cell, m, **kwargs))


def test_sample_matches_stream(
    cell: sb.CellParameters, measurement: sb.Measurement, estimates: dict[str, sb.Estimate],
) -> None:
    est = estimates["paper"]
    obs = sb.IntervalObserver(cell, soc0=0.3)
    for k in range(6):
        out = obs.update(float(measurement.current[k]), float(measurement.voltage[k]), 1.0)
    sample = est.sample(5)
    assert isinstance(sample, sb.EstimateSample)
    for name in ARRAY_FIELDS:
        assert getattr(sample, name) == pytest.approx(getattr(out, name), rel=1e-12, abs=1e-15)
    assert sample.flags == out.flags and sample.time == out.time == 5.0
    obs.reset()
    first = obs.update(float(measurement.current[0]), float(measurement.voltage[0]))
    assert first.time == 0.0 and first.soc == pytest.approx(est.soc[0], rel=1e-14)


def test_streaming_docstring_example(cell: sb.CellParameters) -> None:
    obs = sb.IntervalObserver(cell, soc0=0.3)
    out = obs.update(current=2.3, voltage=3.25, dt=1.0)
    assert out.soc_lower <= out.soc <= out.soc_upper


# -- the paper's pulse experiment (docs/model.md §12) -------------------------------------


@pytest.mark.parametrize("mode", MODES)
def test_pulse_convergence_and_coverage(
    truth: sb.SimulationResult, estimates: dict[str, sb.Estimate], mode: str,
) -> None:
    est = estimates[mode]
    error = np.abs(est.soc - truth.soc)
    below = np.flatnonzero(error < 0.01)
    assert below.size, "the SOC error never fell below 1 %"
    k = int(below[0])
    t_conv = est.time[k] - est.time[0]
    inside = (est.soc_lower[k:] <= truth.soc[k:]) & (truth.soc[k:] <= est.soc_upper[k:])
    coverage = inside.mean()
    rmse = float(np.sqrt(np.mean(error[k:] ** 2)))
    width = float(np.mean(est.soc_upper[k:] - est.soc_lower[k:]))
    v_err = np.abs(est.voltage - est.measured_voltage)
    t_v = est.time[np.flatnonzero(v_err < 3e-3)[0]]
    print(f"[{mode}] SOC error first < 1 %: {t_conv / 60:.2f} min (paper 4.13); "
          f"|V_hat - V_meas| first < 3 mV: {t_v / 60:.2f} min (paper 1.19); "
          f"coverage {coverage:.1%}; RMSE after {rmse:.4f}; max after {error[k:].max():.4f}; "
          f"mean width {width:.4f}")
    assert t_conv <= 600.0
    assert coverage >= 0.95
    # after convergence the error stays at the noise level (2 mV on the LiFePO4
    # plateau is ~1-10 % of stoichiometry after inversion: docs/model.md §3)
    assert rmse < 0.02
    assert error[k:].max() < 0.05
    # the truth starts inside the interval too (delta in [0, 3.3] spans 0.6)
    assert est.soc_lower[0] <= truth.soc[0] <= est.soc_upper[0]


# -- outputs ------------------------------------------------------------------------


def test_to_frame_columns_and_values(estimates: dict[str, sb.Estimate]) -> None:
    est = estimates["paper"]
    frame = est.to_frame()
    for column in ("Time [s]", "Paper SOC", "Paper SOC lower", "Paper SOC upper", "Cell SOC",
                   "Voltage [V]", "Voltage lower [V]", "dSOC/dgamma", "Flags"):
        assert column in frame.columns, column
    for name in THETA_NAMES:
        assert f"dSOC/d{name}" in frame.columns
    assert len(frame) == len(est)
    assert not frame.isna().any().any()
    np.testing.assert_array_equal(frame["Paper SOC"], est.soc)
    np.testing.assert_array_equal(frame["dSOC/dgamma"], est.sensitivity["gamma"])
    np.testing.assert_array_equal(frame["Flags"], est.flags)


def test_cell_soc_is_the_linear_rescaling(
    cell: sb.CellParameters, estimates: dict[str, sb.Estimate],
) -> None:
    est = estimates["hull"]
    x0, x100 = ReducedModel(cell).soc_window
    for name in ("soc", "soc_lower", "soc_upper"):
        rescaled = (getattr(est, name) - x0) / (x100 - x0)
        np.testing.assert_allclose(getattr(est, "cell_" + name),
                                   np.clip(rescaled, 0.0, 1.0), rtol=1e-13)
        # clipping to the physical range is flagged
        outside = (rescaled < 0) | (rescaled > 1)
        assert np.all(est.flags[outside] & sb.Flag.BOUNDS_CLIPPED)
    assert est.concentration.shape == (len(est), 30)
    np.testing.assert_allclose(est.radius[-1], cell.R_n, rtol=1e-15)


def test_voltage_outside_range_is_flagged_not_nan(
    cell: sb.CellParameters, measurement: sb.Measurement,
) -> None:
    # beyond what the cell can show: rejected by the screening (docs/faults.md)
    v = measurement.voltage.copy()
    high, low = [100, 400], [250, 900]
    v[high] = 5.0
    v[low] = -1.0
    m = sb.Measurement(measurement.time, measurement.current, v)
    for mode in MODES:
        est = sb.estimate(cell, m, mode=mode)
        rejected = (est.flags & sb.Flag.VOLTAGE_REJECTED) != 0
        assert set(np.flatnonzero(rejected)) == set(high + low)
        assert not est.to_frame().isna().any().any()
        for name in ARRAY_FIELDS:
            assert np.all(np.isfinite(getattr(est, name))), name
    obs = sb.IntervalObserver(cell)
    first = obs.update(0.0, 5.0)
    assert first.flags & sb.Flag.VOLTAGE_REJECTED
    second = obs.update(2.3, -1.0, 1.0)
    assert second.flags & sb.Flag.VOLTAGE_REJECTED
    assert all(np.isfinite(getattr(second, name)) for name in ARRAY_FIELDS)
    third = obs.update(0.0, float(measurement.voltage[2]), 1.0)
    assert not third.flags & (sb.Flag.VOLTAGE_CLAMPED | sb.Flag.VOLTAGE_REJECTED)


def test_clean_measurement_has_no_clamp_flags(estimates: dict[str, sb.Estimate]) -> None:
    flags = estimates["paper"].flags
    assert not np.any(flags & sb.Flag.VOLTAGE_CLAMPED)


# -- bad input ----------------------------------------------------------------------


def _message(err: pytest.ExceptionInfo) -> str:
    assert isinstance(err.value, sb.SocboundsError)
    message = str(err.value)
    assert message and "\n" not in message
    return message


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        (dict(soc0=0.0), ("soc0", "0")),
        (dict(soc0=1.0), ("soc0", "1")),
        (dict(soc0=-0.2), ("soc0", "-0.2")),
        (dict(soc0=1.5), ("soc0", "1.5")),
        (dict(soc0=float("nan")), ("soc0",)),
        (dict(theta={"kappa": 1.0}), ("kappa",)),
        (dict(theta={"q": float("nan")}), ("q", "nan")),
        (dict(theta={"gamma": float("inf")}), ("gamma", "inf")),
        (dict(theta={"eps": 0.0}), ("eps", "0")),
        (dict(theta={"eps": -1.0}), ("eps", "-1")),
        (dict(lam=0.0), ("lam", "0")),
        (dict(lam=2.0), ("lam", "2")),
        (dict(lam=float("nan")), ("lam",)),
        (dict(mode="box"), ("mode", "box")),
        (dict(bounds=[0.9, 1.1]), ("bounds",)),
    ],
)
def test_bad_settings(
    cell: sb.CellParameters, measurement: sb.Measurement, kwargs: dict, words: tuple[str, ...],
) -> None:
    for build in (lambda: sb.estimate(cell, measurement, **kwargs),
                  lambda: sb.IntervalObserver(cell, **kwargs)):
        with pytest.raises(sb.SocboundsError) as err:
            build()
        message = _message(err)
        for word in words:
            assert word in message, message


def test_bad_cell_and_measurement_types(cell: sb.CellParameters, measurement) -> None:
    with pytest.raises(sb.SocboundsError) as err:
        sb.estimate("perez2015", measurement)
    assert "cell" in _message(err)
    with pytest.raises(sb.SocboundsError) as err:
        sb.estimate(cell, measurement.to_frame())
    assert "measurement" in _message(err)


@pytest.mark.parametrize(
    ("current", "voltage", "word"),
    [(float("nan"), 3.3, "nan"), (1.0, float("inf"), "inf"), (float("-inf"), 3.3, "inf")],
)
def test_update_rejects_non_finite_samples(
    cell: sb.CellParameters, current: float, voltage: float, word: str,
) -> None:
    obs = sb.IntervalObserver(cell)
    with pytest.raises(sb.SocboundsError) as err:
        obs.update(current, voltage)
    message = _message(err)
    assert "finite" in message and word in message
    obs.update(0.0, 3.3)
    with pytest.raises(sb.SocboundsError):
        obs.update(current, voltage, 1.0)
    # the failed update changed nothing
    assert obs.samples == 1 and obs.time == 0.0


@pytest.mark.parametrize("dt", [0.0, -1.0, None, float("nan"), float("inf")])
def test_update_rejects_bad_dt_after_first_sample(cell: sb.CellParameters, dt) -> None:
    obs = sb.IntervalObserver(cell)
    obs.update(0.0, 3.3, dt)  # ignored on the first sample
    state = obs.state.copy()
    with pytest.raises(sb.SocboundsError) as err:
        obs.update(0.0, 3.3, dt)
    assert "dt" in _message(err)
    np.testing.assert_array_equal(obs.state, state)


@pytest.mark.parametrize(
    ("time", "voltage", "words"),
    [
        ([0.0, 1.0, 2.0], [3.3, np.nan, 3.3], ("voltage", "finite", "1")),
        ([0.0, 1.0, 1.0], [3.3, 3.3, 3.3], ("time", "increasing", "2")),
        ([0.0, 2.0, 1.0], [3.3, 3.3, 3.3], ("time", "increasing", "2")),
        ([0.0, 1.0], [3.3, 3.3, 3.3], ("voltage", "samples")),
    ],
)
def test_bad_measurement(time, voltage, words) -> None:
    with pytest.raises(sb.SocboundsError) as err:
        sb.Measurement(time, np.zeros(len(time)), voltage)
    assert isinstance(err.value, sb.InputError)
    message = _message(err)
    for word in words:
        assert word in message, message


@pytest.mark.slow
def test_streaming_many_cells_at_once_equals_one_by_one(cell: sb.CellParameters) -> None:
    """A fleet of cells in one observer gives each cell's own estimate."""
    pulse = sb.Profile.pulse(duration=600.0)
    runs = [sb.simulate(cell, pulse, soc0=s0).measure(noise_std=2e-3, seed=k)
            for k, s0 in enumerate((0.45, 0.55, 0.6))]
    fleet = sb.IntervalObserver(cell, soc0=0.3, mode="hull")
    singles = [sb.IntervalObserver(cell, soc0=0.3, mode="hull") for _ in runs]
    for k in range(len(runs[0])):
        dt = None if k == 0 else 1.0
        together = fleet.update(np.array([r.current[k] for r in runs]),
                                np.array([r.voltage[k] for r in runs]), dt)
        for j, (obs, run) in enumerate(zip(singles, runs, strict=True)):
            alone = obs.update(run.current[k], run.voltage[k], dt)
            for name in ("soc", "soc_lower", "soc_upper", "voltage_upper", "cell_soc"):
                assert getattr(together, name)[j] == pytest.approx(
                    getattr(alone, name), rel=1e-12, abs=1e-14)
            assert together.sensitivity["gamma"][j] == pytest.approx(
                alone.sensitivity["gamma"], rel=1e-12, abs=1e-14)
            assert int(together.flags[j]) == int(alone.flags)
    with pytest.raises(sb.ParameterError, match="3 cell"):
        fleet.update(np.ones(2), np.full(2, 3.3), 1.0)
