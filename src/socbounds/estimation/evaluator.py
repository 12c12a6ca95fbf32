"""From stacked sensitivity states to estimates and bounds, batch or one sample.

The evaluator is what :func:`~socbounds.estimation.estimate.estimate` and
:class:`~socbounds.estimation.streaming.IntervalObserver` share: the output inversion
``phi(V, I)`` with its flags, and the per-sample estimates of SOC, surface
stoichiometry and voltage with their bounds in the chosen mode.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from socbounds.cell.reduced import reduced_model
from socbounds.estimation.bounds import Bounds, integrated_interval, interval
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
        self.theta = theta
        self.bounds = bounds
        self.mode = mode
        self.weights = model.soc_weights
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
        checked. All arguments are per row.
        """
        out = np.zeros(np.shape(y), dtype=np.int64)
        if self.mode == "certified":
            return out
        far = (np.abs(y - predicted) > AMBIGUITY_MIN * self.model.cell.c_max_n) \
            & ((flags & Flag.VOLTAGE_CLAMPED) == 0)
        rows = np.flatnonzero(far)
        if rows.size:
            # the last point next to y may share its root's sign either way: not used
            t = np.linspace(0.0, 1.0, AMBIGUITY_POINTS + 1)[:-2]
            c = predicted[rows, None] + t[None, :] * (y[rows] - predicted[rows])[:, None]
            f = self.reduced.h(np.clip(c, *self.c_range), current[rows, None]) \
                - voltage[rows, None]
            s = np.sign(np.where(np.abs(f) < AMBIGUITY_MARGIN, 0.0, f))
            mixed = (s.max(1) > 0) & (s.min(1) < 0)
            out[rows[mixed]] = Flag.INVERSION_AMBIGUOUS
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
        estimates are corrected for the inversion bias they carry.
        """
        n = self.model.n_radial
        sens = np.moveaxis(states.reshape(states.shape[0], 4, n), 1, 0)  # (4, T, N)
        _, q, gamma, delta = self.theta
        chat = q * sens[1] + gamma * sens[2] + delta * sens[3]
        w, c_max = self.weights, self.model.cell.c_max_n
        soc, surface = chat @ w, chat[:, -1]
        if certified is None:
            mode = "hull" if self.mode == "certified" else self.mode
            soc_lo, soc_hi = integrated_interval(soc, sens, w, self.theta, self.bounds, mode)
            c_lo, c_hi = interval(surface, sens[:, :, -1], self.theta, self.bounds, mode)
        else:
            soc_lo, soc_hi = certified.soc_lower, certified.soc_upper
            c_lo, c_hi = certified.surf_lower, certified.surf_upper
            # the bias-corrected nominal estimate, inside the certified interval
            soc = np.clip(soc - certified.bias, soc_lo, soc_hi)
            surface = np.clip(surface - certified.surf_bias, c_lo, c_hi)
            flags = certified.flags
        surf = np.stack([surface, c_lo, c_hi])
        surf_clipped = np.clip(surf, *self.c_range)
        socs = np.stack([soc, soc_lo, soc_hi])
        socs_clipped = np.clip(socs, 0.0, 1.0)
        clipped = (surf_clipped != surf).any(0) | (socs_clipped != socs).any(0)
        # h is not monotone everywhere under load: bound it over the whole interval
        span = np.linspace(surf_clipped[1], surf_clipped[2], _VOLTAGE_POINTS)
        v_span = self.reduced.h(span, current)
        v = self.reduced.h(surf_clipped[0], current)
        out = {
            "soc": socs_clipped[0],
            "soc_lower": socs_clipped[1],
            "soc_upper": socs_clipped[2],
            "voltage": v,
            "voltage_lower": np.minimum(v_span.min(0), v),
            "voltage_upper": np.maximum(v_span.max(0), v),
            "x_surf": surf_clipped[0] / c_max,
            "x_surf_lower": surf_clipped[1] / c_max,
            "x_surf_upper": surf_clipped[2] / c_max,
            "flags": flags | np.where(clipped, Flag.BOUNDS_CLIPPED, 0),
            "concentration": chat / self.model.r,
        }
        cell_socs = self.reduced.cell_soc(socs_clipped)
        cell_clipped = np.clip(cell_socs, 0.0, 1.0)
        out["flags"] |= np.where((cell_clipped != cell_socs).any(0), Flag.BOUNDS_CLIPPED, 0)
        for key, values in zip(("soc", "soc_lower", "soc_upper"), cell_clipped, strict=True):
            out["cell_" + key] = values
        out["sensitivity"] = dict(zip(THETA_NAMES, sens @ w, strict=True))
        return out

