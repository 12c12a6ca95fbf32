"""Drive cycles: from a vehicle speed schedule to a per-cell current profile.

A :class:`SpeedTrace` (time [s], speed [m/s]) is turned into battery power by the
flat-road vehicle model of ``spec/MODEL.md`` §9 (:class:`VehicleParameters`,
:func:`power_breakdown`) and into a per-cell current :class:`~socbounds.Profile`
(:func:`cell_current`). :func:`drive_cycle` does the whole chain for a shipped EPA
schedule (``"UDDS"``, ``"US06"``, ``"HWFET"``) or a speed CSV, with repeats, a
trailing rest and the authors' rescaling to a given net fraction of capacity
(:func:`scale_to_net_fraction`).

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

import math
import re
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from socbounds.dataio import find_column, numeric_column, read_csv
from socbounds.errors import InputError, ParameterError
from socbounds.profiles import Profile, check_time_and_values

#: one mile per hour [m/s]
MPH = 0.44704
#: one kilometre per hour [m/s]
KMH = 1.0 / 3.6
#: one mile [m]
MILE = 1609.344

#: speed units accepted by :meth:`SpeedTrace.from_csv`, as factors to m/s
SPEED_UNITS = {"mph": MPH, "km/h": KMH, "m/s": 1.0}
_UNIT_ALIASES = {
    "mph": "mph",
    "mi/h": "mph",
    "km/h": "km/h",
    "kmh": "km/h",
    "kph": "km/h",
    "kmph": "km/h",
    "m/s": "m/s",
    "mps": "m/s",
    "ms": "m/s",
}
# unit inference from a column name: km/h first ("kmph" contains "mph"), then mph, m/s
_UNIT_PATTERNS = (
    ("km/h", re.compile(r"km\s*/\s*h|kmh|kph|km_h|kmph|km\s+h|kilomet")),
    ("mph", re.compile(r"mph|mi\s*/\s*h|mi_h|miles?\s*per\s*hour")),
    (
        "m/s",
        re.compile(r"m\s*/\s*s|mps|(?:^|[_\s\[(])m_s(?:$|[_\s\])])|met(?:er|re)s?\s*per\s*sec"),
    ),
)

_TIME_KEYS = ("time", "t_s", "t", "cycsecs", "secs", "seconds")
_SPEED_KEYS = ("speed", "velocity", "cycmps", "mph", "kph", "kmh", "mps", "v")


# -- vehicle --------------------------------------------------------------------------


@dataclass(frozen=True)
class VehicleParameters:
    """A battery electric vehicle on a flat road (``spec/MODEL.md`` §9).

    The defaults are the mid-size PHEV-like vehicle of §9, which gives UDDS cell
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
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                    raise ParameterError(
                        f"vehicle: {f.name} must be a whole number of cells, got {value!r}"
                    )
                if value < 1:
                    raise ParameterError(f"vehicle: {f.name} must be >= 1, got {value!r}")
                object.__setattr__(self, f.name, int(value))
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ParameterError(f"vehicle: {f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"vehicle: {f.name} must be finite, got {value!r}")
            object.__setattr__(self, f.name, float(value))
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
    """Fraction of the braking power that is regenerated, f(v) of ``MODEL.md`` §9.

    ``f(v) = 0.98 / (1 + 500 exp(-0.99 (v_mph + 1)))`` with ``v_mph`` the speed in
    mph: about 0.5 % at standstill, 50 % near 5.3 mph, 97 % above 10 mph.

    Parameters
    ----------
    speed : float or array_like
        Speed [m/s].
    """
    v_mph = np.asarray(speed, dtype=float) / MPH
    return 0.98 / (1.0 + 500.0 * np.exp(-0.99 * (v_mph + 1.0)))


# -- speed traces ---------------------------------------------------------------------


def _unit_factor(unit: str) -> tuple[str, float]:
    key = _UNIT_ALIASES.get(str(unit).strip().lower().replace(" ", ""))
    if key is None:
        raise InputError(f"unknown speed unit {unit!r}; use 'mph', 'km/h' or 'm/s'")
    return key, SPEED_UNITS[key]


def infer_speed_unit(column: str) -> str | None:
    """The speed unit a column name states (``"speed_mph"`` -> ``"mph"``), or None."""
    low = str(column).strip().lower()
    for unit, pattern in _UNIT_PATTERNS:
        if pattern.search(low):
            return unit
    return None


@dataclass(frozen=True)
class SpeedTrace:
    """A vehicle speed schedule.

    Parameters
    ----------
    time : array_like
        Sample times [s], strictly increasing, at least two samples.
    speed : array_like
        Vehicle speed [m/s] at each sample, >= 0.
    name : str
        Label, used to name the current profiles made from the trace.
    """

    time: np.ndarray
    speed: np.ndarray
    name: str = "trace"

    def __post_init__(self) -> None:
        time = np.asarray(self.time, dtype=float)
        speed = np.asarray(self.speed, dtype=float)
        what = f"speed trace {self.name!r}"
        check_time_and_values(time, {"speed": speed}, what)
        if time.size < 2:
            raise InputError(f"{what}: needs at least two samples, got {time.size}")
        bad = np.flatnonzero(speed < 0)
        if bad.size:
            k = int(bad[0])
            raise InputError(f"{what}: speed is negative at sample {k} ({speed[k]!r} m/s)")
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "speed", speed)

    def __len__(self) -> int:
        return self.time.size

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.time[-1] - self.time[0])

    @property
    def distance(self) -> float:
        """Distance driven [m], the trapezoid rule (mean speed per step).

        This is the distance the vehicle model drives. For a schedule that starts
        and ends at rest, as EPA schedules do, it equals the rectangle sum of the
        1 Hz speeds, which is how EPA quotes its distances.
        """
        return float(np.sum(0.5 * (self.speed[1:] + self.speed[:-1]) * np.diff(self.time)))

    @property
    def max_speed(self) -> float:
        """Maximum speed [m/s]."""
        return float(np.max(self.speed))

    @property
    def distance_mi(self) -> float:
        """Distance driven [mi]."""
        return self.distance / MILE

    @property
    def max_speed_mph(self) -> float:
        """Maximum speed [mph]."""
        return self.max_speed / MPH

    def repeat(self, n: int) -> SpeedTrace:
        """The trace driven ``n`` times back to back, named e.g. ``"UDDSx2"``.

        The copies are chained: the first sample of each later copy coincides with
        the last sample of the one before and is dropped, so the result lasts
        exactly ``n`` durations. For a trace that ends at the speed it starts with
        (every EPA schedule starts and ends at rest) the distance is exactly ``n``
        times the distance; otherwise the joining step runs from the final speed
        to the second speed of the trace.
        """
        n = _whole(n, "repeats")
        if n == 1:
            return self
        t = self.time - self.time[0]
        times = [self.time]
        speeds = [self.speed]
        for i in range(1, n):
            times.append(self.time[0] + i * self.duration + t[1:])
            speeds.append(self.speed[1:])
        return SpeedTrace(np.concatenate(times), np.concatenate(speeds), f"{self.name}x{n}")

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        speed_column: str | None = None,
        unit: str | None = None,
        time_column: str | None = None,
        name: str | None = None,
    ) -> SpeedTrace:
        """Load a speed trace from a CSV file (``#`` lines are comments).

        Parameters
        ----------
        path : str or Path
            CSV file with a header row.
        speed_column : str, optional
            Speed column; by default the first whose name starts with or contains
            ``speed`` or ``velocity`` (or is ``mph``, ``kph``, ``mps``, ``v``...).
        unit : {"mph", "km/h", "m/s"}, optional
            Unit of the speed column. By default it is read from the column name
            (``speed_mph``, ``Speed [km/h]``, ``v_mps``, ``speed (m/s)``...); a
            column name that states no unit is an error.
        time_column : str, optional
            Time column [s]; by default the first named ``time``, ``t_s``, ``t`` or
            ``cycSecs``.
        name : str, optional
            Label; by default the file stem.

        Raises
        ------
        InputError
            Unreadable file, missing or non-numeric column, time not increasing,
            negative speed, or a unit that is unknown or cannot be inferred.
        """
        frame = read_csv(path)
        t_col = time_column or find_column(frame, path, _TIME_KEYS, "time")
        v_col = speed_column or _find_speed_column(frame, path, t_col)
        if unit is None:
            inferred = infer_speed_unit(v_col)
            if inferred is None:
                raise InputError(
                    f"{path}: cannot tell the unit of speed column {v_col!r} from its name; "
                    "pass unit='mph', 'km/h' or 'm/s'"
                )
            unit = inferred
        _, factor = _unit_factor(unit)
        return cls(
            numeric_column(frame, t_col, path),
            factor * numeric_column(frame, v_col, path),
            name or Path(path).stem,
        )


def _find_speed_column(frame: pd.DataFrame, path: str | Path, time_column: str) -> str:
    others = frame.drop(columns=[time_column], errors="ignore")
    if others.empty and not len(others.columns):
        raise InputError(f"{path}: no speed column found among {list(frame.columns)}")
    return find_column(others, path, _SPEED_KEYS, "speed")


def _real(value: object, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{what} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ParameterError(f"{what} must be finite, got {value!r}")
    return float(value)


def _whole(n: object, what: str) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError(f"{what} must be a whole number >= 1, got {n!r}")
    return int(n)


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
    """The vehicle model of ``MODEL.md`` §9, step by step.

    Parameters
    ----------
    trace : SpeedTrace
        Speed schedule of ``n`` samples.
    vehicle : VehicleParameters, optional
        Vehicle; the §9 defaults when omitted.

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
        Vehicle; the ``MODEL.md`` §9 defaults when omitted.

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


# -- profile options ------------------------------------------------------------------


def scale_to_net_fraction(
    profile: Profile, fraction: float = 0.40, capacity_Ah: float = 2.3
) -> Profile:
    """Scale a profile's current so that it removes ``fraction`` of capacity net.

    The paper's authors rescaled every drive-cycle profile to remove 40 % of the
    cell capacity net. The current is multiplied by one constant factor, so the
    shape, and the ratio of charge to discharge peaks, is kept.

    Parameters
    ----------
    profile : Profile
        Current profile; its net charge (``Profile.charge_throughput``) must be of
        the sign of ``fraction`` and not close to zero.
    fraction : float
        Net fraction of capacity to remove, in [-1, 1], not 0 (negative = the
        profile charges the cell net).
    capacity_Ah : float
        Cell capacity [Ah] (the Perez2015 cell: 2.3 Ah).

    Returns
    -------
    Profile
        Same times and name, scaled current; ``charge_throughput()`` equals
        ``fraction * capacity_Ah``.

    Raises
    ------
    ParameterError
        ``fraction`` or ``capacity_Ah`` out of range.
    InputError
        The profile's net charge is about zero or of the opposite sign.
    """
    fraction = _real(fraction, "net fraction")
    if not 0 < abs(fraction) <= 1:
        raise ParameterError(f"net fraction must be in [-1, 0) or (0, 1], got {fraction!r}")
    capacity_Ah = _real(capacity_Ah, "capacity_Ah")
    if not capacity_Ah > 0:
        raise ParameterError(f"capacity_Ah must be > 0, got {capacity_Ah!r}")
    net = profile.charge_throughput()
    gross = float(np.sum(np.abs(profile.current[1:]) * np.diff(profile.time)) / 3600.0)
    if gross == 0 or abs(net) <= 1e-6 * gross:
        raise InputError(
            f"profile {profile.name!r}: net charge is about zero ({net:.3g} Ah), "
            "it cannot be scaled to a net fraction of capacity"
        )
    if net * fraction < 0:
        direction = "discharges" if net > 0 else "charges"
        raise InputError(
            f"profile {profile.name!r} {direction} the cell net ({net:.4g} Ah); "
            f"it cannot be scaled to a net fraction of {fraction:g}"
        )
    factor = fraction * capacity_Ah / net
    return Profile(profile.time, profile.current * factor, profile.name)


def append_rest(profile: Profile, seconds: float, dt: float = 1.0) -> Profile:
    """Append ``seconds`` of zero current after the last sample, every ``dt`` s.

    The last rest step is shorter when ``seconds`` is not a multiple of ``dt``.
    The name is unchanged.
    """
    seconds = _real(seconds, "rest")
    dt = _real(dt, "rest time step")
    if seconds < 0:
        raise ParameterError(f"rest must be >= 0 s, got {seconds!r}")
    if not dt > 0:
        raise ParameterError(f"rest time step must be > 0 s, got {dt!r}")
    if seconds == 0:
        return profile
    steps = np.arange(dt, seconds, dt)
    steps = steps[steps < seconds - 1e-9 * max(dt, seconds)]
    extra = profile.time[-1] + np.append(steps, float(seconds))
    return Profile(
        np.concatenate([profile.time, extra]),
        np.concatenate([profile.current, np.zeros(extra.size)]),
        profile.name,
    )


# -- shipped schedules ----------------------------------------------------------------


@dataclass(frozen=True)
class CycleInfo:
    """Metadata of a shipped drive cycle.

    Attributes
    ----------
    name : str
        Cycle name (``"UDDS"``).
    description : str
        What the schedule is.
    duration_s : float
        Duration [s].
    distance_mi : float
        Distance [mi] (trapezoid rule, see :attr:`SpeedTrace.distance`).
    max_speed_mph : float
        Maximum speed [mph].
    source : str
        Where the shipped file comes from (file name and original unit).
    """

    name: str
    description: str
    duration_s: float
    distance_mi: float
    max_speed_mph: float
    source: str


_SHIPPED = {
    "UDDS": ("udds.csv", "EPA Urban Dynamometer Driving Schedule (FTP-72, LA-4)"),
    "US06": ("us06.csv", "EPA US06 Supplemental FTP (aggressive, high-speed driving)"),
    "HWFET": ("hwfet.csv", "EPA Highway Fuel Economy Test"),
}
_SOURCE = (
    "fastsim 2.1.5 (NREL, Apache-2.0), fastsim/resources/cycles/{file} "
    "(columns cycSecs [s], cycMps [m/s]); EPA schedule, public domain"
)


def available_cycles() -> list[str]:
    """Names of the shipped drive cycles (``["HWFET", "UDDS", "US06"]``)."""
    return sorted(_SHIPPED)


def speed_trace(name: str) -> SpeedTrace:
    """The speed trace of a shipped drive cycle, name case-insensitive (``"udds"``)."""
    key = str(name).strip().upper()
    if key not in _SHIPPED:
        raise InputError(
            f"unknown drive cycle {name!r}; shipped cycles: {', '.join(available_cycles())}, "
            "or give the path to a speed CSV"
        )
    resource = resources.files("socbounds").joinpath("data", "cycles", _SHIPPED[key][0])
    with resources.as_file(resource) as path:
        return SpeedTrace.from_csv(
            path, speed_column="cycMps", unit="m/s", time_column="cycSecs", name=key
        )


def cycle_metadata() -> dict[str, CycleInfo]:
    """Metadata of every shipped cycle, computed from the shipped data."""
    info = {}
    for key in available_cycles():
        trace = speed_trace(key)
        file, description = _SHIPPED[key]
        info[key] = CycleInfo(
            name=key,
            description=description,
            duration_s=trace.duration,
            distance_mi=trace.distance_mi,
            max_speed_mph=trace.max_speed_mph,
            source=_SOURCE.format(file=file),
        )
    return info


def drive_cycle(
    name: str | Path | SpeedTrace,
    repeats: int = 1,
    rest: float = 0.0,
    vehicle: VehicleParameters | None = None,
    net_fraction: float | None = None,
    capacity_Ah: float = 2.3,
    unit: str | None = None,
) -> Profile:
    """A per-cell current profile for a drive cycle.

    Parameters
    ----------
    name : str, Path or SpeedTrace
        A shipped cycle (``"UDDS"``, ``"US06"``, ``"HWFET"``, case-insensitive), the
        path to a speed CSV (see :meth:`SpeedTrace.from_csv`) or a trace.
    repeats : int
        Number of times the schedule is driven back to back (:meth:`SpeedTrace.repeat`).
    rest : float
        Seconds of zero current appended at the end, at 1 s steps.
    vehicle : VehicleParameters, optional
        Vehicle; the ``MODEL.md`` §9 defaults when omitted.
    net_fraction : float, optional
        If given, scale the current so that the profile removes this fraction of
        ``capacity_Ah`` net (the authors used 0.40); see :func:`scale_to_net_fraction`.
    capacity_Ah : float
        Cell capacity [Ah] for ``net_fraction``.
    unit : str, optional
        Speed unit of a CSV file when its column name does not state it.

    Returns
    -------
    Profile
        Named ``"UDDS"``, ``"UDDSx2"``... (file stem for a CSV).
    """
    if isinstance(name, SpeedTrace):
        trace = name
    elif str(name).strip().upper() in _SHIPPED:
        trace = speed_trace(str(name))
    elif isinstance(name, Path) or Path(str(name)).suffix or Path(str(name)).is_file():
        trace = SpeedTrace.from_csv(name, unit=unit)
    else:
        speed_trace(str(name))  # raises the unknown-cycle error
        raise AssertionError("unreachable")
    profile = cell_current(trace.repeat(repeats), vehicle)
    if net_fraction is not None:
        profile = scale_to_net_fraction(profile, net_fraction, capacity_Ah)
    return append_rest(profile, rest)


def is_speed_file(path: str | Path) -> bool:
    """Whether a CSV file holds a speed trace: a speed column and no current column."""
    frame = read_csv(path)
    for keys, wanted in ((("current", "i_a", "i"), False), (_SPEED_KEYS, True)):
        try:
            find_column(frame, path, keys, "column")
        except InputError:
            return not wanted
        if not wanted:
            return False
    return True
