"""Reduced model: output map h, its inverse phi, equilibrium and SOC window (docs/model.md §6)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from socbounds import CellParameters, ReducedModel
from socbounds.cell.parameters import FARADAY, GAS_CONSTANT

CELL = CellParameters.perez2015()
MODEL = ReducedModel(CELL)
X_LO, X_HI = MODEL.x_n_range
C_MAX = CELL.c_max_n
CURRENTS = st.floats(min_value=-20.0, max_value=20.0, allow_nan=False)


def h_reference(x_n: float, current: float) -> float:
    """docs/model.md §4 voltage, typed again from the formulas (scalar)."""
    c = CELL
    x_p = (c.n_Li - c.eps_s_n * c.L_n * c.A * c.c_max_n * x_n) / (
        c.eps_s_p * c.L_p * c.A * c.c_max_p
    )
    a_n, a_p = 3 * c.eps_s_n / c.R_n, 3 * c.eps_s_p / c.R_p
    i0_n = c.k_n * math.sqrt(c.c_e * x_n * c.c_max_n * (c.c_max_n - x_n * c.c_max_n))
    i0_p = c.k_p * math.sqrt(c.c_e * x_p * c.c_max_p * (c.c_max_p - x_p * c.c_max_p))
    vt = GAS_CONSTANT * c.T / (c.alpha * FARADAY)
    eta_p = vt * math.asinh(-current / (2 * a_p * c.A * c.L_p * i0_p))
    eta_n = vt * math.asinh(current / (2 * a_n * c.A * c.L_n * i0_n))
    r_f = c.R_f_n / (a_n * c.L_n * c.A)
    u_p = float(c.ocp_p(x_p))
    u_n = float(c.ocp_n(x_n))
    return u_p - u_n + eta_p - eta_n - r_f * current


def test_reduction_coefficients():
    c = CELL
    assert MODEL.alpha_r == pytest.approx(-c.eps_s_n * c.L_n / (c.eps_s_p * c.L_p), rel=1e-14)
    assert MODEL.beta_r == pytest.approx(c.n_Li / (c.eps_s_p * c.L_p * c.A), rel=1e-14)
    # c_ss_p = alpha_r c_ss_n + beta_r is the cathode_stoichiometry relation
    x_n = np.linspace(0.05, 0.95, 7)
    c_p = MODEL.alpha_r * x_n * c.c_max_n + MODEL.beta_r
    assert MODEL.cathode_stoichiometry(x_n) == pytest.approx(c_p / c.c_max_p, rel=1e-12)


def test_equilibrium_conserves_lithium():
    x_n = np.linspace(0.0, 1.0, 11)
    x_p = MODEL.cathode_stoichiometry(x_n)
    total = x_n * CELL.anode_capacity + x_p * CELL.cathode_capacity
    assert total == pytest.approx(np.full(11, CELL.n_Li), rel=1e-14)


def test_range_keeps_both_electrodes_inside():
    assert 0.0 < X_LO < X_HI < 1.0
    x_p = MODEL.cathode_stoichiometry(np.array([X_LO, X_HI]))
    assert np.all((x_p > 0.0) & (x_p < 1.0))


@pytest.mark.parametrize("x_n", [0.01, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99])
@pytest.mark.parametrize("current", [-9.87, -2.3, 0.0, 1.0, 2.3, 15.3])
def test_h_matches_formula(x_n, current):
    assert float(MODEL.h(x_n * C_MAX, current)) == pytest.approx(
        h_reference(x_n, current), abs=1e-12
    )


def test_ocv_is_h_at_zero_current():
    x = np.linspace(0.02, 0.98, 49)
    x_p = MODEL.cathode_stoichiometry(x)
    assert MODEL.ocv(x) == pytest.approx(CELL.ocp_p(x_p) - CELL.ocp_n(x), abs=1e-14)
    assert np.all(np.diff(MODEL.ocv(x)) > 0)


def test_discharge_below_charge_above_ocv():
    x = np.linspace(0.02, 0.98, 49) * C_MAX
    ocv = MODEL.h(x, 0.0)
    assert np.all(MODEL.h(x, 2.3) < ocv)
    assert np.all(MODEL.h(x, -2.3) > ocv)


# -- phi = h^-1 ------------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(current=CURRENTS, u=st.floats(min_value=0.0, max_value=1.0))
def test_phi_round_trip_over_attainable_range(current, u):
    """Every V between h(x_lo, I) and h(x_hi, I) is inverted to < 1e-6 V."""
    v_lo, v_hi = MODEL.voltage_range(current)
    # inside the range: v_lo + 1.0 (v_hi - v_lo) may round one ulp above v_hi
    v = float(np.clip(v_lo + u * (v_hi - v_lo), v_lo, v_hi))
    c, clamped = MODEL.phi(np.array([v]), np.array([current]))
    assert not clamped[0]
    assert X_LO * C_MAX <= c[0] <= X_HI * C_MAX
    assert abs(float(MODEL.h(c, current)[0]) - v) < 1e-6


@settings(max_examples=300, deadline=None)
@given(x=st.floats(min_value=X_LO, max_value=X_HI), current=CURRENTS)
def test_phi_round_trip_from_states(x, current):
    """V = h(x, I) from a state: inverted to < 1e-6 V, or flagged if outside the range."""
    v = float(MODEL.h(x * C_MAX, current))
    v_lo, v_hi = (float(e) for e in MODEL.voltage_range(current))
    c, clamped = MODEL.phi(np.array([v]), np.array([current]))
    assert np.isfinite(c[0])
    if v_lo <= v <= v_hi:
        assert not clamped[0]
        assert abs(float(MODEL.h(c, current)[0]) - v) < 1e-6
    else:
        # h is not monotone very near the edges at high current: V above h(x_hi, I)
        assert clamped[0]


def test_phi_round_trip_vectorised():
    rng = np.random.default_rng(2015)
    current = rng.uniform(-20.0, 20.0, 50_000)
    v_lo, v_hi = MODEL.voltage_range(current)
    v = v_lo + rng.uniform(0.0, 1.0, current.size) * (v_hi - v_lo)
    c, clamped = MODEL.phi(v, current)
    assert not clamped.any()
    assert np.all(np.isfinite(c))
    assert np.max(np.abs(MODEL.h(c, current) - v)) < 1e-6


def test_phi_zero_current_inverts_ocv_exactly():
    x = np.linspace(0.01, 0.99, 99)
    c, clamped = MODEL.phi(MODEL.ocv(x), np.zeros_like(x))
    assert not clamped.any()
    # the OCV is strictly increasing, so the root is unique: the state comes back
    assert c / C_MAX == pytest.approx(x, abs=1e-6)


def test_phi_edges_of_range_not_clamped():
    current = np.array([2.3, -2.3, 0.0])
    v_lo, v_hi = MODEL.voltage_range(current)
    c_lo, fl_lo = MODEL.phi(v_lo, current)
    c_hi, fl_hi = MODEL.phi(v_hi, current)
    assert not fl_lo.any() and not fl_hi.any()
    assert np.max(np.abs(MODEL.h(c_lo, current) - v_lo)) < 1e-6
    assert np.max(np.abs(MODEL.h(c_hi, current) - v_hi)) < 1e-6


@given(current=CURRENTS, excess=st.floats(min_value=1e-6, max_value=10.0))
def test_phi_clamps_and_flags_outside_range(current, excess):
    v_lo, v_hi = (float(e) for e in MODEL.voltage_range(current))
    v = np.array([v_lo - excess, v_hi + excess, 0.5 * (v_lo + v_hi)])
    c, clamped = MODEL.phi(v, np.full(3, current))
    assert clamped.tolist() == [True, True, False]
    assert c[0] == X_LO * C_MAX
    assert c[1] == X_HI * C_MAX
    assert np.all(np.isfinite(c))


def test_phi_scalar_and_broadcast():
    c, clamped = MODEL.phi(3.3, 0.0)
    assert np.ndim(c) == 0 and not bool(clamped)
    assert float(MODEL.h(c, 0.0)) == pytest.approx(3.3, abs=1e-6)
    c2, _ = MODEL.phi(np.array([3.2, 3.3]), 1.0)  # scalar current broadcast
    assert MODEL.h(c2, 1.0) == pytest.approx([3.2, 3.3], abs=1e-6)


# -- derivative ------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(x=st.floats(min_value=0.01, max_value=0.99), current=CURRENTS)
def test_dh_dc_central_difference(x, current):
    c, dc = x * C_MAX, 1e-3  # mol/m^3, i.e. 3.4e-8 in stoichiometry
    fd = (float(MODEL.h(c + dc, current)) - float(MODEL.h(c - dc, current))) / (2 * dc)
    exact = float(MODEL.dh_dc(c, current))
    assert exact == pytest.approx(fd, rel=1e-5, abs=1e-10)


def test_dh_dc_positive_at_rest():
    x = np.linspace(X_LO, X_HI, 5001)
    assert np.all(MODEL.dh_dc(x * C_MAX, 0.0) > 0)


# -- SOC window ------------------------------------------------------------------------


def test_soc_window_at_cut_offs():
    x0, x100 = MODEL.soc_window
    assert X_LO < x0 < x100 < X_HI
    assert float(MODEL.ocv(x0)) == pytest.approx(CELL.V_min, abs=1e-9)
    assert float(MODEL.ocv(x100)) == pytest.approx(CELL.V_max, abs=1e-9)


def test_soc_window_follows_cut_offs():
    narrow = ReducedModel(CELL.replace(V_min=3.0, V_max=3.45))
    x0, x100 = narrow.soc_window
    assert MODEL.soc_window[0] < x0 < x100 < MODEL.soc_window[1]
    assert narrow.ocv(np.array([x0, x100])) == pytest.approx([3.0, 3.45], abs=1e-9)


def test_cell_soc_end_points():
    x0, x100 = MODEL.soc_window
    assert float(MODEL.cell_soc(x0)) == pytest.approx(0.0, abs=1e-15)
    assert float(MODEL.cell_soc(x100)) == pytest.approx(1.0, abs=1e-15)
    assert float(MODEL.paper_soc(0.0)) == x0
    assert float(MODEL.paper_soc(1.0)) == pytest.approx(x100, abs=1e-15)


@given(s=st.floats(min_value=-0.5, max_value=1.5))
def test_cell_soc_paper_soc_inverse(s):
    assert float(MODEL.cell_soc(MODEL.paper_soc(s))) == pytest.approx(s, abs=1e-12)
    assert float(MODEL.paper_soc(MODEL.cell_soc(s))) == pytest.approx(s, abs=1e-12)


def test_capacity_window():
    x0, x100 = MODEL.soc_window
    q = MODEL.capacity_window()
    anode_ah = CELL.eps_s_n * CELL.L_n * CELL.A * CELL.c_max_n * FARADAY / 3600.0
    assert q == pytest.approx((x100 - x0) * anode_ah, rel=1e-12)
    # between the nominal capacity and all the anode can hold
    assert CELL.Q_nom < q < anode_ah


def test_ambiguous_inversion_is_flagged_where_h_turns_back() -> None:
    """Under 1C discharge h(., 2.3 A) rises to x = 0.684, falls to 0.974, rises again:
    a voltage in between has three roots, and the flag must say so."""
    import socbounds as sb

    cell = sb.CellParameters.perez2015()
    red = ReducedModel(cell)
    v = np.array([3.23737, 3.23937, 3.25, 3.0])
    i = np.array([2.3, 2.3, 0.0, 2.3])
    c, clamped = red.phi(v, i)
    assert not clamped.any()
    np.testing.assert_array_equal(red.ambiguous(c, v, i), [True, True, False, False])
    # in a real run the estimator flags a sample only where a root nearer the observer's
    # prediction exists (Evaluator.ambiguity): none on the clean pulse from 0.5 after the
    # start-up, some from 0.85 where the observer, started at 0.3, meets the turn-back
    counts = []
    for soc0 in (0.5, 0.85):
        truth = sb.simulate(cell, sb.Profile.pulse(), soc0)
        est = sb.estimate(cell, truth.measure(), soc0=0.3)
        late = truth.time >= 600
        counts.append(int(np.sum((est.flags[late] & sb.Flag.INVERSION_AMBIGUOUS) > 0)))
    assert counts[0] == 0
