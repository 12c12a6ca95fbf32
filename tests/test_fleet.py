"""Fleets: many cells in batch equal the single-cell results; the streaming state per cell."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import socbounds as sb
from socbounds.estimation.estimate import ARRAY_FIELDS

KIB8 = 8 * 1024


@pytest.fixture(scope="module")
def fleet(measurement):
    """Four cells cut from the pulse run: own lengths, own sample times, own noise."""
    rng = np.random.default_rng(7)
    cells = []
    for k, (start, stop, step) in enumerate([(0, 200, 1), (100, 260, 1), (0, 300, 2),
                                             (400, 480, 1)]):
        sl = slice(start, stop, step)
        noise = rng.normal(0.0, 1e-3, measurement.time[sl].size)
        cells.append(sb.Measurement(measurement.time[sl] - measurement.time[start],
                                    measurement.current[sl], measurement.voltage[sl] + noise,
                                    f"cell-{k}"))
    return sb.FleetMeasurement(tuple(cells))


def _same(a: sb.Estimate, b: sb.Estimate) -> None:
    for name in ("time", "current", "measured_voltage", *ARRAY_FIELDS, "concentration"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in a.sensitivity:
        np.testing.assert_array_equal(a.sensitivity[name], b.sensitivity[name], err_msg=name)
    np.testing.assert_array_equal(a.flags, b.flags)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["paper", "hull"])
def test_fleet_batch_equals_single_cell(cell, fleet, mode):
    soc0 = [0.3, 0.5, 0.25, 0.7]
    out = sb.estimate_fleet(cell, fleet, soc0=soc0, mode=mode, lam=-4.0)
    assert out.cell_ids == fleet.cell_ids and out.soc0 == tuple(soc0)
    assert not fleet.shared_time
    for (cid, meas), s in zip(fleet, soc0, strict=True):
        _same(out[cid], sb.estimate(cell, meas, soc0=s, mode=mode, lam=-4.0))
    frame = out.to_frame()
    assert list(frame.columns[:2]) == ["cell_id", "Time [s]"]
    assert len(frame) == fleet.samples
    one = frame[frame["cell_id"] == "cell-2"].drop(columns="cell_id").reset_index(drop=True)
    pd.testing.assert_frame_equal(one, out["cell-2"].to_frame(), check_exact=True)


def test_estimate_takes_a_fleet(cell, fleet):
    """``sb.estimate`` on a fleet is ``estimate_fleet``: each cell its single-cell estimate."""
    small = sb.FleetMeasurement(fleet.measurements[1:3])
    out = sb.estimate(cell, small, soc0={"cell-1": 0.45, "cell-2": 0.3}, mode="hull")
    assert isinstance(out, sb.FleetEstimate) and out.soc0 == (0.45, 0.3)
    _same(out["cell-2"], sb.estimate(cell, small["cell-2"], soc0=0.3, mode="hull"))
    with pytest.raises(sb.ParameterError, match="2 values for 1 cells"):
        sb.estimate(cell, sb.FleetMeasurement(fleet.measurements[:1]), soc0=[0.3, 0.4])


@pytest.mark.slow
def test_fleet_certified_equals_single_cell(cell, fleet):
    small = sb.FleetMeasurement(fleet.measurements[:2])
    out = sb.estimate_fleet(cell, small, soc0={"cell-0": 0.4, "cell-1": 0.35},
                            mode="certified")
    _same(out["cell-1"], sb.estimate(cell, small["cell-1"], soc0=0.35, mode="certified"))


def test_fleet_from_arrays_and_long_table_round_trip(measurement):
    t = measurement.time[:50]
    current = np.stack([measurement.current[:50], -measurement.current[:50]])
    voltage = np.stack([measurement.voltage[:50], measurement.voltage[:50] + 0.01])
    fleet = sb.FleetMeasurement.from_arrays(t, current, voltage, cell_ids=["b", "a"])
    assert fleet.shared_time and len(fleet) == 2 and fleet.samples == 100
    np.testing.assert_array_equal(fleet["a"].current, -measurement.current[:50])
    own = sb.FleetMeasurement.from_arrays(np.stack([t, 2.0 * t]), current, voltage)
    assert own.cell_ids == ("cell-0", "cell-1") and not own.shared_time
    np.testing.assert_array_equal(own["cell-1"].time, 2.0 * t)
    # rows of the cells interleaved: each cell keeps its own rows, in order of appearance
    table = fleet.to_frame().iloc[np.r_[0:10, 50:70, 10:50, 70:100]]
    back = sb.FleetMeasurement.from_frame(table)
    assert back.cell_ids == ("b", "a")
    for (_, m1), (_, m2) in zip(fleet, back, strict=True):
        np.testing.assert_array_equal(m1.time, m2.time)
        np.testing.assert_array_equal(m1.voltage, m2.voltage)


@pytest.mark.parametrize(("change", "message"), [
    (lambda f: f.drop(columns="Voltage [V]"), "missing column"),
    (lambda f: f.iloc[0:0], "no data rows"),
    (lambda f: f.assign(**{"Time [s]": f["Time [s]"].where(f.index != 5, 1.5)}),
     "cell 'x': time is not increasing at sample 5"),
    # a row without its cell (None, NaN, a nullable integer's NA): named, not a cell "nan"
    (lambda f: f.assign(cell_id=f["cell_id"].where(f.index != 9, None)),
     "row 9 has no cell id"),
    (lambda f: f.assign(cell_id=f["cell_id"].where(f.index != 2, np.nan)),
     "row 2 has no cell id"),
    (lambda f: f.assign(cell_id=pd.array([1] * 8 + [pd.NA] + [2] * 7, dtype="Int64")),
     "row 8 has no cell id"),
    (lambda f: f.assign(**{"Current [A]": f["Current [A]"].astype(object)
                           .where(f.index != 3, "n/a")}), "not a number at row 3"),
])
def test_fleet_table_errors(change, message):
    frame = pd.DataFrame({"cell_id": ["x"] * 8 + ["y"] * 8, "Time [s]": np.r_[0:8, 0:8] * 1.0,
                          "Current [A]": 1.0, "Voltage [V]": 3.6})
    with pytest.raises(sb.InputError, match=message.replace("(", r"\(")):
        sb.FleetMeasurement.from_frame(change(frame))


@pytest.mark.parametrize("time", [
    pd.Timestamp("2024-05-01 10:00") + pd.to_timedelta(np.r_[0:8, 100:108], unit="s"),
    (pd.Timestamp("2024-05-01 10:00") + pd.to_timedelta(np.r_[0:8, 100:108], unit="s"))
    .tz_localize("Europe/Berlin"),
    pd.to_timedelta(np.r_[0:8, 100:108], unit="s"),
], ids=["datetime", "datetime-zone", "timedelta"])
def test_fleet_table_time_of_datetimes_and_durations(time):
    """Read as for one Measurement: date-times as seconds from each cell's first sample,
    durations as seconds (as numbers they were nanoseconds: every step a time gap)."""
    frame = pd.DataFrame({"cell_id": ["x"] * 8 + ["y"] * 8, "Time [s]": time,
                          "Current [A]": 1.0, "Voltage [V]": 3.6})
    fleet = sb.FleetMeasurement.from_frame(frame)
    for cid, rows in (("x", slice(0, 8)), ("y", slice(8, 16))):
        single = sb.Measurement(frame["Time [s]"].iloc[rows].reset_index(drop=True),
                                np.ones(8), np.full(8, 3.6))
        np.testing.assert_array_equal(fleet[cid].time, single.time)
        assert fleet[cid].start_time == single.start_time
    step = np.diff(fleet["y"].time)
    np.testing.assert_array_equal(step, 1.0)


def test_fleet_argument_errors(cell, fleet):
    with pytest.raises(sb.InputError, match="twice"):
        sb.FleetMeasurement((fleet.measurements[0], fleet.measurements[0]))
    with pytest.raises(sb.InputError, match="M x T"):
        sb.FleetMeasurement.from_arrays(np.arange(3.0), np.ones(3), np.ones(3))
    with pytest.raises(sb.ParameterError, match="3 values for 4 cells"):
        sb.estimate_fleet(cell, fleet, soc0=[0.3, 0.3, 0.3])
    with pytest.raises(sb.ParameterError, match="no value for cell"):
        sb.estimate_fleet(cell, fleet, soc0={"cell-0": 0.3})
    with pytest.raises(sb.ParameterError, match="FleetMeasurement"):
        sb.estimate_fleet(cell, fleet.measurements[0])  # type: ignore[arg-type]


def _state_bytes(observer: sb.IntervalObserver) -> int:
    """Bytes of what an observer carries from one sample to the next: the ``state`` part
    of its checkpoint (no settings, no caches), as JSON."""
    return len(json.dumps(observer.state_dict()["state"]))


@pytest.mark.parametrize("mode", ["paper", "hull"])
def test_streaming_state_per_cell_at_most_8_kib(cell, measurement, mode):
    cells = 500
    observer = sb.IntervalObserver(cell, mode=mode)
    for k in range(4):
        observer.update(np.full(cells, measurement.current[k]),
                        np.full(cells, measurement.voltage[k]), 1.0)
    assert observer.state is not None and observer.state.shape[1] == cells
    assert _state_bytes(observer) / cells <= KIB8


def test_certified_streaming_state_at_most_8_kib(cell, measurement):
    """The certified engine's bank on shared rates (docs/certified-bounds.md §3): its
    filters, the noise grid's covariance and the gap's filters, with the observer's own state."""
    observer = sb.IntervalObserver(cell, mode="certified")
    for k in range(4):
        observer.update(measurement.current[k], measurement.voltage[k], 1.0)
    assert _state_bytes(observer) <= KIB8
