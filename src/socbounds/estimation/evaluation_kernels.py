r"""Compiled per-sample evaluation: first-order bounds, the voltage span, the ambiguity check.

What :class:`~socbounds.estimation.evaluator.Evaluator` does to every sample once the
observer has moved, each sample on its own, in compiled code (numba): vectorised over a
whole record numpy does it as fast, but a streaming update is one sample, where a dozen
numpy calls cost more than their arithmetic. One form serves both.

**First-order bounds** (paper eqs. 53-57, ``docs/model.md`` §10). With ``d_lo = theta_lo -
theta_0`` and ``d_hi = theta_hi - theta_0`` and a quantity's sensitivities ``S_i``::

    paper:  lower = nominal - sum_i |S_i| |d_lo_i|,   upper = nominal + sum_i |S_i| |d_hi_i|
    hull:   lower = nominal + sum_i min(S_i d_lo_i, S_i d_hi_i),   upper: max

For the SOC, ``w @ c`` with non-negative quadrature weights, the bound of the integral is
the integral of the pointwise bounds: with ``P_i = w @ max(S_i, 0)`` and ``M_i = w @
min(S_i, 0)``, the paper form takes ``P_i - M_i`` for ``|S_i|`` and the hull
``lower = nominal + sum_i (P_i d_lo_i + M_i d_hi_i)``, ``upper`` with ``d_lo, d_hi``
swapped. :func:`socbounds.estimation.bounds.interval` and
:func:`~socbounds.estimation.bounds.integrated_interval` take the same formulas
(:func:`interval_offsets`, :func:`integrated_offsets`).

**The voltage span.** ``h`` is not monotone everywhere under load, so the voltage bounds
are ``h``'s extremes over points spread across the surface interval (and the
estimate's own): :func:`span_points` places them, ``ReducedModel.h`` evaluates them.

**The ambiguity check** (``docs/model.md`` §6.4): :func:`segment_points` places the points
between the observer's prediction and the inversion where it is checked,
:func:`mixed_signs` judges ``h - V`` there.

``tests/test_hot_path_oracles.py`` checks each against the numpy forms they replaced.
"""

from __future__ import annotations

import numpy as np

from socbounds.jit import compiled


@compiled(inline="always")
def _offsets(s0, s1, s2, s3, d_lo, d_hi, hull):  # pragma: no cover - compiled
    """The lower and upper bound's offsets from the nominal for pointwise sensitivities."""
    down = up = 0.0
    for i, s in enumerate((s0, s1, s2, s3)):
        if hull:
            a, b = s * d_lo[i], s * d_hi[i]
            down += min(a, b)
            up += max(a, b)
        else:
            down -= abs(s) * abs(d_lo[i])
            up += abs(s) * abs(d_hi[i])
    return down, up


@compiled(inline="always")
def _integrated_offsets(positive, negative, d_lo, d_hi, hull):  # pragma: no cover
    """The offsets for a weighted integral, from its sensitivities' weighted positive and
    negative parts."""
    down = up = 0.0
    for i in range(4):
        if hull:
            down += positive[i] * d_lo[i] + negative[i] * d_hi[i]
            up += positive[i] * d_hi[i] + negative[i] * d_lo[i]
        else:
            magnitude = positive[i] - negative[i]
            down -= magnitude * abs(d_lo[i])
            up += magnitude * abs(d_hi[i])
    return down, up


@compiled
def interval_offsets(sens, d_lo, d_hi, hull):  # pragma: no cover - compiled
    """The lower and upper bound's offsets from the nominal (M,) for sensitivities ``sens``
    (4, M)."""
    down, up = np.empty(sens.shape[1]), np.empty(sens.shape[1])
    for m in range(sens.shape[1]):
        down[m], up[m] = _offsets(sens[0, m], sens[1, m], sens[2, m], sens[3, m], d_lo, d_hi,
                                  hull)
    return down, up


@compiled(inline="always")
def _parts(sens, weights, positive, negative):  # pragma: no cover - compiled
    """The weighted positive and negative parts of one sample's sensitivities (4, N)."""
    for i in range(4):
        p = q = 0.0
        for j in range(weights.size):
            s = sens[i, j] * weights[j]
            if s > 0.0:
                p += s
            else:
                q += s
        positive[i], negative[i] = p, q


@compiled
def integrated_offsets(sens, weights, d_lo, d_hi, hull):  # pragma: no cover - compiled
    """The offsets (M,) of the bounds of ``weights @ c`` from its nominal, for the
    pointwise sensitivities ``sens`` (4, M, N)."""
    down, up = np.empty(sens.shape[1]), np.empty(sens.shape[1])
    positive, negative = np.empty(4), np.empty(4)
    for m in range(sens.shape[1]):
        _parts(sens[:, m, :], weights, positive, negative)
        down[m], up[m] = _integrated_offsets(positive, negative, d_lo, d_hi, hull)
    return down, up


@compiled
def first_order_rows(states, theta, weights, d_lo, d_hi, hull):  # pragma: no cover
    """Estimates and first-order bounds from stacked states (T, 4 N).

    Returns ``values`` (T, 10): SOC, its lower and upper bound, the surface
    concentration, its lower and upper bound, and ``dSOC/dtheta_i`` (4); and the
    concentration ``chat = q S2 + gamma S3 + delta S4`` (T, N).
    """
    rows, n = states.shape[0], weights.size
    q, gamma, delta = theta[1], theta[2], theta[3]
    values = np.empty((rows, 10))
    chat = np.empty((rows, n))
    sens = states.reshape(rows, 4, n)
    positive, negative = np.empty(4), np.empty(4)
    for t in range(rows):
        soc = 0.0
        for j in range(n):
            c = q * sens[t, 1, j] + gamma * sens[t, 2, j] + delta * sens[t, 3, j]
            chat[t, j] = c
            soc += c * weights[j]
        _parts(sens[t], weights, positive, negative)
        for i in range(4):
            values[t, 6 + i] = positive[i] + negative[i]
        down, up = _integrated_offsets(positive, negative, d_lo, d_hi, hull)
        values[t, 0], values[t, 1], values[t, 2] = soc, soc + down, soc + up
        surface = chat[t, n - 1]
        down, up = _offsets(sens[t, 0, n - 1], sens[t, 1, n - 1], sens[t, 2, n - 1],
                            sens[t, 3, n - 1], d_lo, d_hi, hull)
        values[t, 3], values[t, 4], values[t, 5] = surface, surface + down, surface + up
    return values, chat


@compiled
def span_points(values, c_low, c_high, c_max, points):  # pragma: no cover - compiled
    """The estimates clipped to their ranges and where the voltage is evaluated.

    ``values`` (T, 6+) hold the SOC, its lower and upper bound, the surface concentration,
    its lower and upper bound; the SOCs are clipped to [0, 1], the surfaces to ``[c_low,
    c_high]``. Returns the clipped SOCs and surface stoichiometries (surface / ``c_max``)
    (T, 6), whether any was clipped (T,), and per sample the clipped surface estimate
    followed by ``points`` points spread evenly from its clipped lower to its upper bound
    (T, 1 + points).
    """
    rows = values.shape[0]
    out = np.empty((rows, 6))
    clipped = np.zeros(rows, dtype=np.bool_)
    at = np.empty((rows, points + 1))
    surf = np.empty(3)
    for t in range(rows):
        for k in range(3):
            s = min(max(values[t, k], 0.0), 1.0)
            c = min(max(values[t, 3 + k], c_low), c_high)
            clipped[t] |= (s != values[t, k]) | (c != values[t, 3 + k])
            out[t, k], out[t, 3 + k], surf[k] = s, c / c_max, c
        at[t, 0] = surf[0]
        lo, hi = surf[1], surf[2]
        for p in range(points):
            # numpy's linspace: start + p step, the last point exactly the stop
            at[t, 1 + p] = hi if p == points - 1 else lo + p * ((hi - lo) / (points - 1))
    return out, clipped, at


@compiled
def segment_points(predicted, y, flags, skip, minimum, c_low, c_high, points):  # pragma: no cover
    """Rows where the inversion ``y`` lies farther than ``minimum`` from the observer's
    ``predicted`` surface (but for those whose ``flags`` hold a bit of ``skip``), and on
    each the points ``predicted + t (y - predicted)`` at ``t = p / points``, ``p = 0 ..
    points - 2`` (the last point next to ``y`` may share its root's sign either way: not
    used), clipped to ``[c_low, c_high]``."""
    far = np.zeros(y.size, dtype=np.bool_)
    for t in range(y.size):
        far[t] = abs(y[t] - predicted[t]) > minimum and (flags[t] & skip) == 0
    rows = np.flatnonzero(far)
    at = np.empty((rows.size, points - 1))
    step = 1.0 / points
    for k in range(rows.size):
        t = rows[k]
        for p in range(points - 1):
            c = predicted[t] + (p * step) * (y[t] - predicted[t])
            at[k, p] = min(max(c, c_low), c_high)
    return rows, at


@compiled
def mixed_signs(off, margin):  # pragma: no cover - compiled
    """Per row of ``off`` (``h - V`` at a segment's points): whether it reaches
    ``margin`` at one point and ``-margin`` at another."""
    out = np.zeros(off.shape[0], dtype=np.bool_)
    for r in range(off.shape[0]):
        above = below = False
        for p in range(off.shape[1]):
            above |= off[r, p] >= margin
            below |= off[r, p] <= -margin
        out[r] = above and below
    return out
