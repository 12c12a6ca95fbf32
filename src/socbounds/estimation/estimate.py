"""Interval SOC estimation from current and voltage over a whole record (batch).

:func:`estimate` runs the whole pipeline on a :class:`~socbounds.Measurement`:
output inversion ``phi(V, I)``, the backstepping observer and its four sensitivity
systems (one LTI system, discretised once per distinct sample interval), the
interval bounds on concentration, SOC and voltage, and the sensitivity ranking.
:class:`~socbounds.estimation.streaming.IntervalObserver` does the same one sample at a
time (``update``), for live telemetry; both give the same numbers.

Sample ``k``'s current flowed over ``(t_{k-1}, t_k]`` and its voltage is read at
``t_k``; the observer holds ``(I_k, phi(V_k, I_k))`` over that interval, so the
estimate at ``t_k`` uses the data up to and including sample ``k``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Integral
from typing import TYPE_CHECKING, Any, overload

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.checks import plain
from socbounds.errors import ParameterError
from socbounds.estimation.bounds import Bounds, sensitivity_ranking
from socbounds.estimation.certified import CertifiedTerms
from socbounds.estimation.core import ObserverCore, RunState
from socbounds.estimation.flags import Flag
from socbounds.estimation.observer import THETA_NAMES
from socbounds.estimation.screening import Screening
from socbounds.estimation.uncertainty import UncertaintyModel
from socbounds.signals.fleet import FleetMeasurement
from socbounds.signals.measurement import Measurement, as_measurement

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from socbounds.estimation.fleet import FleetEstimate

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


ARRAY_FIELDS = (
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
        In certified mode, the admissible surface band, the parts of the width and the
        bias of the nominal estimate.
    uncertainty : UncertaintyModel or None
        In certified mode, the uncertainty model the bound assumes.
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
    mode: str = defaults.MODE
    bounds: Bounds = field(default_factory=Bounds.paper)
    theta: dict[str, float] = field(default_factory=dict)
    lam: float = defaults.LAMBDA
    name: str = "estimate"
    certified: CertifiedTerms | None = field(default=None, repr=False)
    uncertainty: UncertaintyModel | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return self.time.size

    def plot(
        self, true_soc: np.ndarray | None = None, ax: Sequence[Axes] | None = None
    ) -> Figure:
        """Sensitivities, SOC and voltage with bounds (three axes; :mod:`socbounds.plotting`)."""
        from socbounds.plotting import plot_estimate

        return plot_estimate(self, true_soc, ax=ax)

    def ranking(self) -> pd.Series:
        """Sensitivity ranking (paper eq. 57) on dSOC/dtheta, largest first."""
        return sensitivity_ranking(self.time, self.sensitivity)

    def sample(self, k: int) -> EstimateSample:
        """The estimate at sample ``k`` (negative: from the end, as in Python)."""
        n = self.time.size
        if isinstance(k, bool) or not isinstance(k, Integral) or not -n <= k < n:
            raise ParameterError(f"sample must be a whole number from {-n} to {n - 1}, got "
                                 f"{plain(k)}")
        k = int(k)
        return EstimateSample(
            time=float(self.time[k]),
            **{name: float(getattr(self, name)[k]) for name in ARRAY_FIELDS},
            sensitivity={name: float(s[k]) for name, s in self.sensitivity.items()},
            flags=Flag(int(self.flags[k])),
        )

    def to_frame(self) -> pd.DataFrame:
        """Per-sample results with PyBaMM-style column names."""
        import pandas as pd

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



@overload
def estimate(
    cell: CellParameters,
    measurement: FleetMeasurement,
    *,
    soc0: float | Sequence[float] | Mapping[str, float] | np.ndarray | None = ...,
    bounds: Bounds | None = ...,
    lam: float = ...,
    mode: str = ...,
    theta: Mapping[str, float] | None = ...,
    n_radial: int = ...,
    noise_std: float | None = ...,
    noise_bound: float | None = ...,
    voltage_offset: float | None = ...,
    voltage_gain: float | None = ...,
    current_offset: float | None = ...,
    current_averaged: bool | None = ...,
    confidence: float | None = ...,
    uncertainty: UncertaintyModel | None = ...,
    screening: Screening | None = ...,
) -> FleetEstimate: ...


@overload
def estimate(
    cell: CellParameters,
    measurement: Measurement | Any,
    *,
    soc0: float | None = ...,
    bounds: Bounds | None = ...,
    lam: float = ...,
    mode: str = ...,
    theta: Mapping[str, float] | None = ...,
    n_radial: int = ...,
    noise_std: float | None = ...,
    noise_bound: float | None = ...,
    voltage_offset: float | None = ...,
    voltage_gain: float | None = ...,
    current_offset: float | None = ...,
    current_averaged: bool | None = ...,
    confidence: float | None = ...,
    uncertainty: UncertaintyModel | None = ...,
    screening: Screening | None = ...,
) -> Estimate: ...


def estimate(
    cell: CellParameters,
    measurement: Measurement | FleetMeasurement | Any,
    *,
    soc0: Any = defaults.OBSERVER_SOC0,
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
) -> Estimate | FleetEstimate:
    """Interval SOC estimate over a whole measurement (batch).

    Parameters
    ----------
    cell : CellParameters
        The observer's (nominal) cell model.
    measurement : Measurement, pybamm.Solution or FleetMeasurement
        Sampled current [A] (positive on discharge) and voltage [V]; a PyBaMM solution
        is read with :meth:`Measurement.from_pybamm`; a fleet is estimated cell by cell
        (:func:`~socbounds.estimation.fleet.estimate_fleet`, a :class:`FleetEstimate`
        back, each cell's estimate exactly its single-cell one).
    soc0 : float or None
        The observer's initial paper SOC (uniform particle); ``delta`` scales it
        (default :data:`socbounds.defaults.OBSERVER_SOC0`, the paper's). None: the
        observer starts from the readings: the first usable reading places the particle
        and the following ones refine it (a re-anchoring with no prior,
        :mod:`socbounds.estimation.anchoring`), the samples of its first
        ``recovery_time_constants`` flagged :attr:`Flag.RECOVERING` (under load, on a
        flat OCV, readings misplace the cell and the paper and hull intervals do not
        describe it; ``docs/faults.md``). For a fleet also one per cell (a sequence in
        fleet order, or a mapping by cell id).
    bounds : Bounds, optional
        Parameter box; default :meth:`Bounds.paper`.
    lam : float
        Backstepping target damping ``lambda < 0``.
    mode : {"paper", "hull", "certified"}
        Interval form: the paper's (eqs. 55-56), the box hull of the first-order
        expansion (:mod:`socbounds.estimation.bounds`), or the certified bound on the
        true SOC under an explicit uncertainty model
        (:mod:`socbounds.estimation.certified`, ``docs/certified-bounds.md``).
    theta : mapping, optional
        Observer parameters ``eps, q, gamma, delta`` (missing keys nominal = 1).
    n_radial : int
        Radial grid intervals of the observer.
    noise_std, noise_bound, voltage_offset, voltage_gain, current_offset : float, optional
        Certified mode only: the voltage noise's standard deviation [V] or hard bound
        [V], bounds on the voltage sensor's offset [V] and relative gain error, and on
        the current sensor's offset [A] (fields of :class:`UncertaintyModel`; defaults
        in :mod:`socbounds.defaults`).
    current_averaged : bool, optional
        Certified mode only: each current sample is its interval's average.
    confidence : float, optional
        Certified mode only: two-sided confidence of the noise spread.
    uncertainty : UncertaintyModel, optional
        Certified mode only: the whole uncertainty model (e.g. from a fitted cell);
        the keywords above override its fields.
    screening : Screening, optional
        Thresholds of the fault screening (:mod:`socbounds.estimation.screening`,
        ``docs/faults.md``): samples known to be bad are flagged and do not drive the
        estimate.

    Returns
    -------
    Estimate

    Raises
    ------
    ParameterError
        For invalid settings (``lam`` beyond what the observer realises, ``soc0`` outside
        the cell's range, ``theta`` outside ``bounds``), or a certified-only setting in
        another mode.
    """
    if isinstance(measurement, FleetMeasurement):
        from socbounds.estimation.fleet import estimate_fleet

        return estimate_fleet(
            cell, measurement, soc0=soc0, bounds=bounds, lam=lam, mode=mode, theta=theta,
            n_radial=n_radial, noise_std=noise_std, noise_bound=noise_bound,
            voltage_offset=voltage_offset, voltage_gain=voltage_gain,
            current_offset=current_offset, current_averaged=current_averaged,
            confidence=confidence, uncertainty=uncertainty, screening=screening)
    measurement = as_measurement(measurement)
    core = ObserverCore(
        cell, soc0=soc0, bounds=bounds, lam=lam, mode=mode, theta=theta, n_radial=n_radial,
        uncertainty=uncertainty, screening=screening, certified={
            "noise_std": noise_std, "noise_bound": noise_bound,
            "voltage_offset": voltage_offset, "voltage_gain": voltage_gain,
            "current_offset": current_offset, "current_averaged": current_averaged,
            "confidence": confidence,
        })
    return run_block(core, core.initial_state(), measurement)


def run_block(
    core: ObserverCore, state: RunState, measurement: Measurement, *,
    dt_before: float | None = None,
) -> Estimate:
    """The estimate at a block of consecutive samples, continuing ``state`` (advanced).

    The batch :func:`estimate` is one block; the command line's chunked mode runs one per
    chunk, ``dt_before`` being the interval from the previous chunk's last sample.
    """
    dts = np.concatenate([[np.nan if dt_before is None else dt_before],
                          np.diff(measurement.time)])
    out = core.run(measurement.current, measurement.voltage, dts, state)
    box, theta_arr, cell = core.bounds, core.theta, core.cell
    terms = out.pop("terms", None)
    return Estimate(
        time=measurement.time,
        current=measurement.current,
        measured_voltage=measurement.voltage,
        radius=core.model.r * cell.R_n,
        mode=core.mode,
        bounds=box,
        theta=dict(zip(THETA_NAMES, map(float, theta_arr), strict=True)),
        uncertainty=core.unc,
        lam=core.lam,
        name=measurement.name,
        certified=terms,
        **out,
    )
