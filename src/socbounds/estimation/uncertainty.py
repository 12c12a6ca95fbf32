"""The uncertainty model of the certified interval mode: everything the certificate assumes.

One small dataclass, :class:`UncertaintyModel`, holds it: the paper's box of the
observer parameters (:class:`~socbounds.estimation.bounds.Bounds`), the sensors'
errors, the voltage noise, the current's sampling semantics and the model-error
band. :func:`socbounds.estimate` builds it from its keywords (``noise_std=``,
``voltage_offset=``, ...) or takes one whole (``uncertainty=``), for instance set
from a fit of a real cell. The meaning of every field, and what the certificate
then guarantees, is in ``docs/certified-bounds.md``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from numbers import Integral, Real
from typing import Any

import numpy as np

from socbounds import defaults
from socbounds.checks import plain, real_number
from socbounds.errors import ParameterError
from socbounds.estimation.bounds import Bounds

#: the most eps levels a certified bank takes (each is an observer run per sample)
MAX_EPS_LEVELS = 101

@dataclass(frozen=True, eq=False)
class UncertaintyModel:
    """What the certified mode assumes about the cell, the sensors and the model.

    The true cell is an SPM whose anode follows the observer's model at some
    ``(eps, q, gamma, delta)`` in ``bounds``, measured through the sensors below.
    With the measured current ``I_m`` and voltage ``V_m``::

        I(t_k)  = q I_m,k + a_I,                 |a_I| <= current_offset
        V_m,k   = (1 + g) V(t_k) + a_V + n_k,    |g| <= voltage_gain, |a_V| <= voltage_offset
        V(t_k)  = h(c_ss, I, gap) + e_k,
        -m0 - R J_d - r J_c  <=  e_k  <=  m0 + R J_c + r J_d

    where ``h`` is the SPM voltage with the cathode in equilibrium with the anode's
    bulk, ``gap`` the anode's surface-minus-bulk concentration, ``J_d`` and ``J_c`` the
    recent peaks of the discharge and the charge current (decaying with
    ``model_error_time``): polarisation the model misses (``R``) lowers the voltage
    on discharge and raises it on charge; ``r`` allows for the model overdoing it.
    ``m0 = model_error_voltage``, ``R = model_error_resistance``, ``r =
    model_error_reverse``. The noise ``n_k`` is
    zero-mean Gaussian with ``noise_std`` (independent samples) or bounded by
    ``noise_bound``. The anode surface concentration the observer should see is
    ``gamma`` times one consistent with that voltage.

    Attributes
    ----------
    bounds : Bounds
        The paper's box of ``(eps, q, gamma, delta)``.
    voltage_offset : float
        Bound on the voltage sensor's additive offset [V].
    voltage_gain : float
        Bound on the voltage sensor's relative gain error (5e-4 = 0.05 %).
    current_offset : float
        Bound on the current sensor's additive offset [A] (``q`` is its gain).
    noise_std : float
        Standard deviation of the voltage noise [V]; covered at ``confidence``.
    noise_bound : float
        Hard bound on the voltage noise [V], covered deterministically (wider).
    current_averaged : bool
        Each current sample is the average over its interval (not an instantaneous
        value); the voltage then reflects an unknown instantaneous current.
    averaged_step_factor, averaged_floor_c_rate : float
        With averaged current, the instantaneous current at a voltage sample is
        assumed within ``averaged_step_factor * |I_k - I_{k-1}| +
        averaged_floor_c_rate * Q_nom`` amperes of the interval's average.
    model_error_voltage, model_error_resistance, model_error_reverse, model_error_time
        The model-error band on the voltage: [V], [Ohm], [Ohm], [s] (see above).
    confidence : float
        Two-sided coverage of the noise spread.
    weak_observability : float
        Paper-SOC width that the voltage-side errors alone may add before a sample
        is flagged :attr:`Flag.WEAKLY_OBSERVABLE`.
    eps_levels : int
        Levels of the ``eps`` grid (>= 3 for the interpolation margin).
    calibrated_range : (float, float)
        Paper-SOC range where the model-error band was measured (default everywhere):
        the certificate holds inside it only. Where the interval reaches outside, it
        is flagged :attr:`Flag.UNCALIBRATED` and widened over the whole stoichiometry
        range on that side, a margin rather than a guarantee (see the flag).
    """

    bounds: Bounds = field(default_factory=Bounds.paper)
    voltage_offset: float = defaults.VOLTAGE_OFFSET
    voltage_gain: float = defaults.VOLTAGE_GAIN
    current_offset: float = defaults.CURRENT_OFFSET
    noise_std: float = defaults.NOISE_STD
    noise_bound: float = 0.0
    current_averaged: bool = False
    averaged_step_factor: float = defaults.AVERAGED_STEP_FACTOR
    averaged_floor_c_rate: float = defaults.AVERAGED_FLOOR_C_RATE
    model_error_voltage: float = defaults.MODEL_ERROR_VOLTAGE
    model_error_resistance: float = defaults.MODEL_ERROR_RESISTANCE
    model_error_reverse: float = defaults.MODEL_ERROR_REVERSE
    model_error_time: float = defaults.MODEL_ERROR_TIME
    confidence: float = defaults.CONFIDENCE
    weak_observability: float = defaults.WEAK_OBSERVABILITY
    eps_levels: int = defaults.EPS_LEVELS
    calibrated_range: tuple[float, float] = (0.0, 1.0)

    def __post_init__(self) -> None:
        if not isinstance(self.bounds, Bounds):
            raise ParameterError(f"bounds must be a Bounds, got {type(self.bounds).__name__}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("bounds", "current_averaged", "eps_levels", "calibrated_range"):
                continue
            value = real_number(value, f.name)  # a float for the engine and for JSON
            if value < 0:
                raise ParameterError(f"{f.name} must be >= 0, got {plain(value)}")
            object.__setattr__(self, f.name, value)
        if isinstance(self.current_averaged, np.bool_):
            object.__setattr__(self, "current_averaged", bool(self.current_averaged))
        if not isinstance(self.current_averaged, bool):
            raise ParameterError(
                f"current_averaged must be True or False, got {self.current_averaged!r}"
            )
        if self.voltage_gain >= 0.5:
            raise ParameterError(
                f"voltage_gain is relative (5e-4 = 0.05 %), got {plain(self.voltage_gain)}"
            )
        if not 0.0 < self.confidence < 1.0 or not 0.5 + self.confidence / 2.0 < 1.0:
            # (the two-sided quantile of 0.5 + confidence / 2 must stay below 1 in floats)
            raise ParameterError(f"confidence must lie in (0, 1) (at most 1 - 2.2e-16), "
                                 f"got {plain(self.confidence)}")
        if self.model_error_time <= 0:
            raise ParameterError(
                f"model_error_time must be > 0 s, got {plain(self.model_error_time)}")
        if self.weak_observability <= 0:
            raise ParameterError(
                f"weak_observability must be > 0, got {plain(self.weak_observability)}"
            )
        cal = self.calibrated_range
        if isinstance(cal, list):  # read back from JSON (a checkpoint, a report)
            cal = tuple(cal)
            object.__setattr__(self, "calibrated_range", cal)
        if not (isinstance(cal, tuple) and len(cal) == 2
                and all(isinstance(v, Real) and not isinstance(v, bool) for v in cal)
                and 0.0 <= cal[0] < cal[1] <= 1.0):
            raise ParameterError(
                f"calibrated_range must be a (low, high) pair of paper SOCs with "
                f"0 <= low < high <= 1, got {cal!r}")
        if (isinstance(self.eps_levels, bool) or not isinstance(self.eps_levels, Integral)
                or not 3 <= self.eps_levels <= MAX_EPS_LEVELS):
            raise ParameterError(
                f"eps_levels must be an integer from 3 to {MAX_EPS_LEVELS} (each level is a "
                f"bank of the observer), got {plain(self.eps_levels)}")
        object.__setattr__(self, "eps_levels", int(self.eps_levels))

    @property
    def z(self) -> float:
        """The two-sided Gaussian quantile of :attr:`confidence` (2.97 at 0.997): how
        many noise standard deviations the bound covers."""
        from scipy.special import ndtri  # the normal quantile (scipy: not at import)

        return float(ndtri(0.5 + self.confidence / 2.0))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, UncertaintyModel):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    def replace(self, **changes: Any) -> UncertaintyModel:
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ParameterError(
                f"unknown uncertainty setting(s) {sorted(unknown)}; known: "
                f"{[f.name for f in fields(self)]}"
            )
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain values (the box as ``{name: [lower, upper]}``), for reports."""
        out = asdict(self)
        out["bounds"] = self.bounds.to_dict()
        return out
