"""Current profiles: builders, validation and CSV import."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import shared_data_path
from socbounds import InputError, Profile


def write(path, text: str):
    path.write_text(text)
    return path


# -- builders --------------------------------------------------------------------------


def test_constant():
    p = Profile.constant(2.3, 100.0)
    assert len(p) == 101
    assert p.time == pytest.approx(np.arange(101.0))
    assert np.all(p.current == 2.3)
    assert p.duration == 100.0
    assert p.charge_throughput() == pytest.approx(2.3 * 100.0 / 3600.0, rel=1e-14)
    coarse = Profile.constant(-1.0, 60.0, dt=10.0, name="c")
    assert coarse.time.tolist() == [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0]
    assert coarse.name == "c"
    assert coarse.charge_throughput() == pytest.approx(-60.0 / 3600.0)


@pytest.mark.parametrize(("duration", "dt"), [(0.0, 1.0), (-5.0, 1.0), (10.0, 0.0)])
def test_constant_bad_arguments(duration, dt):
    with pytest.raises(InputError, match="positive"):
        Profile.constant(1.0, duration, dt)


def held_current(profile: Profile, start: float, end: float) -> np.ndarray:
    """Currents held over the intervals (t_{k-1}, t_k] inside (start, end]."""
    t = profile.time
    k = np.flatnonzero((t[:-1] >= start) & (t[1:] <= end)) + 1
    return profile.current[k]


def test_pulse_shape():
    """docs/model.md §11.4: period 180 s = 60 s 1C discharge, 30 s rest, 60 s 0.5C charge,
    30 s rest."""
    p = Profile.pulse()
    assert p.name == "pulse"
    assert len(p) == 1801
    assert p.time == pytest.approx(np.arange(1801.0))
    assert p.duration == 1800.0
    assert p.current[0] == 0.0  # before the start: at rest
    for period in range(10):
        t0 = 180.0 * period
        segments = [(0, 60, 2.3), (60, 90, 0.0), (90, 150, -1.15), (150, 180, 0.0)]
        for a, b, value in segments:
            held = held_current(p, t0 + a, t0 + b)
            assert held.size == b - a
            assert np.all(held == value), (period, a, b)
    # net charge: 10 x (60 s x 2.3 A - 60 s x 1.15 A)
    assert p.charge_throughput() == pytest.approx(10 * 60 * (2.3 - 1.15) / 3600, rel=1e-12)


def test_pulse_scales_with_capacity_and_rates():
    p = Profile.pulse(capacity=5.0, duration=360.0, dt=0.5, discharge_c_rate=2.0, charge_c_rate=1.0)
    assert len(p) == 721
    assert np.all(held_current(p, 0.0, 60.0) == 10.0)
    assert np.all(held_current(p, 60.0, 90.0) == 0.0)
    assert np.all(held_current(p, 90.0, 150.0) == -5.0)
    assert np.all(held_current(p, 150.0, 180.0) == 0.0)
    assert p.charge_throughput() == pytest.approx(2 * 60 * (10.0 - 5.0) / 3600)


def test_to_frame():
    frame = Profile.constant(1.5, 3.0).to_frame()
    assert list(frame.columns) == ["Time [s]", "Current [A]"]
    assert frame["Time [s]"].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert frame["Current [A]"].tolist() == [1.5] * 4


# -- validation ------------------------------------------------------------------------


def test_arrays_converted_and_frozen():
    p = Profile([0, 1, 2], [1, 2, 3])
    assert p.time.dtype == float and p.current.dtype == float
    with pytest.raises(AttributeError):
        p.time = np.zeros(3)  # type: ignore[misc]


@pytest.mark.parametrize(
    ("time", "pattern"),
    [
        ([0.0, 1.0, 1.0, 2.0], r"not increasing at sample 2 \(t = 1\.0 s after 1\.0 s\)"),
        ([0.0, 1.0, 2.0, 1.5], r"not increasing at sample 3 \(t = 1\.5 s after 2\.0 s\)"),
        ([5.0, 4.0, 6.0, 7.0], r"not increasing at sample 1"),
    ],
)
def test_time_not_increasing_names_sample(time, pattern):
    with pytest.raises(InputError, match=pattern):
        Profile(time, [0.0] * 4, name="bad")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_current_names_sample(bad):
    pattern = r"profile 'x': current is not a finite number at sample 2"
    with pytest.raises(InputError, match=pattern):
        Profile([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, bad, 1.0], name="x")


def test_non_finite_time_names_sample():
    with pytest.raises(InputError, match=r"time is not a finite number at sample 1"):
        Profile([0.0, np.nan, 2.0], [0.0, 0.0, 0.0])


def test_length_mismatch_and_empty():
    with pytest.raises(InputError, match=r"current has 2 samples, time has 3"):
        Profile([0.0, 1.0, 2.0], [1.0, 2.0])
    with pytest.raises(InputError, match="non-empty"):
        Profile([], [])


@given(
    steps=st.lists(st.floats(min_value=1e-3, max_value=100.0), min_size=2, max_size=50),
    data=st.data(),
)
def test_repeated_time_detected_at_its_sample(steps, data):
    time = np.concatenate([[0.0], np.cumsum(steps)])
    Profile(time, np.zeros_like(time))  # strictly increasing: fine
    k = data.draw(st.integers(min_value=1, max_value=time.size - 1))
    bad = time.copy()
    bad[k] = bad[k - 1]
    with pytest.raises(InputError, match=rf"at sample {k} "):
        Profile(bad, np.zeros_like(bad))


@given(
    currents=st.lists(
        st.floats(min_value=-50, max_value=50, allow_nan=False), min_size=2, max_size=30
    ),
    data=st.data(),
)
def test_nan_current_detected_at_its_sample(currents, data):
    current = np.array(currents)
    k = data.draw(st.integers(min_value=0, max_value=current.size - 1))
    current[k] = np.nan
    with pytest.raises(InputError, match=rf"at sample {k} "):
        Profile(np.arange(current.size, dtype=float), current)


# -- CSV -------------------------------------------------------------------------------


@pytest.fixture
def log_csv(tmp_path):
    return write(
        tmp_path / "cycler.csv",
        "# a comment line\nt_s,I_A,V_V\n0,0.0,3.3\n1,2.0,3.2\n2,-1.0,3.4\n3,0.5,3.3\n",
    )


def test_csv_default_columns(log_csv):
    p = Profile.from_csv(log_csv)
    assert p.name == "cycler"
    assert p.time.tolist() == [0.0, 1.0, 2.0, 3.0]
    assert p.current.tolist() == [0.0, 2.0, -1.0, 0.5]


def test_csv_sign_charge_flips(log_csv):
    discharge = Profile.from_csv(log_csv, sign="discharge")
    charge = Profile.from_csv(log_csv, sign="charge", name="flipped")
    assert charge.name == "flipped"
    assert charge.current.tolist() == [-0.0, -2.0, 1.0, -0.5]
    assert charge.current == pytest.approx(-discharge.current)
    assert charge.charge_throughput() == pytest.approx(-discharge.charge_throughput())


def test_csv_bad_sign(log_csv):
    with pytest.raises(InputError, match=r"sign must be 'discharge' or 'charge'.*'positive'"):
        Profile.from_csv(log_csv, sign="positive")


def test_csv_named_columns(tmp_path):
    path = write(tmp_path / "p.csv", "Test_Time(s),Current(A),Temp\n0,1,25\n10,2,25\n")
    p = Profile.from_csv(path, time_column="Test_Time(s)", current_column="Current(A)")
    assert p.time.tolist() == [0.0, 10.0] and p.current.tolist() == [1.0, 2.0]
    with pytest.raises(InputError, match=r"no column 'Amps'"):
        Profile.from_csv(path, time_column="Test_Time(s)", current_column="Amps")


def test_csv_column_not_found(tmp_path):
    path = write(tmp_path / "p.csv", "seconds,amps\n0,1\n1,2\n")
    with pytest.raises(InputError, match=r"no time column found"):
        Profile.from_csv(path)


def test_csv_text_in_numeric_column(tmp_path):
    path = write(tmp_path / "p.csv", "t_s,I_A\n0,1.0\n1,2.0\n2,two\n3,1.0\n")
    with pytest.raises(InputError, match=r"column 'I_A' is not a number at sample 2 \('two'\)"):
        Profile.from_csv(path)


def test_csv_empty_cell_names_sample(tmp_path):
    path = write(tmp_path / "p.csv", "t_s,I_A\n0,1.0\n1,\n2,1.0\n")
    with pytest.raises(InputError, match=r"'I_A' is not a number at sample 1"):
        Profile.from_csv(path)


def test_csv_time_not_increasing_names_sample(tmp_path):
    path = write(tmp_path / "p.csv", "t_s,I_A\n0,1\n1,1\n2,1\n2,1\n3,1\n")
    with pytest.raises(InputError, match=r"p\.csv.*'t_s' is not increasing at sample 3"):
        Profile.from_csv(path)


def test_csv_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"no such file.*nothere\.csv"):
        Profile.from_csv(tmp_path / "nothere.csv")


@pytest.mark.parametrize(
    ("text", "pattern"),
    [("", "cannot read"), ("t_s,I_A\n", "no data rows")],
    ids=["empty", "header"],
)
def test_csv_empty_file(tmp_path, text, pattern):
    path = write(tmp_path / "p.csv", text)
    with pytest.raises(InputError, match=pattern):
        Profile.from_csv(path)


def test_csv_binary_file(tmp_path):
    path = tmp_path / "p.csv"
    path.write_bytes(b"\xff\xfe\x00\x81\x00garbage")
    with pytest.raises(InputError, match="cannot read"):
        Profile.from_csv(path)


def test_paper_uddsx2_loads():
    path = shared_data_path("paper-currents", "UDDSx2.csv")
    p = Profile.from_csv(path)  # t_s, I_A_positive_discharge: already positive on discharge
    assert p.name == "UDDSx2"
    assert len(p) == 3482
    assert np.all(np.diff(p.time) == 1.0)
    assert p.current.min() == pytest.approx(-9.87, abs=0.01)
    assert p.current.max() == pytest.approx(15.32, abs=0.01)
    assert p.charge_throughput() == pytest.approx(1.339, abs=0.001)


def test_units_in_column_names_are_converted(tmp_path) -> None:
    from socbounds import Measurement

    path = tmp_path / "log.csv"
    path.write_text("Time [h],I/mA,Voltage (mV)\n0,1000,3300\n0.5,-2000,3250\n")
    meas = Measurement.from_csv(path)
    np.testing.assert_allclose(meas.time, [0.0, 1800.0])
    np.testing.assert_allclose(meas.current, [1.0, -2.0])
    np.testing.assert_allclose(meas.voltage, [3.3, 3.25])
    bad = tmp_path / "bad.csv"
    bad.write_text("Time [fortnights],Current [A]\n0,1\n1,1\n")
    with pytest.raises(InputError, match="fortnights"):
        Profile.from_csv(bad)
