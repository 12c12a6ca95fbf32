"""The estimator's settings, validated once at the API edge (batch and streaming alike).

Every check raises a :class:`~socbounds.errors.ParameterError` with a one-line message
before any work is done; the numerical core behind it assumes valid settings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Real

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.errors import ParameterError
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.observer import ObserverModel, parse_theta

#: interval forms: the paper's symmetric bounds, the box hull of the linearisation,
#: and the certified bounds of :mod:`socbounds.estimation.certified`
MODES = ("paper", "hull", "certified")


def real_number(value: object, name: str) -> float:
    """``value`` as a finite float; strings and booleans are not numbers."""
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def observer_settings(
    cell: CellParameters,
    soc0: float,
    bounds: Bounds | None,
    lam: float,
    mode: str,
    theta: Mapping[str, float] | None,
    n_radial: int,
) -> tuple[ObserverModel, np.ndarray, Bounds]:
    """The observer model, its parameter vector and the parameter box, validated."""
    if not isinstance(cell, CellParameters):
        raise ParameterError(f"cell must be CellParameters, got {type(cell).__name__}")
    soc0 = real_number(soc0, "soc0 (observer initial paper SOC)")
    if not 0.0 < soc0 < 1.0:
        raise ParameterError(f"soc0 (observer initial paper SOC) must lie in (0, 1), got {soc0:g}")
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    bounds = Bounds.paper() if bounds is None else bounds
    if not isinstance(bounds, Bounds):
        raise ParameterError(f"bounds must be a Bounds, got {type(bounds).__name__}")
    return ObserverModel(cell, lam, n_radial), parse_theta(theta), bounds


@dataclass(frozen=True)
class CertifiedSettings:
    """What the certified mode assumes about the measurement (see ``docs/certified-bounds.md``).

    Attributes
    ----------
    noise_std : float
        Voltage noise standard deviation [V].
    confidence : float
        Two-sided confidence of the noise widening.
    model_error : float
        Allowance for the observer model's own SOC error (stoichiometry).
    """

    noise_std: float = defaults.NOISE_STD
    confidence: float = defaults.CONFIDENCE
    model_error: float = defaults.MODEL_ERROR


def certified_settings(
    mode: str,
    noise_std: float | None,
    confidence: float | None,
    model_error: float | None,
) -> CertifiedSettings | None:
    """The certified mode's settings, or ``None`` in the other modes.

    A certified-only setting given in another mode is an error, not silently ignored.
    """
    given = {
        name: value
        for name, value in (
            ("noise_std", noise_std), ("confidence", confidence), ("model_error", model_error)
        )
        if value is not None
    }
    if mode != "certified":
        if given:
            raise ParameterError(
                f"{', '.join(given)} only apply to mode='certified', not mode={mode!r}"
            )
        return None
    values = {name: real_number(value, name) for name, value in given.items()}
    settings = CertifiedSettings(**values)
    if settings.noise_std < 0:
        raise ParameterError(f"noise_std must be >= 0, got {settings.noise_std:g}")
    if not 0.0 < settings.confidence < 1.0:
        raise ParameterError(f"confidence must lie in (0, 1), got {settings.confidence:g}")
    if settings.model_error < 0:
        raise ParameterError(f"model_error must be >= 0, got {settings.model_error:g}")
    return settings
