r"""Confidence intervals from the Jacobian, and which parameters the data cannot identify.

For a least-squares fit with residuals ``r`` (``N`` samples) and Jacobian ``J`` at
the optimum, the covariance of the parameters is ``s^2 (J^T J)^-1`` with ``s^2``
the residual variance. The residuals of a model fit to a measured record are not
independent (the model's error is smooth in time), so ``N`` overstates the
information: the variance is inflated by ``N / N_eff`` with the effective sample
size ``N_eff = N (1 - rho)/(1 + rho)``, ``rho`` the lag-1 autocorrelation of the
residuals (the AR(1) rule). Intervals are ``theta +- z sd`` (``z`` for 95 %), on
the scale the fit works on (log for the dynamic parameters: the interval is then a
factor).

A parameter is reported *not identified* when it ends at a bound of the search,
when its interval is wider than :data:`WIDE` (relative half-width, or a factor of
``1 + WIDE``), or when it is correlated with another beyond :data:`CORRELATED`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

#: two-sided confidence of the reported intervals
CONFIDENCE = 0.95
#: relative half-width beyond which a parameter counts as not identified
WIDE = 0.5
#: |correlation| beyond which two parameters count as not separately identified
CORRELATED = 0.99
#: a parameter this close to a bound (relative to the search range) is "at the bound"
AT_BOUND = 1e-3
#: the note of a parameter that ended there
AT_BOUND_NOTE = "at a bound of the search"


@dataclass(frozen=True)
class ParameterEstimate:
    """One fitted parameter with its 95 % interval and whether the data identify it."""

    name: str
    value: float
    lower: float
    upper: float
    identified: bool
    note: str
    unit: str = ""

    def to_dict(self) -> dict[str, object]:
        return {"value": self.value, "ci95": [self.lower, self.upper], "unit": self.unit,
                "identified": self.identified, "note": self.note}


def effective_samples(residual: np.ndarray) -> float:
    """``N (1 - rho)/(1 + rho)`` with ``rho`` the lag-1 autocorrelation (>= 0)."""
    r = np.asarray(residual, dtype=float) - np.mean(residual)
    n = r.size
    if n < 3 or not np.any(r):
        return float(n)
    rho = float(np.clip(np.dot(r[1:], r[:-1]) / np.dot(r, r), 0.0, 0.999))
    return max(n * (1.0 - rho) / (1.0 + rho), 1.0)


def intervals(
    names: Sequence[str],
    values: np.ndarray,
    residual: np.ndarray,
    jacobian: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    log_scale: bool = False,
    units: Sequence[str] | None = None,
    shown: Sequence[float] | None = None,
) -> tuple[list[ParameterEstimate], np.ndarray]:
    """Intervals and identifiability of fitted parameters.

    Parameters
    ----------
    values, lower, upper : ndarray
        The optimum and the search bounds, on the fit's scale (log if ``log_scale``).
    shown : sequence, optional
        The values to report (default ``values``, exponentiated on a log scale).

    Returns
    -------
    estimates : list of ParameterEstimate
    correlation : ndarray
        Correlation matrix of the parameters.
    """
    n, p = jacobian.shape
    dof = max(n - p, 1)
    s2 = float(np.dot(residual, residual)) / dof * n / effective_samples(residual)
    jtj = jacobian.T @ jacobian
    cov = s2 * np.linalg.pinv(jtj)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr = np.nan_to_num(corr)
    z = float(norm.ppf(0.5 + CONFIDENCE / 2))
    span = np.asarray(upper) - np.asarray(lower)
    out = []
    for k, name in enumerate(names):
        v = float(values[k])
        lo, hi = v - z * sd[k], v + z * sd[k]
        notes = []
        if min(v - lower[k], upper[k] - v) <= AT_BOUND * span[k]:
            notes.append(AT_BOUND_NOTE)
        if log_scale:  # (an unidentified parameter's interval may span every float)
            with np.errstate(over="ignore"):
                value, lo, hi = float(np.exp(v)), float(np.exp(lo)), float(np.exp(hi))
                wide = np.exp(z * sd[k]) - 1.0 > WIDE
        else:
            value = v
            wide = z * sd[k] > WIDE * abs(v) if v else True
            lo, hi = max(lo, float(lower[k])), min(hi, float(upper[k]))
        if shown is not None:
            value = float(shown[k])
        if wide:
            notes.append("interval wider than +-50 %")
        partners = [names[j] for j in range(p) if j != k and abs(corr[k, j]) > CORRELATED]
        if partners:
            notes.append(f"correlated with {', '.join(partners)} (|r| > {CORRELATED})")
        out.append(ParameterEstimate(
            name, value, lo, hi, not notes, "; ".join(notes) or "identified",
            (units[k] if units is not None else ""),
        ))
    return out, corr
