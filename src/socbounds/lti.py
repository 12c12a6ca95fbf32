"""Exact zero-order-hold discretisation of linear time-invariant systems.

Both the plant and the observer (with its sensitivities) are LTI systems
``dx/dt = A x + B u`` whose input ``u`` is held constant between samples. Over an
interval ``dt`` the exact solution is ``x+ = Ad x + Bd u`` with::

    expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]

(Van Loan). The Pade approximant behind :func:`scipy.linalg.expm` is a rational
function of ``A``, so linear invariants such as the lithium inventory survive the
discretisation to round-off. Each distinct ``dt`` is discretised once and cached;
intervals are resolved to 1 us, so that timestamps carrying float noise
(0.9975750006 s, 0.9975749998 s, ...) share one discretisation.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

#: resolution of the sample intervals [s]
DT_RESOLUTION = 1e-6
#: at most this many distinct intervals are discretised (see :func:`interval_keys`)
MAX_DISTINCT = 128
#: samples per block of the blocked recursion (see :func:`recurse`)
BLOCK = 48


class BoundedCache(OrderedDict):
    """A dict that forgets its least recently used entries beyond ``maxsize``."""

    def __init__(self, maxsize: int = 2 * 128) -> None:
        super().__init__()
        self.maxsize = maxsize

    def get(self, key, default=None):
        if key in self:
            self.move_to_end(key)
            return self[key]
        return default

    def __setitem__(self, key, value) -> None:
        super().__setitem__(key, value)
        self.move_to_end(key)
        while len(self) > self.maxsize:
            self.popitem(last=False)


def interval_keys(dts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct sample intervals and, per interval, the index of its distinct value.

    Keys are integer multiples of :data:`DT_RESOLUTION` (1 us). A log whose
    timestamps jitter would make nearly every interval distinct, and each distinct
    interval costs a discretisation and its memory: the resolution is coarsened
    (10 us, 100 us, 1 ms, 10 ms) until at most :data:`MAX_DISTINCT` values remain.
    A 1 ms rounding of a 1 s interval changes the map by ~1e-5 relative, well below
    timestamp accuracy.
    """
    keys = np.round(np.asarray(dts, dtype=float) / DT_RESOLUTION)
    for step in (1.0, 10.0, 100.0, 1e3, 1e4):
        unique, index = np.unique(np.round(keys / step) * step, return_inverse=True)
        if unique.size <= MAX_DISTINCT:
            break
    return unique, index


def matrix_powers(ad: np.ndarray, count: int = BLOCK) -> np.ndarray:
    """``ad^m`` for ``m = 0..count``, shape (count + 1, n, n)."""
    powers = np.empty((count + 1, *ad.shape))
    powers[0] = np.eye(ad.shape[0])
    for m in range(count):
        powers[m + 1] = ad @ powers[m]
    return powers


def recurse(
    ad: np.ndarray, forcing: np.ndarray, x0: np.ndarray, powers: np.ndarray | None = None
) -> np.ndarray:
    """All states of ``x[k+1] = ad x[k] + forcing[k]`` from ``x[0] = x0``.

    With ``powers`` (from :func:`matrix_powers`) long runs go in blocks of
    ``M = BLOCK`` samples: within block ``b``, ``x[bM + m] = ad^m x[bM] + g_m``
    where ``g`` is the block's zero-state response. All blocks' ``g`` advance
    together (one matrix product per step of the block), so the Python loop runs
    ``M + samples/M`` times instead of once per sample.

    Parameters
    ----------
    ad : ndarray, shape (n, n)
    forcing : ndarray, shape (intervals, n, ...)
    x0 : ndarray, shape (n, ...)
    powers : ndarray, shape (BLOCK + 1, n, n), optional

    Returns
    -------
    ndarray, shape (intervals + 1, n, ...)
    """
    intervals = forcing.shape[0]
    if powers is None or intervals < 4 * BLOCK:
        if x0.ndim > 2:  # ad @ x would contract the wrong axis of a (n, a, b) state
            flat = recurse(ad, forcing.reshape(intervals, x0.shape[0], -1),
                           x0.reshape(x0.shape[0], -1))
            return flat.reshape(intervals + 1, *x0.shape)
        out = np.empty((intervals + 1, *x0.shape))
        out[0] = x = x0
        for k in range(intervals):
            x = ad @ x + forcing[k]
            out[k + 1] = x
        return out
    # layout (n, block, column): each step of the blocks' zero-state responses is one
    # matrix product of ad with an (n, blocks * columns) matrix
    n, tail = x0.shape[0], x0.shape[1:]
    cols = int(np.prod(tail, dtype=int))
    blocks = -(-(intervals + 1) // BLOCK)
    padded = np.zeros((blocks * BLOCK, n, cols))
    padded[:intervals] = forcing.reshape(intervals, n, cols)
    padded = np.ascontiguousarray(padded.reshape(blocks, BLOCK, n, cols).transpose(1, 2, 0, 3))
    zero_state = np.zeros((BLOCK + 1, n, blocks, cols))
    for m in range(BLOCK):
        np.matmul(ad, zero_state[m].reshape(n, blocks * cols),
                  out=zero_state[m + 1].reshape(n, blocks * cols))
        zero_state[m + 1] += padded[m]
    starts = np.empty((n, blocks, cols))
    starts[:, 0] = x0.reshape(n, cols)
    last = powers[BLOCK]
    for b in range(blocks - 1):
        starts[:, b + 1] = last @ starts[:, b] + zero_state[BLOCK, :, b]
    stacked = np.ascontiguousarray(powers[:BLOCK]).reshape(BLOCK * n, n)  # rows (m, i)
    free = (stacked @ starts.reshape(n, blocks * cols)).reshape(BLOCK, n, blocks, cols)
    free += zero_state[:BLOCK]
    # (M, n, blocks, cols) -> (blocks, M, n, cols) -> (samples, n, *tail)
    states = free.transpose(2, 0, 1, 3).reshape(blocks * BLOCK, n, cols)
    return states[: intervals + 1].reshape(intervals + 1, n, *tail)


def step_through(
    maps: list[tuple[np.ndarray, np.ndarray]],
    index: np.ndarray,
    x0: np.ndarray,
    inputs: np.ndarray,
) -> np.ndarray:
    """States of ``x[k+1] = Ad x[k] + Bd u[k]`` with ``(Ad, Bd) = maps[index[k]]``."""
    out = np.empty((inputs.shape[0] + 1, *x0.shape))
    out[0] = x = x0
    for k in range(inputs.shape[0]):
        ad, bd = maps[index[k]]
        x = ad @ x + bd @ inputs[k]
        out[k + 1] = x
    return out


class DiscretisedLTI:
    """Cache of ``(Ad, Bd)`` per sample interval for ``dx/dt = A x + B u``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    invariants : ndarray, shape (k, n), optional
        Rows ``W`` with ``W A = 0`` (conserved linear functionals). The discrete
        maps are corrected (least-norm, rank k) so that ``W Ad = W`` and
        ``W Bd = W B dt`` hold to round-off: scaling and squaring of a stiff ``A``
        would otherwise let them drift by ~1e-14 per step.
    """

    def __init__(
        self, A: np.ndarray, B: np.ndarray, invariants: np.ndarray | None = None
    ) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.invariants = None if invariants is None else np.atleast_2d(invariants)
        self._cache: BoundedCache = BoundedCache()
        self._powers: BoundedCache = BoundedCache(8)

    def __call__(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Ad, Bd)`` for the interval ``dt`` [s] (resolved to :data:`DT_RESOLUTION`)."""
        key = round(float(dt) / DT_RESOLUTION)
        hit = self._cache.get(key)
        if hit is None:
            dt = key * DT_RESOLUTION
            n, m = self.B.shape
            aug = np.zeros((n + m, n + m))
            aug[:n, :n] = self.A * dt
            aug[:n, n:] = self.B * dt
            from scipy.linalg import expm

            e = expm(aug)
            ad, bd = e[:n, :n], e[:n, n:]
            if self.invariants is not None:
                W = self.invariants
                lift = np.linalg.solve(W @ W.T, W).T  # least-norm right inverse of W
                ad = ad + lift @ (W - W @ ad)
                bd = bd + lift @ (W @ self.B * dt - W @ bd)
            hit = (np.ascontiguousarray(ad), np.ascontiguousarray(bd))
            self._cache[key] = hit
        return hit

    def powers(self, dt: float) -> np.ndarray:
        """``Ad(dt)^m`` for ``m = 0..BLOCK``, cached with the discretisation."""
        key = round(float(dt) / DT_RESOLUTION)
        if key not in self._powers:
            self._powers[key] = matrix_powers(self(dt)[0])
        return self._powers[key]

    def propagate(self, x0: np.ndarray, inputs: np.ndarray, dts: np.ndarray) -> np.ndarray:
        """States at every sample: ``x[0] = x0``, ``x[k+1] = Ad(dt_k) x[k] + Bd(dt_k) u[k]``.

        Parameters
        ----------
        x0 : ndarray, shape (n,) or (n, cells)
            Initial state (a column per cell to run many at once).
        inputs : ndarray, shape (intervals, m) or (intervals, m, cells)
            Input held over each interval ``k -> k + 1``.
        dts : ndarray, shape (intervals,)
            Interval lengths [s].

        Returns
        -------
        ndarray, shape (intervals + 1, n) or (intervals + 1, n, cells)
        """
        x0 = np.asarray(x0, dtype=float)
        unique, index = interval_keys(dts)
        if unique.size == 1:
            dt = unique[0] * DT_RESOLUTION
            ad, bd = self(dt)
            forcing = np.einsum("ij,kj...->ki...", bd, inputs)
            return recurse(ad, forcing, x0, self.powers(dt))
        return step_through([self(key * DT_RESOLUTION) for key in unique], index, x0, inputs)
