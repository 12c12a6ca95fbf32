"""The estimator's settings, validated once at the API edge (batch and streaming alike).

Every check raises a :class:`~socbounds.errors.ParameterError` with a one-line message
before any work is done; the numerical core behind it assumes valid settings.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from socbounds.cell.parameters import CellParameters
from socbounds.checks import real_number
from socbounds.errors import ParameterError
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.observer import ObserverModel, parse_theta
from socbounds.estimation.uncertainty import UncertaintyModel

#: interval forms: the paper's symmetric bounds, the box hull of the linearisation,
#: and the certified bounds of :mod:`socbounds.estimation.certified`
MODES = ("paper", "hull", "certified")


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


#: the keywords of :func:`~socbounds.estimation.estimate.estimate` (and of the streaming
#: observer) that set the certified mode's :class:`UncertaintyModel`
CERTIFIED_KEYWORDS = (
    "noise_std", "noise_bound", "voltage_offset", "voltage_gain", "current_offset",
    "current_averaged", "confidence",
)


def uncertainty_settings(
    mode: str,
    bounds: Bounds | None,
    uncertainty: UncertaintyModel | None,
    given: Mapping[str, object],
) -> UncertaintyModel | None:
    """The certified mode's :class:`UncertaintyModel`, or ``None`` in the other modes.

    ``given`` holds the certified keywords the caller set (``None`` = not set); they
    override the fields of ``uncertainty`` (default: the defaults' model on ``bounds``).
    A certified-only setting in another mode is an error, not silently ignored.
    """
    set_ = {name: value for name, value in given.items() if value is not None}
    if mode != "certified":
        names = [*set_, *(["uncertainty"] if uncertainty is not None else [])]
        if names:
            raise ParameterError(
                f"{', '.join(names)} only apply to mode='certified', not mode={mode!r}"
            )
        return None
    if uncertainty is None:
        uncertainty = UncertaintyModel(bounds=Bounds.paper() if bounds is None else bounds)
    elif not isinstance(uncertainty, UncertaintyModel):
        raise ParameterError(
            f"uncertainty must be an UncertaintyModel, got {type(uncertainty).__name__}"
        )
    elif bounds is not None and not (
        np.array_equal(bounds.lower, uncertainty.bounds.lower)
        and np.array_equal(bounds.upper, uncertainty.bounds.upper)
    ):
        raise ParameterError(
            "bounds and uncertainty.bounds differ: give the box once (in the UncertaintyModel)"
        )
    unknown = set(set_) - set(CERTIFIED_KEYWORDS)
    if unknown:
        raise ParameterError(f"unknown certified setting(s) {sorted(unknown)}")
    return uncertainty.replace(**set_)
