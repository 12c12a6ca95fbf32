"""The flat-road vehicle model: from a speed schedule to a per-cell current profile.

A :class:`~socbounds.drivecycles.speed.SpeedTrace` is turned into battery power by a
flat-road vehicle model (:class:`VehicleParameters`, :func:`power_breakdown`; the
equations are in ``docs/model.md``) and into a per-cell current
:class:`~socbounds.Profile` (:func:`cell_current`).

Sample/interval alignment
-------------------------
A speed trace of ``n`` samples has ``n - 1`` steps. Step ``k`` (``k = 1 .. n-1``)
runs over ``(t_{k-1}, t_k]`` at the mean speed ``(v_{k-1} + v_k)/2`` and gives one
battery power and one cell current. Following the :class:`~socbounds.Profile`
convention (the current of sample ``k`` flows over the interval ending at ``t_k``)
that current is stored at sample ``k``, so the profile has the same ``n`` sample
times as the trace and ``Profile.charge_throughput()`` is exactly the charge of the
``n - 1`` steps. Sample 0 carries the current of the vehicle holding speed ``v_0``
before the trace starts (auxiliaries only for a trace that starts at rest, as every
EPA schedule does); it carries no charge.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from socbounds.checks import real_number, whole_number
from socbounds.drivecycles.speed import MPH, SpeedTrace
from socbounds.errors import ParameterError
from socbounds.signals.profile import Profile


@dataclass(frozen=True)
class VehicleParameters:
    """A battery electric vehicle on a flat road (``docs/model.md``, vehicle model).

    The defaults are the mid-size PHEV-like vehicle of ``docs/model.md``, which gives UDDS cell
    currents close to the paper's profiles.

    Parameters
    ----------
    mass_kg : float
        Vehicle test mass m [kg].
    drag_coefficient : float
        Aerodynamic drag coefficient Cd [-].
    frontal_area_m2 : float
        Frontal area A_f [m^2].
    rolling_resistance : float
        Rolling resistance coefficient Crr [-].
    drivetrain_efficiency : float
        Battery-to-wheel efficiency eta_dt in traction, in (0, 1].
    regen_efficiency : float
        Wheel-to-battery efficiency eta_regen of regenerative braking, in [0, 1].
    auxiliary_power_W : float
        Auxiliary load P_aux [W], drawn at all times (>= 0).
    cells_in_series, cells_in_parallel : int
        Pack layout N_s x N_p (96s10p).
    cell_voltage_V : float
        Nominal cell voltage V_nom [V] used to turn pack power into cell current.
    battery_power_min_W, battery_power_max_W : float
        Clip of the battery power [W]: most negative (charge, -40 kW) and most
        positive (discharge, +60 kW) value.
    air_density_kg_m3 : float
        Air density rho_air [kg/m^3].
    gravity_m_s2 : float
        Gravitational acceleration g [m/s^2].
    """

    mass_kg: float = 1700.0
    drag_coefficient: float = 0.30
    frontal_area_m2: float = 2.2
    rolling_resistance: float = 0.009
    drivetrain_efficiency: float = 0.90
    regen_efficiency: float = 0.90
    auxiliary_power_W: float = 300.0
    cells_in_series: int = 96
    cells_in_parallel: int = 10
    cell_voltage_V: float = 3.3
    battery_power_min_W: float = -40e3
    battery_power_max_W: float = 60e3
    air_density_kg_m3: float = 1.2
    gravity_m_s2: float = 9.81

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.startswith("cells_"):
                object.__setattr__(self, f.name, whole_number(value, f"vehicle: {f.name}"))
            else:
                object.__setattr__(self, f.name, real_number(value, f"vehicle: {f.name}"))
        positive = ("mass_kg", "frontal_area_m2", "cell_voltage_V", "air_density_kg_m3")
        for name in (*positive, "gravity_m_s2"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"vehicle: {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("drag_coefficient", "rolling_resistance", "auxiliary_power_W"):
            if getattr(self, name) < 0:
                raise ParameterError(f"vehicle: {name} must be >= 0, got {getattr(self, name)!r}")
        if not 0 < self.drivetrain_efficiency <= 1:
            raise ParameterError(
                f"vehicle: drivetrain_efficiency must be in (0, 1], "
                f"got {self.drivetrain_efficiency!r}"
            )
        if not 0 <= self.regen_efficiency <= 1:
            raise ParameterError(
                f"vehicle: regen_efficiency must be in [0, 1], got {self.regen_efficiency!r}"
            )
        if not self.battery_power_min_W <= 0:
            raise ParameterError(
                f"vehicle: battery_power_min_W must be <= 0 (charge), "
                f"got {self.battery_power_min_W!r}"
            )
        if not self.battery_power_max_W > 0:
            raise ParameterError(
                f"vehicle: battery_power_max_W must be > 0 (discharge), "
                f"got {self.battery_power_max_W!r}"
            )

    @property
    def n_cells(self) -> int:
        """Number of cells in the pack, N_s N_p."""
        return self.cells_in_series * self.cells_in_parallel

    @property
    def pack_voltage_V(self) -> float:
        """Nominal pack voltage N_s V_nom [V]."""
        return self.cells_in_series * self.cell_voltage_V


def regen_fraction(speed: np.ndarray | float) -> np.ndarray:
    """Fraction of the braking power that is regenerated, f(v) of ``docs/model.md``.

    ``f(v) = 0.98 / (1 + 500 exp(-0.99 (v_mph + 1)))`` with ``v_mph`` the speed in
    mph: about 0.5 % at standstill, 50 % near 5.3 mph, 97 % above 10 mph.

    Parameters
    ----------
    speed : float or array_like
        Speed [m/s].
    """
    v_mph = np.asarray(speed, dtype=float) / MPH
    return 0.98 / (1.0 + 500.0 * np.exp(-0.99 * (v_mph + 1.0)))


# -- vehicle model --------------------------------------------------------------------


@dataclass(frozen=True)
class PowerBreakdown:
    """Power flows of the vehicle model, one value per step (``n - 1`` for ``n`` samples).

    Step ``k`` runs over ``(time[k] - dt[k], time[k]]``. All powers in W. Battery
    power before the clip is
    ``traction_power / eta_dt - recovered_power + auxiliary_power``.

    Attributes
    ----------
    time : ndarray
        End time of each step [s] (trace samples 1 .. n-1).
    dt : ndarray
        Step length [s].
    mean_speed : ndarray
        Mean speed of the step [m/s].
    aerodynamic_power, rolling_power, inertial_power : ndarray
        Road-load terms ``0.5 rho Cd A v^3``, ``m g Crr v``, ``m (v_k^2 - v_k-1^2)/(2 dt)``.
    wheel_power : ndarray
        Their sum, P_wheel (negative when braking).
    traction_power : ndarray
        ``max(P_wheel, 0)``, power at the wheels while driving.
    braking_power : ndarray
        ``max(-P_wheel, 0)``, power at the wheels while braking.
    regen_fraction : ndarray
        f(mean speed), the regenerated fraction of the braking power.
    recovered_power : ndarray
        ``f eta_regen braking_power``, braking power that reaches the battery (>= 0).
    auxiliary_power : ndarray
        P_aux.
    battery_power_unclipped : ndarray
        Battery power (> 0 = discharge) before the clip.
    battery_power : ndarray
        Battery power after the clip to ``[battery_power_min_W, battery_power_max_W]``.
    """

    time: np.ndarray
    dt: np.ndarray
    mean_speed: np.ndarray
    aerodynamic_power: np.ndarray
    rolling_power: np.ndarray
    inertial_power: np.ndarray
    wheel_power: np.ndarray
    traction_power: np.ndarray
    braking_power: np.ndarray
    regen_fraction: np.ndarray
    recovered_power: np.ndarray
    auxiliary_power: np.ndarray
    battery_power_unclipped: np.ndarray
    battery_power: np.ndarray

    @property
    def clipped(self) -> np.ndarray:
        """True for the steps where the clip changed the battery power."""
        return self.battery_power != self.battery_power_unclipped

    def energy(self, name: str) -> float:
        """Time integral of one of the power arrays over all steps [J]."""
        return float(np.sum(getattr(self, name) * self.dt))


def _step_powers(
    v_prev: np.ndarray, v: np.ndarray, dt: np.ndarray, vehicle: VehicleParameters
) -> dict[str, np.ndarray]:
    vm = 0.5 * (v_prev + v)
    aero = 0.5 * vehicle.air_density_kg_m3 * vehicle.drag_coefficient * vehicle.frontal_area_m2
    aero = aero * vm**3
    rolling = vehicle.mass_kg * vehicle.gravity_m_s2 * vehicle.rolling_resistance * vm
    inertial = vehicle.mass_kg * (v**2 - v_prev**2) / (2.0 * dt)
    wheel = aero + inertial + rolling
    traction = np.maximum(wheel, 0.0)
    braking = np.maximum(-wheel, 0.0)
    f = regen_fraction(vm)
    recovered = f * vehicle.regen_efficiency * braking
    aux = np.full_like(vm, vehicle.auxiliary_power_W)
    # traction branch P_wheel/eta_dt + P_aux, braking branch f eta_regen P_wheel + P_aux
    unclipped = traction / vehicle.drivetrain_efficiency - recovered + aux
    battery = np.clip(unclipped, vehicle.battery_power_min_W, vehicle.battery_power_max_W)
    return {
        "mean_speed": vm,
        "aerodynamic_power": aero,
        "rolling_power": rolling,
        "inertial_power": inertial,
        "wheel_power": wheel,
        "traction_power": traction,
        "braking_power": braking,
        "regen_fraction": f,
        "recovered_power": recovered,
        "auxiliary_power": aux,
        "battery_power_unclipped": unclipped,
        "battery_power": battery,
    }


def power_breakdown(trace: SpeedTrace, vehicle: VehicleParameters | None = None) -> PowerBreakdown:
    """The vehicle model of ``docs/model.md``, step by step.

    Parameters
    ----------
    trace : SpeedTrace
        Speed schedule of ``n`` samples.
    vehicle : VehicleParameters, optional
        Vehicle; the ``docs/model.md`` §11.2 defaults when omitted.

    Returns
    -------
    PowerBreakdown
        ``n - 1`` steps; step ``k`` ends at sample ``k + 1`` of the trace.
    """
    vehicle = vehicle or VehicleParameters()
    dt = np.diff(trace.time)
    powers = _step_powers(trace.speed[:-1], trace.speed[1:], dt, vehicle)
    return PowerBreakdown(time=trace.time[1:].copy(), dt=dt, **powers)


def cell_current(trace: SpeedTrace, vehicle: VehicleParameters | None = None) -> Profile:
    """Per-cell current of a vehicle driving ``trace``, ``I = P_bat / (N_s N_p V_nom)``.

    Parameters
    ----------
    trace : SpeedTrace
        Speed schedule of ``n`` samples.
    vehicle : VehicleParameters, optional
        Vehicle; the ``docs/model.md`` defaults when omitted.

    Returns
    -------
    Profile
        ``n`` samples at the trace's times, current [A] positive on discharge,
        named like the trace. ``current[k]`` (``k >= 1``) is the current of the step
        ``(t_{k-1}, t_k]`` (see :func:`power_breakdown`), as the Profile convention
        requires; ``current[0]`` is the current of the vehicle holding speed
        ``v_0`` before the start (auxiliaries only from rest) and carries no charge.
    """
    vehicle = vehicle or VehicleParameters()
    breakdown = power_breakdown(trace, vehicle)
    v0 = trace.speed[:1]
    before = _step_powers(v0, v0, np.ones(1), vehicle)["battery_power"]
    power = np.concatenate([before, breakdown.battery_power])
    return Profile(
        trace.time.copy(), power / (vehicle.n_cells * vehicle.cell_voltage_V), trace.name
    )
