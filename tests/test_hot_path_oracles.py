"""The hot path's fast forms against plain oracles of the same maths.

Each fast form (a filter over runs of one interval, a Newton iteration on the samples
not yet converged, a blocked recursion) is checked against the plain recursion it
replaces: bitwise where the arithmetic is the same per element, to round-off where the
order of a sum changes.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import socbounds as sb
from socbounds.cell.electrochemistry import overpotentials, voltage_and_slope
from socbounds.cell.reduced import _MAX_ITERATIONS, ReducedModel
from socbounds.estimation.kernels import exponential_recursion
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
    return np.repeat(rng.choice([0.5, 0.99, 1.0], 6), rng.integers(1, 32, 6))[:T]


@pytest.mark.parametrize("kind", ["uniform", "first apart", "runs", "jitter", "mixed"])
def test_exponential_average_equals_the_recursion_bitwise(kind):
    rng = np.random.default_rng(abs(hash(kind)) % 2**32)
    for _ in range(25):
        T, cells = int(rng.integers(1, 300)), int(rng.integers(1, 4))
        beta = _betas(kind, T, rng)
        T = beta.size
        x, last = rng.normal(size=(T, cells)), rng.normal(size=cells)
        assert np.array_equal(exponential_recursion(x, beta, last),
                              _average_oracle(x, beta, last))


def _initial_guess(reduced: ReducedModel, v, i):
    """Anode stoichiometry from the OCV curve, corrected once for the overpotentials."""
    ocv, x_grid = reduced._ocv_table
    x = np.interp(v + reduced.cell.R_f * i, ocv, x_grid)
    eta_n, eta_p = overpotentials(reduced.cell, x, reduced.cathode_stoichiometry(x), i)
    return np.interp(v + reduced.cell.R_f * i - eta_p + eta_n, ocv, x_grid)


def _phi_oracle(reduced: ReducedModel, v, i, tol=1e-9):
    """The safeguarded Newton iteration on every sample until all have converged, in
    numpy (the product's form before it was compiled)."""
    v = np.asarray(v, dtype=float)
    i = np.broadcast_to(np.asarray(i, dtype=float), v.shape)
    c_max = reduced.cell.c_max_n
    lo = np.full(v.shape, reduced.x_n_range[0] * c_max)
    hi = np.full(v.shape, reduced.x_n_range[1] * c_max)
    v_lo, v_hi = reduced.h(lo, i), reduced.h(hi, i)
    clamped = (v < v_lo) | (v > v_hi)
    c = np.clip(_initial_guess(reduced, v, i) * c_max, lo, hi)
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
def test_the_stepwise_inversion_iterates_only_where_needed_and_equals_the_full_iteration(
        shape):
    """The form for curves of the user's own (numpy curves, compiled start and steps)
    against the numpy iteration on every sample: bitwise but for the start's
    transcendentals (the compiled arcsinh may differ from numpy's in the last bit)."""
    cell = sb.CellParameters.perez2015()
    reduced = ReducedModel(cell)
    rng = np.random.default_rng(3)
    v = rng.uniform(cell.V_min - 0.3, cell.V_max + 0.3, size=shape)
    i = rng.normal(0.0, 3.0 * cell.Q_nom, size=shape)
    c, clamped = reduced._phi_stepwise(np.asarray(v), np.broadcast_to(i, np.shape(v)), 1e-9)
    c_ref, clamped_ref = _phi_oracle(reduced, v, i)
    assert np.shape(c) == np.shape(v) and np.shape(clamped) == np.shape(v)
    assert np.array_equal(clamped, clamped_ref)
    np.testing.assert_allclose(c, c_ref, rtol=1e-12, atol=0)
    assert np.all(np.abs(reduced.h(c, i) - v)[~clamped] < 1e-9)
    if np.size(v) > 100:  # the draw reaches both sides of the range and inside it
        assert 0 < clamped.sum() < clamped.size


def _cells_of_every_curve_kind():
    from socbounds.cell.ocp import lfp_afshar2017, nca_kim2011, tabulate

    paper = sb.CellParameters.perez2015()
    x = np.linspace(0.0, 1.0, 301)
    yield "graphite/LFP", paper
    yield "tables", paper.replace(ocp_n=tabulate(paper.ocp_n, x),
                                  ocp_p=tabulate(lfp_afshar2017(), x))
    yield "graphite/NCA", sb.CellParameters.perez2015().replace(ocp_p=nca_kim2011())


@pytest.mark.parametrize("shape", [(3000,), (7, 9), (), (0,)])
def test_the_compiled_inversion_equals_the_numpy_iteration(shape):
    """Every kind of curve the kernel compiles (built-in analytic, tables): the same roots
    to 1e-12 relative (the libraries' exp and tanh may differ in the last bit, so the
    Newton iteration may stop one step apart inside its 1e-9 V tolerance) and the same
    clamping."""
    for name, cell in _cells_of_every_curve_kind():
        reduced = ReducedModel(cell)
        assert reduced._compiled is not None, name
        rng = np.random.default_rng(3)
        v = rng.uniform(cell.V_min - 0.3, cell.V_max + 0.3, size=shape)
        i = rng.normal(0.0, 3.0 * cell.Q_nom, size=shape)
        c, clamped = reduced.phi(v, i)
        c_ref, clamped_ref = _phi_oracle(reduced, v, i)
        assert np.shape(c) == np.shape(v) and np.shape(clamped) == np.shape(v)
        assert np.array_equal(clamped, clamped_ref), name
        np.testing.assert_allclose(c, c_ref, rtol=1e-12, atol=0, err_msg=name)
        h = reduced.h(c, i)
        assert np.all(np.abs(h - v)[~clamped] < 1e-9), name
        if np.size(v) > 100 and name == "graphite/LFP":  # both sides of the range, and in it
            assert 0 < clamped.sum() < clamped.size


def test_a_curve_of_the_users_own_is_inverted_with_its_numpy_values_and_the_same_steps():
    from socbounds.cell.ocp import AnalyticOCP, _lfp, _lfp_slope

    paper = sb.CellParameters.perez2015()
    own = AnalyticOCP(lambda y: _lfp(y), lambda y: _lfp_slope(y), name="mine")
    reduced = ReducedModel(paper.replace(ocp_p=own))
    assert reduced._compiled is None
    v = np.linspace(paper.V_min - 0.1, paper.V_max + 0.1, 50)
    c, clamped = reduced.phi(v, np.full(50, 1.5))
    c_ref, clamped_ref = ReducedModel(paper).phi(v, np.full(50, 1.5))
    assert np.array_equal(clamped, clamped_ref)
    np.testing.assert_allclose(c, c_ref, rtol=1e-12)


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
    out = exponential_recursion(np.zeros((0, 3)), np.zeros(0), np.ones(3))
    assert out.shape == (0, 3)


def _sensitivity_oracle(system, x0, inputs, dts):
    """The stacked recursion one interval at a time with the dense ``(Ad, Bd)`` of each
    interval (numpy), the form the compiled kernel replaces; intervals resolved as the
    observer resolves them (:func:`~socbounds.lti.interval_keys`)."""
    from socbounds.lti import DT_RESOLUTION, interval_keys

    unique, index = interval_keys(dts)
    out = np.empty((inputs.shape[0] + 1, x0.size))
    out[0] = x = x0
    for k in range(inputs.shape[0]):
        ad, bd = system(float(unique[index[k]]) * DT_RESOLUTION)
        x = ad @ x + bd @ inputs[k]
        out[k + 1] = x
    return out


def _random_observer(rng):
    from socbounds.estimation.observer import ObserverModel

    cell = sb.CellParameters.perez2015()
    model = ObserverModel(cell, lam=float(rng.uniform(-30.0, -0.5)),
                          n_radial=int(rng.integers(4, 41)),
                          injection=bool(rng.random() < 0.8))
    theta = np.r_[rng.uniform(0.5, 2.0), rng.uniform(0.8, 1.2, 3)]
    return model, model.sensitivity_system(theta)


def _intervals(kind, T, rng):
    if kind == "uniform":
        return np.full(T, float(rng.choice([0.1, 1.0, 10.0])))
    if kind == "jitter":
        return 1.0 + rng.normal(0.0, 1e-3, T)
    return rng.choice([0.5, 1.0, 60.0, 3.7], T)


@pytest.mark.parametrize("kind", ["uniform", "jitter", "mixed"])
def test_the_compiled_recursion_equals_the_dense_maps(kind):
    """The compiled batch recursion against the dense stacked maps, step by step: random
    grids, gains, theta, open or closed loop, sample intervals."""
    rng = np.random.default_rng({"uniform": 1, "jitter": 2, "mixed": 3}[kind])
    for _ in range(6):
        model, system = _random_observer(rng)
        T = int(rng.integers(1, 400))
        c_max = model.cell.c_max_n
        x0 = np.r_[rng.normal(size=3 * model.n_radial) * 10.0,
                   model.initial_profile(rng.uniform(0.1, 0.9))]
        inputs = np.stack([rng.normal(0.0, 5.0, T), rng.uniform(0.1, 0.9, T) * c_max], 1)
        dts = _intervals(kind, T, rng)
        got = system.propagate(x0, inputs, dts)
        want = _sensitivity_oracle(system, x0, inputs, dts)
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * np.abs(want).max())
        # S2..S4 do not see S1: the columns alone are the same numbers
        n = model.n_radial
        columns = system.columns(x0[n:].reshape(3, n).T, inputs, dts)
        assert np.array_equal(columns, got[:, n:].reshape(-1, 3, n).transpose(0, 2, 1))


def test_a_step_equals_the_dense_map_for_one_and_many_cells():
    rng = np.random.default_rng(11)
    for cells in (1, 3, 257):
        model, system = _random_observer(rng)
        x = rng.normal(size=(4 * model.n_radial, cells)) * 1e3
        current, phi = rng.normal(size=cells), rng.normal(size=cells) * 1e4
        for dt in (0.37, 1.0, 60.0):
            ad, bd = system(dt)
            dense = ad @ x + bd @ np.stack([current, phi])
            np.testing.assert_allclose(system.step(x, current, phi, dt), dense, rtol=0,
                                       atol=1e-13 * np.abs(dense).max())
            # a Fortran-ordered state is read as it is, inputs of shape (1, cells) alike
            np.testing.assert_allclose(system.step(np.asfortranarray(x), current, phi, dt),
                                       system.step(x, current, phi, dt), rtol=1e-15)
            assert np.array_equal(system.step(x, current[None, :], phi[None, :], dt),
                                  system.step(x, current, phi, dt))


def test_the_compiled_recursion_is_the_same_run_in_pieces():
    """A run split anywhere continues bit for bit (what a checkpoint resumes from)."""
    rng = np.random.default_rng(5)
    model, system = _random_observer(rng)
    T = 500
    x0 = model.initial_sensitivities(0.6)
    inputs = np.stack([rng.normal(0.0, 5.0, T), rng.uniform(0.2, 0.8, T) * model.cell.c_max_n],
                      1)
    dts = _intervals("mixed", T, rng)
    whole = system.propagate(x0, inputs, dts)
    for cut in (1, 17, 250, 499):
        first = system.propagate(x0, inputs[:cut], dts[:cut])
        second = system.propagate(first[-1], inputs[cut:], dts[cut:])
        assert np.array_equal(np.vstack([first, second[1:]]), whole)


def test_a_cell_sent_to_another_process_is_still_inverted_compiled():
    """A cell pickled to a Dask worker arrives with other curve objects of the same
    functions: it must take the same (compiled) inversion, or the worker's numbers
    differ from one machine's in the last bits."""
    import pickle

    for name, cell in _cells_of_every_curve_kind():
        again = pickle.loads(pickle.dumps(cell))
        assert ReducedModel(again)._compiled is not None, name
        v = np.linspace(cell.V_min, cell.V_max, 101)
        assert np.array_equal(ReducedModel(again).phi(v, np.ones(101))[0],
                              ReducedModel(cell).phi(v, np.ones(101))[0]), name


def _zoh(lam, dt):
    """Per mode, ``exp(lam dt)`` and the held-input gain ``(exp(lam dt) - 1)/lam``."""
    x = lam * dt
    safe = np.where(x == 0.0, 1.0, lam)
    return np.exp(x), np.where(x == 0.0, dt, np.expm1(x) / safe)


def _bank_oracle(engine, state, dts, inputs, s_lo, s_hi, largest):
    """The certified engine's bank on shared rates one interval at a time in numpy, every
    sample's states kept and then read out with einsum (the form the compiled kernel
    replaces)."""
    from socbounds.estimation.certified import CHANNELS, _resolved

    T = dts.size
    n = engine.lam.shape[1]
    z = np.empty((T, CHANNELS, engine.rates.size))
    zb = np.empty((T, n))
    noise = np.empty((T, 2, engine.noise_pairs.shape[1]))
    first, second = engine.noise_pairs
    clock = np.empty(T)
    for k, dt in enumerate(_resolved(dts)):
        if not np.isnan(dt):
            a, beta = _zoh(engine.rates, dt)
            na, nb = _zoh(engine.nominal[0], dt)
            ma, mb = _zoh(engine.noise_rates, dt)
            state.z = a * state.z + beta * inputs[k, :CHANNELS, None]
            state.z_bias = na * state.z_bias + nb * inputs[k, CHANNELS]
            state.noise = ma[first] * ma[second] * state.noise \
                + np.array([s_lo[k], s_hi[k]])[:, None] ** 2 * (mb[first] * mb[second])
            state.clock += dt
        z[k], zb[k], noise[k], clock[k] = state.z, state.z_bias, state.noise, state.clock
    pos, neg = engine.fit_pos, engine.fit_neg
    surface = engine._bank_constants[-2]
    lost = engine.fit_error[None, :, :, 0] * largest[:, None, None] \
        + engine.fit_error[None, :, :, 1] * surface

    def mix(j, lo, hi):
        return (np.einsum("lfr,tr->tlf", pos[:, :, j], lo)
                + np.einsum("lfr,tr->tlf", neg[:, :, j], hi))

    low = mix(0, z[:, 0], z[:, 1]) + mix(1, z[:, 2], z[:, 3]) - lost
    high = mix(0, z[:, 1], z[:, 0]) + mix(1, z[:, 3], z[:, 2]) + lost
    decay = np.exp(engine.lam[None] * clock[:, None, None])  # (T, L, N)
    unit = np.einsum("lfn,tln->tlf", engine.free_readout, decay)
    width = z[:, 4] @ engine.width_fit
    ambiguity = z[:, 5] @ engine.width_fit
    var = np.einsum("lfp,tep->telf", engine.noise_squares, noise)
    return low, high, unit, width, ambiguity, zb, var


def _gap_oracle(engine, state, dts, i_lo, i_hi):
    from socbounds.estimation.certified import _resolved

    T = dts.size
    extremes, n = engine.gap_lam.shape
    z = np.empty((T, extremes, 2, n))
    ga, gb = np.ones((T, extremes, n)), np.zeros((T, extremes, n))
    for k, dt in enumerate(_resolved(dts)):
        if not np.isnan(dt):
            ga[k], gb[k] = _zoh(engine.gap_lam, dt)
            state.gap[:, 0] = ga[k] * state.gap[:, 0] + gb[k] * i_lo[k]
            state.gap[:, 1] = ga[k] * state.gap[:, 1] + gb[k] * i_hi[k]
        z[k] = state.gap
    return z, ga, gb


@pytest.mark.parametrize("kind", ["uniform", "jitter", "mixed"])
def test_the_compiled_certified_recursions_equal_numpy_steps(kind):
    """The certified engine's bank on shared rates, noise covariance on a grid, their
    readouts and the gap filters (compiled) against the numpy recursion: random inputs, intervals (a
    record's first sample without one), states continued from a non-zero start."""
    from socbounds.estimation.certified import CHANNELS, CertifiedEngine, _resolved
    from socbounds.estimation.kernels import gap_histories
    from socbounds.estimation.observer import ObserverModel

    rng = np.random.default_rng({"uniform": 0, "jitter": 1, "mixed": 2}[kind])
    cell = sb.CellParameters.perez2015()
    model = ObserverModel(cell, n_radial=int(rng.integers(16, 31)))
    engine = CertifiedEngine(model, np.ones(4), sb.UncertaintyModel(), 0.5)
    for _ in range(3):
        T = int(rng.integers(1, 300))
        dts = _intervals(kind, T, rng)
        dts[0] = np.nan if rng.random() < 0.5 else dts[0]
        inputs = rng.normal(size=(T, CHANNELS + 1)) * 1e3
        s_lo, s_hi = rng.uniform(0.0, 50.0, T), rng.uniform(0.0, 50.0, T)
        i_lo = rng.normal(0.0, 5.0, T)
        i_hi = i_lo + rng.uniform(0.0, 1.0, T)
        largest = np.maximum.accumulate(rng.uniform(0.0, 10.0, T))
        fast, slow = engine.initial_state(), engine.initial_state()
        for state in (fast, slow):  # the same non-zero start
            start = np.random.default_rng(9)
            state.z = start.normal(size=state.z.shape)
            state.z_bias = start.normal(size=state.z_bias.shape)
            state.noise = start.uniform(size=state.noise.shape)
            state.gap = start.normal(size=state.gap.shape)
            state.clock = 17.0
        saved = fast.noise
        got = engine._bank(fast, dts, inputs, s_lo, s_hi, largest)
        want = _bank_oracle(engine, slow, dts, inputs, s_lo, s_hi, largest)
        assert len(got) == len(want)
        for a, b in zip(got, want, strict=True):
            assert a.shape == b.shape
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())
        for name in ("z", "z_bias", "noise"):
            np.testing.assert_allclose(getattr(fast, name), getattr(slow, name), rtol=1e-11,
                                       atol=1e-11 * np.abs(getattr(slow, name)).max())
        assert fast.clock == pytest.approx(slow.clock, rel=1e-14)
        assert fast.noise is not saved  # advanced on a copy, not in a saved state's array
        fast.gap = slow.gap.copy()
        got = gap_histories(engine.gap_lam, _resolved(dts), i_lo, i_hi, fast.gap)
        want = _gap_oracle(engine, slow, dts, i_lo, i_hi)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
        np.testing.assert_allclose(fast.gap, slow.gap, rtol=1e-12)


def test_a_subclass_of_a_curve_is_not_compiled_as_its_base():
    """A subclass may compute otherwise than its fields say (here: a shifted table)."""
    from socbounds.cell.compiled import curve_code
    from socbounds.cell.ocp import TabulatedOCP, tabulate

    paper = sb.CellParameters.perez2015()

    class Shifted(TabulatedOCP):
        def __call__(self, x):
            return super().__call__(x) + 0.05

    table = tabulate(paper.ocp_p, np.linspace(0.0, 1.0, 201))
    shifted = Shifted(table.stoichiometry, table.potential, name="shifted")
    assert curve_code(table) is not None and curve_code(shifted) is None
    reduced = ReducedModel(paper.replace(ocp_p=shifted))
    v, i = np.linspace(3.0, 3.4, 9), np.full(9, 1.0)
    c, clamped = reduced.phi(v, i)
    assert np.all(np.abs(reduced.h(c, i) - v)[~clamped] < 1e-9)


def test_the_compiled_recursion_checks_its_sizes():
    model, system = _random_observer(np.random.default_rng(0))
    x0 = model.initial_sensitivities(0.5)
    with pytest.raises(ValueError, match="3 inputs, 2 intervals"):
        system.propagate(x0, np.zeros((3, 2)), np.ones(2))
    with pytest.raises(ValueError, match="state of shape"):
        system.propagate(x0[:-1], np.zeros((2, 2)), np.ones(2))


def test_kernels_compile_uncached_where_numba_cannot_cache(monkeypatch):
    """A read-only install and home: numba refuses to cache; the kernels are compiled
    without a cache, with one warning naming NUMBA_CACHE_DIR."""
    import socbounds.jit as jit

    calls = []

    def njit(**options):
        calls.append(options["cache"])
        if options["cache"]:
            raise RuntimeError("cannot cache function 'f': no locator available for file 'x'")
        return lambda f: f

    monkeypatch.setattr(jit, "njit", njit)
    monkeypatch.setattr(jit, "_WARNED", False)
    with pytest.warns(RuntimeWarning, match="NUMBA_CACHE_DIR"):
        f = jit.compiled(lambda x: x + 1)
    g = jit.compiled(lambda x: x + 2)  # warned once
    assert f(1) == 2 and g(1) == 3 and calls == [True, False, True, False]

    def broken(**options):
        raise RuntimeError("something else")

    monkeypatch.setattr(jit, "njit", broken)
    with pytest.raises(RuntimeError, match="something else"):
        jit.compiled(lambda x: x)


def test_the_compiled_output_map_equals_numpys_for_every_curve_kind():
    """``h(c, I)`` compiled against numpy's: shapes broadcast alike, values to 1e-14 V."""
    for name, cell in _cells_of_every_curve_kind():
        reduced = ReducedModel(cell)
        lo, hi = (x * cell.c_max_n for x in reduced.x_n_range)
        rng = np.random.default_rng(4)
        for c_shape, i_shape in (((50,), (50,)), ((7, 9), (7, 1)), ((), ()), ((0,), (0,)),
                                 ((9, 30), (30,))):
            c = rng.uniform(lo, hi, size=c_shape)
            i = rng.normal(0.0, 3.0 * cell.Q_nom, size=i_shape)
            got, want = reduced.h(c, i), reduced._h_numpy(c, i)
            assert np.shape(got) == np.shape(want), (name, c_shape)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-14, err_msg=name)


# -- the evaluator: first-order bounds, the voltage span, the ambiguity check ----------------


def _interval_oracle(nominal, sens, theta0, bounds, mode):
    shape = (4,) + (1,) * (sens.ndim - 1)
    d_lo = (bounds.lower - theta0).reshape(shape)
    d_hi = (bounds.upper - theta0).reshape(shape)
    if mode == "paper":
        mag = np.abs(sens)
        return nominal - (mag * np.abs(d_lo)).sum(0), nominal + (mag * np.abs(d_hi)).sum(0)
    a, b = sens * d_lo, sens * d_hi
    return nominal + np.minimum(a, b).sum(0), nominal + np.maximum(a, b).sum(0)


def _integrated_oracle(nominal, sens, w, theta0, bounds, mode):
    positive = np.maximum(sens, 0.0) @ w
    negative = sens @ w - positive
    shape = (4,) + (1,) * (positive.ndim - 1)
    d_lo = (bounds.lower - theta0).reshape(shape)
    d_hi = (bounds.upper - theta0).reshape(shape)
    if mode == "paper":
        magnitude = positive - negative
        return (nominal - (magnitude * np.abs(d_lo)).sum(0),
                nominal + (magnitude * np.abs(d_hi)).sum(0))
    return (nominal + (positive * d_lo + negative * d_hi).sum(0),
            nominal + (positive * d_hi + negative * d_lo).sum(0))


def _evaluate_oracle(ev, states, current, flags, certified=None):
    """The evaluator's numpy form before it was compiled."""
    from socbounds.estimation.flags import Flag

    n = ev.model.n_radial
    sens = np.moveaxis(states.reshape(states.shape[0], 4, n), 1, 0)
    _, q, gamma, delta = ev.theta
    chat = q * sens[1] + gamma * sens[2] + delta * sens[3]
    w, c_max = ev.weights, ev.model.cell.c_max_n
    soc, surface = chat @ w, chat[:, -1]
    if certified is None:
        mode = "hull" if ev.mode == "certified" else ev.mode
        soc_lo, soc_hi = _integrated_oracle(soc, sens, w, ev.theta, ev.bounds, mode)
        c_lo, c_hi = _interval_oracle(surface, sens[:, :, -1], ev.theta, ev.bounds, mode)
    else:
        soc_lo, soc_hi = certified.soc_lower, certified.soc_upper
        c_lo, c_hi = certified.surf_lower, certified.surf_upper
        soc = np.clip(soc - certified.bias, soc_lo, soc_hi)
        surface = np.clip(surface - certified.surf_bias, c_lo, c_hi)
        flags = certified.flags
    surf = np.stack([surface, c_lo, c_hi])
    surf_clipped = np.clip(surf, *ev.c_range)
    socs = np.stack([soc, soc_lo, soc_hi])
    socs_clipped = np.clip(socs, 0.0, 1.0)
    clipped = (surf_clipped != surf).any(0) | (socs_clipped != socs).any(0)
    span = np.linspace(surf_clipped[1], surf_clipped[2], 9)
    v_span = ev.reduced.h(span, current)
    v = ev.reduced.h(surf_clipped[0], current)
    out = {"soc": socs_clipped[0], "soc_lower": socs_clipped[1], "soc_upper": socs_clipped[2],
           "voltage": v, "voltage_lower": np.minimum(v_span.min(0), v),
           "voltage_upper": np.maximum(v_span.max(0), v), "x_surf": surf_clipped[0] / c_max,
           "x_surf_lower": surf_clipped[1] / c_max, "x_surf_upper": surf_clipped[2] / c_max,
           "flags": flags | np.where(clipped, Flag.BOUNDS_CLIPPED, 0),
           "concentration": chat / ev.model.r}
    cell_socs = ev.reduced.cell_soc(socs_clipped)
    cell_clipped = np.clip(cell_socs, 0.0, 1.0)
    out["flags"] |= np.where((cell_clipped != cell_socs).any(0), Flag.BOUNDS_CLIPPED, 0)
    for key, values in zip(("soc", "soc_lower", "soc_upper"), cell_clipped, strict=True):
        out["cell_" + key] = values
    out["sensitivity"] = dict(zip(("eps", "q", "gamma", "delta"), sens @ w, strict=True))
    return out


def _ambiguity_oracle(ev, predicted, y, voltage, current, flags):
    from socbounds.estimation.evaluator import AMBIGUITY_MARGIN, AMBIGUITY_MIN, AMBIGUITY_POINTS
    from socbounds.estimation.flags import Flag

    out = np.zeros(np.shape(y), dtype=np.int64)
    far = (np.abs(y - predicted) > AMBIGUITY_MIN * ev.model.cell.c_max_n) \
        & ((flags & Flag.VOLTAGE_CLAMPED) == 0)
    rows = np.flatnonzero(far)
    if rows.size:
        t = np.linspace(0.0, 1.0, AMBIGUITY_POINTS + 1)[:-2]
        c = predicted[rows, None] + t[None, :] * (y[rows] - predicted[rows])[:, None]
        f = ev.reduced.h(np.clip(c, *ev.c_range), current[rows, None]) - voltage[rows, None]
        s = np.sign(np.where(np.abs(f) < AMBIGUITY_MARGIN, 0.0, f))
        out[rows[(s.max(1) > 0) & (s.min(1) < 0)]] = Flag.INVERSION_AMBIGUOUS
    return out


def _evaluators():
    from socbounds.estimation.evaluator import Evaluator
    from socbounds.estimation.observer import ObserverModel

    for name, cell in _cells_of_every_curve_kind():
        model = ObserverModel(cell)
        for mode, theta in (("paper", [1.0, 1.0, 1.0, 1.0]), ("hull", [1.05, 0.97, 1.02, 0.4]),
                            ("certified", [1.0, 1.0, 1.0, 1.0])):
            yield name, mode, Evaluator(model, np.array(theta), sb.Bounds.paper(), mode)


def _states(ev, rng, rows):
    """Stacked states around a particle placed across (and a little beyond) its range,
    with sensitivities of both signs and sizes that push some bounds out of range."""
    n = ev.model.n_radial
    c_max = ev.model.cell.c_max_n
    soc = rng.uniform(-0.05, 1.05, rows)
    s = rng.normal(0.0, 1.0, (rows, 4, n)) * rng.choice([0.01, 0.1, 0.5], (rows, 1, 1)) * c_max
    s[:, 1:] /= 3.0
    # chat = q S2 + gamma S3 + delta S4 near the profile soc * c_max
    _, q, gamma, delta = ev.theta
    s[:, 2] += (soc[:, None] * c_max - (q * s[:, 1] + gamma * s[:, 2] + delta * s[:, 3])) / gamma
    return s.reshape(rows, 4 * n)


@pytest.mark.parametrize("rows", [1, 2, 500])
def test_the_compiled_evaluation_equals_its_numpy_form(rows):
    """Estimates, first-order and certified bounds, voltage span, clipping flags and
    sensitivities per sample: to round-off (sums in another order) and identical flags."""
    from socbounds.estimation.certified import CertifiedTerms

    rng = np.random.default_rng(rows)
    for name, mode, ev in _evaluators():
        states = _states(ev, rng, rows)
        current = rng.normal(0.0, 3.0 * ev.model.cell.Q_nom, rows)
        flags = rng.choice([0, 1, 2, 32], rows).astype(np.int64)
        terms = None
        if mode == "certified":
            c_max = ev.model.cell.c_max_n
            lo = rng.uniform(-0.1, 0.9, rows)
            hi = lo + rng.uniform(0.0, 0.3, rows)
            terms = CertifiedTerms(lo, hi, lo * c_max, hi * c_max, lo, hi, hi - lo, 0 * lo,
                                   0 * lo, rng.normal(0, 0.01, rows),
                                   rng.normal(0, 0.01, rows) * c_max,
                                   rng.choice([0, 8, 2048], rows).astype(np.int64))
        got = ev.evaluate(states, current, flags, terms)
        want = _evaluate_oracle(ev, states, current, flags, terms)
        assert set(got) == set(want), name
        assert np.array_equal(got["flags"], want["flags"]), (name, mode)
        if rows == 500:  # the draw clips some samples and not others
            clipped = (got["flags"] & int(sb.Flag.BOUNDS_CLIPPED)) != 0
            assert 0 < clipped.sum() < rows, (name, mode)
        for key in want:
            if key == "flags":
                continue
            a, b = (got[key], want[key]) if key != "sensitivity" else (
                np.array(list(got[key].values())), np.array(list(want[key].values())))
            scale = ev.model.cell.c_max_n if key == "concentration" else 1.0
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale,
                                       err_msg=f"{name} {mode} {key}")


def test_the_compiled_ambiguity_check_equals_its_numpy_form():
    from socbounds.estimation.flags import Flag

    rng = np.random.default_rng(11)
    for name, mode, ev in _evaluators():
        if mode == "certified":
            continue
        cell, rows = ev.model.cell, 4000
        c_max = cell.c_max_n
        # discharges on the plateaus (where h turns back), charges, rests
        current = rng.choice([0.0, -2.0, 2.0, 5.0], rows) * cell.Q_nom
        y = rng.uniform(*ev.c_range, rows)
        predicted = np.clip(y + rng.normal(0.0, 0.1, rows) * c_max, *ev.c_range)
        voltage = ev.reduced.h(y, current)
        flags = rng.choice([0, int(Flag.VOLTAGE_CLAMPED)], rows, p=[0.9, 0.1]).astype(np.int64)
        got = ev.ambiguity(predicted, y, voltage, current, flags)
        want = _ambiguity_oracle(ev, predicted, y, voltage, current, flags)
        assert np.array_equal(got, want), name
        if name == "graphite/LFP":
            assert 0 < (got != 0).sum() < rows
    assert ev.ambiguity(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0),
                        np.zeros(0, dtype=np.int64)).shape == (0,)


@pytest.mark.parametrize("mode", ["paper", "hull"])
@pytest.mark.parametrize("shape", [(), (7,), (3, 5)])
def test_the_compiled_bounds_equal_their_numpy_forms(mode, shape):
    """Elementwise, and broadcast as numpy broadcasts the nominal against the
    sensitivities' shape."""
    from socbounds.estimation.bounds import integrated_interval, interval

    rng = np.random.default_rng(len(shape))
    box = sb.Bounds(np.array([0.9, 0.8, 0.9, 0.0]), np.array([1.1, 1.1, 1.3, 3.3]))
    theta0 = np.array([1.0, 1.0, 1.0, 1.0])
    nominal = rng.normal(size=shape)
    sens = rng.normal(size=(4, *shape))
    for got, want in zip(interval(nominal, sens, theta0, box, mode),
                         _interval_oracle(nominal, sens, theta0, box, mode), strict=True):
        assert np.shape(got) == shape
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
    wide = rng.normal(size=(2, *shape))  # a nominal of more dimensions
    for got, want in zip(interval(wide, sens, theta0, box, mode),
                         _interval_oracle(wide, sens, theta0, box, mode), strict=True):
        assert np.shape(got) == (2, *shape)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
    w = rng.uniform(0.0, 1.0, 6)
    pointwise = rng.normal(size=(4, *shape, 6))
    for got, want in zip(integrated_interval(nominal, pointwise, w, theta0, box, mode),
                         _integrated_oracle(nominal, pointwise, w, theta0, box, mode),
                         strict=True):
        assert np.shape(got) == shape
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)


# -- the screening ---------------------------------------------------------------------------


def _messy_telemetry(cell, rng, T, cells):
    """Currents and voltages with every fault the screening knows, and the times between:
    drop-outs, spikes, frozen readings while the current moves and under a steady one
    (noisy and in coarse steps), a charger's constant-voltage phase, currents beyond the
    limit, gaps, outages, coarse sampling and absurd intervals."""
    q = cell.Q_nom
    current = np.repeat(rng.choice([0.0, 0.5, 1.0, -0.5, 2.0], (T // 20 + 1, cells)) * q,
                        20, axis=0)[:T]
    current = current + rng.choice([0.0, 1.0], (T, cells), p=[0.7, 0.3]) \
        * rng.normal(0.0, 0.05 * q, (T, cells))
    voltage = 3.3 - 0.05 * current / q + rng.normal(0.0, 2e-3, (T, cells))
    steps = rng.random(cells) < 0.5  # some cells log in 1 mV steps
    voltage[:, steps] = np.round(voltage[:, steps], 3)
    for _ in range(T // 40):
        c, t = int(rng.integers(cells)), int(rng.integers(T))
        n = int(rng.integers(1, 60))
        kind = rng.integers(6)
        if kind == 0:
            voltage[t:t + n, c] = 0.0
        elif kind == 1:
            voltage[t:t + n, c] = 9.0
        elif kind == 2:
            voltage[t:t + n, c] = voltage[t, c]
        elif kind == 3:
            current[t:t + n, c] = current[t, c]
            voltage[t:t + n, c] = voltage[t, c]
        elif kind == 4:
            current[t:t + 3, c] = 1000.0
        else:  # a charger's constant-voltage phase: the voltage held, the current falling
            current[t:t + n, c] = -np.linspace(1.0, 0.05, current[t:t + n, c].size) * q
            voltage[t:t + n, c] = cell.V_max
    dts = np.full(T, 1.0)
    dts[rng.random(T) < 0.05] = rng.choice([0.1, 5.0, 60.0, 400.0, 1e4, 3e5, 1e15],
                                           int((rng.random(T) < 0.05).sum()) or 1)[:1]
    for t in rng.integers(1, T, T // 50):
        dts[t] = rng.choice([0.1, 5.0, 60.0, 400.0, 1e4, 3e5, 1e15])
    dts[0] = np.nan
    return current, voltage, dts


def _screen_in_chunks(screener, current, voltage, dts, cuts):
    from socbounds.estimation.screening import ScreenState

    state = ScreenState.initial(current.shape[1])
    parts = [screener.screen(current[a:b], voltage[a:b], dts[a:b], state)
             for a, b in itertools.pairwise(cuts)]
    return parts, state


@pytest.mark.parametrize("cells", [1, 3])
def test_the_compiled_screening_equals_its_numpy_form(cells):
    """Every rule on messy telemetry, screened whole, in chunks and one sample at a time:
    the same decisions as the numpy form (identical flags, currents, bounds and holds) and
    the same state after (to round-off: the numpy form sums a block before adding it, and
    takes the time since a gap as a difference of running sums)."""
    from dataclasses import fields

    from _screening_oracle import NumpyScreener
    from socbounds.estimation.flags import Flag
    from socbounds.estimation.observer import ObserverModel
    from socbounds.estimation.screening import Screener, Screening

    cell = sb.CellParameters.perez2015()
    model = ObserverModel(cell)
    rng = np.random.default_rng(cells)
    seen = 0
    for settings in (Screening(), Screening(stuck_samples=3, stuck_rare=0.2, max_c_rate=3)):
        fast, slow = Screener(model, 1.0, settings), NumpyScreener(model, 1.0, settings)
        for T in (1, 2, 400, 3000):
            current, voltage, dts = _messy_telemetry(cell, rng, T, cells)
            for cuts in ([0, T], sorted({0, T, *rng.integers(1, max(T, 2), 5).tolist()}),
                         list(range(T + 1)) if T <= 400 else [0, T]):
                got, state = _screen_in_chunks(fast, current, voltage, dts, cuts)
                want, oracle = _screen_in_chunks(slow, current, voltage, dts, cuts)
                for a, b in zip(got, want, strict=True):
                    assert np.array_equal(a.flags, b.flags)
                    seen |= int(np.bitwise_or.reduce(a.flags, axis=None)) if a.flags.size else 0
                    for name in ("current", "use_voltage", "dt", "current_low", "current_high",
                                 "hold"):
                        assert np.array_equal(getattr(a, name), getattr(b, name),
                                              equal_nan=name != "use_voltage"), name
                for f in fields(state):
                    np.testing.assert_allclose(np.asarray(getattr(state, f.name), dtype=float),
                                               np.asarray(getattr(oracle, f.name), dtype=float),
                                               rtol=1e-12, atol=1e-6, err_msg=f.name)
    for flag in (Flag.VOLTAGE_REJECTED, Flag.VOLTAGE_STUCK, Flag.CURRENT_REJECTED,
                 Flag.TIME_GAP, Flag.COARSE_SAMPLING, Flag.TIME_INVALID, Flag.RECOVERING):
        assert seen & int(flag), flag.name  # the telemetry reaches every rule


# -- the certified preimage's branches ------------------------------------------------------


def _contradicting_record(seed):
    """The pulse cycle at 1 Hz with 2 mV noise and what makes the certified set doubt: a
    stretch read 60 mV high (a sample the set cannot meet), drop-outs, a gap and a
    stretch of coarse sampling."""
    cell = sb.CellParameters.perez2015()
    truth = sb.simulate(cell, sb.Profile.pulse(cell.Q_nom, duration=2400.0), soc0=0.6)
    meas = truth.measure(noise_std=2e-3, seed=seed)
    t, i, v = meas.time.copy(), meas.current.copy(), meas.voltage.copy()
    rng = np.random.default_rng(seed)
    a = int(rng.integers(600, 900))
    v[a:a + 120] += 0.06
    b = int(rng.integers(1200, 1500))
    v[b:b + 30] = 0.0
    c = int(rng.integers(1800, 2000))
    t[c:] += 600.0
    return cell, sb.Measurement(t, i, v)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("part", ["curves", "branches", "edges", "holes", "refinement", "all"])
def test_the_compiled_preimage_scans_equal_their_numpy_forms(seed, part, monkeypatch):
    """The certified estimate with the preimage's scans compiled and with the numpy form
    each replaced (the branches' Python loop, the vectorised curves, edges, holes and
    refinement),
    on a record that contradicts the set (its doubt opens and closes), drops out and has
    a gap: identical in every output."""
    import _preimage_oracle as oracle
    from socbounds.estimation.certified import CertifiedEngine, SurfacePreimage

    cell, meas = _contradicting_record(seed)
    fast = sb.estimate(cell, meas, mode="certified").to_frame()
    swaps = {"curves": (SurfacePreimage, "curves", oracle.curves_oracle),
             "branches": (CertifiedEngine, "_select", oracle.select_oracle),
             "edges": (SurfacePreimage, "edges", oracle.edges_oracle),
             "holes": (CertifiedEngine, "_holes", oracle.holes_oracle),
             "refinement": (SurfacePreimage, "refine", oracle.refine_oracle)}
    for name, (owner, attribute, form) in swaps.items():
        if part in (name, "all"):
            monkeypatch.setattr(owner, attribute, form)
    slow = sb.estimate(cell, meas, mode="certified").to_frame()
    assert (fast["Flags"].to_numpy() & int(sb.Flag.INCONSISTENT)).any()
    assert fast.equals(slow)


def test_the_compiled_edges_and_holes_equal_their_numpy_forms_on_random_curves():
    """Bumpy curves with impossible points (+-inf), bands above, below and across them,
    windows anywhere: the edges and the holes between branches, bitwise."""
    from types import SimpleNamespace

    import _preimage_oracle as oracle
    from socbounds.estimation.certified import CertifiedEngine, SurfacePreimage

    rng = np.random.default_rng(5)
    pre = SurfacePreimage(sb.CellParameters.perez2015())
    engine = SimpleNamespace(preimage=pre, cell=pre.cell)
    rows, grid = 300, pre.x.size
    base = np.cumsum(rng.normal(0.0, 0.01, (rows, grid)), axis=1) + 3.3
    vmin = base - rng.uniform(0, 0.01, (rows, grid))
    vmax = base + rng.uniform(0, 0.01, (rows, grid))
    impossible = rng.random((rows, grid)) < 0.05
    vmin[impossible], vmax[impossible] = np.inf, -np.inf
    centre = base[np.arange(rows), rng.integers(0, grid, rows)][:, None]
    v_lo = centre + rng.normal(0.0, 0.05, (rows, 5))
    v_hi = v_lo + rng.uniform(0.0, 0.05, (rows, 5))
    w = np.sort(rng.integers(0, grid - 1, (rows, 2)), axis=1)
    for got, want in zip(pre.edges(vmin, vmax, v_lo, v_hi, w),
                         oracle.edges_oracle(pre, vmin, vmax, v_lo, v_hi, w), strict=True):
        assert np.array_equal(got, want)
    got = CertifiedEngine._holes(engine, vmin, vmax, v_lo[:, 0], v_hi[:, 0], w)
    want = oracle.holes_oracle(engine, vmin, vmax, v_lo[:, 0], v_hi[:, 0], w)
    assert np.array_equal(got, want) and (got > 0).any() and (got == 0).any()


def test_the_compiled_preimage_curves_equal_their_numpy_form_for_every_curve_kind():
    """``vmin, vmax`` on the grid and at given points, tied and untied cells, with and
    without a cathode gap band, for built-in curves, tables and a curve of the user's own
    (its values from numpy): bitwise."""
    import _preimage_oracle as oracle
    from socbounds.cell.ocp import AnalyticOCP, _lfp, _lfp_slope
    from socbounds.estimation.certified import SurfacePreimage

    kinds = list(_cells_of_every_curve_kind())
    paper = sb.CellParameters.perez2015()
    own = AnalyticOCP(lambda y: _lfp(y), lambda y: _lfp_slope(y), name="mine")
    kinds.append(("own", paper.replace(ocp_p=own)))
    kinds.append(("tied", paper.replace(D_p=paper.D_n * paper.R_p**2 / paper.R_n**2)))
    rng = np.random.default_rng(8)
    for name, cell in kinds:
        pre = SurfacePreimage(cell)
        assert pre.tied == (name == "tied"), name
        rows = 50
        i_lo = rng.normal(0.0, 3.0 * cell.Q_nom, rows)
        i_hi = i_lo + rng.uniform(0.0, 0.3, rows) * cell.Q_nom
        gap_lo = rng.uniform(-0.05, 0.02, rows)
        gap_hi = gap_lo + rng.uniform(0.0, 0.03, rows)
        cathode = rng.uniform(-0.02, 0.01, rows)
        sub = np.sort(rng.uniform(*pre.reduced.x_n_range, (rows, 17)), axis=1)
        for bands in ((i_lo, i_hi, gap_lo, gap_hi), (i_lo, i_hi, gap_lo, gap_hi, cathode,
                                                      cathode + 0.01)):
            for x in (None, sub):
                got = pre.curves(*bands, x=x)
                want = oracle.curves_oracle(pre, *bands, x=x)
                for a, b in zip(got, want, strict=True):
                    assert np.array_equal(a, b), name
                    assert np.isinf(a).any() or name == "tied" or x is not None


def test_the_compiled_recent_peaks_equal_the_loop_they_replaced():
    """The certified engine's recent peak currents: each sample's own or the one before
    decayed, restarted where the record starts (nan), bitwise against the Python loop."""
    from socbounds.estimation.kernels import recent_peaks

    rng = np.random.default_rng(12)
    for T in (1, 2, 500):
        inv_lo = rng.normal(0.0, 3.0, T)
        inv_hi = inv_lo + rng.uniform(0.0, 1.0, T)
        decays = rng.uniform(0.5, 1.0, T)
        decays[rng.random(T) < 0.05] = np.nan
        peak = (float(rng.uniform(0, 2)), float(rng.uniform(0, 2)))
        want, state = np.empty((T, 2)), peak
        for k in range(T):
            size = (max(inv_hi[k], 0.0), max(-inv_lo[k], 0.0))
            state = size if np.isnan(decays[k]) else (
                max(size[0], decays[k] * state[0]), max(size[1], decays[k] * state[1]))
            want[k] = state
        got = recent_peaks(inv_lo, inv_hi, decays, np.array(peak))
        assert np.array_equal(got, want)
        assert (got[:, 0] > np.maximum(inv_hi, 0.0)).any() or T < 10  # a decayed peak held


def test_the_compiled_screening_equals_its_numpy_form_at_the_rules_edges():
    """Intervals exactly at the outage ratio (2 s then 20 s) and just past it, and at the
    coarse, the gap and the absurd interval's limits and just past them: the same
    decisions as the numpy form."""
    from _screening_oracle import NumpyScreener
    from socbounds.estimation.observer import ObserverModel
    from socbounds.estimation.screening import Screener, Screening

    cell = sb.CellParameters.perez2015()
    model = ObserverModel(cell)
    s = Screening()
    fast, slow = Screener(model, 1.0, s), NumpyScreener(model, 1.0, s)
    coarse, gap = s.coarse_limit / fast.rate, s.gap_limit / fast.rate
    dts = np.array([np.nan, 1.0, 2.0, 20.0, 1.0, 2.0, 20.000001, 1.0, 400.0, 1.0, 1.0,
                    coarse, np.nextafter(coarse, np.inf), gap, np.nextafter(gap, np.inf), 1.0,
                    s.max_interval, np.nextafter(s.max_interval, np.inf), 1.0])
    T = dts.size
    rng = np.random.default_rng(0)
    current = np.full((T, 1), 0.5 * cell.Q_nom)
    voltage = 3.3 + rng.normal(0.0, 2e-3, (T, 1))
    for cuts in ([0, T], list(range(T + 1))):
        got, _ = _screen_in_chunks(fast, current, voltage, dts, cuts)
        want, _ = _screen_in_chunks(slow, current, voltage, dts, cuts)
        flags = np.concatenate([a.flags for a in got])
        assert np.array_equal(flags, np.concatenate([b.flags for b in want]))
        gap_bit, coarse_bit = int(sb.Flag.TIME_GAP), int(sb.Flag.COARSE_SAMPLING)
        assert not flags[3, 0] & gap_bit and flags[6, 0] & gap_bit  # at the ratio: none
        assert not flags[11, 0] & coarse_bit and flags[12, 0] & coarse_bit
        assert flags[17, 0] & int(sb.Flag.TIME_INVALID) and not flags[16, 0] & int(
            sb.Flag.TIME_INVALID)


def test_the_compiled_scatter_averages_equal_two_exponential_averages():
    """The re-anchoring's averages after the last row: the squared residuals where a
    reading was used and the share of used readings, at the observer's rate, from the
    averages before (no interval: no decay)."""
    from socbounds.estimation.kernels import scatter_averages

    rng = np.random.default_rng(13)
    for T, cells in ((1, 1), (5, 3), (300, 2)):
        residual = rng.normal(0.0, 50.0, (T, cells))
        used = rng.random((T, cells)) < 0.7
        dts = rng.uniform(0.1, 60.0, T)
        dts[0] = np.nan if T > 1 else dts[0]
        scatter, weight = rng.uniform(0, 100, cells), rng.uniform(0, 1, cells)
        beta = np.exp(-0.011 * np.where(np.isnan(dts), 0.0, dts))
        want_s = _average_oracle(np.where(used, residual**2, 0.0), beta, scatter.copy())[-1]
        want_w = _average_oracle(used.astype(float), beta, weight.copy())[-1]
        got_s, got_w = scatter_averages(residual, used, dts, 0.011, scatter, weight)
        assert np.array_equal(got_s, want_s) and np.array_equal(got_w, want_w)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_a_plain_float_that_is_not_finite_gets_the_readings_message(value):
    observer = sb.IntervalObserver(sb.CellParameters.perez2015())
    with pytest.raises(sb.ParameterError, match=r"^current must be finite, got "):
        observer.update(value, 3.3)
    with pytest.raises(sb.ParameterError, match=r"^voltage must be finite, got "):
        observer.update(1.0, value)
