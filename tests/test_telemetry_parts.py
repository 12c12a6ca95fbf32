"""The import rules one by one: units in names, column choice, time axes, formats."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from socbounds.errors import InputError
from socbounds.signals.columns import choose_column
from socbounds.signals.cyclers import detect_format
from socbounds.signals.timestamps import time_axis
from socbounds.signals.units import CLOCK, stated_unit


@pytest.mark.parametrize(("column", "signal", "base", "unit"), [
    ("Time [h]", "time", "Time", "h"),
    ("Time (min)", "time", "Time", "min"),
    ("Test Time / s", "time", "Test Time", "s"),
    ("time_h", "time", "time", "h"),
    ("test_time_second", "time", "test time", "second"),
    ("t_s", "time", "t", "s"),
    ("Time(h:min:s.ms)", "time", "Time", CLOCK),
    ("I/mA", "current", "I", "ma"),
    ("<I>/mA", "current", "<I>", "ma"),
    ("current_ampere", "current", "current", "ampere"),
    ("I_A_positive_discharge", "current", "I positive discharge", "a"),
    ("Current [µA]", "current", "Current", "µa"),
    ("Voltage (mV)", "voltage", "Voltage", "mv"),
    ("V_V", "voltage", "V", "v"),
    ("Cell voltage", "voltage", "Cell voltage", None),
    ("Amp-hr", "current", "Amp-hr", None),
])
def test_units_stated_in_names(column: str, signal: str, base: str, unit: str | None) -> None:
    assert stated_unit(column, signal) == (base, unit)


@pytest.mark.parametrize(("columns", "signal", "chosen"), [
    (["Step Time [s]", "Test Time [s]", "Current [A]"], "time", "Test Time [s]"),
    (["Unix Time / s", "Test Time / s"], "time", "Test Time / s"),
    (["Time", "Total Time"], "time", "Total Time"),
    (["Date_Time", "Step_Time(s)"], "time", "Date_Time"),
    (["Timestamp", "Current"], "time", "Timestamp"),
    # Maccor's "Test (Sec)" beside its clock: the test time, not the clock
    (["Rec#", "Test (Sec)", "Step (Sec)", "DPt Time"], "time", "Test (Sec)"),
    (["Test", "Time [s]"], "time", "Time [s]"),  # a "Test" without a unit is not a time
    (["Voltage [V]", "Measured voltage [V]"], "voltage", "Voltage [V]"),
    (["Ewe/V", "Ecell/V"], "voltage", "Ecell/V"),
    (["Amp-hr", "Amps", "Volts"], "current", "Amps"),
    (["I_A_positive_discharge", "t_s"], "current", "I_A_positive_discharge"),
    (["Current limit [A]", "Current [A]"], "current", "Current [A]"),
    # one-word elapsed names beside a date: the elapsed time, not the date
    (["Date", "RunTime(s)", "Current(A)"], "time", "RunTime(s)"),
    (["Date", "RelTime/s"], "time", "RelTime/s"),
    (["Date", "Testtime [s]", "StepTime(s)"], "time", "Testtime [s]"),
    (["Realtime", "ElapsedTime (s)"], "time", "ElapsedTime (s)"),
    (["Realtime", "StepTime(s)"], "time", "Realtime"),
])
def test_column_choice(columns: list[str], signal: str, chosen: str) -> None:
    assert choose_column(columns, signal, "f") == chosen


@pytest.mark.parametrize(("columns", "signal", "fragment"), [
    (["Charge voltage limit [V]", "Cell voltage [V]"], "voltage", "several columns"),
    (["Voltage [V]", "Voltage [mV]"], "voltage", "several columns"),
    (["Step Time [s]", "Current [A]"], "time", "per-step"),
    (["Charge voltage limit [V]", "Current [A]"], "voltage", "limit or a setting"),
    (["seconds", "amps"], "time", "no time column"),
])
def test_column_choice_refused(columns: list[str], signal: str, fragment: str) -> None:
    with pytest.raises(InputError, match=fragment):
        choose_column(columns, signal, "f")


@pytest.mark.parametrize(("values", "unit", "seconds", "start", "kind"), [
    ([0.0, 1.0, 2.0], None, [0, 1, 2], None, "elapsed"),
    ([0.0, 0.5, 1.0], "h", [0, 1800, 3600], None, "elapsed"),
    ([1.7e9, 1.7e9 + 1], None, [0, 1], 1.7e9, "unix s"),
    ([1.7e12, 1.7e12 + 1000], None, [0, 1], 1.7e9, "unix ms"),
    ([1.7e12, 1.7e12 + 1000], "ms", [0, 1], 1.7e9, "unix ms"),
    ([1.7e15, 1.7e15 + 1e6], None, [0, 1], 1.7e9, "unix us"),
    ([45413.5, 45413.5 + 2 / 86400], "d", [0, 2], 1714564800.0, "excel date"),
    # a Unix time in hours or days under its (coarse) unit: still absolute, not elapsed
    ([476266.0, 476266.0 + 1 / 3600], "h", [0, 1], 1714557600.0, "unix"),
    ([19844.5, 19844.5 + 2 / 86400], "d", [0, 2], 1714564800.0, "unix"),
    (["0:00:00", "25:00:01"], None, [0, 90001], None, "h:mm:ss"),
    (["1-02:03:04", "1 day, 02:03:05.5"], None, [93784, 93785.5], None, "h:mm:ss"),
    # Maccor's (.NET's) d.hh:mm:ss, the day left out below one: never a date
    (["23:59:59.500", "1.00:00:00.500", "1.23:59:59"], None, [86399.5, 86400.5, 172799],
     None, "h:mm:ss"),
    (["2024-05-01T10:00:00Z", "2024-05-01T10:00:01.5Z"], None, [0, 1.5], 1714557600.0,
     "date-time"),
    (["2024-05-01 12:00:00+02:00", "2024-05-01 12:00:02+02:00"], None, [0, 2], 1714557600.0,
     "date-time"),
])
def test_time_axes(values: list, unit: str | None, seconds: list, start: float | None,
                   kind: str) -> None:
    axis = time_axis(pd.Series(values), "t", unit, "f")
    np.testing.assert_allclose(axis.seconds, seconds, rtol=1e-12, atol=1e-6)
    assert axis.kind == kind
    assert axis.start_time == (None if start is None else pytest.approx(start))


@pytest.mark.parametrize(("values", "unit", "fragment"), [
    ([1.7e12, 1.7e12 + 1000], "s", "--time-unit ms"),
    (["abc", "def"], None, "neither a number"),
    ([0.0, float("nan")], None, r"not a number at sample 1 \(a missing value: empty, NaN"),
    # (not np.float64(nan))
    (np.array([0.0, np.nan]), None, r"not a number at sample 1 \(a missing value: empty, NaN"),
])
def test_time_axes_refused(values: list, unit: str | None, fragment: str) -> None:
    with pytest.raises(InputError, match=fragment):
        time_axis(pd.Series(values), "t", unit, "f")


@pytest.mark.parametrize(("columns", "name", "sign"), [
    (["Test Time / s", "Current / A", "Voltage / V"], "Battery Data Format", "charge"),
    (["test_time_second", "current_ampere", "voltage_volt"], "Battery Data Format", "charge"),
    (["Rec#", "Cyc#", "Amps", "Volts", "State"], "Maccor", None),
    (["Test_Time(s)", "Step_Index", "Current(A)", "Voltage(V)"], "Arbin", "charge"),
    (["Total Time", "Step Type", "Current(mA)", "Voltage(V)"], "Neware", "charge"),
    (["Record ID", "Total Time(h:min:s.ms)", "Step Type", "Current(mA)", "Voltage(V)"],
     "Neware", "charge"),
    (["time/s", "Ewe/V", "<I>/mA"], "BioLogic", "charge"),
    (["Time [s]", "Current [A]", "Voltage [V]"], "table", "discharge"),
])
def test_formats_and_their_sign(columns: list[str], name: str, sign: str | None) -> None:
    found = detect_format(columns, "f.csv")
    assert (found.name, found.sign) == (name, sign)


def test_a_text_row_in_a_column_of_numbers_is_named() -> None:
    """A `#` comment line inside the data turns the column to text: the message names
    that row, not the first sample."""
    values = pd.Series(["0", "1", "# paused", "3"])
    with pytest.raises(InputError, match=r"sample 2 \('# paused'\) \(a comment line"):
        time_axis(values, "t", None, "f")
    # numbers in Swiss thousands: the first that is none (sample 0, '0', was named)
    with pytest.raises(InputError, match=r"at sample 1 \(\"1'000\"\)"):
        time_axis(pd.Series(["0", "1'000", "2'000", "3'000"]), "t", None, "f")


@pytest.mark.parametrize(("header", "rows"), [
    ("Time [min];Current [A];Voltage [V]", ","),  # the header's separator not the data's
    ("Time [min],Current [A],Voltage [V]", ";"),
    ("Time [min]\tCurrent [A]\tVoltage [V]", ","),
    ("Time [min],Current [A]", ","),  # a header naming fewer columns than the rows hold
])
def test_a_header_that_does_not_split_like_its_rows_is_refused(tmp_path, header: str,
                                                              rows: str) -> None:
    """It was skipped as a preamble and the file read as header-less: its units lost
    (minutes as seconds), a wrong SOC with exit 0 and a note calling it header-less."""
    import socbounds as sb

    frame = _pulses()
    path = tmp_path / "f.csv"
    body = "\n".join(rows.join(f"{v:.6g}" for v in row) for row in frame.to_numpy())
    path.write_text(f"{header}\n{body}\n")
    with pytest.raises(InputError, match=r"line 1 \('Time \[min\].*looks like the column "
                                         r"names.*the rows below have 3"):
        sb.Measurement.from_file(path)
    # the same rows under a header that splits like them are read, in minutes
    path.write_text(rows.join(["Time [min]", "Current [A]", "Voltage [V]"]) + f"\n{body}\n")
    assert sb.Measurement.from_file(path).time[-1] == pytest.approx(60.0 * frame["Time"].iloc[-1])


def test_a_header_less_table_in_another_order_is_named(tmp_path) -> None:
    """Time, voltage, current without a header: read as time, current, voltage, the
    voltage check blamed the cell (--cell cannot fix it)."""
    import socbounds as sb

    frame = _pulses()[["Time", "Voltage", "Current"]]
    path = tmp_path / "f.csv"
    frame.to_csv(path, index=False, header=False)
    with pytest.raises(InputError, match="its second column reads as a cell's voltage"):
        sb.Measurement.from_file(path)
    frame[["Time", "Current", "Voltage"]].to_csv(path, index=False, header=False)
    assert sb.Measurement.from_file(path).voltage[0] == pytest.approx(3.7)
    # pulses with a voltage drop-out to 0 V: in order (the screening's to flag)
    dropped = frame[["Time", "Current", "Voltage"]].copy()
    dropped.loc[20, "Voltage"] = 0.0
    dropped.to_csv(path, index=False, header=False)
    assert sb.Measurement.from_file(path).voltage[20] == 0.0
    # a steady 2.3 A beside the voltage: both read as volts, either order: a header asked
    steady = frame[["Time", "Current", "Voltage"]].assign(Current=2.3)
    for order in (["Time", "Current", "Voltage"], ["Time", "Voltage", "Current"]):
        steady[order].to_csv(path, index=False, header=False)
        with pytest.raises(InputError, match="both read as a cell's voltage"):
            sb.Measurement.from_file(path)


def _pulses(n: int = 60) -> pd.DataFrame:
    """A small record of current pulses (positive on discharge: the voltage sags)."""
    t = np.arange(n, dtype=float)
    current = np.where((t // 10) % 2 == 1, 2.3, 0.0)
    return pd.DataFrame({"Time": t, "Current": current, "Voltage": 3.7 - 0.03 * current
                         - 1e-4 * t})


@pytest.mark.parametrize("layout", ["units-row", "header-less", "repeated-header"])
def test_chunked_reading_states_each_notice_once(layout: str, tmp_path: Path) -> None:
    """The layout's notice (units row, header-less file) is said once, not once per pass."""
    import warnings

    from socbounds.signals.chunks import read_chunks
    from socbounds.signals.notices import TelemetryWarning

    frame = _pulses()
    path = tmp_path / "a.csv"
    if layout == "units-row":
        path.write_text("Time,Current,Voltage\ns,A,V\n" + frame.to_csv(index=False, header=False))
    elif layout == "header-less":
        path.write_text(frame.to_csv(index=False, header=False))
    else:  # a header again on line 31 (logs joined), past the first chunks
        lines = frame.to_csv(index=False).splitlines()
        path.write_text("\n".join([*lines[:30], lines[0], *lines[30:]]) + "\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parts = list(read_chunks(path, chunk=5))
    notes = [str(w.message) for w in caught if issubclass(w.category, TelemetryWarning)]
    assert len(notes) == 1, notes
    assert sum(len(p.time) for p in parts) == len(frame)


@pytest.mark.parametrize(("token", "mark"), [
    ("3,28", ","), ("3.28", "."), ("0,000", ","), ("1234,567", ","), ("1.000,5", ","),
    ("1,000.5", "."), ("1.000.000", ","), ("1,000,000", "."), ("1 000,5", ","),
    ("1,000", "?"), ("-2,300", "?"), ("1.000", "?."), ("12", None), ("01.05.2024", None),
    ("0:00:01.5", None), ("abc", None), ("1,2,3", None),
])
def test_what_a_number_says_of_the_decimal_mark(token: str, mark: str | None) -> None:
    from socbounds.signals.decimals import evidence

    assert evidence(token) == mark


@pytest.mark.parametrize(("values", "decimal", "numbers"), [
    (["0", "1.000", "2.000,5"], ",", [0.0, 1000.0, 2000.5]),
    (["0", "1,000.0", "-12,345"], ".", [0.0, 1000.0, -12345.0]),
    (["1 000", "2\u2009000,25"], ",", [1000.0, 2000.25]),
    (["1,5"], ".", None),  # not a number with a decimal point: left for the error naming it
    (["01.05.2024"], ",", None),
])
def test_grouped_thousands_read(values: list[str], decimal: str,
                                numbers: list[float] | None) -> None:
    from socbounds.signals.decimals import grouped_numbers

    got = grouped_numbers(pd.Series(values), decimal)
    assert (got is None) == (numbers is None)
    if numbers is not None:
        assert got is not None
        np.testing.assert_array_equal(got.to_numpy(), numbers)


@pytest.mark.slow
@pytest.mark.parametrize("share", [0.25, 0.4, 0.6])
@pytest.mark.parametrize("joined", [False, True])
def test_a_part_signed_the_other_way_is_refused(tmp_path, monkeypatch, share: float,
                                               joined: bool) -> None:
    """The last part of a record logged positive on charge (two logs joined, with or
    without the header repeated): refused naming where, whole or in chunks (it had been
    estimated 0.25 off with the truth outside the interval, without a word)."""
    from typer.testing import CliRunner

    import socbounds as sb
    from socbounds.cli import app
    from socbounds.signals import chunks

    # the chunked run reads a head this long first: the other part comes after it
    monkeypatch.setattr(chunks, "CHECK_ROWS", 200)

    meas = sb.simulate(sb.CellParameters.perez2015(), sb.Profile.pulse(duration=1800.0),
                       0.6).measure(noise_std=2e-3, seed=0)
    k = int(len(meas) * (1 - share))
    frame = pd.DataFrame({"Time [s]": meas.time, "Current [A]": meas.current,
                          "Voltage [V]": meas.voltage})
    frame.loc[k:, "Current [A]"] *= -1
    path = tmp_path / "joined.csv"
    text = frame.iloc[:k].to_csv(index=False) + frame.iloc[k:].to_csv(index=False,
                                                                       header=joined)
    path.write_text(text)
    with pytest.raises(InputError, match=f"sign changes within the record: from sample "
                                         f"{k} to"):
        sb.Measurement.from_file(path)
    result = CliRunner().invoke(app, ["estimate", str(path), "--out", str(tmp_path / "o.csv"),
                                      "--checkpoint", str(tmp_path / "ck.json"),
                                      "--chunk", "500"])
    assert isinstance(result.exception, InputError)  # main() prints it as one line
    assert "sign changes within the record" in str(result.exception)
    # the same record with one sign throughout passes, whole and in chunks
    frame.loc[k:, "Current [A]"] *= -1
    frame.to_csv(path, index=False)
    sb.Measurement.from_file(path)
    result = CliRunner().invoke(app, ["estimate", str(path), "--out", str(tmp_path / "o2.csv"),
                                      "--checkpoint", str(tmp_path / "ck2.json"),
                                      "--chunk", "500"])
    assert result.exit_code == 0, result.output


def test_an_unsigned_current_is_refused(tmp_path) -> None:
    """A cycler's current magnitude without its direction: one sign only, the voltage
    answering its steps both ways. A one-direction record (discharge pulses) passes."""
    import socbounds as sb

    meas = sb.simulate(sb.CellParameters.perez2015(), sb.Profile.pulse(), 0.6).measure(
        noise_std=2e-3, seed=0)
    path = tmp_path / "unsigned.csv"
    pd.DataFrame({"Time [s]": meas.time, "Current [A]": np.abs(meas.current),
                  "Voltage [V]": meas.voltage}).to_csv(path, index=False)
    with pytest.raises(InputError, match="looks unsigned"):
        sb.Measurement.from_file(path)
    discharging = np.maximum(meas.current, 0.0) > 0  # the discharge pulses alone
    rows = np.flatnonzero(discharging | (meas.current == 0))
    ok = tmp_path / "discharge.csv"
    sim = sb.simulate(sb.CellParameters.perez2015(),
                      sb.Profile(meas.time[rows] - meas.time[rows[0]],
                                 np.maximum(meas.current[rows], 0.0)), 0.6).measure(
        noise_std=2e-3, seed=0)
    pd.DataFrame({"Time [s]": sim.time, "Current [A]": sim.current,
                  "Voltage [V]": sim.voltage}).to_csv(ok, index=False)
    assert len(sb.Measurement.from_file(ok)) == len(sim)
    # the same record from a logger that reads the voltage a sample late passes too
    late = tmp_path / "late.csv"
    pd.DataFrame({"Time [s]": sim.time, "Current [A]": sim.current,
                  "Voltage [V]": np.r_[sim.voltage[0], sim.voltage[:-1]]}).to_csv(late,
                                                                                  index=False)
    assert len(sb.Measurement.from_file(late)) == len(sim)


@pytest.mark.parametrize(("values", "kind", "start"), [
    # dotted dates are day first (European), across midnight
    (["01.05.2024 23:59:58", "01.05.2024 23:59:59", "02.05.2024 00:00:00"], "d/m/y",
     "2024-05-01 23:59:58"),
    # a first field above 12: day first; a second one: month first
    (["13/05/2024 10:00:00", "13/05/2024 10:00:01"], "d/m/y", "2024-05-13 10:00:00"),
    (["05/13/2024 10:00:00", "05/13/2024 10:00:01"], "m/d/y", "2024-05-13 10:00:00"),
    # neither: the order under which the log is regular (no month's jump at midnight)
    (["01/05/2024 23:59:59", "02/05/2024 00:00:00", "02/05/2024 00:00:01"], "d/m/y",
     "2024-05-01 23:59:59"),
    (["05/01/2024 23:59:59", "05/02/2024 00:00:00", "05/02/2024 00:00:01"], "m/d/y",
     "2024-05-01 23:59:59"),
])
def test_day_and_month_order_of_dates(values: list, kind: str, start: str) -> None:
    axis = time_axis(pd.Series(values), "t", None, "f")
    assert axis.kind == f"date-time {kind}"
    np.testing.assert_array_equal(axis.seconds, np.arange(len(values), dtype=float))
    assert pd.Timestamp(axis.start_time, unit="s") == pd.Timestamp(start)


def test_dates_within_one_day_say_their_order_is_uncertain() -> None:
    from socbounds.signals.notices import TelemetryWarning

    with pytest.warns(TelemetryWarning, match="do not tell the day from the month"):
        axis = time_axis(pd.Series(["01/05/2024 10:00:00", "01/05/2024 10:00:01"]), "t",
                         None, "f")
    np.testing.assert_array_equal(axis.seconds, [0.0, 1.0])
    # a later chunk keeps the first rows' order (13 cannot be a month there)
    with pytest.raises(InputError, match=r"not a date-time \(m/d/y\)"):
        time_axis(pd.Series(["13/05/2024 10:00:00"]), "t", None, "f", order="m/d/y")


def test_api_types_at_the_edge() -> None:
    """Date-times are converted, durations too; text, booleans, masked samples and
    NumPy's timedelta as a current are one-line errors; 0-d arrays are numbers."""
    import datetime

    import socbounds as sb

    t = np.arange(5.0)
    i, v = np.ones(5), np.full(5, 3.6)
    stamps = pd.date_range("2024-05-01", periods=5, freq="2s").values
    m = sb.Measurement(stamps, i, v)
    np.testing.assert_array_equal(m.time, 2.0 * t)
    assert m.start_time == pd.Timestamp("2024-05-01").timestamp()
    np.testing.assert_array_equal(sb.Measurement(stamps - stamps[0], i, v).time, 2.0 * t)
    for current, message in ((i.astype(str), "got text"), (i > 0, "got booleans"),
                             (np.ma.masked_array(i, mask=[0, 0, 1, 0, 0]), "masked at sample 2"),
                             (i[:, None], r"shape \(5, 1\)")):
        with pytest.raises(sb.InputError, match=message):
            sb.Measurement(t, current, v)
    obs = sb.IntervalObserver(sb.CellParameters.perez2015(), soc0=np.array(0.5))
    obs.update(0.0, 3.6)
    a = obs.update(0.0, 3.6, dt=np.timedelta64(1500, "ms"))
    b = obs.update(0.0, 3.6, dt=datetime.timedelta(seconds=1.5))
    assert a.time == 1.5 and b.time == 3.0
    with pytest.raises(sb.ParameterError, match="current must be a number"):
        obs.update(np.timedelta64(1, "s"), 3.6, dt=1.0)


def test_zoned_and_python_date_times_as_measurement_times() -> None:
    import datetime

    import socbounds as sb

    i, v = np.ones(4), np.full(4, 3.6)
    for t in (pd.Series(pd.date_range("2024-01-01", periods=4, freq="2s", tz="UTC")),
              pd.date_range("2024-01-01 01:00", periods=4, freq="2s", tz="Europe/Berlin"),
              [datetime.datetime(2024, 1, 1) + datetime.timedelta(seconds=2 * k)
               for k in range(4)]):
        m = sb.Measurement(t, i, v)
        np.testing.assert_array_equal(m.time, [0.0, 2.0, 4.0, 6.0])
        assert m.start_time == pd.Timestamp("2024-01-01", tz="UTC").timestamp()
    for current, got in ((np.array([True] * 4, dtype=object), "booleans"),
                         (np.array(["1.5"] * 4, dtype=object), "text"),
                         (np.array([1.0, b"2", 1.0, 1.0], dtype=object), "text"),
                         ([1.0, np.timedelta64(5, "s"), 1.0, 1.0], "date-times"),
                         ([1.0, np.datetime64("2024-01-01"), 1.0, 1.0], "date-times"),
                         ([1.0, datetime.timedelta(seconds=5), 1.0, 1.0], "date-times")):
        with pytest.raises(sb.InputError, match=f"must be numbers, got {got}"):
            sb.Measurement(np.arange(4.0), current, v)
        with pytest.raises(sb.ParameterError, match="must be numbers"):
            sb.IntervalObserver(sb.CellParameters.perez2015()).update(current, v)
    obs = sb.IntervalObserver(sb.CellParameters.perez2015())
    obs.update(0.0, 3.6)
    assert obs.update(0.0, 3.6, dt=np.array(2.0)).time == 2.0


def test_chunks_settle_a_date_order_the_first_rows_cannot_tell(tmp_path, monkeypatch) -> None:
    """The first rows lie within one day (either order reads them alike); the order is
    settled at the first midnight further down, as the whole file reads it."""
    import socbounds as sb
    from socbounds.signals import chunks

    monkeypatch.setattr(chunks, "CHECK_ROWS", 40)
    stamps = pd.Timestamp("2024-03-05 23:59:00") + pd.to_timedelta(np.arange(120.0), "s")
    current = np.where(np.arange(120) % 20 < 10, 1.0, 0.0)
    frame = pd.DataFrame({"Date Time": stamps.strftime("%d/%m/%Y %H:%M:%S"),
                          "Current [A]": current, "Voltage [V]": 3.7 - 0.02 * current})
    path = tmp_path / "dmy.csv"
    frame.to_csv(path, index=False)
    whole = sb.Measurement.from_file(path)
    parts = list(chunks.read_chunks(path, chunk=25))
    np.testing.assert_array_equal(np.concatenate([c.time for c in parts]), whole.time)
    np.testing.assert_array_equal(whole.time, np.arange(120.0))


def test_semicolon_tables_with_three_decimals_and_parquet_row_counters(tmp_path) -> None:
    """Review cases: in a semicolon table a lone `1,000` is a decimal comma (the
    semicolon is there because the comma is the decimal mark); a Parquet index that
    counts rows (`Rec#`) is not data (it would make the file a Maccor export and flip the
    current); an unnamed duration index beside a time column is left out."""
    import socbounds as sb

    path = tmp_path / "three.csv"
    rows = "".join(f"{k + 1},000;2,500;3,{950 - 3 * k:03d}\n" for k in range(20))
    path.write_text("Time [s];Current [A];Voltage [V]\n" + rows)
    m = sb.Measurement.from_file(path)
    np.testing.assert_array_equal(m.time, np.arange(1.0, 21.0))
    assert m.current[0] == 2.5 and m.voltage[1] == 3.947
    t = np.arange(20.0)
    counted = pd.DataFrame({"Time [s]": t, "Current [A]": 2.5, "Voltage [V]": 3.9 - 1e-3 * t},
                           index=pd.Index(np.arange(20) * 7, name="Rec#"))
    counted.to_parquet(tmp_path / "rec.parquet")
    assert sb.Measurement.from_file(tmp_path / "rec.parquet").current[0] == 2.5
    timed = pd.DataFrame({"Time [s]": t, "Current [A]": 1.0, "Voltage [V]": 3.9},
                         index=pd.to_timedelta(t, unit="s"))
    timed.to_parquet(tmp_path / "td.parquet")
    np.testing.assert_array_equal(sb.Measurement.from_file(tmp_path / "td.parquet").time, t)


@pytest.mark.parametrize(("seconds", "names", "fragment"), [
    ([0.0, 1.0, 2.0, 0.0, 1.0], ["t"], r"sample 3 \(t = 0.0 s after 2.0 s\); it starts again"),
    ([0.0, 3000.0, 3600.0, 1.0], ["t"], "sample 3 .*daylight saving"),
    # a per-step time after a one-hour step: it starts again, not a clock set back
    ([0.0, 1800.0, 3580.0, 0.0, 20.0], ["t"], "sample 3 .*it starts again"),
    ([0.0, 1.0, 1.0], ["t"], "sample 2 .*a time repeats: a sample logged twice"),
    ([86398.0, 86399.0, 0.0], ["t"], "sample 2 .*a time of day without its date"),
    ([0.0, 1.0, 0.0], ["t", "Test Time"], "sample 2 .*'Test Time'.*--time-column"),
])
def test_a_time_axis_not_increasing_names_the_likely_cause(seconds: list, names: list,
                                                           fragment: str) -> None:
    from socbounds.signals.reader import check_increasing

    with pytest.raises(InputError, match=fragment):
        check_increasing(np.array(seconds), "t", names, "f", 0)


def test_chunks_count_a_backwards_time_from_the_files_first_sample(tmp_path,
                                                                   monkeypatch) -> None:
    """Past the first rows (the whole-file checks), a chunk's time that restarts is named
    by its sample in the file, not in the chunk."""
    from socbounds.signals import chunks
    from socbounds.signals.reader import read_record

    monkeypatch.setattr(chunks, "CHECK_ROWS", 40)
    path = tmp_path / "steps.csv"
    t = np.arange(200.0)
    pd.DataFrame({"Time [s]": t % 90, "Current [A]": 1.0, "Voltage [V]": 3.5}).to_csv(
        path, index=False)
    with pytest.raises(InputError, match=r"sample 90 .*starts again"):
        list(chunks.read_chunks(path, chunk=37))
    # a header repeated before it (dropped): the same sample as the whole file names
    lines = path.read_text().splitlines()
    path.write_text("\n".join([*lines[:61], lines[0], *lines[61:]]) + "\n")
    with pytest.raises(InputError, match=r"sample 90 .*starts again"):
        read_record(path, {"time": None, "current": None, "voltage": None})
    with pytest.raises(InputError, match=r"sample 90 .*starts again"):
        list(chunks.read_chunks(path, chunk=37))


def test_chunks_count_the_rows_of_a_chunk_that_was_all_dropped(tmp_path) -> None:
    """A chunk wholly of dropped rows (a header and its units row repeated) is counted
    with the next one: the rows a resume skips are the rows read, none read twice."""
    from socbounds.signals.chunks import read_chunks

    t = np.arange(40.0)
    body = pd.DataFrame({"Time": t, "Current": 1.0, "Voltage": 3.5}).to_csv(
        index=False, header=False).splitlines()
    head = ["Time,Current,Voltage", "s,A,V"]
    path = tmp_path / "joined.csv"
    path.write_text("\n".join([*head, *body[:20], *head, *body[20:]]) + "\n")
    parts = list(read_chunks(path, chunk=2))
    assert sum(p.rows for p in parts) == 42  # 40 samples and the repeated two rows
    done = sum(p.rows for p in parts[:10])  # stopped past the repeated header
    rest = np.concatenate([p.time for p in read_chunks(path, chunk=2, skip=done)])
    np.testing.assert_array_equal(rest, t[20:])


def test_one_sample_pulses_on_a_noisy_rest_are_not_refused() -> None:
    """A rest with real one-sample pulses (a radio burst logged at 1 Hz) and a few mA of
    sensor noise: the pulses decide the sign; a count without them (as for a glitch)
    would leave noise, whose steps the unsigned rule must not judge."""
    import socbounds as sb
    from socbounds.signals.sign import check_current_sign

    rng = np.random.default_rng(2)
    current = rng.normal(0.0, 5e-3, 1200)
    current[100::100] += 3.0
    time = np.arange(current.size, dtype=float)
    run = sb.simulate(sb.CellParameters.perez2015(), sb.Profile(time, current), 0.6)
    voltage = run.measure(noise_std=2e-3, seed=2).voltage
    check_current_sign(current, voltage, "discharge", "pulses")  # no error
    with pytest.raises(InputError, match="looks inverted"):
        check_current_sign(-current, voltage, "discharge", "pulses")


@pytest.mark.parametrize(("c_rate", "soc0", "rest"), [
    (1.0, 0.9, 0), (1.0, 0.9, 60), (-0.5, 0.3, 0), (2.0, 0.7, 300), (-1.0, 0.2, 120)])
def test_a_constant_current_logged_with_the_other_sign_is_refused(c_rate, soc0, rest) -> None:
    """One load, no steps to tell the sign by (a held-out review: a 1C discharge logged
    positive on charge was estimated at cell SOC 0.13 for 0.53, unflagged): the charge
    counted the other way round explains the voltage far better."""
    import socbounds as sb
    from socbounds.signals.plausibility import check_against_cell

    cell = sb.CellParameters.perez2015()
    time = np.arange(0.0, 1500.0 + rest)
    current = np.where(time >= rest, c_rate * cell.Q_nom, 0.0)
    run = sb.simulate(cell, sb.Profile(time, current), soc0, stop_at_cutoff=True)
    meas = run.measure(noise_std=2e-3, seed=3)
    check_against_cell(meas.time, meas.current, meas.voltage, cell, "as logged")  # no error
    with pytest.raises(InputError, match=r"looks inverted.*counted the other way.*--sign charge"):
        check_against_cell(meas.time, -meas.current, meas.voltage, cell, "other sign")


def test_a_record_of_another_chemistry_is_not_called_inverted() -> None:
    """An NCA/graphite discharge against the LiFePO4 default cell: neither sign explains
    it, and the other one is not taken for the answer."""
    import socbounds as sb
    from socbounds.cell.ocp import graphite_chen2020, nca_kim2011
    from socbounds.signals.plausibility import explained_either_way

    lfp = sb.CellParameters.perez2015()
    nca = lfp.replace(ocp_n=graphite_chen2020(), ocp_p=nca_kim2011(), V_min=2.5, V_max=4.2)
    time = np.arange(0.0, 3000.0)
    run = sb.simulate(nca, sb.Profile(time, np.full(time.size, nca.Q_nom)), cell_soc0=0.95,
                      stop_at_cutoff=True)
    read, other = explained_either_way(run.time, run.current, run.voltage, lfp)
    assert not (other <= 0.35 * read and other <= 0.75 * float(np.std(run.voltage)))
    from socbounds.signals.plausibility import check_against_cell

    # refused, as another cell's record (its voltage outside the cell's window), not as
    # an inverted one (a held-out review: estimated at cell SOC 0.97 for 0.14, exit 0)
    with pytest.raises(InputError, match=r"outside the cell's window 2-3\.6 V .* another "
                                         r"cell's record") as info:
        check_against_cell(run.time, run.current, run.voltage, lfp, "NCA as LFP")
    assert "inverted" not in str(info.value)
    check_against_cell(run.time, run.current, run.voltage, nca, "NCA as NCA")  # no error


@pytest.mark.parametrize(("chemistry", "c_rate", "soc0", "seconds", "kind"), [
    ("lfp", 1.0, 0.85, 600, "cc"),      # LiFePO4's plateau: the voltage spreads 4 mV
    ("lfp", 0.5, 0.5, 1200, "cc"),
    ("lfp", -1.0, 0.5, 2400, "cccv"),   # a constant-voltage decay: no steps, a drift
    ("lfp", -0.3, 0.15, 2400, "cccv"),
    ("nca", -0.3, 0.15, 2400, "cccv"),
    ("nca", -1.0, 0.5, 600, "cccv"),
])
def test_a_plateau_or_a_constant_voltage_charge_logged_with_the_other_sign_is_refused(
        chemistry, c_rate, soc0, seconds, kind) -> None:
    """Held-out review cases that passed the sign checks: a 1C partial discharge on
    LiFePO4's plateau (the other sign left 4.6 mV, under the voltage's 3.8 mV spread
    times 0.75 but far below the 16 mV as read; estimated 0.16 for 0.70, the certified
    interval missing, unflagged), and CC-CV charges, whose decaying current counted as
    steps that the voltage's drift answered."""
    import socbounds as sb
    from socbounds.cell.ocp import graphite_chen2020, nca_kim2011
    from socbounds.signals.plausibility import check_against_cell

    cell = sb.CellParameters.perez2015()
    if chemistry == "nca":
        cell = cell.replace(ocp_n=graphite_chen2020(), ocp_p=nca_kim2011(), V_min=2.5,
                            V_max=4.2)
    time = np.arange(0.0, float(seconds))
    current = np.full(time.size, c_rate * cell.Q_nom)
    if kind == "cccv":
        knee = seconds // 2
        current = np.where(time >= knee, current * np.exp(-(time - knee) / 400.0), current)
    run = sb.simulate(cell, sb.Profile(time, current), cell_soc0=soc0, stop_at_cutoff=True)
    meas = run.measure(noise_std=2e-3, seed=1)
    check_against_cell(meas.time, meas.current, meas.voltage, cell, "as logged")  # no error
    with pytest.raises(InputError, match=r"looks inverted.*counted the other way"):
        check_against_cell(meas.time, -meas.current, meas.voltage, cell, "other sign")


@pytest.mark.parametrize(("names", "scale", "fragment"), [
    (("Time [s]", "Current [A]", "Voltage [V]"), (1.0, 4.0), "a module or pack"),
    (("Time [s]", "Current [A]", "Voltage [V]"), (1.0, 1e3), "--voltage-unit mV"),
    (("Time [s]", "Current [kA]", "Voltage [V]"), (3e3, 1.0), "--current-unit A"),
    (("Time [s]", "Current", "Voltage"), (3e3, 1.0), "--current-unit mA"),
])
def test_units_messages_name_the_likely_cause(tmp_path, names, scale, fragment) -> None:
    """A 4-cell pack is not sent to millivolts (and back); a column that names kA is
    not told to say mA."""
    import socbounds as sb

    t = np.arange(200.0)
    i = np.where(t % 40 < 20, 1.0, 0.0)
    path = tmp_path / "log.csv"
    pd.DataFrame({names[0]: t, names[1]: scale[0] * i,
                  names[2]: scale[1] * (3.7 - 0.05 * i)}).to_csv(path, index=False)
    with pytest.raises(sb.InputError, match=re.escape(fragment)) as info:
        sb.Measurement.from_file(path)
    assert "\n" not in str(info.value)


def test_fortran_exponents_are_named(tmp_path) -> None:
    import socbounds as sb

    path = tmp_path / "f.csv"
    t = np.arange(20.0)
    pd.DataFrame({"Time [s]": t, "Current [A]": [f"{x:.3E}".replace("E", "D") for x in t],
                  "Voltage [V]": 3.7}).to_csv(path, index=False)
    with pytest.raises(sb.InputError, match="Fortran exponent"):
        sb.Measurement.from_file(path)
    pd.DataFrame({"Time [s]": [f"{x:.3E}".replace("E", "D") for x in t], "Current [A]": 0.0,
                  "Voltage [V]": 3.7}).to_csv(path, index=False)
    with pytest.raises(sb.InputError, match="Fortran exponent"):
        sb.Measurement.from_file(path)


def test_float32_unix_times_are_named(tmp_path) -> None:
    """A Parquet file with Unix seconds in float32 repeats times in 128 s steps."""
    import socbounds as sb

    t = (1_714_557_600.0 + np.arange(600.0)).astype(np.float32)
    path = tmp_path / "f32.parquet"
    pd.DataFrame({"Unix Time [s]": t, "Current [A]": 1.0, "Voltage [V]": 3.6}).to_parquet(path)
    with pytest.raises(sb.InputError, match="float32"):
        sb.Measurement.from_file(path)


def test_a_parquet_index_named_t_is_the_time_when_no_column_is(tmp_path) -> None:
    """Before, an integer index was dropped as a row counter, and the message then asked
    for a time column the file did not show."""
    import socbounds as sb

    frame = pd.DataFrame({"Current [A]": 1.0, "Voltage [V]": 3.7},
                         index=pd.Index(np.arange(0, 100, 2), name="t"))
    frame.to_parquet(tmp_path / "t.parquet")
    np.testing.assert_array_equal(sb.Measurement.from_file(tmp_path / "t.parquet").time,
                                  np.arange(0.0, 100.0, 2.0))
    frame.rename_axis("Rec#").assign(**{"Test Time [s]": np.arange(50.0)}).to_parquet(
        tmp_path / "rec.parquet")  # a row counter beside a time column is not data
    np.testing.assert_array_equal(sb.Measurement.from_file(tmp_path / "rec.parquet").time,
                                  np.arange(50.0))


def test_minutes_seconds_that_wrap_at_an_hour_are_refused(tmp_path) -> None:
    import socbounds as sb

    t = np.arange(0.0, 4000.0, 10.0)
    path = tmp_path / "wrap.csv"
    pd.DataFrame({"Time": [f"{int(x // 60) % 60:02d}:{x % 60:04.1f}" for x in t],
                  "Current [A]": 1.0, "Voltage [V]": 3.6}).to_csv(path, index=False)
    with pytest.raises(sb.InputError, match="wrap at 60 minutes"):
        sb.Measurement.from_file(path)


def test_joined_logs_with_a_byte_order_mark_and_quoted_names(tmp_path) -> None:
    import socbounds as sb

    frame = pd.DataFrame({"Time [s]": np.arange(40.0), "Current [A]": 0.0,
                          "Voltage [V]": 3.6})
    text = "".join("\ufeff" + part.to_csv(index=False, quoting=1)
                   for part in (frame.iloc[:20], frame.iloc[20:]))
    path = tmp_path / "joined.csv"
    path.write_bytes(text.encode())
    with pytest.warns(Warning, match="repeats the header"):
        meas = sb.Measurement.from_file(path)
    np.testing.assert_array_equal(meas.time, np.arange(40.0))


def test_the_cell_check_tells_a_column_that_names_its_unit_so(tmp_path) -> None:
    """`Current [kA]` holding amperes (under 2000 A, past 100C of the cell): not told to
    say mA."""
    import socbounds as sb

    t = np.arange(200.0)
    path = tmp_path / "ka.csv"
    pd.DataFrame({"Time [s]": t, "Current [kA]": np.where(t % 40 < 20, 0.5, 0.0),
                  "Voltage [V]": 3.6}).to_csv(path, index=False)
    with pytest.raises(sb.InputError, match=r"names its unit.*--current-unit A"):
        sb.Measurement.from_file(path, cell=sb.CellParameters.perez2015())


def test_a_resumed_chunk_names_a_bad_value_by_its_sample_in_the_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Blank lines before a bad value are rows, not samples: a resumed read names the
    value by the same sample as a fresh one (it counts from the samples skipped)."""
    from socbounds.signals import chunks

    monkeypatch.setattr(chunks, "CHECK_ROWS", 20)
    lines = [f"{t},1.5,{3.7 - 0.001 * t:.3f}\n" for t in range(60)]
    lines[45] = "45,1.5,abc\n"
    path = tmp_path / "rep.csv"
    path.write_text("Time [s],Current [A],Voltage [V]\n" + "".join(lines[:5]) + "\n\n\n"
                    + "".join(lines[5:]))
    with pytest.raises(InputError, match="at sample 45 "):
        list(chunks.ChunkReader(path).chunks(10))
    first = next(chunks.ChunkReader(path).chunks(10))
    with pytest.raises(InputError, match="at sample 45 "):
        list(chunks.ChunkReader(path, resumed=True).chunks(10, skip=first.rows,
                                                           samples=first.time.size))


@pytest.mark.parametrize(("date_format", "time_format"), [
    ("%Y-%m-%d", "%H:%M:%S"), ("%d.%m.%Y", "%H:%M:%S"), ("%m/%d/%Y", "%I:%M:%S %p"),
    # the dates as midnight date-times (a spreadsheet's date cells written as text)
    ("%Y-%m-%d 00:00:00", "%H:%M:%S"), ("%d.%m.%Y 00:00", "%H:%M:%S"),
    ("%m/%d/%Y 12:00:00 AM", "%I:%M:%S %p")])
def test_separate_date_and_time_columns_are_one_date_time(tmp_path, monkeypatch,
                                                          date_format: str,
                                                          time_format: str) -> None:
    """A BMS or spreadsheet export's Date and Time columns, across midnight: read as one
    date-time, whole and in chunks (the times of day alone had gone back at midnight,
    and picking the dates gave a float32 diagnosis)."""
    from typer.testing import CliRunner

    import socbounds as sb
    from socbounds.cli import app
    from socbounds.signals import chunks

    meas = sb.simulate(sb.CellParameters.perez2015(), sb.Profile.pulse(duration=1800.0),
                       0.6).measure(noise_std=2e-3, seed=0)
    moments = pd.to_datetime(1714607100 + meas.time, unit="s")  # 23:45 to 00:15
    path = tmp_path / "bms.csv"
    pd.DataFrame({"Date": moments.strftime(date_format), "Time": moments.strftime(time_format),
                  "Current [A]": meas.current, "Voltage [V]": meas.voltage}).to_csv(path,
                                                                                   index=False)
    read = sb.Measurement.from_file(path)
    np.testing.assert_allclose(read.time, meas.time, atol=1e-9)
    monkeypatch.setattr(chunks, "CHECK_ROWS", 500)
    result = CliRunner().invoke(app, ["estimate", str(path), "--out", str(tmp_path / "o.csv"),
                                      "--checkpoint", str(tmp_path / "ck.json"),
                                      "--chunk", "400"])
    assert result.exit_code == 0, result.exception
    np.testing.assert_allclose(pd.read_csv(tmp_path / "o.csv")["Time [s]"], meas.time,
                               atol=1e-6)
    with pytest.raises(InputError, match="dates without times of day"):
        sb.Measurement.from_file(path, time_column="Date")


@pytest.mark.parametrize("chunked", [False, True])
def test_a_date_before_an_elapsed_time_is_not_a_date_time(tmp_path, monkeypatch,
                                                          chunked: bool) -> None:
    """A Date column beside an elapsed h:mm:ss time: a column named as elapsed (``Test
    Time``) is read alone; a plain ``Time`` that goes on where the date changes is
    refused naming it, whole and with the change at a chunk boundary (the date-times had
    jumped a day at midnight, silently)."""
    from typer.testing import CliRunner

    import socbounds as sb
    from socbounds.cli import app
    from socbounds.signals import chunks

    meas = sb.simulate(sb.CellParameters.perez2015(), sb.Profile.pulse(duration=1800.0),
                       0.6).measure(noise_std=2e-3, seed=0)
    moments = pd.Timestamp("2024-05-01 23:45:00") + pd.to_timedelta(meas.time, unit="s")
    elapsed = [f"{int(s // 3600):02d}:{int(s % 3600 // 60):02d}:{int(s % 60):02d}"
               for s in meas.time]
    monkeypatch.setattr(chunks, "CHECK_ROWS", 300)
    for name, fails in (("Test Time", False), ("TestTime", False), ("Testtime", False),
                        ("Runtime", False), ("RelTime", False), ("Time", True)):
        path = tmp_path / f"{name.replace(' ', '')}.csv"
        pd.DataFrame({"Date": moments.strftime("%Y-%m-%d"), name: elapsed,
                      "Current [A]": meas.current, "Voltage [V]": meas.voltage}
                     ).to_csv(path, index=False)
        if chunked:  # the date changes at sample 900, the first of the fourth chunk
            result = CliRunner().invoke(app, ["estimate", str(path), "--out",
                                              str(tmp_path / "o.csv"), "--checkpoint",
                                              str(tmp_path / f"{name}.json"), "--chunk", "300"])
            assert (result.exit_code != 0) == fails, result.output
            if fails:
                assert "looks like an elapsed time" in str(result.exception)
                assert "sample 900" in str(result.exception)
            else:
                np.testing.assert_allclose(pd.read_csv(tmp_path / "o.csv")["Time [s]"],
                                           meas.time, atol=1e-6)
        elif fails:
            with pytest.raises(InputError, match=r"sample 900.*looks like an elapsed time"):
                sb.Measurement.from_file(path)
        else:
            np.testing.assert_allclose(sb.Measurement.from_file(path).time, meas.time)


def test_dates_beside_times_of_day_keep_their_outages_and_their_order(tmp_path,
                                                                      monkeypatch) -> None:
    """Date and Time of day with true outages (a day and 30 s at 1 Hz, three days and
    5 min at 1 min, a day and 50 min at 10 min) are read with their gaps, and a Time that
    holds whole date-times beside a Date is not checked as joined; an elapsed Time beside
    dates, sampled every 120 s at rest when the date changes, is refused; day-first dates
    whose first rows lie within one day keep their order in chunks (the order had been
    settled on the times of day alone, and the chunks read month first)."""
    from typer.testing import CliRunner

    import socbounds as sb
    from socbounds.cli import app
    from socbounds.signals import chunks

    meas = sb.simulate(sb.CellParameters.perez2015(), sb.Profile.pulse(duration=1800.0),
                       0.6).measure(noise_std=2e-3, seed=0)
    n = meas.time.size

    def write(name: str, moments, time=None, **columns) -> Path:
        path = tmp_path / name
        pd.DataFrame({"Date": moments.strftime("%Y-%m-%d"),
                      "Time": moments.strftime("%H:%M:%S") if time is None else time,
                      "Current [A]": meas.current, "Voltage [V]": meas.voltage}
                     ).to_csv(path, index=False)
        return path

    start = pd.Timestamp("2024-05-01 08:00:00")
    for step, outage in ((1.0, 86430.0), (60.0, 3 * 86400.0 + 300.0), (600.0, 89400.0)):
        elapsed = np.arange(n) * step + outage * (np.arange(n) >= n // 2)
        moments = start + pd.to_timedelta(elapsed, unit="s")
        read = sb.Measurement.from_file(write(f"outage{step:g}.csv", moments))
        np.testing.assert_allclose(read.time, elapsed)
        whole = sb.Measurement.from_file(write(f"whole{step:g}.csv", moments,
                                               moments.strftime("%Y-%m-%d %H:%M:%S")))
        np.testing.assert_allclose(whole.time, elapsed)
    elapsed = np.r_[np.arange(n - 1), n + 86400.0 + 7 * 3600.0]  # an outage before the last
    moments = start + pd.to_timedelta(elapsed, unit="s")
    np.testing.assert_allclose(sb.Measurement.from_file(write("last.csv", moments)).time,
                               elapsed)
    steps = np.where((meas.time > 1700) & (meas.time < 2000), 120.0, 1.0)[:n]
    elapsed = np.r_[0.0, np.cumsum(steps[1:])]
    moments = pd.Timestamp("2024-05-01 23:30:00") + pd.to_timedelta(elapsed, unit="s")
    assert moments.day[-1] == 2 and moments.day[1700] == 1
    clock = [f"{int(t // 3600):02d}:{int(t % 3600 // 60):02d}:{int(t % 60):02d}"
             for t in elapsed]
    with pytest.raises(InputError, match="looks like an elapsed time"):
        sb.Measurement.from_file(write("elapsed.csv", moments, clock))
    monkeypatch.setattr(chunks, "CHECK_ROWS", 300)
    for start_at in ("23:50:00", "23:55:00"):  # the change inside a chunk, at its first row
        moments = pd.Timestamp(f"2024-01-05 {start_at}") + pd.to_timedelta(meas.time, unit="s")
        path = tmp_path / "dmy.csv"
        pd.DataFrame({"Date": moments.strftime("%d/%m/%Y"),
                      "Time": moments.strftime("%H:%M:%S"),
                      "Current [A]": meas.current, "Voltage [V]": meas.voltage}
                     ).to_csv(path, index=False)
        result = CliRunner().invoke(app, ["estimate", str(path), "--out",
                                          str(tmp_path / "o.csv"), "--checkpoint",
                                          str(tmp_path / f"{start_at[:5]}.json"),
                                          "--chunk", "300"])
        assert result.exit_code == 0, result.exception
        np.testing.assert_allclose(pd.read_csv(tmp_path / "o.csv")["Time [s]"], meas.time,
                                   atol=1e-6)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_the_spring_change_at_a_chunk_start_is_refused_in_chunks(tmp_path, monkeypatch,
                                                                 suffix: str) -> None:
    """The checks that look at a sample and the one before see across a chunk's start:
    the spring change at the first sample of a chunk is refused as in the whole file (it
    had been read as an hour's gap in chunks)."""
    from typer.testing import CliRunner

    import socbounds as sb
    from socbounds.cli import app
    from socbounds.signals import chunks

    meas = sb.simulate(sb.CellParameters.perez2015(), sb.Profile.pulse(duration=1800.0),
                       0.6).measure(noise_std=2e-3, seed=0)
    berlin = pd.to_datetime(1711845900 + meas.time, unit="s", utc=True).tz_convert(
        "Europe/Berlin").tz_localize(None)  # 01:59:59 then 03:00:00 at sample 900
    frame = pd.DataFrame({"Timestamp": berlin, "Current [A]": meas.current,
                          "Voltage [V]": meas.voltage})
    path = tmp_path / f"log{suffix}"
    frame.to_parquet(path) if suffix == ".parquet" else frame.to_csv(path, index=False)
    monkeypatch.setattr(chunks, "CHECK_ROWS", 300)
    result = CliRunner().invoke(app, ["estimate", str(path), "--out", str(tmp_path / "o.csv"),
                                      "--checkpoint", str(tmp_path / "ck.json"),
                                      "--chunk", "300"])
    assert result.exit_code != 0
    assert "jumps an hour forward at sample 900" in str(result.exception)


def test_a_time_going_back_is_told_alike_whole_and_in_chunks(tmp_path, monkeypatch) -> None:
    """A time that goes back part of the way (not to the record's start) gets the same
    message in chunks as in the whole file (a chunk had compared it with its own first
    time and called it a per-step time starting again)."""
    from typer.testing import CliRunner

    import socbounds as sb
    from socbounds.cli import app
    from socbounds.signals import chunks

    meas = sb.simulate(sb.CellParameters.perez2015(), sb.Profile.pulse(duration=600.0),
                       0.6).measure(noise_std=2e-3, seed=4)
    time = meas.time.copy()
    time[437] = 400.5
    path = tmp_path / "back.csv"
    pd.DataFrame({"Time [s]": time, "Current [A]": meas.current,
                  "Voltage [V]": meas.voltage}).to_csv(path, index=False)
    with pytest.raises(InputError) as whole:
        sb.Measurement.from_file(path)
    monkeypatch.setattr(chunks, "CHECK_ROWS", 300)
    result = CliRunner().invoke(app, ["estimate", str(path), "--out", str(tmp_path / "o.csv"),
                                      "--checkpoint", str(tmp_path / "ck.json"),
                                      "--chunk", "7"])
    assert str(result.exception) == str(whole.value)


def test_a_resumed_run_checks_across_its_resume_point(tmp_path, monkeypatch) -> None:
    """A chunked run stopped just before the spring change and resumed refuses it as the
    whole file does (the resumed run's first chunk had been read without the rows before
    it, and every later time came an hour late); a true outage of a day and 7 h in chunks
    of 3 is read as the whole file reads it (a chunk's last step had been taken for one
    beside a day's jump)."""
    import socbounds as sb
    from socbounds.estimation.chunked import run_chunked
    from socbounds.signals import chunks

    cell = sb.CellParameters.perez2015()
    meas = sb.simulate(cell, sb.Profile.pulse(duration=1800.0), 0.6).measure(
        noise_std=2e-3, seed=0)
    berlin = pd.to_datetime(1711845900 + meas.time, unit="s", utc=True).tz_convert(
        "Europe/Berlin").strftime("%Y-%m-%d %H:%M:%S")  # the change at sample 900
    path = tmp_path / "log.csv"
    pd.DataFrame({"Timestamp": berlin, "Current [A]": meas.current,
                  "Voltage [V]": meas.voltage}).to_csv(path, index=False)
    monkeypatch.setattr(chunks, "CHECK_ROWS", 300)

    class Stopped(Exception):
        pass

    def stop(rows: int) -> None:
        if rows >= 900:
            raise Stopped

    out, ck = tmp_path / "o.csv", tmp_path / "ck.json"
    with pytest.raises(Stopped):
        run_chunked(cell, path, out, ck, chunk=300, options={}, after_chunk=stop)
    with pytest.raises(InputError, match="jumps an hour forward at sample 900"):
        run_chunked(cell, path, out, ck, chunk=300, options={})
    elapsed = meas.time + (86400.0 + 7 * 3600.0) * (meas.time >= 1000)
    moments = pd.Timestamp("2024-05-01 08:00:00") + pd.to_timedelta(elapsed, unit="s")
    pd.DataFrame({"Date": moments.strftime("%Y-%m-%d"), "Time": moments.strftime("%H:%M:%S"),
                  "Current [A]": meas.current, "Voltage [V]": meas.voltage}
                 ).to_csv(path, index=False)
    run_chunked(cell, path, out, tmp_path / "ck2.json", chunk=3, options={})
    np.testing.assert_allclose(pd.read_csv(out)["Time [s]"], elapsed, atol=1e-6)


def test_local_times_across_the_spring_change_are_refused(tmp_path) -> None:
    """Zone-less local times jumping from 01:59:59 to 03:00:00 (daylight saving starts):
    refused naming it (they had been read as a one-hour gap, every later time an hour
    late); the same times with their UTC offset, and an outage of an hour at another
    time of day, are read."""
    import socbounds as sb

    meas = sb.simulate(sb.CellParameters.perez2015(), sb.Profile.pulse(duration=1800.0),
                       0.6).measure(noise_std=2e-3, seed=0)
    utc = pd.to_datetime(1711845900 + meas.time, unit="s", utc=True)  # 00:45 UTC, 31 Mar
    berlin = utc.tz_convert("Europe/Berlin")

    def write(stamps, name: str) -> Path:
        path = tmp_path / name
        pd.DataFrame({"Timestamp": stamps, "Current [A]": meas.current,
                      "Voltage [V]": meas.voltage}).to_csv(path, index=False)
        return path

    with pytest.raises(InputError, match=r"jumps an hour forward at sample 900 .*spring"):
        sb.Measurement.from_file(write(berlin.strftime("%Y-%m-%d %H:%M:%S"), "local.csv"))
    zoned = sb.Measurement.from_file(write(berlin.strftime("%Y-%m-%dT%H:%M:%S%z"), "zoned.csv"))
    np.testing.assert_allclose(zoned.time, meas.time)
    later = pd.to_datetime(1711872000 + meas.time + 3600.0 * (meas.time >= 900), unit="s")
    outage = sb.Measurement.from_file(write(later.strftime("%Y-%m-%d %H:%M:%S"), "gap.csv"))
    assert np.diff(outage.time).max() == pytest.approx(3601.0)


def test_the_spring_change_check_reads_only_local_spring_sundays(tmp_path) -> None:
    """The spring-change check on what it must and must not refuse: the UK's 00:59:59 to
    02:00:00 and a Parquet file's zone-less date-times are refused; the same jump in a
    column named as UTC, or on a Wednesday (an outage, read as a gap), is read."""
    import socbounds as sb

    meas = sb.simulate(sb.CellParameters.perez2015(), sb.Profile.pulse(duration=1800.0),
                       0.6).measure(noise_std=2e-3, seed=0)
    utc = pd.to_datetime(1711845900 + meas.time, unit="s", utc=True)  # 00:45 UTC, 31 Mar

    def read(stamps, name: str, column: str = "Timestamp") -> sb.Measurement:
        path = tmp_path / name
        frame = pd.DataFrame({column: stamps, "Current [A]": meas.current,
                              "Voltage [V]": meas.voltage})
        frame.to_parquet(path) if path.suffix == ".parquet" else frame.to_csv(path, index=False)
        return sb.Measurement.from_file(path)

    london = utc.tz_convert("Europe/London").strftime("%Y-%m-%d %H:%M:%S")
    with pytest.raises(InputError, match=r"'2024-03-31 00:59:59' then '2024-03-31 02:00:00'"):
        read(london, "london.csv")
    berlin = utc.tz_convert("Europe/Berlin").tz_localize(None)
    with pytest.raises(InputError, match=r"jumps an hour forward at sample 900"):
        read(berlin, "local.parquet")
    for column in ("Time (UTC)", "timestamp_utc", "Date Time GMT", "DateTimeUTC"):
        assert np.diff(read(berlin.strftime("%Y-%m-%d %H:%M:%S"), "utc.csv",
                            column).time).max() == pytest.approx(3601.0)
    for zone, utc_start in (("Asia/Jerusalem", 1711669500),  # Friday 29 March 2024
                            ("America/Santiago", 1725767100)):  # 23:59:59 to 01:00
        local = (pd.to_datetime(utc_start + meas.time, unit="s", utc=True).tz_convert(zone)
                 .strftime("%Y-%m-%d %H:%M:%S"))
        with pytest.raises(InputError, match=r"jumps an hour forward at sample 900"):
            read(local, f"{zone.replace('/', '-')}.csv")
    k = np.arange(meas.time.size)  # 1 s, then every 60 s from sample 1000, which the
    slow = np.where(k < 1000, k, 1000 + 60 * (k - 1000))  # change falls among
    stamps = pd.to_datetime(1711846800 - 1330 + slow, unit="s", utc=True)
    with pytest.raises(InputError, match=r"jumps an hour forward at sample 1006"):
        read(stamps.tz_convert("Europe/Berlin").strftime("%Y-%m-%d %H:%M:%S"), "slow.csv")
    two_hourly = pd.Timestamp("2024-03-28 23:00:00") + pd.to_timedelta(
        np.arange(meas.time.size) * 7200.0, unit="s")  # 01:00 then 03:00 on 31 March
    np.testing.assert_allclose(np.diff(read(two_hourly.strftime("%Y-%m-%d %H:%M:%S"),
                                            "two-hourly.csv").time), 7200.0)
    wednesday = berlin - pd.Timedelta(days=4)  # 27 March 2024, the same small hours
    gap = read(wednesday.strftime("%Y-%m-%d %H:%M:%S"), "wednesday.csv")
    assert np.diff(gap.time).max() == pytest.approx(3601.0)
