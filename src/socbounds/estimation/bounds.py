r"""Interval bounds from sensitivities (paper eqs. 53-57, docs/model.md §10).

The first-order expansion (eq. 53) around the observer's parameters ``theta_0``::

    chat(theta) ~= chat(theta_0) + sum_i S_i (theta_i - theta_0_i)

is exact in ``q``, ``gamma`` and ``delta`` (the observer is affine in them) and
first-order in ``eps``. Over the box ``theta_lo <= theta <= theta_hi``:

- ``mode="paper"`` (the published, symmetric form of eqs. 55-56)::

      lower = chat - sum |S_i| |theta_lo_i - theta_0_i|
      upper = chat + sum |S_i| |theta_hi_i - theta_0_i|

- ``mode="hull"`` (the exact range of eq. 53 over the box)::

      lower = chat + sum min(S_i (theta_lo_i - theta_0_i), S_i (theta_hi_i - theta_0_i))
      upper = chat + sum max(...)

  For a symmetric range both agree; for an asymmetric one (``delta`` in [0, 3.3])
  with a negative sensitivity the paper's form misses part of the range.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from socbounds.checks import real_number
from socbounds.errors import ParameterError
from socbounds.estimation.observer import THETA_NAMES

if TYPE_CHECKING:
    import pandas as pd

#: the first-order interval forms (the certified one lives in socbounds.estimation.certified)
FIRST_ORDER_MODES = ("paper", "hull")


@dataclass(frozen=True)
class Bounds:
    """Box of the uncertain observer parameters ``(eps, q, gamma, delta)``.

    Parameters
    ----------
    lower, upper : mapping or sequence
        Lower and upper bound per parameter, in :data:`THETA_NAMES` order when a
        sequence.
    """

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        lo, hi = (self._as_array(v, side) for v, side in ((self.lower, "lower"),
                                                            (self.upper, "upper")))
        for name, a, b in zip(THETA_NAMES, lo, hi, strict=True):
            if not a <= b:
                raise ParameterError(
                    f"bounds out of order for {name}: lower {float(a)!r} > upper {float(b)!r}"
                )
        if lo[0] <= 0:
            raise ParameterError(f"the lower bound of eps must be > 0, got {float(lo[0])!r}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @staticmethod
    def _as_array(values: Mapping[str, float] | np.ndarray, side: str) -> np.ndarray:
        if isinstance(values, Mapping):
            unknown = set(values) - set(THETA_NAMES)
            if unknown or len(values) != 4:
                raise ParameterError(
                    f"{side} bounds need exactly the keys {list(THETA_NAMES)}, got {list(values)}"
                )
            items = [values[name] for name in THETA_NAMES]
        else:
            raw = np.asarray(values, dtype=object) if not isinstance(values, np.ndarray) \
                else values
            if raw.shape != (4,):
                raise ParameterError(f"{side} bounds need 4 values (eps, q, gamma, delta)")
            items = list(raw)
        # (a string or a boolean is not a bound, nor a complex number)
        return np.array([real_number(v, f"{side} bound of {name}")
                         for name, v in zip(THETA_NAMES, items, strict=True)])

    @classmethod
    def paper(cls) -> Bounds:
        """The paper's box: +-10 % on eps, q, gamma and delta in [0, 3.3]."""
        return cls(np.array([0.9, 0.9, 0.9, 0.0]), np.array([1.1, 1.1, 1.1, 3.3]))

    def contains(self, theta: np.ndarray) -> bool:
        """Whether ``theta`` lies in the box."""
        theta = np.asarray(theta, dtype=float)
        return bool(np.all(self.lower <= theta) and np.all(theta <= self.upper))

    def vertices(self) -> np.ndarray:
        """The 16 corners of the box, shape (16, 4)."""
        grids = np.meshgrid(*zip(self.lower, self.upper, strict=True), indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=1)

    def to_dict(self) -> dict[str, list[float]]:
        return {name: [float(a), float(b)] for name, a, b in
                zip(THETA_NAMES, self.lower, self.upper, strict=True)}


def _deviations(bounds: Bounds, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``theta_lo - theta0`` and ``theta_hi - theta0``."""
    theta0 = np.asarray(theta0, dtype=float)
    return (np.ascontiguousarray(bounds.lower - theta0, dtype=float),
            np.ascontiguousarray(bounds.upper - theta0, dtype=float))


def _hull(mode: str) -> bool:
    if mode not in FIRST_ORDER_MODES:
        raise ParameterError(f"mode must be one of {FIRST_ORDER_MODES}, got {mode!r}")
    return mode == "hull"


def interval(
    nominal: np.ndarray,
    sensitivities: np.ndarray,
    theta0: np.ndarray,
    bounds: Bounds,
    mode: str = "paper",
) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bound of a quantity from its sensitivities.

    Computed per element in compiled code
    (:func:`socbounds.estimation.evaluation_kernels.interval_offsets`, the formulas the
    estimator runs).

    Parameters
    ----------
    nominal : ndarray, shape (...)
        The estimate at ``theta0``.
    sensitivities : ndarray, shape (4, ...)
        ``d nominal / d theta_i``, in :data:`THETA_NAMES` order.
    theta0 : ndarray, shape (4,)
        Parameters at which the observer ran.
    bounds : Bounds
    mode : {"paper", "hull"}

    Returns
    -------
    lower, upper : ndarray, shape (...)
    """
    from socbounds.estimation.evaluation_kernels import interval_offsets

    hull = _hull(mode)
    sens = np.asarray(sensitivities, dtype=float)
    rows = np.ascontiguousarray(sens).reshape(4, -1)
    # the offsets over the sensitivities' own shape, then added to the nominal (they
    # broadcast against each other as numpy broadcasts)
    down, up = interval_offsets(rows, *_deviations(bounds, theta0), hull)
    return nominal + down.reshape(sens.shape[1:]), nominal + up.reshape(sens.shape[1:])


def integrated_interval(
    nominal: np.ndarray,
    sensitivities: np.ndarray,
    weights: np.ndarray,
    theta0: np.ndarray,
    bounds: Bounds,
    mode: str = "paper",
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of ``weights @ c`` when ``c`` is bounded pointwise by :func:`interval`.

    With non-negative weights (the SOC quadrature) the bound of the integral is the
    integral of the pointwise bounds. Since ``theta_lo <= theta_hi``,
    ``min(S d_lo, S d_hi)`` is ``S d_lo`` where ``S >= 0`` and ``S d_hi`` where
    ``S < 0``, so only the weighted positive and negative parts of each ``S_i`` are
    needed, not the pointwise bounds themselves. Compiled
    (:func:`socbounds.estimation.evaluation_kernels.integrated_offsets`).

    Parameters
    ----------
    nominal : ndarray, shape (...)
        ``weights @ c`` at ``theta0``.
    sensitivities : ndarray, shape (4, ..., N)
        Pointwise sensitivities of ``c``.
    weights : ndarray, shape (N,)
        Non-negative quadrature weights.
    """
    from socbounds.estimation.evaluation_kernels import integrated_offsets

    hull = _hull(mode)
    sens = np.asarray(sensitivities, dtype=float)
    n = sens.shape[-1]
    rows = np.ascontiguousarray(sens).reshape(4, -1, n)
    down, up = integrated_offsets(rows, np.ascontiguousarray(weights, dtype=float),
                                  *_deviations(bounds, theta0), hull)
    shape = sens.shape[1:-1]
    return nominal + down.reshape(shape), nominal + up.reshape(shape)


def sensitivity_ranking(time: np.ndarray, sensitivity: Mapping[str, np.ndarray]) -> pd.Series:
    """Paper eq. 57: ``S_rank_i = (1/T) integral_0^T |S_i| dt``, largest first.

    Parameters
    ----------
    time : ndarray
        Sample times [s].
    sensitivity : mapping
        Per parameter, the sensitivity time series (here dSOC/dtheta_i).
    """
    span = time[-1] - time[0]
    ranks = {}
    for name, s in sensitivity.items():
        ranks[name] = (
            float(np.trapezoid(np.abs(s), time) / span) if span > 0 else float(abs(s[0]))
        )
    import pandas as pd

    series = pd.Series(ranks, name="S_rank").sort_values(ascending=False)
    series.index.name = "parameter"
    return series
