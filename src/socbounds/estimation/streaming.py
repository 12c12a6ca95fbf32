"""Streaming interval estimation: one sample (of one cell or of many) per :meth:`update`.

The same numbers as the batch :func:`~socbounds.estimation.estimate.estimate` (to
1e-12 in the paper and hull modes, 1e-9 in the certified one): both discretise the
same stacked sensitivity system and share the
:class:`~socbounds.estimation.evaluator.Evaluator`; the certified mode is causal and
both run the same :class:`~socbounds.estimation.certified.CertifiedEngine` (batch over
the whole record at once, streaming one sample per call). Where a record's sample
intervals take more than 128 distinct values (a logger's timestamps jitter), the batch
resolves them more coarsely (:func:`~socbounds.lti.interval_keys`: a 1 ms rounding of a
1 s interval changes the map by about 1e-5 relative) and the two agree to about 1e-5.
"""

from __future__ import annotations

import datetime
import math
from collections.abc import Mapping
from decimal import Decimal
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.checks import dated, not_numbers, plain, real_number, scalar
from socbounds.errors import ParameterError
from socbounds.estimation import checkpoint
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.core import ObserverCore
from socbounds.estimation.estimate import ARRAY_FIELDS, Estimate, EstimateSample, run_block
from socbounds.estimation.flags import Flag
from socbounds.estimation.screening import Screening
from socbounds.estimation.uncertainty import UncertaintyModel
from socbounds.signals.measurement import Measurement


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
        soc0: float | None = defaults.OBSERVER_SOC0,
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
        screening: Screening | None = None,
    ) -> None:
        self._core = ObserverCore(
            cell, soc0=soc0, bounds=bounds, lam=lam, mode=mode, theta=theta,
            n_radial=n_radial, uncertainty=uncertainty, screening=screening, certified={
                "noise_std": noise_std, "noise_bound": noise_bound,
                "voltage_offset": voltage_offset, "voltage_gain": voltage_gain,
                "current_offset": current_offset, "current_averaged": current_averaged,
                "confidence": confidence,
            })
        self.model, self.theta, self.bounds = self._core.model, self._core.theta, \
            self._core.bounds
        self.uncertainty = self._core.unc
        self.soc0 = None if self._core.from_readings else self._core.soc0
        self.reset()

    def reset(self) -> None:
        """Back to the initial state, before the first sample."""
        self._run = self._core.initial_state()

    @property
    def state(self) -> np.ndarray | None:
        """Stacked sensitivity states (4 N, cells) after the last sample (None before)."""
        return self._run.x

    @property
    def time(self) -> float:
        """Time since the first sample [s]."""
        return self._run.time

    @property
    def samples(self) -> int:
        """Samples taken."""
        return self._run.samples

    def state_dict(self) -> dict[str, Any]:
        """The observer's state and settings as plain values (a checkpoint).

        Versioned and small: the settings, the cell's parameters (to check on load) and
        the state carried from sample to sample, never the discretisation caches.
        :meth:`from_state_dict` continues exactly where this one stopped: the resumed run
        equals the uninterrupted one bit for bit. JSON-ready (:func:`json.dumps`).
        """
        return checkpoint.to_state_dict(self._core, self._run)

    @classmethod
    def from_state_dict(cls, state: Mapping[str, Any], cell: CellParameters) -> IntervalObserver:
        """An observer restored from :meth:`state_dict` for ``cell``.

        Raises
        ------
        ParameterError
            For another version, another cell, or a state of the wrong shape.
        """
        obs = cls(cell, **checkpoint.settings_from_state(state, cell))
        obs._run = checkpoint.run_from_state(obs._core, state)
        return obs

    def save(self, path: str | Path) -> Path:
        """Write :meth:`state_dict` to ``path`` (JSON), atomically."""
        return checkpoint.write_json(self.state_dict(), path)

    @classmethod
    def load(cls, path: str | Path, cell: CellParameters) -> IntervalObserver:
        """An observer restored from a file written by :meth:`save`."""
        return cls.from_state_dict(checkpoint.read_json(path), cell)

    def run(self, measurement: Measurement, dt_before: float | None = None) -> Estimate:
        """Take a block of consecutive samples of one cell at once and continue the stream.

        The same estimates as :meth:`update` sample by sample (to 1e-12; certified
        1e-9), at the speed of the batch :func:`~socbounds.estimation.estimate.estimate`;
        ``dt_before`` is the interval from the previous sample (needed unless this is the
        first block). Used by the command line's chunked mode.
        """
        if not isinstance(measurement, Measurement):
            raise ParameterError(
                f"measurement must be a Measurement, got {type(measurement).__name__}")
        if self._run.x is not None:
            if self._run.x.shape[1] != 1:
                raise ParameterError("run() follows one cell; this observer follows many")
            if dt_before is None:
                raise ParameterError("dt_before must be a positive number of seconds, "
                                     "got None")
            dt_before = _seconds(dt_before)
            if not 0 < dt_before < np.inf:
                raise ParameterError(
                    f"dt_before must be a positive number of seconds, got {plain(dt_before)}")
        return run_block(self._core, self._run, measurement,
                         dt_before=None if self._run.x is None else dt_before)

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
            Floats for one cell, arrays over the cells for array input. Samples the
            screening catches (``docs/faults.md``) are flagged and do not drive the
            estimate.
        """
        i = _numbers(current, "current")
        v = _numbers(voltage, "voltage")
        if dt is not None:
            dt = _seconds(dt)
        if i.size == 0:
            raise ParameterError("current and voltage hold no cells (empty arrays)")
        if i.ndim != 1 or i.shape != v.shape:
            raise ParameterError(
                f"current and voltage must be scalars or equally long 1-D arrays, got "
                f"shapes {i.shape} and {v.shape}"
            )
        if not (np.isfinite(i).all() and np.isfinite(v).all()):
            if i.size == 1:
                raise ParameterError(f"current and voltage must be finite, got "
                                     f"{_plain(current)}, {_plain(voltage)}")
            k = int(np.flatnonzero(~(np.isfinite(i) & np.isfinite(v)))[0])
            raise ParameterError(f"current and voltage must be finite, got {float(i[k]):g} and "
                                 f"{float(v[k]):g} at cell {k}")
        if self._core.engine is not None and i.size != 1:
            raise ParameterError(
                f"the certified mode follows one cell per observer, got {i.size} samples"
            )
        if self._run.x is not None:
            if i.size != self._run.x.shape[1]:
                raise ParameterError(
                    f"this observer follows {self._run.x.shape[1]} cell(s), got {i.size} samples"
                )
            if dt is None or not 0 < dt < np.inf:
                raise ParameterError(f"dt must be a positive number of seconds, got {dt!r}")
        out = self._core.step(i, v, None if dt is None else float(dt), self._run)
        pick = (lambda a: float(a[0])) if np.ndim(current) == 0 else np.asarray
        return EstimateSample(
            time=self._run.time,
            **{name: pick(out[name]) for name in ARRAY_FIELDS},
            sensitivity={name: pick(s) for name, s in out["sensitivity"].items()},
            flags=Flag(int(out["flags"][0])) if np.ndim(current) == 0 else out["flags"],
        )


def _seconds(dt: object) -> float:
    """An interval in seconds: a number, or a ``timedelta`` (NumPy's or Python's)."""
    dt = scalar(dt)
    if type(dt).__name__ == "timedelta64":
        return float(dt / np.timedelta64(1, "s"))  # type: ignore[operator]
    if isinstance(dt, datetime.timedelta):
        return dt.total_seconds()
    if isinstance(dt, Decimal):
        return _decimal(dt, "dt")
    if isinstance(dt, bool | np.bool_) or not isinstance(dt, Real) or dated(dt):
        raise ParameterError(f"dt must be a number of seconds, got {plain(dt)}")
    try:
        return float(dt)
    except OverflowError:  # a Python int beyond any float: an absurd interval
        raise ParameterError(f"dt must be a positive number of seconds, got {plain(dt)}"
                             ) from None


def _numbers(value: object, what: str) -> np.ndarray:
    """A number or a 1-D array of numbers as floats; strings and booleans are not numbers."""
    if type(value) in (float, np.float64) and math.isfinite(value):  # type: ignore[arg-type]
        return np.array([value], dtype=float)  # the common case, checked no further
    if hasattr(value, "to_numpy") and not isinstance(value, np.ndarray):
        value = value.to_numpy()  # a pandas Series
    if np.ma.isMaskedArray(value) and np.ma.getmaskarray(value).any():
        k = int(np.flatnonzero(np.ma.getmaskarray(value).ravel())[0])
        raise ParameterError(f"{what} is masked at entry {k}: a masked value is not a "
                             "reading (pass the cells' readings, or leave the cell out)")
    if isinstance(value, np.ndarray | list | tuple):
        arr = np.asarray(value)
        if arr.dtype == object and not_numbers(arr) is None:
            try:  # Decimals or Fractions, as a Measurement takes them
                arr = np.asarray(arr, dtype=float)
            except (TypeError, ValueError, OverflowError):
                pass
        if arr.dtype.kind not in "iuf":
            raise ParameterError(f"{what} must be numbers, got an array of {arr.dtype}")
        return np.atleast_1d(arr.astype(float))
    if isinstance(value, np.bool_):
        raise ParameterError(f"{what} must be a number, got {value!r}")
    if isinstance(value, Decimal):
        return np.atleast_1d(_decimal(value, what))
    return np.atleast_1d(real_number(value, what))


def _decimal(value: Decimal, what: str) -> float:
    """A reading given as a Decimal (as a Measurement takes them), as a float."""
    try:
        number = float(value)
    except ValueError:  # a signalling NaN
        number = math.nan
    if not math.isfinite(number):
        raise ParameterError(f"{what} must be a finite number, got {value}")
    return number


def _plain(value: object) -> str:
    """A number or array as plain text (never ``np.float64(...)``)."""
    arr = np.asarray(value, dtype=float)
    return f"{float(arr):g}" if arr.ndim == 0 else np.array2string(arr, precision=6)
