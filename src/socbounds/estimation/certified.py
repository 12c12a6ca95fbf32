r"""Certified interval bounds: what the first-order bounds leave out.

The paper's bounds (and their box hull) come from the first-order expansion
(eq. 53). They miss what follows, which ``mode="certified"`` adds; the derivation
and its assumptions are in ``docs/certified-bounds.md``.

1. **The current scale in the inversion.** A current-sensor gain error ``q`` scales
   the current the inversion should use as well as the one entering the particle:
   the observer at ``q`` inverts ``y_q = phi(V, q I)``. On the flat OCP plateaus
   this is far from negligible, and far from linear in ``q``.
2. **The nonlinearity in eps (and q) and the cross terms.** For fixed ``(eps, q)``
   the observer is affine in ``(gamma, delta)``: ``chat = q S2 + gamma S3[y_q] +
   delta S4``, so its range over the ``(gamma, delta)`` box is exact. That range is
   computed on a grid of ``(eps, q)`` levels spanning their bounds (one run of the
   column system per level); between levels the envelope deviates from its
   interpolation by at most ``h^2/8 |f''|`` per axis, estimated from the second
   differences of the grid and added as a margin.
3. **The bias of inverting a noisy voltage.** ``phi`` is strongly curved around the
   OCP steps, so zero-mean voltage noise gives a biased ``y``:
   ``b = E[phi(V + n, I)] - phi(V, I)`` (Gauss-Hermite quadrature at the
   observer's own, noise-filtered voltage). The observer is linear in ``y``; its
   response to ``b`` shifts the interval.
4. **The noise itself.** The fluctuation ``phi(V + n) - E[phi(V + n)]`` has a
   per-sample standard deviation ``s`` (same quadrature); through the observer it
   gives an output variance ``w^T P w`` with ``P+ = E P E^T + s^2 g g^T``
   (independent samples). The interval is widened by ``z`` standard deviations
   (``confidence`` two-sided, Gaussian quantile).
5. **A model-error allowance.** The observer's model (reduced SPM, finite
   differences) is not the cell: at nominal parameters and without noise its SOC
   differs from the full SPM's by 0.05-0.35 % where the output is observable
   (measured, see the docs). ``model_error`` (default 0.3 % SOC) widens both sides.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

from socbounds import defaults
from socbounds.cell.reduced import ReducedModel
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.observer import ObserverModel, held_inputs
from socbounds.lti import DT_RESOLUTION, interval_keys

#: Gauss-Hermite nodes for the noise expectations
_QUADRATURE = 9


@dataclass(frozen=True)
class CertifiedTerms:
    """The certified bounds on paper SOC and anode surface concentration, and their parts.

    Attributes
    ----------
    soc_lower, soc_upper, surf_lower, surf_upper : ndarray
        The bounds (surface in mol/m^3).
    parametric_width, noise_width, bias : ndarray
        SOC width from the parameter box (eps grid, exact in q, gamma, delta), the
        noise widening ``2 z sd`` and the bias of the SOC estimate, per sample (the
        model-error allowance adds ``2 model_error`` to the width).
    surf_bias : ndarray
        Bias of the surface concentration estimate [mol/m^3].
    """

    soc_lower: np.ndarray
    soc_upper: np.ndarray
    surf_lower: np.ndarray
    surf_upper: np.ndarray
    parametric_width: np.ndarray
    noise_width: np.ndarray
    bias: np.ndarray
    surf_bias: np.ndarray


def _second_difference_margin(values: np.ndarray, axis: int) -> np.ndarray:
    """``h^2/8 max|f''|`` along ``axis`` of a grid, from its second differences."""
    if values.shape[axis] < 3:
        return np.zeros(values.shape[2:])
    v = np.moveaxis(values, axis, 0)
    return np.abs(v[2:] - 2 * v[1:-1] + v[:-2]).max(0).max(0) / 8.0


def parametric_envelope(
    model: ObserverModel,
    bounds: Bounds,
    start: np.ndarray,
    current: np.ndarray,
    voltage: np.ndarray,
    dts: np.ndarray,
    functionals: np.ndarray,
    levels: int = 5,
) -> tuple[np.ndarray, np.ndarray]:
    """Range of output functionals of the observer over the whole parameter box.

    On a grid of ``(eps, q)`` levels the observer is run exactly, with the
    inversion at the scaled current, ``y_q = phi(V, q I)``; there it is affine in
    ``(gamma, delta)``: ``chat = q S2 + gamma S3[y_q] + delta S4``, whose range over
    the ``(gamma, delta)`` box is exact. Between grid levels the envelope deviates
    from its interpolation by at most ``h^2/8 |f''|`` per axis, estimated from the
    grid's second differences and added.

    Parameters
    ----------
    start : ndarray, shape (N, 3)
        Initial ``S2, S3, S4``.
    current, voltage : ndarray, shape (samples,)
        The measurement.
    functionals : ndarray, shape (N, k)
        Output functionals (columns: SOC weights, surface selector, ...).
    levels : int
        Levels per axis (>= 3 for the margin) spanning the eps and q bounds.

    Returns
    -------
    lower, upper : ndarray, shape (samples, k)
    """
    reduced = ReducedModel(model.cell)
    eps_grid = np.linspace(bounds.lower[0], bounds.upper[0], levels)
    q_grid = np.linspace(bounds.lower[1], bounds.upper[1], levels)
    lows = np.empty((levels, levels, current.size, functionals.shape[1]))
    highs = np.empty_like(lows)
    for j, q in enumerate(q_grid):
        y, _ = reduced.phi(voltage, q * current)
        inputs = held_inputs(current, y)
        for i, eps in enumerate(eps_grid):
            system = model.sensitivity_system(np.array([eps, 1.0, 1.0, 1.0]))
            a = np.einsum("tnc,nk->tkc", system.columns(start, inputs, dts), functionals)
            fixed = q * a[..., 0]
            lo = a[..., 1:] * bounds.lower[2:]
            hi = a[..., 1:] * bounds.upper[2:]
            lows[i, j] = fixed + np.minimum(lo, hi).sum(-1)
            highs[i, j] = fixed + np.maximum(lo, hi).sum(-1)
    margin = np.maximum(
        _second_difference_margin(lows, 0) + _second_difference_margin(lows, 1),
        _second_difference_margin(highs, 0) + _second_difference_margin(highs, 1),
    )
    return lows.min((0, 1)) - margin, highs.max((0, 1)) + margin


def inversion_noise(
    reduced: ReducedModel,
    voltage: np.ndarray,
    current: np.ndarray,
    noise_std: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Bias and standard deviation of ``phi(V + n, I)`` for ``n ~ N(0, noise_std^2)``."""
    z, weights = np.polynomial.hermite_e.hermegauss(_QUADRATURE)
    weights = weights / weights.sum()
    samples = np.stack([reduced.phi(voltage + noise_std * zk, current)[0] for zk in z])
    mean = weights @ samples
    sd = np.sqrt(np.maximum(weights @ (samples - mean) ** 2, 0.0))
    return mean - reduced.phi(voltage, current)[0], sd


def noise_response(
    model: ObserverModel,
    theta: np.ndarray,
    bias: np.ndarray,
    sd: np.ndarray,
    dts: np.ndarray,
    functionals: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The observer's response to the inversion bias, and the output standard deviation.

    Parameters
    ----------
    bias, sd : ndarray, shape (intervals,)
        Per held interval, the bias and standard deviation of ``phi``.
    functionals : ndarray, shape (N, k)

    Returns
    -------
    shift, std : ndarray, shape (samples, k)
    """
    system = model.sensitivity_system(theta)
    gamma = theta[2]
    unique, index = interval_keys(dts)
    blocks = [system.blocks(key * DT_RESOLUTION) for key in unique]
    n = model.n_radial
    x = np.zeros(n)
    cov = np.zeros((n, n))
    shift = np.zeros((dts.size + 1, functionals.shape[1]))
    var = np.zeros_like(shift)
    for k in range(dts.size):
        E, _, gc, _ = blocks[index[k]]
        g = gamma * gc[:, 1]
        x = E @ x + g * bias[k]
        cov = E @ cov @ E.T + np.outer(g, g) * sd[k] ** 2
        shift[k + 1] = x @ functionals
        var[k + 1] = np.einsum("nk,nm,mk->k", functionals, cov, functionals)
    return shift, np.sqrt(var)


def certified_terms(
    model: ObserverModel,
    theta: np.ndarray,
    bounds: Bounds,
    start: np.ndarray,
    current: np.ndarray,
    voltage: np.ndarray,
    dts: np.ndarray,
    estimated_voltage: np.ndarray,
    noise_std: float,
    confidence: float = defaults.CONFIDENCE,
    levels: int = 5,
    model_error: float = defaults.MODEL_ERROR,
) -> CertifiedTerms:
    """Certified bounds on paper SOC and surface concentration (see module docstring).

    Parameters
    ----------
    start : ndarray, shape (N, 3)
        Initial ``S2, S3, S4`` of the observer.
    current, voltage : ndarray, shape (samples,)
        The measurement.
    estimated_voltage : ndarray, shape (samples,)
        The nominal observer's voltage estimate (the noise-filtered operating point
        at which the inversion bias is evaluated).
    noise_std : float
        Standard deviation [V] of the voltage noise (for noise bounded by ``b``,
        pass ``b``: bounded zero-mean noise is sub-Gaussian with scale ``b``).
    confidence : float
        Two-sided coverage of the noise widening.
    model_error : float
        Allowance for the observer model's own error, in paper SOC (applied to the
        surface stoichiometry too).
    """
    functionals = np.stack([model.soc_weights, np.eye(model.n_radial)[-1]], axis=1)
    lo, hi = parametric_envelope(model, bounds, start, current, voltage, dts, functionals,
                                 levels)
    reduced = ReducedModel(model.cell)
    if noise_std > 0:
        bias, sd = inversion_noise(reduced, estimated_voltage, current, noise_std)
        shift, std = noise_response(model, theta, bias[1:], sd[1:], dts, functionals)
    else:
        shift = std = np.zeros_like(lo)
    z = float(norm.ppf(0.5 + confidence / 2.0))
    allowance = model_error * np.array([1.0, model.cell.c_max_n])
    lower = lo - shift - z * std - allowance
    upper = hi - shift + z * std + allowance
    return CertifiedTerms(
        soc_lower=lower[:, 0],
        soc_upper=upper[:, 0],
        surf_lower=lower[:, 1],
        surf_upper=upper[:, 1],
        parametric_width=hi[:, 0] - lo[:, 0],
        noise_width=2.0 * z * std[:, 0],
        bias=shift[:, 0],
        surf_bias=shift[:, 1],
    )
