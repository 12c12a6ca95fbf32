"""The certified bank on shared rates: its fits' error bounds, the noise bound on a grid
of rates, and the bank against the mode-by-mode one it replaces (docs/certified-bounds.md §3-4)."""

from __future__ import annotations

import numpy as np
import pytest

import socbounds as sb
from socbounds.estimation.certified import CHANNELS, CertifiedEngine, _neg, _pos, _resolved
from socbounds.estimation.exponential_sums import (
    convex_split,
    fit_sum,
    geometric_rates,
    shared_rates,
)
from socbounds.estimation.observer import ObserverModel

CELL = sb.CellParameters.perez2015()


def _zoh(lam, dt):
    x = lam * dt
    return np.exp(x), np.where(x == 0.0, dt, np.expm1(x) / np.where(x == 0.0, 1.0, lam))


def _l1(lam, w, rates, rho):
    """``int |h - h_r|`` by a grid 50 times finer than the fit's, to far beyond its end."""
    everything = np.r_[lam, rates]
    tau = np.r_[0.0, np.geomspace(1e-6 / -everything.min(), 200.0 / -everything.max(), 100_000)]
    miss = np.abs(np.exp(np.outer(tau, lam)) @ w - np.exp(np.outer(tau, rates)) @ rho)
    return float(np.sum(0.5 * (miss[1:] + miss[:-1]) * np.diff(tau)))


@pytest.mark.parametrize("seed", range(6))
def test_a_fits_error_bound_holds_and_is_not_vacuous(seed):
    rng = np.random.default_rng(seed)
    lam = -np.sort(np.exp(rng.uniform(np.log(1e-3), np.log(50.0), int(rng.integers(3, 40)))))
    w = rng.uniform(0.0, 1.0, lam.size) * (1.0 if seed % 2 else -1.0)
    rates = shared_rates([lam], int(rng.integers(4, 20)), int(rng.integers(0, 3)))
    rho, error = fit_sum(lam, w, rates)
    assert np.all(rho * np.sign(w.sum()) >= 0.0)  # the weights' sign: the edges' order holds
    true = _l1(lam, w, rates, rho)
    assert true <= error
    assert error <= 3.0 * true + 1e-12 * np.sum(np.abs(w) / -lam)


def test_a_fit_without_weights_is_exact():
    rho, error = fit_sum(np.array([-1.0, -2.0]), np.zeros(2), np.array([-1.5]))
    assert error == 0.0 and not rho.any()


def _exact_variance(lam, w, dts, s):
    """``sum_j s_j^2 g_j^2`` by the full covariance of the modes (the exact recursion)."""
    cov = np.zeros((lam.size, lam.size))
    out = []
    for dt, sj in zip(dts, s, strict=True):
        a, beta = _zoh(lam, dt)
        cov = np.outer(a, a) * cov + sj**2 * np.outer(beta * w, beta * w)
        out.append(float(np.sum(cov)))
    return np.array(out)


def _grid_variance(lam, w, dts, s, rates):
    """``c^T F c``: the modes split onto a grid of rates, its exact covariance."""
    return _exact_variance(rates, convex_split(lam, w, rates), dts, s)


@pytest.mark.parametrize("seed", range(6))
def test_the_noise_bound_holds_at_any_intervals(seed):
    rng = np.random.default_rng(seed)
    lam = -np.exp(rng.uniform(np.log(1e-2), np.log(20.0), int(rng.integers(2, 25))))
    w = rng.uniform(0.0, 1.0, lam.size) * (1.0 if seed % 2 else -1.0)
    T = 400
    dts = rng.choice([0.1, 1.0, 3.7, 60.0], T) if seed % 3 else np.full(T, 1.0)
    s = rng.uniform(0.0, 2.0, T)
    exact = _exact_variance(lam, w, dts, s)
    bound = _grid_variance(lam, w, dts, s, geometric_rates(lam, int(rng.integers(2, 12))))
    assert np.all(bound >= exact * (1.0 - 1e-12))


@pytest.mark.parametrize("dt", [1.0, 10.0, 60.0])
@pytest.mark.parametrize("diffusion", [1.0, 20.0])
def test_the_noise_bound_is_close_at_any_sampling(dt, diffusion):
    """The noise functionals of the paper's cell (and of one whose anode diffuses 20 times
    faster: faster modes) at 1-60 s intervals: within 7 % in standard deviation, SOC and
    surface (the engine's grid; an independent review measured a majorant on pair sums
    100-600 % over at 60 s)."""
    cell = CELL.replace(D_n=CELL.D_n * diffusion)
    engine = CertifiedEngine(ObserverModel(cell), np.ones(4), sb.UncertaintyModel(), 0.5)
    T = int(40 * 90 / dt) + 10  # forty of the slowest time constants
    dts, s = np.full(T, dt), np.full(T, 1.0)
    for lv in range(engine.lam.shape[0]):
        for output in range(2):
            w = _pos(engine.kappa[lv, output, 1])
            exact = _exact_variance(engine.lam[lv], w, dts, s)[-1]
            bound = _grid_variance(engine.lam[lv], w, dts, s, engine.noise_rates)[-1]
            assert 1.0 <= np.sqrt(bound / exact) < 1.07, (lv, output)


def _modal_bank(engine, dts, inputs, s_lo, s_hi):
    """The bank mode by mode, every level's every mode, with the full noise covariance:
    what the shared rates replace."""
    levels, n = engine.lam.shape
    z = np.zeros((4, levels, n))
    cov = np.zeros((2, levels, n, n))
    ky = engine.kappa[:, :, 1, :]
    # the noise functionals' readouts: each output's modes by the sign of their weights
    readout = np.stack([np.where(ky > 0, engine.c, 0.0), np.where(ky < 0, engine.c, 0.0)],
                       2).reshape(levels, 4, n)
    low, high, var = [], [], []
    for k, dt in enumerate(_resolved(dts)):
        if not np.isnan(dt):
            a, beta = _zoh(engine.lam, dt)
            z = a * z + beta * inputs[k, :4, None, None]
            gain = beta * engine.b[:, :, 1]
            for e, s in enumerate((s_lo[k], s_hi[k])):
                cov[e] = a[:, :, None] * a[:, None, :] * cov[e] \
                    + s**2 * gain[:, :, None] * gain[:, None, :]
        ki, ks = engine.kappa[:, :, 0], engine.kappa[:, :, 1]

        def mix(w, lo, hi):
            return np.einsum("lfn,ln->lf", _pos(w), lo) + np.einsum("lfn,ln->lf", _neg(w), hi)

        low.append(mix(ki, z[0], z[1]) + mix(ks, z[2], z[3]))
        high.append(mix(ki, z[1], z[0]) + mix(ks, z[3], z[2]))
        var.append(np.einsum("lfn,elnm,lfm->elf", readout, cov, readout))
    return np.array(low), np.array(high), np.array(var)


@pytest.mark.parametrize("kind", ["uniform", "mixed"])
def test_the_shared_bank_holds_the_modal_bank(kind):
    """Every bound of the bank on shared rates holds the mode-by-mode bank's (its fits'
    errors are added), within 1e-5 of it in SOC, and its noise variances bound the
    full covariance's."""
    rng = np.random.default_rng({"uniform": 3, "mixed": 4}[kind])
    engine = CertifiedEngine(ObserverModel(CELL), np.ones(4), sb.UncertaintyModel(), 0.5)
    T = 600
    dts = np.full(T, 1.0) if kind == "uniform" else rng.choice([0.2, 1.0, 5.0, 30.0], T)
    dts[0] = np.nan
    current = np.repeat(rng.uniform(-3.0, 4.0, T // 20 + 1), 20)[:T] * CELL.Q_nom
    i_lo, i_hi = current - 0.05, current + 0.05
    x_lo, x_hi = (x * CELL.c_max_n for x in engine.preimage.reduced.x_n_range)
    y_lo = rng.uniform(x_lo, 0.5 * (x_lo + x_hi), T)
    y_hi = np.minimum(y_lo + rng.uniform(0.0, 0.05, T) * CELL.c_max_n, x_hi)
    inputs = np.column_stack([i_lo, i_hi, y_lo, y_hi, np.zeros((T, CHANNELS + 1 - 4))])
    s_lo, s_hi = rng.uniform(0.0, 30.0, T), rng.uniform(0.0, 30.0, T)
    state = engine.initial_state()
    largest = np.maximum.accumulate(np.maximum(np.abs(i_lo), np.abs(i_hi)))
    low, high, _, _, _, _, var = engine._bank(state, dts, inputs, s_lo, s_hi, largest)
    want_low, want_high, want_var = _modal_bank(engine, dts, inputs, s_lo, s_hi)
    scale = np.abs(want_low).max(0)  # per level and output
    assert np.all(low <= want_low + 1e-13 * scale)
    assert np.all(high >= want_high - 1e-13 * scale)
    assert np.abs(low - want_low)[:, :, 0].max() < 1e-5  # SOC
    assert np.abs(high - want_high)[:, :, 0].max() < 1e-5
    assert np.all(var >= want_var * (1.0 - 1e-12) - 1e-300)
