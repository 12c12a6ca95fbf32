"""From stacked sensitivity states to estimates and bounds, batch or one sample.

The evaluator is what :func:`~socbounds.estimation.estimate.estimate` and
:class:`~socbounds.estimation.streaming.IntervalObserver` share: the output inversion
``phi(V, I)`` with its flags, and the per-sample estimates of SOC, surface
stoichiometry and voltage with their bounds in the chosen mode.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np

from socbounds.cell.reduced import reduced_model
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.certified import CertifiedTerms
from socbounds.estimation.flags import Flag
from socbounds.estimation.observer import THETA_NAMES, ObserverModel

#: points at which h is evaluated across the surface interval for the voltage bounds
_VOLTAGE_POINTS = 9
#: inversions this close to the observer's prediction (stoichiometry) are not checked
#: for a nearer root; the segment between them is sampled at this many points; a sign
#: change counts from this margin [V] on
AMBIGUITY_MIN = 0.02
AMBIGUITY_POINTS = 16
AMBIGUITY_MARGIN = 1e-4


class Evaluator:
    """Turns stacked sensitivity states into estimates and bounds (batch or one sample)."""

    def __init__(
        self, model: ObserverModel, theta: np.ndarray, bounds: Bounds, mode: str
    ) -> None:
        self.model = model
        self.reduced = reduced_model(model.cell)
        self.theta = np.ascontiguousarray(theta, dtype=float)
        self.bounds = bounds
        self.mode = mode
        self.weights = np.ascontiguousarray(model.soc_weights, dtype=float)
        c_max = model.cell.c_max_n
        self.c_range = (self.reduced.x_n_range[0] * c_max, self.reduced.x_n_range[1] * c_max)

    def invert(self, voltage: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``phi(V, I)`` and the clamping flag (ambiguity needs the state: :meth:`ambiguity`)."""
        c, clamped = self.reduced.phi(voltage, current)
        return c, np.where(clamped, Flag.VOLTAGE_CLAMPED, 0)

    def predicted_surface(self, states: np.ndarray) -> np.ndarray:
        """The observer's surface concentration in stacked states of shape (rows, 4 N)."""
        n = self.model.n_radial
        _, q, gamma, delta = self.theta
        return states.reshape(-1, 4, n)[:, 1:, -1] @ np.array([q, gamma, delta])

    def ambiguity(
        self,
        predicted: np.ndarray,
        y: np.ndarray,
        voltage: np.ndarray,
        current: np.ndarray,
        flags: np.ndarray,
    ) -> np.ndarray:
        """:attr:`Flag.INVERSION_AMBIGUOUS` where another root is nearer the prediction.

        For the paper and hull modes. A sample's inversion ``y`` is checked against
        the observer's surface concentration before the sample (``predicted``, what the
        observer expects): if ``h(., I) - V`` changes sign (by more than
        :data:`AMBIGUITY_MARGIN` either way) strictly between the two, a root nearer
        the prediction exists and the one used may be on the wrong branch. Inversions
        within :data:`AMBIGUITY_MIN` of the prediction and clamped ones are not
        checked. All arguments are per row (compiled:
        :mod:`socbounds.estimation.evaluation_kernels`).
        """
        out = np.zeros(np.shape(y), dtype=np.int64)
        if self.mode == "certified":
            return out
        from socbounds.estimation.evaluation_kernels import mixed_signs, segment_points

        rows, at = segment_points(
            *(np.ascontiguousarray(a, dtype=float) for a in (predicted, y)),
            np.ascontiguousarray(flags, dtype=np.int64), int(Flag.VOLTAGE_CLAMPED),
            AMBIGUITY_MIN * self.model.cell.c_max_n, *self.c_range, AMBIGUITY_POINTS)
        if rows.size:
            off = self.reduced.h_rows(at, current[rows]) - voltage[rows, None]
            out[rows[mixed_signs(off, AMBIGUITY_MARGIN)]] = Flag.INVERSION_AMBIGUOUS
        return out

    def evaluate(
        self,
        states: np.ndarray,
        current: np.ndarray,
        flags: np.ndarray,
        certified: CertifiedTerms | None = None,
    ) -> dict[str, Any]:
        """Estimates and bounds from states of shape (samples, 4 N).

        With ``certified`` terms the bounds are those, and the SOC and surface
        estimates are corrected for the inversion bias they carry. Per sample in compiled
        code (:mod:`socbounds.estimation.evaluation_kernels`), but for ``h``, which the
        reduced model evaluates.
        """
        from socbounds.estimation.evaluation_kernels import first_order_rows, span_points

        mode = "hull" if self.mode == "certified" else self.mode
        values, chat = first_order_rows(
            np.ascontiguousarray(states, dtype=float), self.theta, self.weights,
            self._deviations[0], self._deviations[1], mode == "hull")
        if certified is not None:
            soc_lo, soc_hi = certified.soc_lower, certified.soc_upper
            c_lo, c_hi = certified.surf_lower, certified.surf_upper
            # the bias-corrected nominal estimate, inside the certified interval
            values[:, 0] = np.clip(values[:, 0] - certified.bias, soc_lo, soc_hi)
            values[:, 3] = np.clip(values[:, 3] - certified.surf_bias, c_lo, c_hi)
            values[:, 1], values[:, 2], values[:, 4], values[:, 5] = soc_lo, soc_hi, c_lo, c_hi
            flags = certified.flags
        clipped_values, clipped, at = span_points(values, *self.c_range,
                                                  self.model.cell.c_max_n, _VOLTAGE_POINTS)
        # h is not monotone everywhere under load: bound it over the whole interval
        volts = self.reduced.h_rows(at, current)
        cell_socs = self.reduced.cell_soc(clipped_values[:, :3])
        cell_clipped = np.clip(cell_socs, 0.0, 1.0)
        clipped |= (cell_clipped != cell_socs).any(1)
        # each output its own contiguous array (a column view would keep its whole table)
        out = dict(zip(("soc", "soc_lower", "soc_upper", "x_surf", "x_surf_lower",
                        "x_surf_upper"), np.ascontiguousarray(clipped_values.T), strict=True))
        out.update(zip(("cell_soc", "cell_soc_lower", "cell_soc_upper"),
                       np.ascontiguousarray(cell_clipped.T), strict=True))
        out.update(voltage=volts[:, 0].copy(), voltage_lower=volts.min(1),
                   voltage_upper=volts.max(1),
                   flags=flags | np.where(clipped, Flag.BOUNDS_CLIPPED, 0),
                   concentration=chat / self.model.r,
                   sensitivity=dict(zip(THETA_NAMES, np.ascontiguousarray(values[:, 6:].T),
                                        strict=True)))
        return out

    @cached_property
    def _deviations(self) -> tuple[np.ndarray, np.ndarray]:
        """``theta_lo - theta_0`` and ``theta_hi - theta_0``."""
        return (np.ascontiguousarray(self.bounds.lower - self.theta, dtype=float),
                np.ascontiguousarray(self.bounds.upper - self.theta, dtype=float))
