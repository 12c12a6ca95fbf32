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

import numpy as np
from scipy.linalg import expm

#: resolution of the sample intervals [s]
DT_RESOLUTION = 1e-6
#: samples per block of the blocked recursion (see DiscretisedLTI._propagate_blocked)
BLOCK = 48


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
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._power_cache: dict[float, np.ndarray] = {}

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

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
        intervals = inputs.shape[0]
        keys = np.round(np.asarray(dts, dtype=float) / DT_RESOLUTION)
        unique, index = np.unique(keys, return_inverse=True)
        pairs = [self(key * DT_RESOLUTION) for key in unique]
        if unique.size == 1 and x0.ndim == 1 and intervals >= 4 * BLOCK:
            ad, bd = pairs[0]
            return self._propagate_blocked(unique[0], x0, inputs @ bd.T)
        out = np.empty((intervals + 1, *x0.shape))
        out[0] = x0
        x = out[0]
        if unique.size == 1:
            ad, bd = pairs[0]
            forcing = np.einsum("ij,kj...->ki...", bd, inputs)
            for k in range(intervals):
                x = ad @ x + forcing[k]
                out[k + 1] = x
            return out
        for k in range(intervals):
            ad, bd = pairs[index[k]]
            x = ad @ x + bd @ inputs[k]
            out[k + 1] = x
        return out

    def _powers(self, key: float) -> np.ndarray:
        """``Ad^m`` for ``m = 0..BLOCK``, cached with the discretisation."""
        hit = self._power_cache.get(key)
        if hit is None:
            ad, _ = self(key * DT_RESOLUTION)
            hit = np.empty((BLOCK + 1, *ad.shape))
            hit[0] = np.eye(ad.shape[0])
            for m in range(BLOCK):
                hit[m + 1] = ad @ hit[m]
            self._power_cache[key] = hit
        return hit

    def _propagate_blocked(self, key: float, x0: np.ndarray, forcing: np.ndarray) -> np.ndarray:
        """Uniform-interval recursion in blocks of :data:`BLOCK` samples.

        Within block ``b``, ``x[bM + m] = Ad^m x[bM] + g_m`` where ``g`` is the
        block's zero-state response. All blocks' ``g`` are advanced together (one
        matrix product per step of the block), so the Python loop runs
        ``M + samples/M`` times instead of once per sample.
        """
        ad, _ = self(key * DT_RESOLUTION)
        powers = self._powers(key)
        n, intervals = x0.size, forcing.shape[0]
        blocks = -(-(intervals + 1) // BLOCK)
        padded = np.zeros((blocks * BLOCK, n))
        padded[:intervals] = forcing
        padded = padded.reshape(blocks, BLOCK, n)
        zero_state = np.empty((BLOCK + 1, blocks, n))
        zero_state[0] = 0.0
        for m in range(BLOCK):
            zero_state[m + 1] = zero_state[m] @ ad.T + padded[:, m]
        starts = np.empty((blocks, n))
        starts[0] = x0
        last = powers[BLOCK]
        for b in range(blocks - 1):
            starts[b + 1] = last @ starts[b] + zero_state[BLOCK, b]
        states = np.einsum("mij,bj->bmi", powers[:BLOCK], starts, optimize=True)
        states += zero_state[:BLOCK].transpose(1, 0, 2)
        return states.reshape(blocks * BLOCK, n)[: intervals + 1]
