"""The hot path's fast forms against plain oracles of the same maths.

Each fast form (a filter over runs of one interval, a Newton iteration on the samples
not yet converged, a blocked recursion) is checked against the plain recursion it
replaces: bitwise where the arithmetic is the same per element, to round-off where the
order of a sum changes.
"""

from __future__ import annotations

import numpy as np
import pytest

import socbounds as sb
from socbounds.cell.electrochemistry import voltage_and_slope
from socbounds.cell.reduced import _MAX_ITERATIONS, ReducedModel
from socbounds.estimation.averaging import FILTERED_RUN, exponential_average
from socbounds.lti import BLOCK, matrix_powers, recurse


def _average_oracle(x, beta, last):
    y = np.empty(x.shape)
    for k in range(beta.size):
        b = float(beta[k])
        last = y[k] = (1.0 - b) * x[k] + b * last
    return y


def _betas(kind, T, rng):
    if kind == "uniform":
        return np.full(T, rng.random())
    if kind == "first apart":  # a record's first sample has no interval before it
        return np.r_[1.0, np.full(T - 1, 0.97)][:T]
    if kind == "runs":
        return np.repeat(rng.random(3), T)[:T]
    if kind == "jitter":
        return rng.uniform(0.9, 1.0, T)
    return np.repeat(rng.choice([0.5, 0.99, 1.0], 6), rng.integers(1, 2 * FILTERED_RUN, 6))[:T]


@pytest.mark.parametrize("kind", ["uniform", "first apart", "runs", "jitter", "mixed"])
def test_exponential_average_equals_the_recursion_bitwise(kind):
    rng = np.random.default_rng(abs(hash(kind)) % 2**32)
    for _ in range(25):
        T, cells = int(rng.integers(1, 300)), int(rng.integers(1, 4))
        beta = _betas(kind, T, rng)
        T = beta.size
        x, last = rng.normal(size=(T, cells)), rng.normal(size=cells)
        assert np.array_equal(exponential_average(x, beta, last),
                              _average_oracle(x, beta, last))


def _phi_oracle(reduced: ReducedModel, v, i, tol=1e-9):
    """The safeguarded Newton iteration on every sample until all have converged."""
    v = np.asarray(v, dtype=float)
    i = np.broadcast_to(np.asarray(i, dtype=float), v.shape)
    c_max = reduced.cell.c_max_n
    lo = np.full(v.shape, reduced.x_n_range[0] * c_max)
    hi = np.full(v.shape, reduced.x_n_range[1] * c_max)
    v_lo, v_hi = reduced.h(lo, i), reduced.h(hi, i)
    clamped = (v < v_lo) | (v > v_hi)
    c = np.clip(reduced._initial_guess(v, i) * c_max, lo, hi)
    for _ in range(_MAX_ITERATIONS):
        x = c / c_max
        h, slope = voltage_and_slope(reduced.cell, x, reduced.cathode_stoichiometry(x), i,
                                     reduced._dxp_dxn)
        f = h - v
        done = (np.abs(f) < tol) | clamped
        if done.all():
            break
        below = f < 0
        lo, hi = np.where(below, c, lo), np.where(below, hi, c)
        step = c - f * c_max / slope
        inside = (step > lo) & (step < hi)
        c = np.where(done, c, np.where(inside, step, 0.5 * (lo + hi)))
    c = np.where(v < v_lo, reduced.x_n_range[0] * c_max, c)
    c = np.where(v > v_hi, reduced.x_n_range[1] * c_max, c)
    return c, clamped


@pytest.mark.parametrize("shape", [(2000,), (7, 9), (), (0,)])
def test_the_inversion_iterates_only_where_needed_and_equals_the_full_iteration(shape):
    cell = sb.CellParameters.perez2015()
    reduced = ReducedModel(cell)
    rng = np.random.default_rng(3)
    v = rng.uniform(cell.V_min - 0.3, cell.V_max + 0.3, size=shape)
    i = rng.normal(0.0, 3.0 * cell.Q_nom, size=shape)
    c, clamped = reduced.phi(v, i)
    c_ref, clamped_ref = _phi_oracle(reduced, v, i)
    assert np.shape(c) == np.shape(v)
    assert np.array_equal(c, c_ref) and np.array_equal(clamped, clamped_ref)
    if np.size(v) > 100:  # the draw reaches both sides of the range and inside it
        assert 0 < clamped.sum() < clamped.size


@pytest.mark.parametrize("tail", [(), (3,), (2, 5), (12, 2)])
@pytest.mark.parametrize("intervals", [7, 4 * BLOCK - 1, 4 * BLOCK, 4 * BLOCK + 1,
                                       10 * BLOCK - 1, 1000])
def test_the_blocked_recursion_equals_the_plain_one(tail, intervals):
    """Short runs go the plain way, long ones by blocks; tails of any shape (a (12, 2)
    tail on 12 states once contracted the wrong axis of a short run)."""
    rng = np.random.default_rng(intervals + len(tail))
    n = 12
    ad = rng.normal(size=(n, n))
    ad /= 1.05 * np.abs(np.linalg.eigvals(ad)).max()
    forcing = rng.normal(size=(intervals, n, *tail))
    x0 = rng.normal(size=(n, *tail))
    fast = recurse(ad, forcing, x0, matrix_powers(ad))
    plain = np.empty((intervals + 1, n, *tail))
    plain[0] = x = x0
    for k in range(intervals):
        x = np.tensordot(ad, x, axes=1) + forcing[k]
        plain[k + 1] = x
    assert fast.shape == plain.shape == (intervals + 1, n, *tail)
    np.testing.assert_allclose(fast, plain, rtol=0, atol=1e-12 * np.abs(plain).max())


@pytest.mark.parametrize("theta", [None, {"eps": 1.1, "q": 0.95, "gamma": 1.05, "delta": 0.97}])
@pytest.mark.parametrize("dt", [0.37, 1.0, 60.0])
def test_a_step_by_blocks_equals_the_dense_stacked_map(theta, dt):
    from socbounds.estimation.core import ObserverCore

    core = ObserverCore(sb.CellParameters.perez2015(), soc0=0.3, bounds=None, lam=-5.0,
                        mode="paper", theta=theta, n_radial=20, uncertainty=None,
                        certified={}, screening=None)
    rng = np.random.default_rng(7)
    for system in (core.system, core.open_loop):
        x = rng.normal(size=(80, 5)) * 1e3
        current, phi = rng.normal(size=5), rng.normal(size=5) * 1e4
        ad, bd = system(dt)
        dense = ad @ x + bd @ np.stack([current, phi])
        np.testing.assert_allclose(system.step(x, current, phi, dt), dense, rtol=0,
                                   atol=1e-13 * np.abs(dense).max())


def test_the_shared_reduced_model_is_one_per_cell_and_its_value_types():
    from socbounds.cell.reduced import reduced_model

    assert reduced_model(sb.CellParameters.perez2015()) is \
        reduced_model(sb.CellParameters.perez2015())
    # a float32 temperature is stored as a float: the same cell, the same model
    cell = sb.CellParameters.perez2015().replace(T=298.0)
    single = cell.replace(T=np.float32(298.0))
    assert type(single.T) is float
    assert single == cell and hash(single) == hash(cell)
    assert reduced_model(single) is reduced_model(cell)


def test_an_average_of_no_samples_is_empty():
    out = exponential_average(np.zeros((0, 3)), np.zeros(0), np.ones(3))
    assert out.shape == (0, 3)
