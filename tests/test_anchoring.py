"""The re-anchoring after a gap (socbounds.estimation.anchoring), equation by equation."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

import socbounds as sb
from socbounds.estimation.anchoring import AnchorState

CELL = sb.CellParameters.perez2015()


@lru_cache(maxsize=1)
def _core():
    return sb.IntervalObserver(CELL, soc0=0.5)._core


def test_a_uniform_shift_is_the_open_loop_conserved_mode() -> None:
    """A uniform shift of the concentration (``r`` in the observer's ``r c``) commutes
    with the open-loop diffusion in every sensitivity, and a reading's whole residual
    moves the surface onto the reading and the paper SOC by the same amount."""
    core = _core()
    n = core.model.n_radial
    for block in range(4):
        shift = np.zeros(4 * n)
        shift[block * n:(block + 1) * n] = core.model.r
        for dt in (0.1, 1.0, 60.0, 3600.0):
            ad, _ = core.open_loop(dt)
            # to rounding (the matrix exponential of an hour: 2e-9 with numpy 2.4 and
            # scipy 1.17); a mode that is not conserved would decay by order one
            np.testing.assert_allclose(ad @ shift, shift, rtol=0, atol=1e-8)
    x = core.model.initial_sensitivities(0.5)[:, None]
    held = float(core.evaluator.predicted_surface(x.T)[0])
    moved = core._shifted(x, np.array([held + 700.0]), np.ones(1))
    np.testing.assert_allclose(core.evaluator.predicted_surface(moved.T), held + 700.0,
                               rtol=1e-12)
    _, q, gamma, delta = core.theta
    chat = (moved - x).reshape(4, n)[1:].T @ np.array([q, gamma, delta])
    np.testing.assert_allclose(chat @ core.model.soc_weights * CELL.c_max_n, 700.0,
                               rtol=1e-12)


def test_the_readings_running_mean_with_the_held_estimate_as_prior() -> None:
    """At rest (the open loop stands still) the k-th reading corrects by 1/(k + w0) of
    its residual: the surface is then the mean of the readings and the held estimate
    counted w0 times, exactly (recursive least squares)."""
    core = _core()
    x = core.model.initial_sensitivities(0.5)[:, None]
    held = float(core.evaluator.predicted_surface(x.T)[0])
    rng = np.random.default_rng(3)
    readings = held + 900.0 + rng.normal(0.0, 400.0, 40)
    for w0 in (0.0, 2.5):
        state = AnchorState.initial(1)
        state.count[:] = 0
        state.prior[:] = w0
        xs = x.copy()
        for k, y in enumerate(readings, start=1):
            gain = core.anchoring.gains(state, np.ones(1, dtype=bool), 1.0)
            xs = core._anchor(xs, np.zeros(1), np.array([y]), 1.0, gain)
            expected = (w0 * held + readings[:k].sum()) / (k + w0)
            np.testing.assert_allclose(core.evaluator.predicted_surface(xs.T)[0], expected,
                                       rtol=1e-12)
        # the observer takes over when 1/(k + 1 + w0) reaches its own correction
        gain_obs = core.anchoring.correction(1.0)
        assert state.count[0] == (-1 if 1.0 / (41 + w0) <= gain_obs else 40)


def test_the_held_estimate_weighs_as_scatter_over_the_gaps_charge() -> None:
    core = _core()
    a = core.anchoring
    state = AnchorState.initial(3)
    state.scatter[:], state.weight[:] = 4.0e6, 1.0  # R: (2000 mol/m^3)^2
    state.last_current[:] = [0.0, 2.3, 0.1]
    a.start(state, np.array([0.0, 0.0, 0.0]), 900.0, np.ones(3, dtype=bool))
    moved = np.array([0.0, 2.3, 0.1]) * 900.0 * a.per_coulomb
    # a rest on both sides moves nothing: no re-anchoring
    assert state.count[0] == -1
    # 15 min at 2.3 A: the held estimate weighs little
    assert state.count[1] == 0
    np.testing.assert_allclose(state.prior[1], 4.0e6 / moved[1] ** 2, rtol=1e-12)
    # 15 min at 0.1 A: it weighs more than the observer would forget: the observer goes on
    assert 4.0e6 / moved[2] ** 2 > 1.0 / a.correction(900.0) - 1.0
    assert state.count[2] == -1
    # uniform concentration per coulomb: the SOC window's charge moves the window
    x0, x100 = core.evaluator.reduced.soc_window
    window = core.evaluator.reduced.capacity_window() * 3600.0
    np.testing.assert_allclose(a.per_coulomb * window, abs(x100 - x0) * CELL.c_max_n,
                               rtol=1e-12)


def test_the_scatter_is_one_recursion_in_blocks_and_one_sample_at_a_time() -> None:
    """Batch (a filter over a block) and streaming (one sample at a time) take the same
    residuals into the same bits."""
    a = _core().anchoring
    rng = np.random.default_rng(0)
    r = rng.normal(0.0, 300.0, (50, 2))
    used = rng.random((50, 2)) > 0.2
    block, single = AnchorState.initial(2), AnchorState.initial(2)
    a.observe(block, r, used, np.ones(50))
    for k in range(50):
        a.observe(single, r[k:k + 1], used[k:k + 1], np.ones(1))
    assert np.array_equal(block.scatter, single.scatter)
    assert np.array_equal(block.weight, single.weight)
    # the weighted mean square of what was used
    beta = np.exp(-a.rate)
    w = (1.0 - beta) * beta ** np.arange(49, -1, -1.0)
    expected = (w[:, None] * used * r**2).sum(0) / (w[:, None] * used).sum(0)
    np.testing.assert_allclose(block.scatter / block.weight, expected, rtol=1e-12)
