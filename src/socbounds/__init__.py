"""socbounds: interval state-of-charge estimation for lithium-ion cells.

Data flows one way: profile -> plant -> measurement -> estimator -> estimate.
"""

from socbounds.bounds import Bounds
from socbounds.errors import InputError, OutOfRangeError, ParameterError, SocboundsError
from socbounds.estimate import Estimate, EstimateSample, Flag, IntervalObserver, estimate
from socbounds.measurement import Measurement
from socbounds.observer import ObserverModel
from socbounds.ocp import OCP, AnalyticOCP, TabulatedOCP
from socbounds.parameters import CellParameters
from socbounds.plant import SPM, SimulationResult, simulate
from socbounds.profiles import Profile
from socbounds.reduced import ReducedModel

__version__ = "0.1.0"

__all__ = [
    "OCP",
    "SPM",
    "AnalyticOCP",
    "Bounds",
    "CellParameters",
    "Estimate",
    "EstimateSample",
    "Flag",
    "InputError",
    "IntervalObserver",
    "Measurement",
    "ObserverModel",
    "OutOfRangeError",
    "ParameterError",
    "Profile",
    "ReducedModel",
    "SimulationResult",
    "SocboundsError",
    "TabulatedOCP",
    "estimate",
    "simulate",
]
