r"""Compiled kernels of the estimator's recursions along time (numba).

What runs sample after sample, each sample depending on the one before, cannot be
handed to numpy or BLAS without a Python call per sample; compiled, a sample costs its
arithmetic and no call at all. The kernels:

- :func:`run_sensitivities`: the observer and its four sensitivities. Per sample
  interval ``k -> k + 1``, with the maps ``E, F, Gc, G1`` of that interval
  (:class:`~socbounds.estimation.observer.SensitivitySystem`)::

      chat = q S2 + gamma S3 + delta S4
      S1+ = E S1 + F chat + G1 [q I, gamma phi]
      S2+ = E S2 + Gc[:, 0] I
      S3+ = E S3 + Gc[:, 1] phi
      S4+ = E S4

  about ``5 N^2`` multiply-adds a sample. The loops run over the rows of the maps'
  transposes, so that the innermost loop is an ``axpy`` over contiguous memory, which
  the compiler vectorises without reordering any sum's terms beyond the order of
  ``j``. (One step of many cells, the streaming update, is a matrix product across
  the cells: BLAS does that best, and
  :meth:`~socbounds.estimation.observer.SensitivitySystem.step` leaves it to BLAS.)
- :func:`running_in_runs`: the stuck-voltage rule's running extremes, counts and
  charges inside runs of repeated readings
  (:mod:`socbounds.estimation.screening`).
- :func:`exponential_recursion`: the exponential average at the observer's rate
  (:mod:`socbounds.estimation.averaging`).
- :func:`certified_bank` and :func:`gap_histories`: the certified engine's modal
  filters, noise covariance and gap modes (:mod:`socbounds.estimation.certified`).

Each is checked against a plain numpy form of the same maths in
``tests/test_hot_path_oracles.py``. numba is imported with this module, which its
users import on first use (not at ``import socbounds``); the machine code is cached on
disk (``cache=True``): the first run on a machine compiles (several seconds), later
ones load it.
"""

from __future__ import annotations

import numpy as np

from socbounds.jit import compiled


@compiled
def run_sensitivities(  # pragma: no cover - compiled (checked against an oracle)
    e_t: np.ndarray,
    f_t: np.ndarray,
    gc: np.ndarray,
    g1: np.ndarray,
    index: np.ndarray,
    theta: np.ndarray,
    x0: np.ndarray,
    inputs: np.ndarray,
) -> np.ndarray:
    """Stacked states after every interval of one cell.

    Parameters
    ----------
    e_t, f_t : ndarray, shape (K, N, N)
        ``E^T`` and ``F^T`` of the ``K`` distinct intervals.
    gc, g1 : ndarray, shape (K, N, 2)
    index : ndarray of int64, shape (T,)
        The distinct interval of each interval.
    theta : ndarray, shape (4,)
        ``(eps, q, gamma, delta)``.
    x0 : ndarray, shape (4 N,)
    inputs : ndarray, shape (T, 2)
        ``(I, phi)`` held over each interval.

    Returns
    -------
    ndarray, shape (T + 1, 4 N)
    """
    n = e_t.shape[1]
    q, gamma, delta = theta[1], theta[2], theta[3]
    steps = inputs.shape[0]
    out = np.empty((steps + 1, 4 * n))
    out[0] = x0
    acc = np.empty((5, n))
    for k in range(steps):
        m = index[k]
        prev = out[k]
        current, phi = inputs[k, 0], inputs[k, 1]
        acc[:] = 0.0
        for j in range(n):
            s1, s2, s3, s4 = prev[j], prev[n + j], prev[2 * n + j], prev[3 * n + j]
            chat = q * s2 + gamma * s3 + delta * s4
            for i in range(n):
                e = e_t[m, j, i]
                acc[0, i] += e * s1
                acc[1, i] += e * s2
                acc[2, i] += e * s3
                acc[3, i] += e * s4
                acc[4, i] += f_t[m, j, i] * chat
        nxt = out[k + 1]
        qi, gp = q * current, gamma * phi
        for i in range(n):
            nxt[i] = acc[0, i] + acc[4, i] + (g1[m, i, 0] * qi + g1[m, i, 1] * gp)
            nxt[n + i] = acc[1, i] + gc[m, i, 0] * current
            nxt[2 * n + i] = acc[2, i] + gc[m, i, 1] * phi
            nxt[3 * n + i] = acc[3, i]
    return out


@compiled
def running_in_runs(  # pragma: no cover - compiled (checked against pandas)
    current: np.ndarray, repeat: np.ndarray, charge: np.ndarray, segment: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Running statistics inside runs of samples, restarted where ``segment`` changes.

    Per column (cell) and per run of equal ``segment`` (consecutive rows): the running
    minimum and maximum of ``current``, the running count of ``repeat`` and the running
    sum of ``charge`` (what pandas' grouped ``cummin``, ``cummax`` and ``cumsum`` give
    with the runs as groups), all of shape (T, cells).
    """
    rows, cells = current.shape
    low = np.empty((rows, cells))
    high = np.empty((rows, cells))
    count = np.empty((rows, cells), dtype=np.int64)
    total = np.empty((rows, cells))
    for c in range(cells):
        lo = hi = acc = 0.0
        n = 0
        for t in range(rows):
            value = current[t, c]
            if t == 0 or segment[t, c] != segment[t - 1, c]:
                lo, hi, n, acc = value, value, 0, 0.0
            lo, hi = min(lo, value), max(hi, value)
            n += 1 if repeat[t, c] else 0
            acc += charge[t, c]
            low[t, c], high[t, c], count[t, c], total[t, c] = lo, hi, n, acc
    return low, high, count, total


@compiled
def _zoh(lam, dt):  # pragma: no cover - compiled
    """``exp(lam dt)`` and the held-input gain ``(exp(lam dt) - 1)/lam`` of one mode."""
    x = lam * dt
    if x == 0.0:
        return np.exp(x), dt
    return np.exp(x), np.expm1(x) / lam


@compiled
def _signed(weight, low, high):  # pragma: no cover - compiled
    """A mode's share of the low and the high bound of a weighted sum over modes whose
    states lie between ``low`` and ``high``: a positive weight takes the low edge for the
    low bound, a negative one the high edge."""
    if weight > 0.0:
        return weight * low, weight * high
    if weight < 0.0:
        return weight * high, weight * low
    return 0.0, 0.0


@compiled
def certified_bank(  # pragma: no cover - compiled (checked against an oracle)
    lam, b_y, nominal, dts, inputs, s_lo, s_hi, pairs, squares, k_i, k_s, c, mid, z, z_bias,
    free, cov,
):
    """The certified engine's modal bank after every sample, one interval at a time, read
    out as it goes (the modal states of every sample are never stored).

    Per interval ``dt`` (``nan``: none, the record's first sample) and mode ``i`` of each
    ``eps`` level, with ``a = exp(lam dt)`` and ``beta = (a - 1)/lam``::

        z+ = a z + beta u          (the filtered inputs, per channel)
        free+ = a free             (the initial state's free response)
        cov+ = a_i a_j cov + s^2 (beta b_y)_i (beta b_y)_j   (the noise, per band edge)

    and the nominal observer's bias filter at its own modes. ``z, z_bias, free, cov``
    (the state) are advanced in place.

    Parameters
    ----------
    lam, b_y : ndarray, shape (L, N)
        The levels' modes and the surface input's modal gains.
    nominal : ndarray, shape (N,)
        The nominal observer's modes.
    dts : ndarray, shape (T,)
    inputs : ndarray, shape (T, 7)
        The filtered channels (current low and high, surface low and high, band width,
        branch gaps), then the bias input.
    s_lo, s_hi : ndarray, shape (T,)
        The noise's standard deviation at the band's lower and upper edge.
    pairs : ndarray of int64, shape (2, P)
        The mode pairs ``i <= j`` of the noise covariance (``P = N (N + 1)/2``): it is
        symmetric and kept packed, ``cov[e, l, p]`` the pair ``p``'s entry.
    squares : ndarray, shape (L, P, 4)
        The four functionals the noise variance is read through, squared over the pairs:
        ``r_i r_j`` (twice off the diagonal), so that a variance is one dot product.
    k_i, k_s : ndarray, shape (L, 2, N)
        The outputs' (SOC, surface) modal weights of the current and the surface inputs.
    c : ndarray, shape (L, 2, N)
        The outputs' modal readouts (of the free response).
    mid : int
        The middle level (of the voltage and ambiguity widths).
    z, z_bias, free, cov : ndarray, shapes (6, L, N), (N,), (L, N), (2, L, P)

    Returns
    -------
    low, high : ndarray, shape (T, L, 2)
        The outputs' bounds from the filtered bands (each mode's state lies between the
        states of its input's edges; positive weights take the low edge for the low
        bound, negative ones the high edge).
    unit : ndarray, shape (T, L, 2)
        The outputs' free response (per unit ``delta``).
    width, ambiguity : ndarray, shape (T,)
        The SOC's share of the band width and of the branch gaps at the middle level.
    z_bias : ndarray, shape (T, N)
    var : ndarray, shape (T, 2, L, F)
    """
    steps = dts.size
    channels, levels, n = z.shape
    count, functionals = squares.shape[1], 4
    first, second = pairs[0], pairs[1]
    low = np.zeros((steps, levels, 2))
    high = np.zeros((steps, levels, 2))
    unit = np.zeros((steps, levels, 2))
    width = np.zeros(steps)
    ambiguity = np.zeros(steps)
    zb_out = np.empty((steps, n))
    var = np.zeros((steps, 2, levels, functionals))
    a = np.empty(n)
    by = np.empty(n)
    for k in range(steps):
        dt = dts[k]
        if not np.isnan(dt):
            for lv in range(levels):
                for i in range(n):
                    a[i], beta = _zoh(lam[lv, i], dt)
                    by[i] = beta * b_y[lv, i]
                    for ch in range(channels):
                        z[ch, lv, i] = a[i] * z[ch, lv, i] + beta * inputs[k, ch]
                    free[lv, i] = a[i] * free[lv, i]
                for e in range(2):
                    s2 = s_lo[k] ** 2 if e == 0 else s_hi[k] ** 2
                    for p in range(count):
                        i, j = first[p], second[p]
                        cov[e, lv, p] = a[i] * a[j] * cov[e, lv, p] + s2 * (by[i] * by[j])
            for i in range(n):
                na, nb = _zoh(nominal[i], dt)
                z_bias[i] = na * z_bias[i] + nb * inputs[k, channels]
        zb_out[k] = z_bias
        for lv in range(levels):
            for f in range(2):
                lo_sum = hi_sum = free_sum = 0.0
                for i in range(n):
                    # the current channels (0, 1), then the surface channels (2, 3)
                    low_part, high_part = _signed(k_i[lv, f, i], z[0, lv, i], z[1, lv, i])
                    lo_sum += low_part
                    hi_sum += high_part
                    low_part, high_part = _signed(k_s[lv, f, i], z[2, lv, i], z[3, lv, i])
                    lo_sum += low_part
                    hi_sum += high_part
                    free_sum += c[lv, f, i] * free[lv, i]
                low[k, lv, f], high[k, lv, f], unit[k, lv, f] = lo_sum, hi_sum, free_sum
        for i in range(n):
            weight = abs(k_s[mid, 0, i])
            width[k] += weight * z[4, mid, i]
            ambiguity[k] += weight * z[5, mid, i]
        for e in range(2):
            for lv in range(levels):
                # four functionals (SOC and surface, each by the sign of its weights):
                # four independent sums side by side, each in the order of p
                t0 = t1 = t2 = t3 = 0.0
                for p in range(count):
                    entry = cov[e, lv, p]
                    t0 += squares[lv, p, 0] * entry
                    t1 += squares[lv, p, 1] * entry
                    t2 += squares[lv, p, 2] * entry
                    t3 += squares[lv, p, 3] * entry
                var[k, e, lv, 0], var[k, e, lv, 1] = t0, t1
                var[k, e, lv, 2], var[k, e, lv, 3] = t2, t3
    return low, high, unit, width, ambiguity, zb_out, var


@compiled
def gap_histories(gap_lam, dts, i_lo, i_hi, gap):  # pragma: no cover - compiled
    """The plant's gap modes driven by the current band's edges, one interval at a time.

    ``gap`` (shape (E, 2, M): ``eps`` extreme, current edge, mode) is advanced in place;
    returns its value after every sample (T, E, 2, M) and each interval's ``exp(lam dt)``
    and held-input gain (T, E, M; 1 and 0 where there is no interval).
    """
    steps = dts.size
    extremes, m = gap_lam.shape
    z = np.empty((steps, extremes, 2, m))
    ga = np.ones((steps, extremes, m))
    gb = np.zeros((steps, extremes, m))
    for k in range(steps):
        if not np.isnan(dts[k]):
            for e in range(extremes):
                for i in range(m):
                    a, b = _zoh(gap_lam[e, i], dts[k])
                    ga[k, e, i], gb[k, e, i] = a, b
                    gap[e, 0, i] = a * gap[e, 0, i] + b * i_lo[k]
                    gap[e, 1, i] = a * gap[e, 1, i] + b * i_hi[k]
        z[k] = gap
    return z, ga, gb


@compiled
def exponential_recursion(  # pragma: no cover - compiled (checked against an oracle)
    x: np.ndarray, beta: np.ndarray, last: np.ndarray
) -> np.ndarray:
    """``y_k = (1 - b_k) x_k + b_k y_(k-1)`` after each row of ``x`` (T, cells), from
    ``y_(-1) = last``."""
    rows, cells = x.shape
    y = np.empty((rows, cells))
    previous = last.copy()
    for k in range(rows):
        b = beta[k]
        for c in range(cells):
            previous[c] = (1.0 - b) * x[k, c] + b * previous[c]
            y[k, c] = previous[c]
    return y
