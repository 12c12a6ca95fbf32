"""Drive cycles: shipped EPA schedules, vehicle model, profile options, file errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from socbounds import Profile
from socbounds.drivecycles.catalogue import (
    available_cycles,
    cycle_metadata,
    drive_cycle,
    speed_trace,
)
from socbounds.drivecycles.speed import MILE, MPH, SpeedTrace, infer_speed_unit
from socbounds.drivecycles.vehicle import (
    VehicleParameters,
    cell_current,
    power_breakdown,
    regen_fraction,
)
from socbounds.errors import InputError, ParameterError

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
EPA = SHARED / "epa-speed"
CAPACITY = 2.3  # Ah, Perez2015 cell; 1C = 2.3 A


def epa_trace(name: str) -> SpeedTrace:
    path = EPA / f"{name}_1hz_mph.csv"
    if not path.is_file():
        pytest.skip(f"reference EPA speed trace {path} not available (needs ../shared/data)")
    return SpeedTrace.from_csv(path, name=name.upper())


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# -- fingerprints -------------------------------------------------------------------------

# duration [s], distance [mi], max speed [mph] as published by EPA. EPA's distance is
# the sum of the 1 Hz speeds; for schedules that start and end at rest that is the
# trapezoid rule SpeedTrace.distance uses (tested below).
SHIPPED_FINGERPRINTS = {
    "UDDS": (1369.0, 7.45, 56.7),
    "US06": (600.0, 8.01, 80.3),
    "HWFET": (765.0, 10.26, 59.9),
}
REFERENCE_FINGERPRINTS = {
    "sc03": (600.0, 3.58, None),
    "la92": (1435.0, 9.82, 67.2),
}


def check_fingerprint(trace: SpeedTrace, duration, distance_mi, max_mph) -> None:
    assert trace.duration == duration
    assert trace.distance_mi == pytest.approx(distance_mi, rel=5e-3)
    if max_mph is not None:
        assert trace.max_speed_mph == pytest.approx(max_mph, abs=0.1)


def test_available_cycles():
    assert available_cycles() == ["HWFET", "UDDS", "US06"]


@pytest.mark.parametrize("name", sorted(SHIPPED_FINGERPRINTS))
def test_shipped_fingerprints(name):
    trace = speed_trace(name)
    check_fingerprint(trace, *SHIPPED_FINGERPRINTS[name])
    assert np.all(np.diff(trace.time) == 1.0)
    assert trace.speed[0] == 0 and trace.speed[-1] == 0


@pytest.mark.parametrize("name", sorted(SHIPPED_FINGERPRINTS))
def test_metadata_matches_data(name):
    info = cycle_metadata()[name]
    trace = speed_trace(name)
    duration, distance, vmax = SHIPPED_FINGERPRINTS[name]
    assert info.name == name
    assert info.duration_s == duration
    assert info.distance_mi == pytest.approx(distance, rel=5e-3)
    assert info.max_speed_mph == pytest.approx(vmax, abs=0.1)
    assert info.distance_mi == trace.distance_mi
    assert "fastsim 2.1.5" in info.source and "Apache-2.0" in info.source


@pytest.mark.parametrize("name", sorted(REFERENCE_FINGERPRINTS))
def test_reference_fingerprints(name):
    check_fingerprint(epa_trace(name), *REFERENCE_FINGERPRINTS[name])


@pytest.mark.parametrize("name", sorted(SHIPPED_FINGERPRINTS))
def test_shipped_schedule_matches_epa_reference(name):
    reference = epa_trace(name.lower())
    shipped = speed_trace(name)
    np.testing.assert_array_equal(shipped.time, reference.time)
    # the fastsim copies are the EPA 0.1 mph grid converted to m/s (UDDS and HWFET
    # with a slightly rounded factor: < 0.001 mph off)
    np.testing.assert_allclose(shipped.speed / MPH, reference.speed / MPH, rtol=0, atol=2e-3)
    check_fingerprint(reference, *SHIPPED_FINGERPRINTS[name])


def test_distance_is_trapezoid_and_equals_rectangle_from_rest():
    # constant acceleration 0 -> 10 m/s in 10 s: 50 m (rectangle sums give 45 or 55)
    ramp = SpeedTrace(np.arange(11.0), np.arange(11.0), "ramp")
    assert ramp.distance == pytest.approx(50.0, abs=1e-12)
    udds = speed_trace("UDDS")
    rectangle = np.sum(udds.speed[1:] * np.diff(udds.time))
    assert udds.distance == pytest.approx(rectangle, rel=1e-12)
    assert udds.distance == pytest.approx(np.trapezoid(udds.speed, udds.time), rel=1e-12)
    assert MILE == 1609.344 and MPH == 0.44704


# -- vehicle model --------------------------------------------------------------------------


def balance(name: str, vehicle: VehicleParameters | None = None):
    vehicle = vehicle or VehicleParameters()
    b = power_breakdown(speed_trace(name), vehicle)
    expected = (
        b.energy("traction_power") / vehicle.drivetrain_efficiency
        - b.energy("recovered_power")
        + b.energy("auxiliary_power")
    )
    return b, expected


def test_energy_balance_udds_clip_inactive():
    b, expected = balance("UDDS")
    assert not b.clipped.any()
    assert b.energy("battery_power") == pytest.approx(expected, rel=1e-12)
    # recovered braking is a real fraction of the braking energy, never more
    assert 0 < b.energy("recovered_power") < 0.9 * b.energy("braking_power")
    # road load: aero + rolling + inertial = wheel, kinetic energy returns to zero
    np.testing.assert_allclose(
        b.aerodynamic_power + b.rolling_power + b.inertial_power, b.wheel_power, rtol=1e-14
    )
    assert abs(b.energy("inertial_power")) < 1e-6 * b.energy("traction_power")
    assert b.energy("traction_power") - b.energy("braking_power") == pytest.approx(
        b.energy("aerodynamic_power") + b.energy("rolling_power"), rel=1e-9
    )


def test_energy_balance_us06_with_clip_accounted_for():
    vehicle = VehicleParameters()
    b, expected = balance("US06", vehicle)
    assert b.clipped.any()  # US06 exceeds the default +60 / -40 kW clip
    assert b.energy("battery_power_unclipped") == pytest.approx(expected, rel=1e-12)
    clip = b.energy("battery_power") - b.energy("battery_power_unclipped")
    assert clip != 0
    hit = b.battery_power[b.clipped]
    assert set(np.unique(hit)) <= {vehicle.battery_power_min_W, vehicle.battery_power_max_W}
    unclipped_vehicle = VehicleParameters(battery_power_min_W=-1e9, battery_power_max_W=1e9)
    b_free, _ = balance("US06", unclipped_vehicle)
    assert not b_free.clipped.any()
    np.testing.assert_array_equal(b_free.battery_power, b.battery_power_unclipped)


def test_single_steps_by_hand():
    v = VehicleParameters()
    # cruise at 20 m/s: no inertia, traction branch
    cruise = power_breakdown(SpeedTrace([0.0, 1.0], [20.0, 20.0]), v)
    wheel = 0.5 * 1.2 * 0.30 * 2.2 * 20.0**3 + 1700 * 9.81 * 0.009 * 20.0
    assert cruise.wheel_power[0] == pytest.approx(wheel, rel=1e-14)
    assert cruise.battery_power[0] == pytest.approx(wheel / 0.9 + 300.0, rel=1e-14)
    # braking 10 -> 8 m/s in 1 s: mean speed 9 m/s
    brake = power_breakdown(SpeedTrace([0.0, 1.0], [10.0, 8.0]), v)
    wheel = 0.5 * 1.2 * 0.30 * 2.2 * 9.0**3 + 1700 * (64.0 - 100.0) / 2 + 1700 * 9.81 * 0.009 * 9
    f = 0.98 / (1 + 500 * np.exp(-0.99 * (9.0 / 0.44704 + 1)))
    assert wheel < 0
    assert brake.battery_power[0] == pytest.approx(f * 0.9 * wheel + 300.0, rel=1e-14)
    assert brake.recovered_power[0] == pytest.approx(-f * 0.9 * wheel, rel=1e-14)
    # the current divides pack power by N_s N_p V_nom
    profile = cell_current(SpeedTrace([0.0, 1.0], [10.0, 8.0]), v)
    assert profile.current[1] == pytest.approx(brake.battery_power[0] / (96 * 10 * 3.3))


def test_regen_fraction():
    assert regen_fraction(0.0) == pytest.approx(0.98 / (1 + 500 * np.exp(-0.99)), rel=1e-14)
    assert float(regen_fraction(0.0)) < 0.01
    assert float(regen_fraction(30 * MPH)) == pytest.approx(0.98, abs=1e-6)
    low = regen_fraction(np.linspace(0, 10, 50) * MPH)
    assert np.all(np.diff(low) > 0)  # rises steeply below 10 mph
    assert np.all(np.diff(regen_fraction(np.linspace(0, 40, 50))) >= 0)
    assert float(regen_fraction(5.3 * MPH)) == pytest.approx(0.49, abs=0.02)


def test_current_alignment_follows_profile_convention():
    trace = speed_trace("UDDS")
    vehicle = VehicleParameters()
    b = power_breakdown(trace, vehicle)
    profile = cell_current(trace, vehicle)
    assert len(b.battery_power) == len(trace) - 1
    assert len(profile) == len(trace)
    np.testing.assert_array_equal(profile.time, trace.time)
    np.testing.assert_array_equal(b.time, trace.time[1:])
    per_cell = vehicle.n_cells * vehicle.cell_voltage_V
    np.testing.assert_allclose(profile.current[1:], b.battery_power / per_cell, rtol=1e-14)
    # sample 0 is the vehicle standing before the start: auxiliaries only
    assert profile.current[0] == pytest.approx(300.0 / per_cell)
    assert profile.charge_throughput() == pytest.approx(
        b.energy("battery_power") / per_cell / 3600.0, rel=1e-12
    )
    # the first step with positive acceleration is a discharge step ending at that sample
    k = int(np.flatnonzero(trace.speed > 0)[0])
    assert profile.current[k] > profile.current[k - 1]


def test_udds_peak_c_rates():
    profile = drive_cycle("UDDS")
    c_rate = profile.current / CAPACITY
    assert 4.0 < c_rate.max() < 8.0
    assert -6.0 < c_rate.min() < -2.0
    assert profile.charge_throughput() > 0  # UDDS discharges net


# -- repeats, rest, rescaling ----------------------------------------------------------------


def test_repeat_chains_copies():
    udds = speed_trace("UDDS")
    twice = udds.repeat(2)
    assert twice.name == "UDDSx2"
    assert len(twice) == 2 * len(udds) - 1
    assert twice.duration == 2 * udds.duration
    assert twice.distance == pytest.approx(2 * udds.distance, rel=1e-12)
    assert np.all(np.diff(twice.time) == 1.0)
    np.testing.assert_array_equal(twice.speed[len(udds) - 1 :], udds.speed)
    assert udds.repeat(1) is udds
    profile = drive_cycle("udds", repeats=2)
    assert profile.name == "UDDSx2"
    assert profile.charge_throughput() == pytest.approx(
        2 * drive_cycle("UDDS").charge_throughput(), rel=1e-12
    )


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_repeat_rejects_bad_counts(bad):
    with pytest.raises(ParameterError, match="repeats"):
        drive_cycle("UDDS", repeats=bad)


def test_trailing_rest():
    base = drive_cycle("US06")
    rested = drive_cycle("US06", rest=300)
    assert len(rested) == len(base) + 300
    assert rested.time[-1] == base.time[-1] + 300
    assert np.all(rested.current[len(base) :] == 0)
    assert np.all(np.diff(rested.time) == 1.0)
    assert rested.charge_throughput() == pytest.approx(base.charge_throughput(), rel=1e-14)
    partial = base.append_rest(2.5)
    np.testing.assert_allclose(partial.time[len(base) :] - base.time[-1], [1.0, 2.0, 2.5])
    assert base.append_rest(0) is base
    with pytest.raises(ParameterError, match="rest"):
        drive_cycle("US06", rest=-1)


def test_rescale_udds_x2_removes_40_percent():
    raw = drive_cycle("UDDS", repeats=2)
    scaled = drive_cycle("UDDS", repeats=2, net_fraction=0.40, capacity_Ah=CAPACITY, rest=100)
    assert scaled.charge_throughput() == pytest.approx(0.40 * CAPACITY, rel=1e-12)
    assert scaled.name == "UDDSx2"
    n = len(raw)
    ratio = scaled.current[:n] / raw.current
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)
    assert ratio[0] > 1  # unscaled UDDSx2 removes less than 40 %
    same = raw.scale_to_net_fraction(0.4, CAPACITY)
    assert same.charge_throughput() == pytest.approx(0.92, rel=1e-12)


def test_rescale_errors():
    t = np.arange(5.0)
    zero_net = Profile(t, [0.0, 1.0, -1.0, 1.0, -1.0], "balanced")
    with pytest.raises(InputError, match="about zero"):
        zero_net.scale_to_net_fraction(0.4, CAPACITY)
    with pytest.raises(InputError, match="about zero"):
        Profile(t, np.zeros(5), "idle").scale_to_net_fraction(0.4, CAPACITY)
    charging = Profile(t, [0.0, -1.0, -1.0, -1.0, 0.5], "charging")
    with pytest.raises(InputError, match="charges the cell net"):
        charging.scale_to_net_fraction(0.4, CAPACITY)
    assert charging.scale_to_net_fraction(-0.1, 2.0).charge_throughput() == pytest.approx(-0.2)
    for fraction in (0.0, 1.5, float("nan")):
        with pytest.raises(ParameterError, match="fraction"):
            drive_cycle("UDDS").scale_to_net_fraction(fraction, CAPACITY)
    with pytest.raises(ParameterError, match="capacity_Ah"):
        drive_cycle("UDDS").scale_to_net_fraction(0.4, capacity_Ah=0)


# -- files and units -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("column", "unit"),
    [
        ("speed_mph", "mph"),
        ("Speed [km/h]", "km/h"),
        ("speed_kph", "km/h"),
        ("v_kmph", "km/h"),
        ("mps", "m/s"),
        ("cycMps", "m/s"),
        ("Speed [m/s]", "m/s"),
        ("speed_m_s", "m/s"),
        ("speed", None),
        ("v", None),
    ],
)
def test_infer_speed_unit(column, unit):
    assert infer_speed_unit(column) == unit


@pytest.mark.parametrize(
    ("header", "factor"),
    [("t_s,speed_mph", MPH), ("Time [s],Speed [km/h]", 1 / 3.6), ("time,mps", 1.0)],
)
def test_from_csv_units(tmp_path, header, factor):
    path = write(tmp_path / "trace.csv", f"{header}\n0,0\n1,10\n2,20\n3,0\n")
    trace = SpeedTrace.from_csv(path)
    np.testing.assert_allclose(trace.speed, factor * np.array([0, 10, 20, 0]), rtol=1e-15)
    assert trace.name == "trace"


def test_from_csv_explicit_unit_and_column(tmp_path):
    path = write(tmp_path / "log.csv", "# logger\nt,vehicle speed,other\n0,0,5\n1,36,5\n")
    with pytest.raises(InputError, match="unit="):
        SpeedTrace.from_csv(path)
    trace = SpeedTrace.from_csv(path, unit="km/h")
    assert trace.speed[1] == pytest.approx(10.0)
    trace = SpeedTrace.from_csv(path, speed_column="other", unit="m/s", name="x")
    assert trace.speed[0] == 5.0 and trace.name == "x"
    with pytest.raises(InputError, match="unknown speed unit 'furlong/fortnight'"):
        SpeedTrace.from_csv(path, unit="furlong/fortnight")


def test_drive_cycle_from_path_matches_shipped(tmp_path):
    udds = speed_trace("UDDS")
    lines = "\n".join(f"{t:g},{v / MPH:.4f}" for t, v in zip(udds.time, udds.speed, strict=True))
    path = write(tmp_path / "city.csv", "t_s,speed_mph\n" + lines + "\n")
    from_file = drive_cycle(path, repeats=2)
    assert from_file.name == "cityx2"
    np.testing.assert_allclose(
        from_file.current, drive_cycle("UDDS", repeats=2).current, rtol=0, atol=1e-3
    )
    assert drive_cycle(str(path)).name == "city"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t_s,foo\n0,1\n1,2\n", "no speed column"),
        ("foo,speed_mph\n0,1\n1,2\n", "no time column"),
        ("t_s,speed_mph\n0,0\n1,fast\n2,3\n", "not a number at sample 1"),
        ("t_s,speed_mph\n0,0\n1,1\n1,2\n", "time is not increasing at sample 2"),
        ("t_s,speed_mph\n0,0\n1,-3\n", "negative at sample 1"),
        ("t_s,speed_mph\n0,0\n", "at least two samples"),
        ("t_s,speed\n0,0\n1,2\n", "cannot tell the unit"),
    ],
)
def test_bad_speed_files(tmp_path, text, match):
    path = write(tmp_path / "bad.csv", text)
    with pytest.raises(InputError, match=match):
        SpeedTrace.from_csv(path)
    with pytest.raises(InputError, match=match):
        drive_cycle(path)


def test_missing_file_and_unknown_cycle(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        drive_cycle(tmp_path / "nope.csv")
    with pytest.raises(InputError, match=r"unknown drive cycle 'FTP99'.*HWFET, UDDS, US06"):
        drive_cycle("FTP99")
    with pytest.raises(InputError, match="unknown drive cycle"):
        speed_trace("la92")


def test_drive_cycle_accepts_trace_and_case_insensitive_names():
    np.testing.assert_array_equal(drive_cycle("udds").current, drive_cycle("UDDS").current)
    np.testing.assert_array_equal(drive_cycle(" Us06 ").current, drive_cycle("US06").current)
    trace = SpeedTrace([0.0, 1.0, 2.0], [0.0, 5.0, 0.0], "tiny")
    assert drive_cycle(trace, repeats=3).name == "tinyx3"


# -- vehicle parameters ----------------------------------------------------------------------


def test_vehicle_defaults():
    v = VehicleParameters()
    assert (v.mass_kg, v.drag_coefficient, v.frontal_area_m2, v.rolling_resistance) == (
        1700.0,
        0.30,
        2.2,
        0.009,
    )
    assert (v.drivetrain_efficiency, v.regen_efficiency, v.auxiliary_power_W) == (0.9, 0.9, 300)
    assert (v.cells_in_series, v.cells_in_parallel, v.cell_voltage_V) == (96, 10, 3.3)
    assert (v.battery_power_min_W, v.battery_power_max_W) == (-40e3, 60e3)
    assert (v.air_density_kg_m3, v.gravity_m_s2) == (1.2, 9.81)
    assert v.n_cells == 960 and v.pack_voltage_V == pytest.approx(316.8)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("mass_kg", 0.0),
        ("mass_kg", float("nan")),
        ("frontal_area_m2", -2.2),
        ("drag_coefficient", -0.1),
        ("drivetrain_efficiency", 1.5),
        ("drivetrain_efficiency", 0.0),
        ("regen_efficiency", -0.1),
        ("auxiliary_power_W", -300.0),
        ("cells_in_series", 0),
        ("cells_in_parallel", 2.5),
        ("cell_voltage_V", 0.0),
        ("battery_power_min_W", 1000.0),
        ("battery_power_max_W", -1.0),
        ("gravity_m_s2", "9.81"),
    ],
)
def test_vehicle_validation_names_parameter_and_value(field, value):
    with pytest.raises(ParameterError) as err:
        VehicleParameters(**{field: value})
    assert field in str(err.value) and repr(value) in str(err.value)
