"""socbounds: interval state-of-charge estimation for lithium-ion cells.

Data flows one way: profile -> plant -> measurement -> estimator -> estimate.
"""

from socbounds.errors import InputError, OutOfRangeError, ParameterError, SocboundsError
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
    "CellParameters",
    "InputError",
    "OutOfRangeError",
    "ParameterError",
    "Profile",
    "ReducedModel",
    "SimulationResult",
    "SocboundsError",
    "TabulatedOCP",
    "simulate",
]
