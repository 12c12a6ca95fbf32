r"""Compiled kernels of the observer's recursion (numba).

The observer and its four sensitivities advance, per sample interval ``k -> k + 1``
with the maps ``E, F, Gc, G1`` of that interval
(:class:`~socbounds.estimation.observer.SensitivitySystem`), as::

    chat = q S2 + gamma S3 + delta S4
    S1+ = E S1 + F chat + G1 [q I, gamma phi]
    S2+ = E S2 + Gc[:, 0] I
    S3+ = E S3 + Gc[:, 1] phi
    S4+ = E S4

A recursion over samples cannot be handed to BLAS one product at a time without a
Python call per sample; compiled, one sample costs about ``5 N^2`` multiply-adds and
no call at all. The loops run over the rows of the maps' transposes, so that the
innermost loop is an ``axpy`` over contiguous memory, which the compiler vectorises
without reordering any sum's terms beyond the order of ``j``. (One step of many cells,
the streaming update, is a matrix product across the cells: BLAS does that best, and
:meth:`~socbounds.estimation.observer.SensitivitySystem.step` leaves it to BLAS.)

numba is imported with this module, which the observer imports on first use (not at
``import socbounds``); the machine code is cached on disk (``cache=True``): the first
run on a machine compiles (a few seconds), later ones load it.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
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
