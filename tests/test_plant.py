"""The full SPM plant (docs/model.md §5) and its exact LTI integrator (lti.py)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from conftest import shared_data_path
from socbounds import (
    CellParameters,
    InputError,
    OutOfRangeError,
    ParameterError,
    Profile,
    ReducedModel,
    SocboundsError,
    simulate,
)
from socbounds.cell.parameters import FARADAY, GAS_CONSTANT
from socbounds.lti import DiscretisedLTI

CELL = CellParameters.perez2015()
MODEL = ReducedModel(CELL)
AH_PER_STOICHIOMETRY = CELL.anode_capacity * FARADAY / 3600.0  # anode Ah per unit x_n


@pytest.fixture(scope="module")
def pulse() -> Profile:
    return Profile.pulse()


@pytest.fixture(scope="module")
def pulse20(pulse):
    return simulate(CELL, pulse, 0.6, n_radial=20)


@pytest.fixture(scope="module")
def pulse80(pulse):
    return simulate(CELL, pulse, 0.6, n_radial=80)


def max_relative_drift(lithium: np.ndarray) -> float:
    return float(np.max(np.abs(lithium / lithium[0] - 1.0)))


def ocv_at_surface(result) -> np.ndarray:
    return CELL.ocp_p(result.x_surf_p) - CELL.ocp_n(result.x_surf_n)


def coulomb_count(result, x0: float) -> np.ndarray:
    """Bulk anode stoichiometry from the held current alone."""
    charge = np.concatenate([[0.0], np.cumsum(result.current[1:] * np.diff(result.time))])
    return x0 - charge / (FARADAY * CELL.anode_capacity)


# -- lithium inventory -------------------------------------------------------------------


@pytest.mark.parametrize("fixture", ["pulse20", "pulse80"])
def test_lithium_conserved_over_pulse(request, fixture):
    result = request.getfixturevalue(fixture)
    assert result.lithium[0] == pytest.approx(CELL.n_Li, rel=1e-13)
    assert max_relative_drift(result.lithium) < 1e-10


def test_lithium_conserved_over_uddsx2():
    path = shared_data_path("paper-currents", "UDDSx2.csv")
    profile = Profile.from_csv(path, time_column="t_s", current_column="I_A_positive_discharge")
    result = simulate(CELL, profile, 0.6)
    assert len(result) == 3482
    assert max_relative_drift(result.lithium) < 1e-10
    # 1.339 Ah net discharge out of an anode of ~2.70 Ah per unit stoichiometry
    assert result.soc[-1] == pytest.approx(0.6 - 1.33948 / AH_PER_STOICHIOMETRY, abs=1e-4)
    assert result.soc == pytest.approx(coulomb_count(result, 0.6), abs=1e-12)
    assert np.all(np.isfinite(result.voltage))


def test_bulk_soc_is_coulomb_counting(pulse20, pulse80):
    # the finite volumes are conservative: the paper SOC does not depend on the grid
    assert pulse20.soc == pytest.approx(coulomb_count(pulse20, 0.6), abs=1e-12)
    assert pulse80.soc == pytest.approx(pulse20.soc, abs=1e-12)
    cathode = (CELL.n_Li - pulse20.soc * CELL.anode_capacity) / CELL.cathode_capacity
    assert pulse20.x_bulk_p == pytest.approx(cathode, abs=1e-12)


# -- spatial convergence -----------------------------------------------------------------


def test_spatial_convergence_20_vs_80_shells(pulse20, pulse80):
    assert np.max(np.abs(pulse20.voltage - pulse80.voltage)) < 1e-4  # 0.1 mV
    assert np.max(np.abs(pulse20.x_surf_n - pulse80.x_surf_n)) < 1e-4


# -- voltage -----------------------------------------------------------------------------


def test_rest_voltage_is_ocv_at_surface():
    profile = Profile.constant(0.0, 300.0, dt=10.0)
    for soc0 in (0.1, 0.6, 0.95):
        result = simulate(CELL, profile, soc0)
        assert result.x_surf_n == pytest.approx(np.full(len(result), soc0), abs=1e-11)
        assert result.x_bulk_n == pytest.approx(np.full(len(result), soc0), abs=1e-11)
        assert result.voltage == pytest.approx(ocv_at_surface(result), abs=1e-12)
        assert result.voltage == pytest.approx(
            np.full(len(result), float(MODEL.ocv(soc0))),
            abs=1e-10,  # round-off
        )


def test_discharge_below_charge_above_ocv(pulse20):
    r = pulse20
    gap = r.voltage - ocv_at_surface(r)
    assert np.all(gap[r.current > 0] < 0)
    assert np.all(gap[r.current < 0] > 0)
    # at zero current the overpotentials vanish whatever the concentration profile
    assert np.max(np.abs(gap[r.current == 0])) < 1e-12
    assert np.count_nonzero(r.current > 0) > 500 and np.count_nonzero(r.current < 0) > 500


def test_overpotentials_match_formula(pulse20):
    """V - OCV(surface) = eta_p - eta_n - R_f I with docs/model.md §4 typed again here."""
    c, r = CELL, pulse20
    a_n, a_p = 3 * c.eps_s_n / c.R_n, 3 * c.eps_s_p / c.R_p
    i0_n = c.k_n * np.sqrt(c.c_e * r.x_surf_n * c.c_max_n * (c.c_max_n - r.x_surf_n * c.c_max_n))
    i0_p = c.k_p * np.sqrt(c.c_e * r.x_surf_p * c.c_max_p * (c.c_max_p - r.x_surf_p * c.c_max_p))
    vt = GAS_CONSTANT * c.T / (c.alpha * FARADAY)
    eta_p = vt * np.arcsinh(-r.current / (2 * a_p * c.A * c.L_p * i0_p))
    eta_n = vt * np.arcsinh(r.current / (2 * a_n * c.A * c.L_n * i0_n))
    r_f = c.R_f_n / (a_n * c.L_n * c.A)
    expected = ocv_at_surface(r) + eta_p - eta_n - r_f * r.current
    assert r.voltage == pytest.approx(expected, abs=1e-12)


def test_relaxes_to_equilibrium_ocv():
    # 10 min at 1C, then 20 min rest (>> tau_n / 20 ~ 37 s, the slowest mode)
    time = np.arange(0.0, 1801.0)
    current = np.where(time <= 600.0, 2.3, 0.0)
    current[0] = 0.0
    result = simulate(CELL, Profile(time, current), 0.8)
    x_end = 0.8 - 600 * 2.3 / (FARADAY * CELL.anode_capacity)
    assert result.soc[-1] == pytest.approx(x_end, abs=1e-12)
    assert result.x_surf_n[-1] == pytest.approx(x_end, abs=1e-7)
    assert result.voltage[-1] == pytest.approx(float(MODEL.ocv(x_end)), abs=1e-6)
    # during discharge the anode surface is emptied first
    assert result.x_surf_n[600] < result.x_bulk_n[600] - 0.005


def test_surface_lag_at_steady_discharge():
    """Constant flux into a sphere: c_bar - c_surf -> I rho / 5 (mol/m^3)."""
    result = simulate(CELL, Profile.constant(2.3, 1200.0), 0.8)
    lag = result.x_bulk_n[-1] - result.x_surf_n[-1]
    assert lag == pytest.approx(2.3 * CELL.rho / (5 * CELL.c_max_n), rel=1e-4)


# -- capacity ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def full_1c_discharge():
    # start at 100 % cell SOC (OCV = 3.6 V = V_max exactly, a rest state on the cut-off)
    profile = Profile.constant(2.3, 6000.0)
    return simulate(CELL, profile, cell_soc0=1.0, stop_at_cutoff=True)


def delivered_ah(result) -> float:
    return float(np.sum(result.current[1:] * np.diff(result.time)) / 3600.0)


def test_1c_discharge_stops_at_lower_cut_off(full_1c_discharge):
    r = full_1c_discharge
    assert r.stop_reason is not None and r.stop_reason.startswith("lower voltage cut-off")
    assert r.voltage[-1] < CELL.V_min <= r.voltage[:-1].min()
    k = int(re.search(r"at sample (\d+)", r.stop_reason).group(1))
    assert k == len(r) - 1
    assert r.soc[0] == pytest.approx(MODEL.soc_window[1], abs=1e-12)


@pytest.mark.xfail(
    strict=True,
    reason=(
        "physics, not a bug: at 1C the anode surface runs I rho/(5 c_max_n) = 0.01175 in "
        "stoichiometry (1.22 % of the window) below the bulk, so the 2.0 V cut-off comes "
        "early; measured 2.5747 Ah vs 2.6083 Ah window (-1.29 %). See the two tests below."
    ),
)
def test_1c_discharge_delivers_window_capacity_within_1_percent(full_1c_discharge):
    window = MODEL.capacity_window()
    assert delivered_ah(full_1c_discharge) == pytest.approx(window, rel=0.01)


def test_1c_discharge_shortfall_is_the_surface_lag(full_1c_discharge):
    r, window = full_1c_discharge, MODEL.capacity_window()
    q = delivered_ah(r)
    assert 0.985 * window < q < window
    # the bulk stoichiometry change is exactly the charge delivered
    assert (r.soc[0] - r.soc[-1]) * AH_PER_STOICHIOMETRY == pytest.approx(q, rel=1e-10)
    # what is left in the anode at cut-off is the steady surface lag
    lag = r.x_bulk_n[-1] - r.x_surf_n[-1]
    assert lag == pytest.approx(2.3 * CELL.rho / (5 * CELL.c_max_n), rel=1e-4)
    # delivered + the lithium held back by the lag = the window, to 0.2 %
    assert q + lag * AH_PER_STOICHIOMETRY == pytest.approx(window, rel=2e-3)


def test_c10_discharge_delivers_window_capacity():
    profile = Profile.constant(0.23, 12 * 3600.0, dt=10.0)
    r = simulate(CELL, profile, cell_soc0=1.0, stop_at_cutoff=True)
    assert r.stop_reason.startswith("lower voltage cut-off")
    assert delivered_ah(r) == pytest.approx(MODEL.capacity_window(), rel=0.005)


# -- initial state -----------------------------------------------------------------------


@pytest.mark.slow
@settings(max_examples=15, deadline=None)
@given(x=st.floats(min_value=0.05, max_value=0.98))
def test_initial_state_three_ways_agree(x):
    profile = Profile.pulse(duration=240.0)
    by_soc = simulate(CELL, profile, x)
    by_cell_soc = simulate(CELL, profile, cell_soc0=float(MODEL.cell_soc(x)))
    by_voltage = simulate(CELL, profile, rest_voltage=float(MODEL.ocv(x)))
    assert by_cell_soc.soc[0] == pytest.approx(x, abs=1e-12)
    # phi inverts to 1e-9 V: on the flat plateau that is ~1e-7 in stoichiometry
    assert float(MODEL.ocv(by_voltage.soc[0])) == pytest.approx(float(MODEL.ocv(x)), abs=1e-9)
    assert by_voltage.soc[0] == pytest.approx(x, abs=1e-6)
    assert by_cell_soc.voltage == pytest.approx(by_soc.voltage, abs=1e-8)
    # the rest-voltage start differs from x by the inversion's dx; a uniform shift of
    # the particle is an equilibrium of the diffusion, so every surface stoichiometry
    # is shifted by the same dx and the voltages differ by (dh/dx) dx, to first order
    dx = abs(float(by_voltage.soc[0]) - x)
    slope = np.abs(MODEL.dh_dc(by_soc.x_surf_n * CELL.c_max_n, by_soc.current)) * CELL.c_max_n
    tolerance = 2.0 * slope * dx + 1e-9  # 1e-9 V: what phi guarantees at the start
    assert np.all(np.abs(by_voltage.voltage - by_soc.voltage) <= tolerance)
    assert by_soc.cell_soc == pytest.approx(MODEL.cell_soc(by_soc.soc), abs=1e-15)


def test_initial_state_defaults_and_end_points():
    profile = Profile.constant(0.0, 10.0)
    assert simulate(CELL, profile).soc[0] == 0.6
    top = simulate(CELL, profile, cell_soc0=1.0)
    assert top.soc[0] == pytest.approx(MODEL.soc_window[1], abs=1e-15)
    assert top.voltage[0] == pytest.approx(CELL.V_max, abs=1e-9)
    assert simulate(CELL, profile, rest_voltage=3.6).soc[0] == pytest.approx(top.soc[0], abs=1e-9)
    bottom = simulate(CELL, profile, cell_soc0=0.0)
    assert bottom.voltage[0] == pytest.approx(CELL.V_min, abs=1e-9)
    assert bottom.cell_soc[0] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"soc0": 1.5}, r"soc0 must lie in \[0, 1\].*1\.5"),
        ({"soc0": -0.1}, r"soc0 must lie in \[0, 1\]"),
        ({"cell_soc0": 60.0}, r"cell_soc0 must lie in \[0, 1\] \(a fraction, not percent\)"),
        ({"soc0": float("nan")}, r"soc0 must be finite, got nan"),
        ({"soc0": float("inf")}, r"soc0 must be finite"),
        ({"rest_voltage": float("nan")}, r"rest_voltage must be finite"),
        ({"soc0": "0.5"}, r"soc0 must be a number, got '0.5'"),
        ({"soc0": 0.5, "cell_soc0": 0.5}, r"give one initial state, not soc0 and cell_soc0"),
        ({"cell_soc0": 0.5, "rest_voltage": 3.3}, r"not cell_soc0 and rest_voltage"),
        ({"rest_voltage": 5.0}, r"rest_voltage 5\.0 V is outside the open-circuit range"),
        ({"rest_voltage": 0.1}, r"outside the open-circuit range"),
    ],
)
def test_bad_initial_state(kwargs, pattern):
    with pytest.raises(InputError, match=pattern):
        simulate(CELL, Profile.constant(1.0, 10.0), **kwargs)


@pytest.mark.parametrize("soc0", [0.0, 1.0])
def test_initial_stoichiometry_outside_open_interval(soc0):
    # 1.0 empties the cathode below zero (n_Li < anode capacity); 0.0 has no lithium
    with pytest.raises(OutOfRangeError, match=r"initial (negative|positive) electrode"):
        simulate(CELL, Profile.constant(1.0, 10.0), soc0)


def test_bad_n_radial():
    with pytest.raises(ParameterError, match="n_radial"):
        simulate(CELL, Profile.constant(1.0, 10.0), n_radial=3)
    with pytest.raises(ParameterError, match="n_radial"):
        simulate(CELL, Profile.constant(1.0, 10.0), n_radial=10.5)


# -- sample times ------------------------------------------------------------------------


def split_intervals(profile: Profile, rng: np.random.Generator) -> tuple[Profile, np.ndarray]:
    """Jittered sampling: every interval cut at 0-2 random points (0.1 s grid).

    The current held over (t_{k-1}, t_k] is held over each piece of it. Returns the
    new profile and the indices of the original samples in it.
    """
    times, currents, keep = [profile.time[0]], [profile.current[0]], [0]
    for k in range(1, len(profile)):
        a, b = profile.time[k - 1], profile.time[k]
        n_cuts = int(rng.integers(0, 3))
        cuts = np.unique(np.round(rng.uniform(a, b, n_cuts), 1))
        cuts = cuts[(cuts > a + 0.05) & (cuts < b - 0.05)]
        times.extend(cuts)
        currents.extend([profile.current[k]] * cuts.size)
        times.append(b)
        currents.append(profile.current[k])
        keep.append(len(times) - 1)
    return Profile(np.array(times), np.array(currents), "jittered"), np.array(keep)


def test_non_uniform_sampling_matches_uniform(pulse):
    base = Profile(pulse.time[:601], pulse.current[:601], "base")
    jittered, keep = split_intervals(base, np.random.default_rng(7))
    assert len(jittered) > len(base) + 300
    dt = np.diff(jittered.time)
    assert dt.min() < 0.5 and np.unique(np.round(dt, 3)).size >= 8
    uniform = simulate(CELL, base, 0.6)
    fine = simulate(CELL, jittered, 0.6)
    assert fine.time[keep] == pytest.approx(uniform.time, abs=0)
    assert fine.voltage[keep] == pytest.approx(uniform.voltage, abs=1e-9)
    assert fine.soc[keep] == pytest.approx(uniform.soc, abs=1e-12)
    assert fine.x_surf_n[keep] == pytest.approx(uniform.x_surf_n, abs=1e-10)
    assert max_relative_drift(fine.lithium) < 1e-10


def test_coarse_sampling_of_constant_current():
    # 1C for 600 s sampled every 1 s or every 10 s: same state at the common times
    fine = simulate(CELL, Profile.constant(2.3, 600.0, dt=1.0), 0.7)
    coarse = simulate(CELL, Profile.constant(2.3, 600.0, dt=10.0), 0.7)
    assert coarse.voltage[1:] == pytest.approx(fine.voltage[10::10], abs=1e-9)
    assert coarse.soc == pytest.approx(fine.soc[::10], abs=1e-12)


# -- output ------------------------------------------------------------------------------


def test_to_frame(pulse20):
    frame = pulse20.to_frame()
    for column in (
        "Time [s]",
        "Current [A]",
        "Voltage [V]",
        "Negative particle surface stoichiometry",
        "Positive particle surface stoichiometry",
        "Average negative particle stoichiometry",
        "Average positive particle stoichiometry",
        "Paper SOC",
        "Cell SOC",
        "Total lithium in particles [mol]",
    ):
        assert column in frame.columns
    assert len(frame) == len(pulse20) == 1801
    assert not frame.isna().any().any()
    assert frame["Voltage [V]"].to_numpy() == pytest.approx(pulse20.voltage)
    assert frame["Paper SOC"].to_numpy() == pytest.approx(pulse20.soc)
    assert frame["Cell SOC"].to_numpy() == pytest.approx(MODEL.cell_soc(pulse20.soc))


def test_keep_states(pulse):
    result = simulate(CELL, pulse, 0.6, n_radial=12, keep_states=True)
    assert result.states.shape == (1801, 24)
    assert simulate(CELL, pulse, 0.6, n_radial=12).states is None
    n = 12
    volume = np.diff(np.linspace(0.0, 1.0, n + 1) ** 3)
    assert result.states[:, :n] @ volume / CELL.c_max_n == pytest.approx(result.soc, abs=1e-12)


# -- leaving the range -------------------------------------------------------------------

OVERDRIVE = [
    # (initial paper SOC, current [A], cut-off that would otherwise stop the run first)
    (0.05, 23.0, {"V_min": 1e-3}),
    (0.99, -23.0, {"V_max": 10.0}),
]


@pytest.mark.parametrize(("soc0", "current", "cut_offs"), OVERDRIVE)
def test_out_of_range_raises_naming_sample(soc0, current, cut_offs):
    cell = CELL.replace(**cut_offs)
    with pytest.raises(OutOfRangeError, match=r"stoichiometry out of \(0, 1\) at sample \d+ "):
        simulate(cell, Profile.constant(current, 600.0), soc0)


@pytest.mark.parametrize(("soc0", "current", "cut_offs"), OVERDRIVE)
def test_out_of_range_stops_cleanly(soc0, current, cut_offs):
    cell, profile = CELL.replace(**cut_offs), Profile.constant(current, 600.0)
    with pytest.raises(OutOfRangeError) as info:
        simulate(cell, profile, soc0)
    k = int(re.search(r"at sample (\d+)", str(info.value)).group(1))
    result = simulate(cell, profile, soc0, stop_at_cutoff=True)
    assert result.stop_reason is not None
    assert f"at sample {k} " in result.stop_reason
    assert len(result) == k  # everything before the offending sample
    frame = result.to_frame()
    assert not frame.isna().any().any()
    for x in (result.x_surf_n, result.x_surf_p):
        assert np.all((x > 0) & (x < 1))


def test_error_is_a_socbounds_error():
    assert issubclass(OutOfRangeError, SocboundsError)


@pytest.mark.parametrize(("soc0", "current", "edge"), [(0.3, 4.6, "lower"), (0.9, -2.3, "upper")])
def test_voltage_cut_off_stop(soc0, current, edge):
    result = simulate(CELL, Profile.constant(current, 3600.0), soc0, stop_at_cutoff=True)
    k = len(result) - 1
    assert result.stop_reason.startswith(f"{edge} voltage cut-off reached at sample {k}")
    inside = (result.voltage[:-1] >= CELL.V_min) & (result.voltage[:-1] <= CELL.V_max)
    assert np.all(inside)
    if edge == "lower":
        assert result.voltage[-1] < CELL.V_min
    else:
        assert result.voltage[-1] > CELL.V_max
    assert not result.to_frame().isna().any().any()


def test_within_range_no_stop(pulse20):
    assert pulse20.stop_reason is None
    again = simulate(CELL, Profile.pulse(), 0.6, stop_at_cutoff=True)
    assert again.stop_reason is None and len(again) == 1801


# -- DiscretisedLTI ----------------------------------------------------------------------


def scalar_exact(a: float, b: float, x0: float, u: np.ndarray, dts: np.ndarray) -> np.ndarray:
    x = [x0]
    for uk, dt in zip(u, dts, strict=True):
        gain = dt if a == 0 else (math.exp(a * dt) - 1.0) / a
        x.append(math.exp(a * dt) * x[-1] + gain * b * uk)
    return np.array(x)


@pytest.mark.parametrize("a", [-0.3, 0.0, 0.2, -50.0])
def test_lti_scalar_ode_exact(a):
    rng = np.random.default_rng(1)
    dts = rng.choice([0.25, 0.5, 1.0, 2.0, 0.123456], size=40)
    u = rng.normal(size=40)
    system = DiscretisedLTI(np.array([[a]]), np.array([[2.0]]))
    out = system.propagate(np.array([1.5]), u[:, None], dts)
    assert out.shape == (41, 1)
    assert out[:, 0] == pytest.approx(scalar_exact(a, 2.0, 1.5, u, dts), rel=1e-12, abs=1e-14)


def test_lti_matches_matrix_exponential():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 4)) - 3 * np.eye(4)
    B = rng.normal(size=(4, 2))
    ad, bd = DiscretisedLTI(A, B)(0.7)
    assert ad == pytest.approx(expm(A * 0.7), abs=1e-13)
    # Bd = A^-1 (Ad - I) B
    assert bd == pytest.approx(np.linalg.solve(A, (expm(A * 0.7) - np.eye(4)) @ B), abs=1e-12)


def stiff_chain(n: int = 6, k: float = 1e4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A conservative diffusion chain (columns sum to zero) with a boundary input."""
    A = np.zeros((n, n))
    for i in range(n - 1):
        A[i, i] -= k
        A[i, i + 1] += k
        A[i + 1, i + 1] -= k
        A[i + 1, i] += k
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    return A, B, np.ones((1, n))


def test_lti_preserves_invariant():
    A, B, W = stiff_chain()
    system = DiscretisedLTI(A, B, invariants=W)
    for dt in (1.0, 0.37, 1e-3):
        ad, bd = system(dt)
        assert np.max(np.abs(W @ ad - W)) < 1e-15
        assert (W @ bd)[0, 0] == pytest.approx(dt, rel=1e-15)
    rng = np.random.default_rng(5)
    dts = rng.choice([1.0, 0.5, 2.0], size=2000)
    u = rng.normal(size=2000)
    x0 = rng.uniform(1.0, 2.0, size=6)
    out = system.propagate(x0, u[:, None], dts)
    expected = x0.sum() + np.concatenate([[0.0], np.cumsum(u * dts)])
    assert np.max(np.abs(out.sum(axis=1) - expected)) < 1e-12 * np.abs(expected).max()


@given(
    dts=st.lists(st.sampled_from([0.1, 0.25, 1.0, 1.5, 3.0]), min_size=1, max_size=30),
    seed=st.integers(0, 2**32 - 1),
)
@settings(max_examples=20, deadline=None)
def test_lti_propagate_matches_step_by_step(dts, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 3)) - 2 * np.eye(3)
    B = rng.normal(size=(3, 2))
    system = DiscretisedLTI(A, B)
    u = rng.normal(size=(len(dts), 2))
    x = rng.normal(size=3)
    out = system.propagate(x, u, np.array(dts))
    for k, dt in enumerate(dts):
        ad, bd = system(dt)
        x = ad @ x + bd @ u[k]
        assert out[k + 1] == pytest.approx(x, rel=1e-12, abs=1e-12)


def test_lti_many_cells_at_once():
    A, B, W = stiff_chain(4, 3.0)
    system = DiscretisedLTI(A, B, invariants=W)
    rng = np.random.default_rng(9)
    x0 = rng.normal(size=(4, 3))
    u = rng.normal(size=(50, 1, 3))
    for dts in (np.full(50, 1.0), rng.choice([0.5, 1.0], size=50)):
        together = system.propagate(x0, u, dts)
        assert together.shape == (51, 4, 3)
        for j in range(3):
            alone = system.propagate(x0[:, j], u[:, :, j], dts)
            assert together[:, :, j] == pytest.approx(alone, rel=1e-13, abs=1e-13)


def test_lti_no_intervals():
    system = DiscretisedLTI(np.array([[-1.0]]), np.array([[1.0]]))
    out = system.propagate(np.array([2.0]), np.zeros((0, 1)), np.zeros(0))
    assert out.tolist() == [[2.0]]
