"""The certified mode: its uncertainty model, its bound, streaming, flags, rest bias."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

import socbounds as sb
from socbounds.drivecycles.catalogue import drive_cycle
from socbounds.estimation.certified import CertifiedEngine, SurfacePreimage
from socbounds.estimation.flags import WARNINGS, warning_fraction
from socbounds.estimation.observer import ObserverModel
from socbounds.estimation.streaming import IntervalObserver
from socbounds.estimation.uncertainty import UncertaintyModel

CELL = sb.CellParameters.perez2015()


# -- item 5: no rest bias, charge conserved ----------------------------------------------

@pytest.mark.parametrize("n", [4, 7, 30, 64, 101])
def test_uniform_particle_reads_its_own_soc_for_any_n(n: int) -> None:
    model = ObserverModel(CELL, -5.0, n)
    for x in (0.05, 0.3, 0.6, 0.97):
        assert model.soc_weights @ model.initial_profile(x) == pytest.approx(x, abs=1e-12)


def test_estimate_at_rest_started_at_the_truth_has_no_bias() -> None:
    """No current, no noise, observer started at the plant's SOC: it stays there."""
    x = 0.6
    truth = sb.simulate(CELL, sb.Profile.constant(0.0, 600.0), soc0=x)
    est = sb.estimate(CELL, truth.measure(noise_std=0.0), soc0=x)
    np.testing.assert_allclose(est.soc, x, atol=1e-9)


@pytest.mark.parametrize("n", [5, 30])
def test_discrete_observer_conserves_charge_exactly(n: int) -> None:
    """Without output injection the discretised anode counts the charge exactly."""
    model = ObserverModel(CELL, -5.0, n)
    _, A1, _, B1 = model.operators()
    k, h = model.time_scale, 1.0 / n
    _, p10 = sb.estimation.observer.backstepping_gains(-5.0, model.r)
    # the plant's own anode: diffusion with the flux boundary, no injection
    A = A1.copy()
    A[-1, -1] += k * 2.0 * h * p10 / h**2
    B = B1[:, :1]
    w = model.soc_weights
    assert np.abs(w @ A1[:, :-1]).max() < 1e-9 * np.abs(A1).max() * w.max()
    rng = np.random.default_rng(0)
    x = model.initial_profile(0.5)
    charge = 0.0
    for dt, current in zip(rng.uniform(0.5, 5.0, 40), rng.normal(0.0, 5.0, 40), strict=True):
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n], aug[:n, n:] = A * dt, B * dt
        e = expm(aug)
        x = e[:n, :n] @ x + e[:n, n] * current
        charge += current * dt
    capacity = CELL.anode_capacity * sb.cell.parameters.FARADAY
    assert w @ x == pytest.approx(0.5 - charge / capacity, abs=1e-12)


# -- the uncertainty model and the API edge ----------------------------------------------

def _meas(n: int = 5) -> sb.Measurement:
    t = np.arange(n, dtype=float)
    return sb.Measurement(t, np.ones(n), np.full(n, 3.3))


@pytest.mark.parametrize("kwargs", [
    {"voltage_offset": 2e-3}, {"current_averaged": True}, {"noise_std": 1e-3},
    {"uncertainty": UncertaintyModel()},
])
def test_certified_settings_are_errors_in_other_modes(kwargs) -> None:
    for mode in ("paper", "hull"):
        with pytest.raises(sb.ParameterError, match="only to mode='certified'"):
            sb.estimate(CELL, _meas(), mode=mode, **kwargs)
        with pytest.raises(sb.ParameterError, match="only to mode"):
            IntervalObserver(CELL, mode=mode, **kwargs)


@pytest.mark.parametrize("field, value", [
    ("voltage_offset", -1e-3), ("voltage_gain", 0.7), ("current_offset", float("nan")),
    ("noise_std", "2 mV"), ("confidence", 1.0), ("model_error_time", 0.0),
    ("current_averaged", 1), ("eps_levels", 2), ("calibrated_range", (0.6, 0.4)),
    ("calibrated_range", (-0.1, 1.0)), ("calibrated_range", (0.2,)),
])
def test_uncertainty_model_rejects_bad_values(field, value) -> None:
    with pytest.raises(sb.ParameterError, match=field):
        UncertaintyModel(**{field: value})


def test_keywords_build_the_uncertainty_model_and_bounds_are_given_once() -> None:
    est = sb.estimate(CELL, _meas(), mode="certified", voltage_offset=1e-3,
                      current_averaged=True, noise_std=0.0)
    assert est.uncertainty == UncertaintyModel(voltage_offset=1e-3, current_averaged=True,
                                               noise_std=0.0)
    box = sb.Bounds([0.95, 0.95, 0.95, 0.0], [1.05, 1.05, 1.05, 3.3])
    assert sb.estimate(CELL, _meas(), mode="certified", bounds=box).uncertainty.bounds is box
    with pytest.raises(sb.ParameterError, match="differ"):
        sb.estimate(CELL, _meas(), mode="certified", bounds=box, uncertainty=UncertaintyModel())


# -- the bound's ingredients ----------------------------------------------------------

def test_preimage_contains_every_consistent_surface_concentration() -> None:
    """Brute force on a fine grid: every x whose voltage range meets the band is inside."""
    pre = SurfacePreimage(CELL)
    rng = np.random.default_rng(1)
    fine = np.linspace(pre.x[0], pre.x[-1], 40001)[None, :]
    for _ in range(40):
        i = rng.uniform(-10, 15)
        bands = tuple(np.array([v]) for v in (
            i - abs(i) * 0.1 - 0.05, i + abs(i) * 0.1 + 0.05, *sorted(rng.uniform(-0.05, 0.02, 2))))
        v0, half = rng.uniform(3.15, 3.42), rng.uniform(0.2e-3, 8e-3)
        vmin, vmax = pre.curves(*bands, x=fine)
        truth = fine[0][(vmax[0] >= v0 - half) & (vmin[0] <= v0 + half)]
        vmin, vmax = pre.curves(*bands)
        lo, hi = pre.edges(vmin, vmax, np.array([[v0 - half]]), np.array([[v0 + half]]),
                           np.array([[0, pre.x.size - 2]]))
        lo, hi = pre.refine(bands, np.array([v0 - half]), np.array([v0 + half]), lo[:, 0],
                            hi[:, 0])
        # within 3 % of the range's ends, or with the bulk within 1 % of full, the map
        # has features narrower than the grid (a known limit, docs/certified-bounds.md):
        # checked away from them
        top = pre.reduced.x_n_range[1] - 0.01
        every = truth
        truth = truth[(truth > 0.03) & (truth < 0.97) & (truth - bands[2][0] < top)]
        if truth.size:
            assert lo[0] <= truth.min() and hi[0] >= truth.max()
            truth = every
            # and not much more: within a cell's sixteenth of the brute-force edges
            step = 2 * (pre.x[1] - pre.x[0]) / 16
            assert truth.min() - lo[0] < step + 1e-6 or lo[0] < 0.03
            assert hi[0] - truth.max() < step + 1e-6 or hi[0] > 0.97


def test_tied_cell_map_follows_the_plant() -> None:
    """One normalised diffusion time (a fitted cell): the map places the cathode by the
    anode's surface and reads the plant's voltage; by the bulk it would not."""
    cell = CELL.replace(D_p=CELL.R_p**2 / CELL.tau_n)
    assert cell.tau_p == pytest.approx(cell.tau_n, rel=1e-12)
    t = np.arange(0.0, 1200.0, 5.0)
    current = np.where(t > 0, 1.0 * cell.Q_nom, 0.0)
    run = sb.simulate(cell, sb.Profile(t, current), soc0=0.75)
    gap = run.x_surf_n - run.x_bulk_n
    pre = SurfacePreimage(cell)
    assert pre.tied
    vmin, vmax = pre.curves(run.current, run.current, gap, gap, x=run.x_surf_n[:, None])
    assert np.max(np.abs(vmin[:, 0] - run.voltage)) < 1e-6
    assert np.max(np.abs(vmax[:, 0] - run.voltage)) < 1e-6
    # the bulk placement (a cell with a fast cathode) misses the cathode's diffusion
    # polarisation: small on this flat LFP cathode, tens of mV on a sloped NCA one
    pre.tied = False
    vmin, _ = pre.curves(run.current, run.current, gap, gap, x=run.x_surf_n[:, None])
    assert np.max(np.abs(vmin[:, 0] - run.voltage)) > 1e-4


def test_observer_modes_are_real_and_the_bank_bounds_every_input_in_the_band() -> None:
    """Random inputs inside the current and surface bands stay inside the bank's bound."""
    model = ObserverModel(CELL, -5.0, 30)
    unc = UncertaintyModel(bounds=sb.Bounds([1, 1, 1, 1], [1, 1, 1, 1]), noise_std=0.0)
    engine = CertifiedEngine(model, np.ones(4), unc, 0.3)
    rng = np.random.default_rng(2)
    T = 300
    dts = np.concatenate([[np.nan], rng.uniform(0.5, 3.0, T - 1)])
    i_lo = rng.normal(0, 3, T)
    i_hi = i_lo + rng.uniform(0, 1, T)
    y_lo = rng.uniform(0.2, 0.7, T) * CELL.c_max_n
    y_hi = y_lo + rng.uniform(0, 0.1, T) * CELL.c_max_n
    zeros = np.zeros(T)
    no = np.zeros(T, dtype=bool)  # no voltage at a cut-off
    terms = engine._propagate(engine.initial_state(), dts, i_lo, i_hi, y_lo, y_hi, zeros,
                              zeros, zeros, zeros, zeros, np.zeros(T, dtype=np.int64),
                              (no, no))
    A, B = model.observer_system(1.0)
    n = model.n_radial
    for _ in range(20):
        u_i = i_lo + rng.uniform(0, 1, T) * (i_hi - i_lo)
        u_y = y_lo + rng.choice([0.0, 1.0], T) * (y_hi - y_lo)
        x = model.initial_profile(0.3)
        soc = [model.soc_weights @ x]
        for k in range(1, T):
            aug = np.zeros((n + 2, n + 2))
            aug[:n, :n], aug[:n, n:] = A * dts[k], B * dts[k]
            e = expm(aug)
            x = e[:n, :n] @ x + e[:n, n:] @ np.array([u_i[k], u_y[k]])
            soc.append(model.soc_weights @ x)
        assert np.all(np.array(soc) >= terms.soc_lower - 1e-9)
        assert np.all(np.array(soc) <= terms.soc_upper + 1e-9)


@pytest.mark.parametrize("eps", [0.9, 1.1])
def test_the_bank_at_an_eps_level_bounds_the_anode_that_diffuses_eps_times_as_fast(eps) -> None:
    """At level ``eps`` the truth is an SPM anode whose diffusivity is ``eps`` times the
    cell's, its flux set by its current: not the paper's observer at ``eps``, whose flux
    is ``eps`` times the current's (a held-out review: a fitted cell at the box's corner,
    eps 1.087 and q 0.973, was outside its interval on 840 of 2288 samples, unflagged)."""
    model = ObserverModel(CELL, -5.0, 30)
    unc = UncertaintyModel(bounds=sb.Bounds([eps, 1, 1, 1], [eps, 1, 1, 1]), noise_std=0.0)
    engine = CertifiedEngine(model, np.ones(4), unc, 0.3)
    anode = ObserverModel(CELL.replace(D_n=CELL.D_n * eps), -5.0, 30, injection=False)
    A, B = anode.observer_system(1.0)
    n, T, dt = model.n_radial, 600, 1.0
    rng = np.random.default_rng(5)
    current = np.repeat(rng.uniform(-2.0, 3.0, T // 60), 60) * CELL.Q_nom
    aug = np.zeros((n + 2, n + 2))
    aug[:n, :n], aug[:n, n:] = A * dt, B * dt
    step = expm(aug)
    x = model.initial_profile(0.3)
    soc, surface = [model.soc_weights @ x], [x[-1]]
    for k in range(1, T):
        x = step[:n, :n] @ x + step[:n, n:] @ np.array([current[k], 0.0])
        soc.append(model.soc_weights @ x)
        surface.append(x[-1])
    surface = np.array(surface)
    before = np.r_[surface[0], surface[:-1]]  # the surface moves monotonically in a step
    pad = 1e-6 * CELL.c_max_n
    y_lo, y_hi = np.minimum(before, surface) - pad, np.maximum(before, surface) + pad
    dts = np.r_[np.nan, np.full(T - 1, dt)]
    zeros = np.zeros(T)
    no = np.zeros(T, dtype=bool)  # no voltage at a cut-off
    terms = engine._propagate(engine.initial_state(), dts, current, current, y_lo, y_hi,
                              zeros, zeros, zeros, zeros, zeros, np.zeros(T, dtype=np.int64),
                              (no, no))
    assert np.all(np.array(soc) >= terms.soc_lower - 1e-9)
    assert np.all(np.array(soc) <= terms.soc_upper + 1e-9)


# -- item 3: streaming equals batch --------------------------------------------------------

@pytest.mark.parametrize("jitter", [False, True])
def test_streaming_certified_equals_batch(jitter: bool) -> None:
    profile = sb.Profile.pulse(CELL.Q_nom, duration=420.0)
    truth = sb.simulate(CELL, profile, soc0=0.55)
    meas = truth.measure(noise_std=2e-3, seed=4)
    if jitter:
        rng = np.random.default_rng(5)
        # a few distinct intervals (the batch coarsens beyond 128 distinct ones)
        steps = rng.choice([0.5, 1.0, 2.0], len(meas) - 1)
        time = np.concatenate([[0.0], np.cumsum(steps)])
        meas = sb.Measurement(time, meas.current, meas.voltage)
    kw = {"mode": "certified", "voltage_offset": 2e-3, "voltage_gain": 5e-4,
          "current_offset": 0.02}
    est = sb.estimate(CELL, meas, **kw)
    obs = IntervalObserver(CELL, **kw)
    got = []
    for k in range(len(meas)):
        dt = None if k == 0 else meas.time[k] - meas.time[k - 1]
        got.append(obs.update(meas.current[k], meas.voltage[k], dt))
    for name in ("soc", "soc_lower", "soc_upper", "x_surf_lower", "x_surf_upper",
                 "cell_soc_lower", "cell_soc_upper"):
        np.testing.assert_allclose([getattr(s, name) for s in got], getattr(est, name),
                                   rtol=0, atol=1e-9, err_msg=name)
    for name in ("voltage_lower", "voltage_upper"):  # h is steep near empty: relative
        np.testing.assert_allclose([getattr(s, name) for s in got], getattr(est, name),
                                   rtol=1e-9, atol=0, err_msg=name)
    np.testing.assert_array_equal([int(s.flags) for s in got], est.flags)
    with pytest.raises(sb.ParameterError, match="one cell"):
        IntervalObserver(CELL, mode="certified").update(np.ones(2), np.full(2, 3.3))


# -- item 2 and 6: honest where unobservable, flags that mean something ------------------

def test_plateau_rest_with_voltage_offset_is_wide_flagged_and_contains_the_truth() -> None:
    """The issue's case: a rest on the upper plateau read through a +2.5 mV offset."""
    truth = sb.simulate(CELL, sb.Profile.constant(0.0, 1800.0), soc0=0.82)
    meas = truth.measure(noise_std=2e-3, seed=6)
    meas = sb.Measurement(meas.time, meas.current, meas.voltage + 2.5e-3)
    est = sb.estimate(CELL, meas, mode="certified", voltage_offset=2.5e-3)
    after = meas.time >= 600
    assert np.all((truth.soc >= est.soc_lower) & (truth.soc <= est.soc_upper))
    assert np.all(est.flags[after] & sb.Flag.WEAKLY_OBSERVABLE)
    assert (est.soc_upper - est.soc_lower)[after].min() > 0.1


@pytest.mark.slow
def test_clean_record_has_few_warning_flags() -> None:
    """UDDS x2 from SOC 0.6, 2 mV noise, nominal cell: <= 2 % warned after 10 min."""
    profile = drive_cycle("UDDS", repeats=2, net_fraction=0.4, capacity_Ah=CELL.Q_nom)
    truth = sb.simulate(CELL, profile, soc0=0.6)
    meas = truth.measure(noise_std=2e-3, seed=0)
    after = meas.time >= 600
    for mode in ("paper", "hull", "certified"):
        est = sb.estimate(CELL, meas, mode=mode)
        fraction = warning_fraction(est.flags[after])
        print(f"\n{mode}: {100 * fraction:.2f} % of the samples after 10 min warned")
        assert fraction <= 0.02
        inside = (truth.soc >= est.soc_lower) & (truth.soc <= est.soc_upper)
        if mode == "certified":
            assert inside.all()
    assert not WARNINGS & sb.Flag.BOUNDS_CLIPPED


def test_startup_clipping_is_informational() -> None:
    truth = sb.simulate(CELL, sb.Profile.pulse(CELL.Q_nom, duration=120.0), soc0=0.6)
    est = sb.estimate(CELL, truth.measure(noise_std=2e-3, seed=0), mode="certified")
    assert est.flags[0] & sb.Flag.BOUNDS_CLIPPED  # the initial interval is [0, 0.99]
    assert warning_fraction(est.flags) < 1.0


# -- the calibrated range: no promise where the model error was not measured ------------

@pytest.mark.slow
def test_an_interval_outside_the_calibrated_range_is_widened_and_flagged() -> None:
    """Below ``calibrated_range[0]`` the interval reaches the bottom of the stoichiometry
    range and at least up to the calibrated edge; elsewhere nothing changes."""
    profile = drive_cycle("UDDS", repeats=2, net_fraction=0.4, capacity_Ah=CELL.Q_nom)
    truth = sb.simulate(CELL, profile, soc0=0.75)
    meas = truth.measure(noise_std=2e-3, seed=3)
    plain = sb.estimate(CELL, meas, mode="certified", soc0=0.6)
    edge = float(np.quantile(plain.soc_lower, 0.3))  # the lower bound crosses it
    cut = sb.estimate(CELL, meas, mode="certified", soc0=0.6,
                      uncertainty=UncertaintyModel(calibrated_range=(edge, 1.0)))
    flagged = (cut.flags & int(sb.Flag.UNCALIBRATED)) != 0
    assert flagged.any() and not flagged.all()
    assert sb.Flag.UNCALIBRATED & WARNINGS
    lo_range = sb.ReducedModel(CELL).x_n_range[0]
    assert np.all(cut.soc_lower[flagged] <= max(lo_range, 0.0) + 1e-12)
    assert np.all(cut.soc_upper[flagged] >= min(edge, 1.0) - 1e-12)
    # where the interval stays inside, it is the same interval
    inside = ~flagged
    np.testing.assert_array_equal(cut.soc_lower[inside], plain.soc_lower[inside])
    np.testing.assert_array_equal(cut.soc_upper[inside], plain.soc_upper[inside])
    # the interval is widened where it reaches below the edge: it covers the truth there
    truth_soc = np.interp(cut.time, truth.time, truth.soc)
    assert np.all((truth_soc[flagged] >= cut.soc_lower[flagged])
                  & (truth_soc[flagged] <= cut.soc_upper[flagged]))
    # batch = streaming with the range
    obs = IntervalObserver(CELL, mode="certified", soc0=0.6,
                           uncertainty=UncertaintyModel(calibrated_range=(edge, 1.0)))
    stream = obs.run(meas)
    np.testing.assert_allclose(stream.soc_lower, cut.soc_lower, rtol=0, atol=1e-9)
    np.testing.assert_allclose(stream.soc_upper, cut.soc_upper, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(stream.flags, cut.flags)


def test_a_voltage_at_a_cut_off_counts_as_leaving_the_calibrated_range() -> None:
    """A held-out review: a fitted cell's 1C discharge reached its cut-off with the
    interval still inside the calibrated range and the cell below it, flags 0 (the model
    over-polarises there). At a cut-off voltage the interval now reaches the bottom and is
    flagged, where a range was calibrated; with the default range (everywhere) nothing
    changes."""
    time = np.arange(0.0, 4000.0)
    truth = sb.simulate(CELL, sb.Profile(time, np.full(time.size, CELL.Q_nom)), soc0=0.3,
                        stop_at_cutoff=True)
    meas = truth.measure(noise_std=2e-3, seed=1)
    at_cutoff = meas.voltage <= CELL.V_min
    assert at_cutoff.any()
    unc = UncertaintyModel(calibrated_range=(0.02, 1.0))
    cut = sb.estimate(CELL, meas, mode="certified", soc0=0.3, uncertainty=unc)
    flagged = (cut.flags & int(sb.Flag.UNCALIBRATED)) != 0
    assert flagged[at_cutoff].all()
    lo_range = sb.ReducedModel(CELL).x_n_range[0]
    assert np.all(cut.soc_lower[at_cutoff] <= max(lo_range, 0.0) + 1e-12)
    plain = sb.estimate(CELL, meas, mode="certified", soc0=0.3)
    assert not ((plain.flags & int(sb.Flag.UNCALIBRATED)) != 0).any()
    stream = IntervalObserver(CELL, mode="certified", soc0=0.3, uncertainty=unc).run(meas)
    np.testing.assert_array_equal(stream.flags, cut.flags)


# -- a sample that contradicts the set: neither it nor the set is assumed right ----------

def _constant_discharge(samples: int):
    t = np.arange(0.0, float(samples))
    i = np.where(t < 600, 0.0, CELL.Q_nom)
    return sb.simulate(CELL, sb.Profile(t, i), soc0=0.9)


@pytest.mark.slow
@pytest.mark.parametrize(("offset", "length"), [(0.1, 14), (-1.3, 14), (0.1, 100), (-0.1, 100)])
def test_wrong_but_plausible_voltage_keeps_the_truth_inside(offset: float, length: int) -> None:
    """A voltage sensor reading 0.1 V high (or 1.3 V low: a nearly empty cell's voltage)
    for 14 or 100 samples under 1 C, each reading within the cell's range: the set
    followed it and then the readings after it (all plausible on this flat curve) kept
    it on the wrong branch, the interval above the truth for 1500 samples, unflagged."""
    truth = _constant_discharge(2400)
    meas = truth.measure(noise_std=2e-3, seed=1)
    voltage = meas.voltage.copy()
    voltage[900:900 + length] += offset
    est = sb.estimate(CELL, sb.Measurement(meas.time, meas.current, voltage),
                      mode="certified", soc0=0.9)
    inside = (truth.cell_soc >= est.cell_soc_lower - 1e-12) \
        & (truth.cell_soc <= est.cell_soc_upper + 1e-12)
    assert inside.all(), np.nonzero(~inside)[0][:5]
    assert np.all(est.flags[900:900 + length] & sb.Flag.INCONSISTENT)
    clean = sb.estimate(CELL, meas, mode="certified", soc0=0.9)
    assert not np.any(clean.flags & sb.Flag.INCONSISTENT)


@pytest.mark.slow
def test_a_doubt_is_carried_by_streaming_and_checkpoints() -> None:
    truth = _constant_discharge(760)
    meas = truth.measure(noise_std=2e-3, seed=1)
    voltage = meas.voltage.copy()
    voltage[700:720] += 0.1
    est = sb.estimate(CELL, sb.Measurement(meas.time, meas.current, voltage),
                      mode="certified", soc0=0.9)
    assert np.all(est.flags[700:720] & sb.Flag.INCONSISTENT)
    obs = IntervalObserver(CELL, mode="certified", soc0=0.9)
    got = []
    for k in range(len(meas)):
        if k == 710:  # in the middle of the doubt
            assert obs.state_dict()["state"]["certified"]["doubt"] is not None
            obs = IntervalObserver.from_state_dict(obs.state_dict(), CELL)
        dt = None if k == 0 else meas.time[k] - meas.time[k - 1]
        got.append(obs.update(meas.current[k], voltage[k], dt))
    np.testing.assert_array_equal([int(s.flags) for s in got], est.flags)
    np.testing.assert_allclose([s.cell_soc_lower for s in got], est.cell_soc_lower,
                               rtol=0, atol=1e-9)


def test_the_noise_spread_is_taken_at_the_reading_where_v_hat_is_far() -> None:
    """At start-up the nominal observer's voltage v_hat may lie many noise deviations from
    the reading; where every quadrature node around v_hat then gives the kept window's
    edge (no spread at all), the nodes around the reading measure the noise instead. A
    cell with a fast anode (NCA_Kim2011) at rest from cell SOC 0.65, the plant at the
    parameter box's edge (gamma 0.9): the spread over the first two minutes' far samples
    is that of the steady state (it was 1e-10 of it, and 3-6 % of the samples missed)."""
    pytest.importorskip("pybamm")
    cell = sb.CellParameters.from_pybamm("NCA_Kim2011")
    from socbounds.cell.reduced import ReducedModel

    reduced = ReducedModel(cell)
    truth = sb.simulate(cell, sb.Profile.constant(0.0, 600.0), cell_soc0=0.65)
    c = truth.x_surf_n * cell.c_max_n
    edge = [x * cell.c_max_n for x in reduced.x_n_range]
    voltage = truth.voltage + reduced.h(np.clip(c / 0.9, *edge), truth.current) \
        - reduced.h(c, truth.current)
    voltage = voltage + np.random.default_rng(0).normal(0.0, 2e-3, voltage.shape)
    est = sb.estimate(cell, sb.Measurement(truth.time, truth.current, voltage),
                      mode="certified")
    far = (np.abs(est.measured_voltage - est.voltage) > 5 * 2e-3) & (truth.time < 120)
    width = est.certified.noise_width
    assert far.sum() > 30
    assert np.median(width[far]) > 0.5 * np.median(width[truth.time >= 120])


@pytest.mark.parametrize("seed", [1, 2])
def test_heavy_noise_is_taken_where_the_true_voltage_may_be(seed: int) -> None:
    """30 mV of Gaussian noise, declared, on the pulse cycle from near full: the noise's
    bias and spread were evaluated at the observer's own voltage estimate only, which a
    wrong start and heavy noise put far from the cell's; the interval then missed the
    truth (3 samples by 0.004 with seed 1, unflagged; 26 with seed 2). They are taken at
    their worst over the voltages the truth may have."""
    cell = sb.CellParameters.perez2015()
    truth = sb.simulate(cell, sb.Profile.pulse(duration=900.0), 0.95)
    noise = np.random.default_rng(seed).normal(0.0, 0.03, truth.time.size)
    meas = sb.Measurement(truth.time, truth.current, truth.voltage + noise)
    est = sb.estimate(cell, meas, mode="certified", noise_std=0.03)
    outside = (truth.cell_soc < est.cell_soc_lower - 1e-12) | (
        truth.cell_soc > est.cell_soc_upper + 1e-12)
    assert not outside.any(), np.flatnonzero(outside)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="known limit (docs/certified-bounds.md §6): near "
                   "full under load the kept set can lose the cell's branch and follow the "
                   "kinetic branch at the top of the range, unflagged")
def test_a_start_near_full_under_load_keeps_the_cell() -> None:
    """A 1C discharge from paper SOC 0.9895, the cell's surface 1.1 times the model's
    (``gamma`` at its box's edge; the voltage built as the coverage study builds it):
    at the very top of the range the voltage map under load has a kinetic branch that
    every lower voltage meets. The kept set loses the cell's own branch near the start
    and follows that one: the truth lies outside from the ninth minute to the end
    (1870 of 2401 samples, by up to 0.39), unflagged (an independent review)."""
    from socbounds.cell.reduced import reduced_model

    cell = sb.CellParameters.perez2015()
    red, gamma = reduced_model(cell), 1.1
    profile = sb.Profile.constant(cell.Q_nom, 2400.0)
    truth = sb.simulate(cell, profile, soc0=0.9895, stop_at_cutoff=True)
    c, edge = truth.x_surf_n * cell.c_max_n, [x * cell.c_max_n for x in red.x_n_range]
    voltage = truth.voltage + red.h(np.clip(c / gamma, *edge), truth.current) \
        - red.h(np.clip(c, *edge), truth.current)
    meas = sb.Measurement(truth.time, profile.current[: truth.time.size], voltage)
    est = sb.estimate(cell, meas, soc0=0.3, mode="certified", noise_std=2e-3)
    miss = np.maximum(est.soc_lower - truth.soc, truth.soc - est.soc_upper)
    assert (miss <= 0).all()


@pytest.mark.parametrize("setting", [{"noise_std": 10.0}, {"noise_std": 1e300},
                                     {"noise_bound": 2.0}])
def test_a_noise_wider_than_the_voltage_window_is_an_error(setting) -> None:
    """Declared noise that spans the cell's whole voltage window (a unit slip) left the
    interval where the bands' clamped edges put it, narrower than the start's."""
    cell = sb.CellParameters.perez2015()
    meas = sb.simulate(cell, sb.Profile.pulse(duration=60.0), 0.6).measure()
    with pytest.raises(sb.ParameterError, match="whole voltage window"):
        sb.estimate(cell, meas, mode="certified", **setting)
    with pytest.raises(sb.ParameterError, match="whole voltage window"):
        sb.IntervalObserver(cell, mode="certified", **setting)
