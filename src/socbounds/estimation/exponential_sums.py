r"""Banks of first-order filters carried on a few shared rates, with what that loses bounded.

The certified engine's linear parts (:mod:`socbounds.estimation.certified`) are banks of
first-order filters: every output is a weighted sum of modes,

.. math::

    y(t) = \int_0^t h(t - s)\, u(s)\, ds, \qquad h(\tau) = \sum_i w_i e^{\lambda_i \tau},

with ``u`` held over each sample interval (the filters' zero-order-hold recursion is this
integral exactly, for any intervals). Carried mode by mode, a cell's state is every mode
of every ``eps`` level for every input (about 6 200 numbers with the noise covariance):
too much to follow thousands of cells. Two reductions keep what the bounds need:

**Inputs: one bank on shared rates.** A single-signed ``h`` (all ``w_i`` of one sign, as
the sign-split weights of a bound are) is fitted by a single-signed sum on rates
``nu_q`` shared by every level and output (:func:`shared_rates`: the slowest modes of
every group exactly, a geometric grid over the rest),
``h_r(tau) = sum_q rho_q exp(nu_q tau)``. A rate's filter weights the past positively, so
the state of each driven by the true input lies between those driven by the input
band's edges, as each mode's did; and the fit's loss is bounded by its L1 error,

.. math::

    |y - y_r| \le \|h - h_r\|_1 \sup |u|,

which :func:`fit_sum` returns with a margin (twice the trapezoid rule's value on a fine
grid, plus the exponentials' tails beyond it). The engine adds it to its bounds.

**Noise: the covariance on a grid of rates.** Zero-mean noise of standard deviation
``s_j`` on the input held over the interval ``dt_j`` before sample ``j`` gives the output
the variance :math:`\sum_j s_j^2 g_j^2`, with ``g_j = sum_i w_i f_i(j)`` and
:math:`f_i(j) = \beta_i(dt_j) e^{\lambda_i \tau_j} = \int_{\tau_j}^{\tau_j + dt_j}
e^{\lambda_i x} dx` (``tau_j`` the time since the sample). For a mode between two rates of
a grid, :math:`\lambda = \theta \mu_m + (1 - \theta) \mu_{m+1}`,
:math:`e^{\lambda x} \le \theta e^{\mu_m x} + (1 - \theta) e^{\mu_{m+1} x}` for every
``x >= 0`` (convexity of the exponential in its rate), so ``f_i <= theta f_m + (1 - theta)
f_(m+1)``; with the weights split by sign (``w_i >= 0``), ``0 <= g_j <= sum_m c_m f_m(j)``
(:func:`convex_split` gives ``c >= 0``) and the variance is at most ``c^T F c``, ``F`` the
exact covariance of the grid's rates driven by the noise (``M (M + 1)/2`` numbers per band
edge, shared by every level and output). It is an upper bound for any intervals and any
modes; with 10 rates on the paper's cell within 2-6 % of the exact standard deviation
at steady 1-60 s intervals (and a cell diffusing 20 times faster; more where the
intervals are mixed, docs/certified-bounds.md §4).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.optimize import nnls

#: points of the grid on which a fit is made and its L1 error integrated
FIT_POINTS = 2000
#: the grid's span: from this fraction of the fastest time constant to this many of the
#: slowest (beyond it the exponentials' tails are bounded in closed form)
FIT_START, FIT_END = 1e-3, 40.0
#: the trapezoid rule's value of the L1 error is taken this many times over
ERROR_MARGIN = 2.0


def shared_rates(groups: list[np.ndarray], grid: int, slowest: int) -> np.ndarray:
    """Rates shared by banks of modes: each group's ``slowest`` slowest modes exactly and
    ``grid`` rates spaced geometrically from the slowest mode of all to the fastest.

    The slow modes are kept exactly because they carry most of a bank's weight (a
    mode's gain is its weight over its rate): a grid alone, however fine, leaves a slow
    mode between two rates and its fit's error with it.
    """
    rates = np.concatenate([np.asarray(g, dtype=float).ravel() for g in groups])
    exact = [np.sort(np.asarray(g, dtype=float).ravel())[::-1][:slowest] for g in groups]
    return np.unique(np.concatenate([*exact, geometric_rates(rates, grid)]))


def _grid(lam: np.ndarray, rates: np.ndarray) -> np.ndarray:
    everything = np.concatenate([lam, rates])
    fastest, slowest = -everything.min(), -everything.max()
    return np.concatenate([[0.0], np.geomspace(FIT_START / fastest, FIT_END / slowest,
                                               FIT_POINTS)])


def fit_sum(lam: np.ndarray, weights: np.ndarray, rates: np.ndarray) -> tuple[np.ndarray, float]:
    r"""Residues on ``rates`` for :math:`h(\tau) = \sum_i w_i e^{\lambda_i \tau}` and a bound
    on the fit's L1 error.

    Parameters
    ----------
    lam : ndarray, shape (N,)
        The modes' rates (negative) [1/s].
    weights : ndarray, shape (N,)
        Their weights, all of one sign (zeros allowed).
    rates : ndarray, shape (R,)
        The shared rates (negative) [1/s].

    Returns
    -------
    residues : ndarray, shape (R,)
        Of the weights' sign (non-negative least squares on a grid of ``tau``, each
        point weighted by its share of the integral).
    error : float
        A bound on :math:`\int_0^\infty |h - h_r| d\tau`.
    """
    residues, errors = fit_sums(lam, np.asarray(weights, dtype=float)[None, :], rates)
    return residues[0], float(errors[0])


def fit_sums(lam: np.ndarray, weights: np.ndarray, rates: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`fit_sum` of several weight vectors of the same modes, ``weights`` of shape
    (K, N): residues (K, R) and errors (K,). Cached: an engine of the same cell and
    settings (a fleet's, a study's) fits once."""
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (lam, weights, rates)]
    residues, errors = _fit_sums(*(a.tobytes() for a in arrays), arrays[1].shape)
    return residues.copy(), errors.copy()


@lru_cache(maxsize=64)
def _fit_sums(lam_bytes: bytes, weights_bytes: bytes, rates_bytes: bytes,
              shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    lam, rates = np.frombuffer(lam_bytes), np.frombuffer(rates_bytes)
    weights = np.frombuffer(weights_bytes).reshape(shape)
    tau = _grid(lam, rates)
    root = np.sqrt(np.gradient(tau))
    modes = np.exp(np.outer(tau, lam))
    basis = np.exp(np.outer(tau, rates))
    scaled = basis * root[:, None]
    end = tau[-1]
    residues, errors = np.zeros((shape[0], rates.size)), np.zeros(shape[0])
    for k, w in enumerate(weights):
        if not np.any(w):
            continue
        sign = 1.0 if w.sum() > 0 else -1.0
        h = modes @ (sign * w)
        rho, _ = nnls(scaled, h * root, maxiter=50 * rates.size)
        miss = np.abs(h - basis @ rho)
        tails = (np.sum(np.abs(w) * np.exp(lam * end) / -lam)
                 + np.sum(rho * np.exp(rates * end) / -rates))
        errors[k] = ERROR_MARGIN * float(np.sum(0.5 * (miss[1:] + miss[:-1]) * np.diff(tau))) \
            + tails
        residues[k] = sign * rho
    return residues, errors


def geometric_rates(lam: np.ndarray, count: int) -> np.ndarray:
    """``count`` rates spaced geometrically over the modes ``lam`` (any shape), from the
    fastest to the slowest: the grid of :func:`convex_split` and the span of
    :func:`shared_rates`."""
    lam = np.asarray(lam, dtype=float)
    return np.sort(-np.geomspace(-lam.max(), -lam.min(), count))


def convex_split(lam: np.ndarray, weights: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """Each mode's weight shared between the two rates around it, by convexity (see the
    module's docstring): ``c`` (non-negative) with ``|sum_i w_i exp(lam_i x)| <= sum_m c_m
    exp(mu_m x)`` for every ``x >= 0``.

    Parameters
    ----------
    lam, weights : ndarray, shape (N,)
        The modes' rates and their weights, all of one sign.
    rates : ndarray, shape (M,)
        Increasing, spanning ``lam`` (:func:`geometric_rates`).
    """
    lam, weights = np.asarray(lam, dtype=float), np.abs(np.asarray(weights, dtype=float))
    # the grid's ends are the extreme modes' (they may differ in their last bit)
    lam = np.clip(lam, rates[0], rates[-1])
    upper = np.clip(np.searchsorted(rates, lam), 1, rates.size - 1)
    below, above = rates[upper - 1], rates[upper]
    theta = (above - lam) / (above - below)  # the share of the faster rate, below
    c = np.zeros(rates.size)
    np.add.at(c, upper - 1, weights * theta)
    np.add.at(c, upper, weights * (1.0 - theta))
    return c
