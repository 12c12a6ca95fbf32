"""Streaming interval estimation: one sample (of one cell or of many) per :meth:`update`.

The same numbers as the batch :func:`~socbounds.estimation.estimate.estimate` (to
1e-12 in the paper and hull modes, 1e-9 in the certified one): both discretise the
same stacked sensitivity system and share the
:class:`~socbounds.estimation.evaluator.Evaluator`; the certified mode is causal and
both run the same :class:`~socbounds.estimation.certified.CertifiedEngine` (batch over
the whole record at once, streaming one sample per call).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.errors import ParameterError
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.certified import CertifiedEngine, inversion_noise
from socbounds.estimation.estimate import ARRAY_FIELDS, EstimateSample
from socbounds.estimation.evaluator import Evaluator
from socbounds.estimation.flags import Flag
from socbounds.estimation.settings import observer_settings, uncertainty_settings
from socbounds.estimation.uncertainty import UncertaintyModel


class IntervalObserver:
    """Streaming interval observer: feed one sample at a time with :meth:`update`.

    Parameters are those of :func:`~socbounds.estimation.estimate.estimate`. The first
    call to :meth:`update` returns the estimate at the initial state; each later call
    first advances the observer over ``dt`` with the new sample's current and inverted
    voltage held.

    Many cells at once: pass arrays of currents and voltages (one entry per cell,
    the same cells in every call) and every output is an array over the cells; the
    cost per cell then falls to a few microseconds (paper and hull modes; the
    certified mode follows one cell per observer).

    ``mode="certified"`` takes the certified keywords of
    :func:`~socbounds.estimation.estimate.estimate` (``noise_std``, ``voltage_offset``,
    ..., ``uncertainty``) and gives, sample by sample, the batch run's bounds.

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
        *,
        soc0: float = defaults.OBSERVER_SOC0,
        bounds: Bounds | None = None,
        lam: float = defaults.LAMBDA,
        mode: str = defaults.MODE,
        theta: Mapping[str, float] | None = None,
        n_radial: int = defaults.OBSERVER_N_RADIAL,
        noise_std: float | None = None,
        noise_bound: float | None = None,
        voltage_offset: float | None = None,
        voltage_gain: float | None = None,
        current_offset: float | None = None,
        current_averaged: bool | None = None,
        confidence: float | None = None,
        uncertainty: UncertaintyModel | None = None,
    ) -> None:
        self.model, self.theta, self.bounds = observer_settings(
            cell, soc0, bounds, lam, mode, theta, n_radial
        )
        self.uncertainty = uncertainty_settings(mode, bounds, uncertainty, {
            "noise_std": noise_std, "noise_bound": noise_bound,
            "voltage_offset": voltage_offset, "voltage_gain": voltage_gain,
            "current_offset": current_offset, "current_averaged": current_averaged,
            "confidence": confidence,
        })
        self._engine = None
        if self.uncertainty is not None:
            self.bounds = self.uncertainty.bounds
            self._engine = CertifiedEngine(self.model, self.theta, self.uncertainty, soc0)
        self.soc0 = soc0
        self._evaluator = Evaluator(self.model, self.theta, self.bounds, mode)
        self._system = self.model.sensitivity_system(self.theta)
        self.reset()

    def reset(self) -> None:
        """Back to the initial state, before the first sample."""
        self.state: np.ndarray | None = None  # (4 N, cells), set by the first sample
        self.time = 0.0
        self.samples = 0
        self._certified = None if self._engine is None else self._engine.initial_state()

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
        if self._engine is not None and i.size != 1:
            raise ParameterError(
                f"the certified mode follows one cell per observer, got {i.size} samples"
            )
        y, flags = self._evaluator.invert(v, i)
        before = self.state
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
        if before is not None and self._engine is None:
            flags = flags | self._evaluator.ambiguity(
                self._evaluator.predicted_surface(before.T), y, v, i, flags)
        out = self._evaluator.evaluate(self.state.T, i, flags)
        if self._engine is not None and self._certified is not None:
            noise = self._engine.unc.noise_std
            phi_bias = (inversion_noise(self._evaluator.reduced, out["voltage"], i, noise)[0]
                        if noise > 0 else np.zeros(1))
            dts = np.array([np.nan if before is None or dt is None else dt])
            terms = self._engine.run(i, v, dts, out["voltage"], out["x_surf"], phi_bias,
                                     self._certified)
            out = self._evaluator.evaluate(self.state.T, i, flags, terms)
        pick = (lambda a: float(a[0])) if np.ndim(current) == 0 else np.asarray
        return EstimateSample(
            time=self.time,
            **{name: pick(out[name]) for name in ARRAY_FIELDS},
            sensitivity={name: pick(s) for name, s in out["sensitivity"].items()},
            flags=Flag(int(out["flags"][0])) if np.ndim(current) == 0 else out["flags"],
        )
