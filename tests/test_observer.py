"""Backstepping observer: gains, error spectrum, and sensitivities (docs/model.md §7-8).

The checks here are independent of the implementation where it matters: the target
spectrum comes from ``tan(mu) = -2 mu``, the gain from a power series, the plant of
the error-system test is discretised here, and the sensitivities are compared with
central finite differences of the observer run off-nominal.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

import socbounds as sb
from socbounds.cell.reduced import ReducedModel
from socbounds.estimation.observer import THETA_NAMES, backstepping_gains

LAMBDAS = (-5.0, -2.0, -10.0)
GRIDS = (10, 20, 40, 80)
N_MODES = 4

#: a box holding every theta these tests try (theta outside the box is refused)
WIDE = sb.Bounds({"eps": 1e-5, "q": 0.0, "gamma": 0.0, "delta": 0.0},
                 {"eps": 10.0, "q": 10.0, "gamma": 10.0, "delta": 10.0})


# -- fixtures -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def nominal(cell: sb.CellParameters, measurement: sb.Measurement) -> sb.Estimate:
    return sb.estimate(cell, measurement, soc0=0.3)


@pytest.fixture(scope="module")
def nominal_states(cell: sb.CellParameters, measurement: sb.Measurement) -> np.ndarray:
    """Stacked sensitivity states (samples, 4, N) at nominal theta."""
    model = sb.ObserverModel(cell)
    y, _ = ReducedModel(cell).phi(measurement.voltage, measurement.current)
    inputs = np.stack([measurement.current, y], axis=1)[1:]
    states = model.sensitivity_system(np.ones(4)).propagate(
        model.initial_sensitivities(0.3), inputs, np.diff(measurement.time)
    )
    return states.reshape(len(measurement), 4, model.n_radial)


def _chat(est: sb.Estimate) -> np.ndarray:
    """Normalised observer state ``chat = r c_s`` (samples, N), unclipped."""
    return est.concentration * (est.radius / est.radius[-1])


def _target_eigenvalues(lam: float, k: int) -> np.ndarray:
    """``lam - mu_j^2`` with ``tan(mu) = -2 mu`` (``w_r(1) = -w(1)/2``, ``w(0) = 0``)."""
    mus = [
        brentq(lambda m: math.sin(m) + 2.0 * m * math.cos(m),
               (j + 0.5) * math.pi + 1e-12, (j + 1.0) * math.pi - 1e-12)
        for j in range(k)
    ]
    return lam - np.array(mus) ** 2


def _series_p1(lam: float, r: np.ndarray, terms: int = 60) -> np.ndarray:
    """``p1`` from the power series of I1 and I2 in ``x = z^2/4 = lam (r^2 - 1)/4``.

    ``I1(z)/z = (1/2) sum x^k/(k!(k+1)!)``, ``I2(z)/z^2 = (1/4) sum x^k/(k!(k+2)!)``.
    """
    x = lam * (r**2 - 1.0) / 4.0
    s1 = sum(x**k / (math.factorial(k) * math.factorial(k + 1)) for k in range(terms))
    s2 = sum(x**k / (math.factorial(k) * math.factorial(k + 2)) for k in range(terms))
    return -(lam * r / 2.0) * (0.5 * s1 - 2.0 * lam * 0.25 * s2)


# -- gains --------------------------------------------------------------------------


def test_gain_limits_at_the_surface() -> None:
    p1, p10 = backstepping_gains(-5.0, np.array([1.0]))
    assert p1[0] == pytest.approx(4.375, rel=1e-14)
    assert p10 == pytest.approx(4.0, rel=1e-14)
    for lam in LAMBDAS:
        p1, p10 = backstepping_gains(lam, np.array([1.0]))
        assert p1[0] == pytest.approx(-lam / 4 + lam**2 / 8, rel=1e-14)
        assert p10 == pytest.approx((3 - lam) / 2, rel=1e-14)


@pytest.mark.parametrize("lam", LAMBDAS)
def test_gain_continuous_at_the_surface(lam: float) -> None:
    limit = -lam / 4 + lam**2 / 8
    r = 1.0 - np.array([1e-12, 1e-9, 1e-6, 1e-4])
    p1, _ = backstepping_gains(lam, r)
    assert np.all(np.isfinite(p1))
    # p1 is smooth in r: |p1(r) - p1(1)| = O(1 - r)
    assert np.all(np.abs(p1 - limit) <= 50.0 * (1.0 - r) * abs(limit) + 1e-12)


@pytest.mark.parametrize("lam", LAMBDAS)
def test_gain_matches_bessel_series(lam: float) -> None:
    r = np.linspace(0.0, 1.0, 101)
    p1, _ = backstepping_gains(lam, r)
    reference = _series_p1(lam, r)
    np.testing.assert_allclose(p1, reference, rtol=1e-12, atol=1e-13)
    assert p1[0] == 0.0  # the gain vanishes at the centre with the state c = r c_s


# -- spectrum of the error system ---------------------------------------------------


def _error_spectrum_errors(cell: sb.CellParameters, lam: float) -> list[np.ndarray]:
    target = _target_eigenvalues(lam, N_MODES)
    errors = []
    for n in GRIDS:
        model = sb.ObserverModel(cell, lam=lam, n_radial=n)
        a, _ = model.observer_system(1.0)
        ev = np.linalg.eigvals(a / model.time_scale)
        ev = ev[np.argsort(-ev.real)][:N_MODES]
        assert np.all(np.abs(ev.imag) <= 1e-8 * np.abs(ev.real)), ev
        errors.append(np.abs(ev.real - target))
    return errors


@pytest.mark.parametrize("lam", LAMBDAS)
def test_error_spectrum_converges_to_target(cell: sb.CellParameters, lam: float) -> None:
    errors = _error_spectrum_errors(cell, lam)
    target = _target_eigenvalues(lam, N_MODES)
    for n, err in zip(GRIDS, errors, strict=True):
        print(f"lam={lam:g} N={n:3d} |eig - target| =", np.array2string(err, precision=3))
    for coarse, fine in itertools.pairwise(errors):
        order = np.log2(coarse / fine)
        assert np.all(order > 1.8), order  # second-order central differences
    assert np.all(errors[-1] / np.abs(target) < 2e-3)
    # the observer is stable, and its slowest mode is the target's slowest mode
    assert np.all(np.sign(target) < 0)


def test_error_system_decays_at_target_rate(cell: sb.CellParameters) -> None:
    """Reduced plant discretised here, observer fed y = c(1) exactly: e ~ exp(k1 t)."""
    lam, n = -5.0, 30
    model = sb.ObserverModel(cell, lam=lam, n_radial=n)
    k, h, rho = model.time_scale, 1.0 / n, cell.rho
    # plant c_t = c_rr, c(0) = 0, c_r(1) - c(1) = -rho I (ghost node at r = 1 + h)
    lap = (np.diag(-2.0 * np.ones(n)) + np.diag(np.ones(n - 1), 1)
           + np.diag(np.ones(n - 1), -1))
    lap[-1, -2] = 2.0
    lap[-1, -1] = -2.0 + 2.0 * h
    a_plant = k * lap / h**2
    b_plant = np.zeros(n)
    # the same discretisation as the observer's: its current input carries the factor
    # that keeps the charge exact with the exact-uniform SOC weights
    b_plant[-1] = k * 2.0 * h * (-rho * model.current_scale) / h**2
    a_obs, b_obs = model.observer_system(1.0)
    # joint state (c, chat), input I; observer inputs (q I, gamma y) = (I, c_N)
    a = np.zeros((2 * n, 2 * n))
    a[:n, :n] = a_plant
    a[n:, n:] = a_obs
    a[n:, n - 1] = b_obs[:, 1]
    b = np.concatenate([b_plant, b_obs[:, 0]])
    aug = np.zeros((2 * n + 1, 2 * n + 1))
    aug[: 2 * n, : 2 * n] = a
    aug[: 2 * n, -1] = b
    e = expm(aug)
    ad, bd = e[: 2 * n, : 2 * n], e[: 2 * n, -1]
    profile = sb.Profile.pulse()
    x = np.concatenate([model.initial_profile(0.6), model.initial_profile(0.3)])
    err = [np.linalg.norm(x[:n] - x[n:])]
    for current in profile.current[1:]:
        x = ad @ x + bd * current
        err.append(np.linalg.norm(x[:n] - x[n:]))
    err = np.array(err)
    t = profile.time
    i0, i1 = np.searchsorted(t, 600.0), np.searchsorted(t, 1500.0)
    rate = -np.log(err[i1] / err[i0]) / (t[i1] - t[i0]) / k
    slowest = -_target_eigenvalues(lam, 1)[0]
    print(f"error decay rate {rate:.5f} (normalised), target {slowest:.5f}")
    assert rate == pytest.approx(slowest, rel=2e-3)
    assert err[-1] < 1e-6 * err[0]


# -- the observer itself against a direct run ---------------------------------------


def _direct_observer(
    cell: sb.CellParameters, measurement: sb.Measurement, theta: dict[str, float],
    soc0: float = 0.3,
) -> np.ndarray:
    """chat per sample from ``A(eps), B(eps)`` alone, ZOH of sample k over (t_{k-1}, t_k]."""
    th = {name: 1.0 for name in THETA_NAMES} | theta
    model = sb.ObserverModel(cell)
    a, b = model.observer_system(th["eps"])
    y, _ = ReducedModel(cell).phi(measurement.voltage, measurement.current)
    n = model.n_radial
    dts = np.diff(measurement.time)
    assert np.allclose(dts, dts[0])
    aug = np.zeros((n + 2, n + 2))
    aug[:n, :n] = a * dts[0]
    aug[:n, n:] = b * dts[0]
    e = expm(aug)
    ad, bd = e[:n, :n], e[:n, n:]
    x = th["delta"] * model.initial_profile(soc0)
    out = [x]
    for k in range(1, len(measurement)):
        x = ad @ x + bd @ np.array([th["q"] * measurement.current[k], th["gamma"] * y[k]])
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize(
    "theta", [{}, {"eps": 1.07, "q": 0.93, "gamma": 1.04, "delta": 2.1}]
)
def test_estimate_matches_direct_observer_run(
    cell: sb.CellParameters, measurement: sb.Measurement, theta: dict[str, float]
) -> None:
    est = sb.estimate(cell, measurement, soc0=0.3, theta=theta)
    direct = _direct_observer(cell, measurement, theta)
    scale = np.abs(direct).max()
    assert np.abs(_chat(est) - direct).max() <= 1e-10 * scale


def test_estimate_at_sample_k_uses_data_up_to_k_only(
    cell: sb.CellParameters, measurement: sb.Measurement
) -> None:
    base = sb.estimate(cell, measurement)
    k = 700
    v = measurement.voltage.copy()
    v[k] += 0.02
    est = sb.estimate(cell, sb.Measurement(measurement.time, measurement.current, v))
    assert np.array_equal(est.soc[:k], base.soc[:k])
    assert est.soc[k] != base.soc[k]  # sample k's voltage acts over (t_{k-1}, t_k]


# -- sensitivities against finite differences ---------------------------------------


def _relative(fd: np.ndarray, s: np.ndarray) -> float:
    return float(np.abs(fd - s).max() / np.abs(s).max())


@pytest.mark.parametrize(
    ("name", "step", "tol"),
    [("q", 0.5, 1e-6), ("gamma", 0.5, 1e-6), ("delta", 0.5, 1e-6),
     ("q", 0.1, 1e-6), ("gamma", 0.1, 1e-6), ("delta", 0.1, 1e-6),
     ("eps", 1e-3, 1e-4), ("eps", 1e-4, 1e-4)],
)
def test_sensitivities_match_central_differences(
    cell: sb.CellParameters,
    measurement: sb.Measurement,
    nominal: sb.Estimate,
    nominal_states: np.ndarray,
    name: str,
    step: float,
    tol: float,
) -> None:
    plus = sb.estimate(cell, measurement, soc0=0.3, theta={name: 1.0 + step}, bounds=WIDE)
    minus = sb.estimate(cell, measurement, soc0=0.3, theta={name: 1.0 - step}, bounds=WIDE)
    i = THETA_NAMES.index(name)
    # paper SOC (public output) and the whole concentration profile
    fd_soc = (plus.soc - minus.soc) / (2 * step)
    rel_soc = _relative(fd_soc, nominal.sensitivity[name])
    fd_profile = (_chat(plus) - _chat(minus)) / (2 * step)
    rel_profile = _relative(fd_profile, nominal_states[:, i])
    print(f"FD {name} h={step:g}: rel err SOC {rel_soc:.2e}, profile {rel_profile:.2e}")
    assert rel_soc <= tol
    assert rel_profile <= tol


def test_observer_is_affine_in_q_gamma_delta(
    cell: sb.CellParameters,
    measurement: sb.Measurement,
    nominal: sb.Estimate,
    nominal_states: np.ndarray,
) -> None:
    chat0 = _chat(nominal)
    cases = [{"q": 1.6}, {"gamma": 0.4}, {"delta": 3.3}, {"delta": 0.0},
             {"q": 0.7, "gamma": 1.3, "delta": 2.5}]
    for theta in cases:
        est = sb.estimate(cell, measurement, soc0=0.3, theta=theta, bounds=WIDE)
        expansion = chat0.copy()
        soc = nominal.soc.copy()
        for name, value in theta.items():
            i = THETA_NAMES.index(name)
            expansion += nominal_states[:, i] * (value - 1.0)
            soc += nominal.sensitivity[name] * (value - 1.0)
        rel = np.abs(_chat(est) - expansion).max() / np.abs(expansion).max()
        print(f"affinity {theta}: rel err {rel:.1e}")
        assert rel <= 1e-10
        inside = (soc > 0) & (soc < 1)  # the SOC output is clipped to [0, 1]
        assert inside.mean() > 0.9
        np.testing.assert_allclose(est.soc[inside], soc[inside], rtol=1e-10, atol=1e-12)


def test_eps_is_not_affine(
    cell: sb.CellParameters, measurement: sb.Measurement, nominal: sb.Estimate
) -> None:
    """The first-order expansion in eps has a genuine second-order remainder."""
    est = sb.estimate(cell, measurement, soc0=0.3, theta={"eps": 1.1})
    linear = nominal.soc + 0.1 * nominal.sensitivity["eps"]
    assert np.abs(est.soc - linear).max() > 1e-8


def test_sensitivity_initial_conditions(cell: sb.CellParameters, nominal: sb.Estimate) -> None:
    model = sb.ObserverModel(cell)
    assert nominal.sensitivity["delta"][0] == pytest.approx(nominal.soc[0], rel=1e-14)
    for name in ("eps", "q", "gamma"):
        assert nominal.sensitivity[name][0] == 0.0
    # the uniform initial profile has the requested SOC up to the trapezoid error h^2/2
    soc = model.soc_weights @ model.initial_profile(0.3)
    assert soc == pytest.approx(0.3, rel=1.0 / model.n_radial**2)


@pytest.mark.parametrize("bad", [0.0, 1.0, 3.0, float("nan"), float("-inf")])
def test_observer_model_rejects_bad_lambda(cell: sb.CellParameters, bad: float) -> None:
    with pytest.raises(sb.SocboundsError, match="lam"):
        sb.ObserverModel(cell, lam=bad)
