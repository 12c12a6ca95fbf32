"""The shipped drive cycles, and profiles named on the command line.

:func:`drive_cycle` does the whole chain for a shipped EPA schedule (``"UDDS"``,
``"US06"``, ``"HWFET"``) or a speed CSV: repeats, the vehicle model, the authors'
rescaling to a net fraction of capacity and a trailing rest. :func:`profile_from_spec`
resolves what a user names: ``pulse``, a shipped cycle, a speed CSV or a current file.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from socbounds.cell.parameters import CellParameters
from socbounds.drivecycles.speed import SpeedTrace, is_speed_file
from socbounds.drivecycles.vehicle import VehicleParameters, cell_current
from socbounds.errors import InputError, ParameterError
from socbounds.signals.profile import Profile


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
    resource = resources.files("socbounds.drivecycles").joinpath("data", "cycles", _SHIPPED[key][0])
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
    capacity_Ah: float | None = None,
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
        Vehicle; the ``docs/model.md`` defaults when omitted.
    net_fraction : float, optional
        If given, scale the current so that the profile removes this fraction of
        ``capacity_Ah`` net (the authors used 0.40); see :func:`scale_to_net_fraction`.
    capacity_Ah : float, optional
        Cell capacity [Ah]; needed with ``net_fraction``.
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
    else:  # neither shipped nor a file: the unknown-cycle error
        trace = speed_trace(str(name))
    profile = cell_current(trace.repeat(repeats), vehicle)
    if net_fraction is not None:
        if capacity_Ah is None:
            raise ParameterError("net_fraction needs the cell's capacity_Ah")
        profile = profile.scale_to_net_fraction(net_fraction, capacity_Ah)
    return profile.append_rest(rest)


def profile_from_spec(
    spec: str,
    cell: CellParameters,
    *,
    repeats: int = 1,
    sign: str | None = None,
    rest: float = 0.0,
    net_fraction: float | None = None,
) -> Profile:
    """The profile a user names: ``pulse``, a shipped drive cycle, or a file.

    A CSV with a speed column is driven through the vehicle model; any other file is
    read as a current profile (``sign`` says what a positive current in it means;
    default the format's convention, else discharge).
    Repeats, the rescaling to a net fraction of the cell's capacity and the trailing
    rest apply to every kind.
    """
    path = Path(spec)
    cycles = [c.lower() for c in available_cycles()]
    if spec.lower() in cycles or (path.is_file() and is_speed_file(path)):
        return drive_cycle(
            spec, repeats=repeats, rest=rest, net_fraction=net_fraction, capacity_Ah=cell.Q_nom
        )
    if spec.lower() == "pulse":
        profile = Profile.pulse(cell.Q_nom)
    elif path.is_file():
        profile = Profile.from_csv(path, sign=sign)
    else:
        known = ", ".join(["pulse", *cycles])
        raise InputError(f"profile {spec!r} is neither a known profile ({known}) nor a file")
    profile = profile.repeat(repeats)
    if net_fraction is not None:
        profile = profile.scale_to_net_fraction(net_fraction, cell.Q_nom)
    return profile.append_rest(rest)
