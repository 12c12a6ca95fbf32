"""Interval SOC estimation from current and voltage: batch and streaming.

:func:`estimate` runs the whole pipeline on a :class:`~socbounds.Measurement`:
output inversion ``phi(V, I)``, the backstepping observer and its four sensitivity
systems (one LTI system, discretised once per distinct sample interval), the
interval bounds on concentration, SOC and voltage, and the sensitivity ranking.
:class:`IntervalObserver` does the same one sample at a time (``update``), for live
telemetry; both give the same numbers.

Sample ``k``'s current flowed over ``(t_{k-1}, t_k]`` and its voltage is read at
``t_k``; the observer holds ``(I_k, phi(V_k, I_k))`` over that interval, so the
estimate at ``t_k`` uses the data up to and including sample ``k``.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from numbers import Real

import numpy as np
import pandas as pd

from socbounds.bounds import Bounds, integrated_interval, interval, sensitivity_ranking
from socbounds.certified import CertifiedTerms, certified_terms
from socbounds.errors import ParameterError
from socbounds.measurement import Measurement
from socbounds.observer import THETA_NAMES, ObserverModel, parse_theta
from socbounds.parameters import CellParameters
from socbounds.reduced import ReducedModel

#: interval forms: the paper's symmetric bounds, the box hull of the linearisation,
#: and the certified bounds of :mod:`socbounds.certified`
MODES = ("paper", "hull", "certified")


class Flag(enum.IntFlag):
    """Per-sample quality flags (a bit mask; 0 means nothing to report)."""

    #: the measured voltage is outside what the reduced model can produce at that
    #: current: the inverted surface concentration was clamped to the range edge
    VOLTAGE_CLAMPED = 1
    #: h(c, I) = V has other roots than the one returned (flat OCP plateaus under
    #: load): phi(V, I) is not unique there and the SOC is not observable
    INVERSION_AMBIGUOUS = 2
    #: a bound (or the estimate) left the physical range (stoichiometry in [0, 1],
    #: cell SOC in [0, 1]) and was clipped to it
    BOUNDS_CLIPPED = 4


#: a per-sample value: one cell's float, or an array over many cells
Value = float | np.ndarray


@dataclass(frozen=True)
class EstimateSample:
    """The interval estimate at one sample (what :meth:`IntervalObserver.update` returns).

    Fields are floats for one cell and arrays over the cells when the observer
    follows many (``flags`` is then an integer array of :class:`Flag` bits).
    """

    time: float
    soc: Value
    soc_lower: Value
    soc_upper: Value
    cell_soc: Value
    cell_soc_lower: Value
    cell_soc_upper: Value
    voltage: Value
    voltage_lower: Value
    voltage_upper: Value
    x_surf: Value
    x_surf_lower: Value
    x_surf_upper: Value
    sensitivity: dict[str, Value]
    flags: Flag | np.ndarray


#: points at which h is evaluated across the surface interval for the voltage bounds
_VOLTAGE_POINTS = 9

_ARRAY_FIELDS = (
    "soc", "soc_lower", "soc_upper", "cell_soc", "cell_soc_lower", "cell_soc_upper",
    "voltage", "voltage_lower", "voltage_upper", "x_surf", "x_surf_lower", "x_surf_upper",
)


@dataclass(frozen=True)
class Estimate:
    """Interval estimate over a measurement, per sample.

    Attributes
    ----------
    time, current, measured_voltage : ndarray
        The measurement.
    soc, soc_lower, soc_upper : ndarray
        Paper SOC (bulk anode stoichiometry) and its bounds.
    cell_soc, cell_soc_lower, cell_soc_upper : ndarray
        Cell SOC (0..1 between the OCV cut-offs) and its bounds.
    voltage, voltage_lower, voltage_upper : ndarray
        Estimated terminal voltage [V] and its bounds.
    x_surf, x_surf_lower, x_surf_upper : ndarray
        Anode surface stoichiometry and its bounds.
    sensitivity : dict
        ``dSOC/dtheta`` per parameter (``"eps"``, ``"q"``, ``"gamma"``, ``"delta"``).
    flags : ndarray of int
        :class:`Flag` bit mask per sample.
    concentration : ndarray, shape (samples, N)
        Estimated anode concentration ``c_s`` [mol/m^3] at the grid radii ``radius``.
    mode, bounds, theta, lam
        The settings used.
    certified : CertifiedTerms or None
        In certified mode, the parts of the width (parameters, noise) and the bias.
    """

    time: np.ndarray
    current: np.ndarray
    measured_voltage: np.ndarray
    soc: np.ndarray
    soc_lower: np.ndarray
    soc_upper: np.ndarray
    cell_soc: np.ndarray
    cell_soc_lower: np.ndarray
    cell_soc_upper: np.ndarray
    voltage: np.ndarray
    voltage_lower: np.ndarray
    voltage_upper: np.ndarray
    x_surf: np.ndarray
    x_surf_lower: np.ndarray
    x_surf_upper: np.ndarray
    sensitivity: dict[str, np.ndarray]
    flags: np.ndarray
    concentration: np.ndarray = field(repr=False)
    radius: np.ndarray = field(repr=False)
    mode: str = "paper"
    bounds: Bounds = field(default_factory=Bounds.paper)
    theta: dict[str, float] = field(default_factory=dict)
    lam: float = -5.0
    name: str = "estimate"
    certified: CertifiedTerms | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return self.time.size

    def ranking(self) -> pd.Series:
        """Sensitivity ranking (paper eq. 57) on dSOC/dtheta, largest first."""
        return sensitivity_ranking(self.time, self.sensitivity)

    def sample(self, k: int) -> EstimateSample:
        """The estimate at sample ``k``."""
        return EstimateSample(
            time=float(self.time[k]),
            **{name: float(getattr(self, name)[k]) for name in _ARRAY_FIELDS},
            sensitivity={name: float(s[k]) for name, s in self.sensitivity.items()},
            flags=Flag(int(self.flags[k])),
        )

    def to_frame(self) -> pd.DataFrame:
        """Per-sample results with PyBaMM-style column names."""
        frame = pd.DataFrame(
            {
                "Time [s]": self.time,
                "Current [A]": self.current,
                "Measured voltage [V]": self.measured_voltage,
                "Paper SOC": self.soc,
                "Paper SOC lower": self.soc_lower,
                "Paper SOC upper": self.soc_upper,
                "Cell SOC": self.cell_soc,
                "Cell SOC lower": self.cell_soc_lower,
                "Cell SOC upper": self.cell_soc_upper,
                "Voltage [V]": self.voltage,
                "Voltage lower [V]": self.voltage_lower,
                "Voltage upper [V]": self.voltage_upper,
                "Negative particle surface stoichiometry": self.x_surf,
                "Negative particle surface stoichiometry lower": self.x_surf_lower,
                "Negative particle surface stoichiometry upper": self.x_surf_upper,
            }
        )
        for name in THETA_NAMES:
            frame[f"dSOC/d{name}"] = self.sensitivity[name]
        frame["Flags"] = self.flags
        return frame


class _Evaluator:
    """Turns stacked sensitivity states into estimates and bounds (batch or one sample)."""

    def __init__(
        self, model: ObserverModel, theta: np.ndarray, bounds: Bounds, mode: str
    ) -> None:
        self.model = model
        self.reduced = ReducedModel(model.cell)
        self.theta = theta
        self.bounds = bounds
        self.mode = mode
        self.weights = model.soc_weights
        c_max = model.cell.c_max_n
        self.c_range = (self.reduced.x_n_range[0] * c_max, self.reduced.x_n_range[1] * c_max)

    def invert(self, voltage: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``phi(V, I)`` and the inversion flags."""
        c, clamped = self.reduced.phi(voltage, current)
        flags = np.where(clamped, Flag.VOLTAGE_CLAMPED, 0)
        ambiguous = ~clamped & self.reduced.ambiguous(c, voltage, current)
        flags |= np.where(ambiguous, Flag.INVERSION_AMBIGUOUS, 0)
        return c, flags

    def evaluate(
        self,
        states: np.ndarray,
        current: np.ndarray,
        flags: np.ndarray,
        certified: CertifiedTerms | None = None,
    ) -> dict[str, np.ndarray]:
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
            soc = soc - certified.bias
            surface = surface - certified.surf_bias
            soc_lo, soc_hi = certified.soc_lower, certified.soc_upper
            c_lo, c_hi = certified.surf_lower, certified.surf_upper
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


def _settings(
    cell: CellParameters,
    soc0: float,
    bounds: Bounds | None,
    lam: float,
    mode: str,
    theta: Mapping[str, float] | None,
    n_radial: int,
) -> tuple[ObserverModel, np.ndarray, Bounds]:
    """Validate the estimator settings at the boundary."""
    if not isinstance(cell, CellParameters):
        raise ParameterError(f"cell must be CellParameters, got {type(cell).__name__}")
    if not isinstance(soc0, Real) or not 0.0 < soc0 < 1.0:
        raise ParameterError(f"soc0 (observer initial paper SOC) must lie in (0, 1), got {soc0!r}")
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {MODES}, got {mode!r}")
    bounds = Bounds.paper() if bounds is None else bounds
    if not isinstance(bounds, Bounds):
        raise ParameterError(f"bounds must be a Bounds, got {type(bounds).__name__}")
    return ObserverModel(cell, lam, n_radial), parse_theta(theta), bounds


def estimate(
    cell: CellParameters,
    measurement: Measurement,
    soc0: float = 0.3,
    bounds: Bounds | None = None,
    lam: float = -5.0,
    mode: str = "paper",
    theta: Mapping[str, float] | None = None,
    n_radial: int = 30,
    noise_std: float = 2e-3,
    confidence: float = 0.997,
    model_error: float = 3e-3,
) -> Estimate:
    """Interval SOC estimate over a whole measurement (batch).

    Parameters
    ----------
    cell : CellParameters
        The observer's (nominal) cell model.
    measurement : Measurement
        Sampled current [A] (positive on discharge) and voltage [V].
    soc0 : float
        The observer's initial paper SOC (uniform particle); ``delta`` scales it.
    bounds : Bounds, optional
        Parameter box; default :meth:`Bounds.paper`.
    lam : float
        Backstepping target damping ``lambda < 0``.
    mode : {"paper", "hull", "certified"}
        Interval form: the paper's (eqs. 55-56), the box hull of the first-order
        expansion (:mod:`socbounds.bounds`), or certified bounds that add the
        eps nonlinearity, cross terms and the measurement noise
        (:mod:`socbounds.certified`; the SOC estimate is then bias-corrected).
    theta : mapping, optional
        Observer parameters ``eps, q, gamma, delta`` (missing keys nominal = 1).
    n_radial : int
        Radial grid intervals of the observer.
    noise_std : float
        Voltage noise standard deviation [V] (certified mode only).
    confidence : float
        Two-sided confidence of the noise widening (certified mode only).
    model_error : float
        Allowance for the observer model's own SOC error (certified mode only).

    Returns
    -------
    Estimate
    """
    model, theta_arr, bounds = _settings(cell, soc0, bounds, lam, mode, theta, n_radial)
    if not isinstance(measurement, Measurement):
        raise ParameterError(f"measurement must be a Measurement, got {type(measurement).__name__}")
    evaluator = _Evaluator(model, theta_arr, bounds, mode)
    y, flags = evaluator.invert(measurement.voltage, measurement.current)
    inputs = np.stack([measurement.current, y], axis=1)[1:]
    system = model.sensitivity_system(theta_arr)
    states = system.propagate(
        model.initial_sensitivities(soc0), inputs, np.diff(measurement.time)
    )
    out = evaluator.evaluate(states, measurement.current, flags)
    terms = None
    if mode == "certified":
        if not isinstance(noise_std, Real) or not isinstance(model_error, Real):
            raise ParameterError(
                f"noise_std and model_error must be numbers, got {noise_std!r}, {model_error!r}"
            )
        if not (np.isfinite(noise_std) and noise_std >= 0):
            raise ParameterError(f"noise_std must be a non-negative number, got {noise_std!r}")
        if not 0.0 < confidence < 1.0:
            raise ParameterError(f"confidence must lie in (0, 1), got {confidence!r}")
        if not (np.isfinite(model_error) and model_error >= 0):
            raise ParameterError(f"model_error must be a non-negative number, got {model_error!r}")
        start = model.initial_sensitivities(soc0).reshape(4, -1)[1:].T
        terms = certified_terms(model, theta_arr, bounds, start, measurement.current,
                                measurement.voltage, np.diff(measurement.time),
                                out["voltage"], noise_std, confidence, model_error=model_error)
        out = evaluator.evaluate(states, measurement.current, flags, terms)
    return Estimate(
        time=measurement.time,
        current=measurement.current,
        measured_voltage=measurement.voltage,
        radius=model.r * cell.R_n,
        mode=mode,
        bounds=bounds,
        theta=dict(zip(THETA_NAMES, map(float, theta_arr), strict=True)),
        lam=float(lam),
        name=measurement.name,
        certified=terms,
        **out,
    )


class IntervalObserver:
    """Streaming interval observer: feed one sample at a time with :meth:`update`.

    Parameters are those of :func:`estimate`. The first call to :meth:`update`
    returns the estimate at the initial state; each later call first advances the
    observer over ``dt`` with the new sample's current and inverted voltage held.

    Many cells at once: pass arrays of currents and voltages (one entry per cell,
    the same cells in every call) and every output is an array over the cells; the
    cost per cell then falls to a few microseconds.

    Examples
    --------
    >>> import socbounds as sb
    >>> obs = sb.IntervalObserver(sb.CellParameters.perez2015(), soc0=0.3)
    >>> out = obs.update(current=2.3, voltage=3.25, dt=1.0)
    >>> out.soc_lower <= out.soc <= out.soc_upper
    True
    """

    def __init__(
        self,
        cell: CellParameters,
        soc0: float = 0.3,
        bounds: Bounds | None = None,
        lam: float = -5.0,
        mode: str = "paper",
        theta: Mapping[str, float] | None = None,
        n_radial: int = 30,
    ) -> None:
        if mode == "certified":
            raise ParameterError(
                "mode='certified' is batch-only (it needs the whole record): "
                "use socbounds.estimate, or mode='hull' for streaming"
            )
        self.model, self.theta, self.bounds = _settings(
            cell, soc0, bounds, lam, mode, theta, n_radial
        )
        self.soc0 = soc0
        self._evaluator = _Evaluator(self.model, self.theta, self.bounds, mode)
        self._system = self.model.sensitivity_system(self.theta)
        self.reset()

    def reset(self) -> None:
        """Back to the initial state, before the first sample."""
        self.state: np.ndarray | None = None  # (4 N, cells), set by the first sample
        self.time = 0.0
        self.samples = 0

    def update(
        self, current: float | np.ndarray, voltage: float | np.ndarray, dt: float | None = None
    ) -> EstimateSample:
        """Take one sample (of one cell or of many) and return the estimate at its time.

        Parameters
        ----------
        current : float or array
            Current [A] that flowed since the previous sample (positive discharge).
        voltage : float or array
            Terminal voltage [V] now.
        dt : float
            Time since the previous sample [s]; ignored on the first sample.

        Returns
        -------
        EstimateSample
            Floats for one cell, arrays over the cells for array input.
        """
        try:
            i = np.atleast_1d(np.asarray(current, dtype=float))
            v = np.atleast_1d(np.asarray(voltage, dtype=float))
            dt = None if dt is None else float(dt)
        except (TypeError, ValueError):
            raise ParameterError(
                f"current, voltage and dt must be numbers, got {current!r}, {voltage!r}, {dt!r}"
            ) from None
        if i.ndim != 1 or i.shape != v.shape:
            raise ParameterError(
                f"current and voltage must be scalars or equally long 1-D arrays, got "
                f"shapes {i.shape} and {v.shape}"
            )
        if not (np.isfinite(i).all() and np.isfinite(v).all()):
            raise ParameterError(
                f"current and voltage must be finite, got {current!r}, {voltage!r}"
            )
        # no warm start from the previous sample: where h is not monotone the root
        # found depends on the start, and batch and streaming must agree
        y, flags = self._evaluator.invert(v, i)
        if self.state is None:
            start = self.model.initial_sensitivities(self.soc0)
            self.state = np.repeat(start[:, None], i.size, axis=1)
        elif i.size != self.state.shape[1]:
            raise ParameterError(
                f"this observer follows {self.state.shape[1]} cell(s), got {i.size} samples"
            )
        else:
            if dt is None or not np.isfinite(dt) or dt <= 0:
                raise ParameterError(f"dt must be a positive number of seconds, got {dt!r}")
            ad, bd = self._system(dt)
            self.state = ad @ self.state + bd @ np.stack([i, y])
            self.time += float(dt)
        self.samples += 1
        out = self._evaluator.evaluate(self.state.T, i, flags)
        pick = (lambda a: float(a[0])) if np.ndim(current) == 0 else np.asarray
        return EstimateSample(
            time=self.time,
            **{name: pick(out[name]) for name in _ARRAY_FIELDS},
            sensitivity={name: pick(s) for name, s in out["sensitivity"].items()},
            flags=Flag(int(out["flags"][0])) if np.ndim(current) == 0 else out["flags"],
        )
