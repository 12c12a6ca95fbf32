"""socbounds: interval state-of-charge estimation for lithium-ion cells.

Data flows one way: profile -> plant -> measurement -> estimator -> estimate.
"""

from socbounds.cell.ocp import OCP, AnalyticOCP, TabulatedOCP
from socbounds.cell.parameters import CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.errors import (
    InputError,
    ModelWarning,
    OutOfRangeError,
    ParameterError,
    SocboundsError,
)
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.estimate import Estimate, EstimateSample, estimate
from socbounds.estimation.flags import Flag
from socbounds.estimation.fleet import FleetEstimate, estimate_fleet
from socbounds.estimation.observer import ObserverModel
from socbounds.estimation.screening import Screening
from socbounds.estimation.streaming import IntervalObserver
from socbounds.estimation.uncertainty import UncertaintyModel
from socbounds.plant import SPM, SimulationResult, simulate
from socbounds.signals.fleet import FleetMeasurement
from socbounds.signals.measurement import Measurement
from socbounds.signals.profile import Profile

__version__ = "0.1.0"


def __getattr__(name: str) -> object:
    """``sb.fit_cell`` without importing the fitting machinery at ``import socbounds``."""
    if name == "fit_cell":
        from socbounds.studies.fitting import fit_cell

        return fit_cell
    raise AttributeError(f"module 'socbounds' has no attribute {name!r}")


__all__ = [
    "OCP",
    "SPM",
    "AnalyticOCP",
    "Bounds",
    "CellParameters",
    "Estimate",
    "EstimateSample",
    "Flag",
    "FleetEstimate",
    "FleetMeasurement",
    "InputError",
    "IntervalObserver",
    "Measurement",
    "ModelWarning",
    "ObserverModel",
    "OutOfRangeError",
    "ParameterError",
    "Profile",
    "ReducedModel",
    "Screening",
    "SimulationResult",
    "SocboundsError",
    "TabulatedOCP",
    "UncertaintyModel",
    "estimate",
    "estimate_fleet",
    "fit_cell",
    "simulate",
]
