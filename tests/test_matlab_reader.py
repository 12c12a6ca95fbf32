"""Cycler files as they are: MATLAB ``.mat`` exports, CSV, Parquet; the current-sign check;
records of one test joined on their timestamps."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.io import savemat

import socbounds as sb
from socbounds.signals.join import join_records
from socbounds.signals.matlab import read_mat
from socbounds.signals.notices import TelemetryWarning
from socbounds.signals.sign import check_current_sign, current_sign_evidence


def _cycler_record(seed: int = 0) -> dict[str, np.ndarray]:
    """A pulse record as a cycler logs it: positive on CHARGE, degC, an Ah counter."""
    cell = sb.CellParameters.perez2015()
    profile = sb.Profile.pulse(duration=900.0)
    truth = sb.simulate(cell, profile, soc0=0.6)
    charge = np.r_[0.0, np.cumsum(profile.current[1:] * np.diff(profile.time))] / 3600
    rng = np.random.default_rng(seed)
    return {
        "Time": truth.time, "Current": -truth.current, "Voltage": truth.voltage,
        "Ah": -charge, "Battery_Temp_degC": 25.0 + rng.normal(0, 0.1, truth.time.size),
    }


def _savemat(path: Path, record: dict[str, np.ndarray], *, struct: bool = True,
             stamps: bool = True) -> Path:
    data = dict(record)
    if stamps:
        data["TimeStamp"] = np.array(["1/2/2020 3:04:05 PM"] * data["Time"].size, dtype=object)
    savemat(path, {"meas": data} if struct else data)
    return path


def test_mat_struct_is_read_in_si_positive_on_discharge(tmp_path: Path) -> None:
    record = _cycler_record()
    path = _savemat(tmp_path / "cycle.mat", record)
    frame, start = read_mat(path, sign="charge")
    np.testing.assert_array_equal(frame["Time [s]"], record["Time"])
    np.testing.assert_array_equal(frame["Current [A]"], -record["Current"])
    np.testing.assert_array_equal(frame["Voltage [V]"], record["Voltage"])
    np.testing.assert_allclose(frame["Temperature [K]"], record["Battery_Temp_degC"] + 273.15)
    np.testing.assert_array_equal(frame["Discharge capacity [A.h]"], -record["Ah"])
    assert start == pytest.approx(1577977445.0)  # 2020-01-02 15:04:05, read as UTC
    meas = sb.Measurement.from_file(path, sign="charge")
    assert meas.name == "cycle" and meas.start_time == start
    assert meas.discharge_capacity[-1] > 0 and (meas.temperature > 290).all()
    # the estimator runs on it as on the simulation it came from
    est = sb.estimate(sb.CellParameters.perez2015(), meas, soc0=0.5)
    assert np.isfinite(est.cell_soc).all()


def test_mat_top_level_variables_and_repeated_times(tmp_path: Path) -> None:
    record = _cycler_record()
    # a tester that logged one instant twice: the second row is kept
    k = 100
    for key in record:
        record[key] = np.insert(record[key], k + 1, record[key][k] + (key == "Voltage") * 1e-3)
    path = _savemat(tmp_path / "flat.mat", record, struct=False, stamps=False)
    frame, start = read_mat(path, sign="charge")
    assert start is None
    assert len(frame) == record["Time"].size - 1
    assert frame["Voltage [V]"].iloc[k] == record["Voltage"][k + 1]
    assert (np.diff(frame["Time [s]"]) > 0).all()


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        ({"meas": {"Voltage": np.ones(3), "Current": np.ones(3)}}, "no time field"),
        ({"meas": {"Time": np.arange(3.0), "Voltage": np.ones(3), "Current": np.ones(4)}},
         "has 4 samples, time has 3"),
        ({"a": {"Time": np.arange(3.0)}, "b": {"Time": np.arange(3.0)}}, "several structs"),
        ({"meas": {"Time": np.array([0.0, 2.0, 1.0]), "Voltage": np.ones(3),
                   "Current": np.ones(3)}}, "not increasing"),
    ],
)
def test_bad_mat_files_are_one_line_errors(tmp_path: Path, content: dict, fragment: str) -> None:
    path = tmp_path / "bad.mat"
    savemat(path, content)
    with pytest.raises(sb.InputError) as info:
        sb.Measurement.from_file(path, sign="charge")
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_not_a_mat_file(tmp_path: Path) -> None:
    path = tmp_path / "x.mat"
    path.write_bytes(b"not a matlab file at all")
    with pytest.raises(sb.InputError, match="MATLAB"):
        sb.Measurement.from_file(path)
    with pytest.raises(sb.InputError, match="no such file"):
        sb.Measurement.from_file(tmp_path / "missing.mat")


def test_wrong_sign_is_an_error_saying_so(tmp_path: Path) -> None:
    """The file is positive on charge; read as positive on discharge it must be refused."""
    path = _savemat(tmp_path / "cycle.mat", _cycler_record())
    with pytest.raises(sb.InputError) as info:
        sb.Measurement.from_file(path, sign="discharge")
    message = str(info.value)
    assert "current looks inverted" in message and "--sign charge" in message
    assert "\n" not in message
    # read with the right sign there is no complaint, and the evidence is clear
    meas = sb.Measurement.from_file(path, sign="charge")
    found = current_sign_evidence(meas.current, meas.voltage)
    assert found.steps >= 10 and found.wrong == 0


def test_sign_check_on_csv_and_parquet(tmp_path: Path) -> None:
    record = _cycler_record()
    frame = pd.DataFrame({"Time [s]": record["Time"], "Current [A]": record["Current"],
                          "Voltage [V]": record["Voltage"]})
    for path in (tmp_path / "log.csv", tmp_path / "log.parquet"):
        if path.suffix == ".csv":
            frame.to_csv(path, index=False)
        else:
            frame.to_parquet(path, index=False)
        with pytest.raises(sb.InputError, match="--sign charge"):
            sb.Measurement.from_file(path)
        meas = sb.Measurement.from_file(path, sign="charge")
        np.testing.assert_array_equal(meas.current, -record["Current"])
    with pytest.raises(sb.InputError, match="current looks inverted"):
        sb.Measurement.from_csv(tmp_path / "log.csv")


def test_sign_check_cannot_tell_without_steps() -> None:
    """A rest or a constant current carries no evidence: the check passes."""
    t = np.arange(100.0)
    check_current_sign(np.full(100, 2.0), 3.3 - 1e-4 * t, "discharge", "constant")
    check_current_sign(np.zeros(100), np.full(100, 3.3), "discharge", "rest")
    found = current_sign_evidence(np.r_[0.0, np.full(9, 1.0)], np.r_[3.3, np.full(9, 3.4)])
    assert found.steps == 1 and not found.inverted


def test_records_of_one_test_are_joined_on_timestamps(tmp_path: Path) -> None:
    """A pulse file and a slow file of the discharges between (as the HPPC test logs)."""
    cell = sb.CellParameters.perez2015()
    t = np.arange(0.0, 3001.0, 1.0)
    current = np.where((t > 100) & (t <= 110), 2.3, 0.0) + np.where(
        (t > 1000) & (t <= 2000), 0.5, 0.0)
    truth = sb.simulate(cell, sb.Profile(t, current), soc0=0.6)
    counter = np.r_[0.0, np.cumsum(current[1:] * np.diff(t))] / 3600
    fast = (t <= 1000) | (t > 2000)   # the pulse file misses the discharge
    slow = (t > 1000) & (t <= 2000) & (np.mod(t, 60) == 0)
    slow[2000] = True

    def record(mask: np.ndarray, start: float, name: str) -> sb.Measurement:
        return sb.Measurement(t[mask] - t[mask][0], current[mask], truth.voltage[mask], name,
                              discharge_capacity=counter[mask], start_time=start + t[mask][0])

    pulses, between = record(fast, 1e9, "pulses"), record(slow, 1e9, "between")
    joined = join_records([pulses, between])
    kept = fast | slow
    np.testing.assert_array_equal(joined.time, t[kept] - t[kept][0])
    np.testing.assert_array_equal(joined.voltage, truth.voltage[kept])
    # the held current of the slow file's samples carries the discharge: charge conserved
    integral = np.sum(joined.current[1:] * np.diff(joined.time)) / 3600
    assert integral == pytest.approx(counter[-1], rel=1e-3)
    # half of the slow file missing: the counter shows charge the current does not carry
    with pytest.raises(sb.InputError, match="disagree with their charge counter"):
        join_records([pulses, record(slow & (t < 1500), 1e9, "half")])
    with pytest.raises(sb.InputError, match="does not overlap"):
        join_records([pulses, record(slow, 1e9 + 7200, "late")])
    with pytest.raises(sb.InputError, match="no wall-clock start time"):
        join_records([pulses, sb.Measurement(t, current, truth.voltage)])
    assert join_records([pulses]) is pulses


def test_sign_check_on_a_measured_1hz_drive_log(tmp_path: Path) -> None:
    """The paper's measured UDDSx2 (smooth 1 Hz current): read inverted, it is refused."""
    from conftest import shared_data_path

    source = shared_data_path("paper-currents", "UDDSx2.csv")
    frame = pd.read_csv(source)
    flipped = tmp_path / "flipped.csv"
    pd.DataFrame({"t_s": frame["t_s"], "I_A": -frame["I_A_positive_discharge"],
                  "V_V": frame["V_V"]}).to_csv(flipped, index=False)
    meas = sb.Measurement.from_csv(source, "t_s", "I_A_positive_discharge", "V_V")
    found = current_sign_evidence(meas.current, meas.voltage)
    assert found.steps > 100 and found.wrong < 0.05 * found.steps
    with pytest.raises(sb.InputError, match="current looks inverted"):
        sb.Measurement.from_file(flipped)


def test_an_unlabelled_temperature_in_degc_is_read_as_degc(tmp_path: Path) -> None:
    """A field named only ``Temperature`` holding 25: no cell works at 25 K."""
    record = _cycler_record()
    record["Temperature"] = record.pop("Battery_Temp_degC")
    with pytest.warns(TelemetryWarning, match="read as degC"):
        frame, _ = read_mat(_savemat(tmp_path / "c.mat", record), sign="charge")
    np.testing.assert_allclose(frame["Temperature [K]"], record["Temperature"] + 273.15)
    record["Temperature"] = record["Temperature"] + 273.15  # in K: kept, no notice
    with warnings.catch_warnings():
        warnings.simplefilter("error", TelemetryWarning)
        frame, _ = read_mat(_savemat(tmp_path / "k.mat", record), sign="charge")
    np.testing.assert_allclose(frame["Temperature [K]"], record["Temperature"])


def test_a_mat_file_in_millivolts_takes_the_unit_its_message_names(tmp_path: Path) -> None:
    """The check says ``--voltage-unit mV``; a .mat file accepts it (SI otherwise)."""
    from typer.testing import CliRunner

    from socbounds.cli import app

    record = _cycler_record()
    clean = sb.Measurement.from_file(_savemat(tmp_path / "v.mat", record), sign="charge")
    record["Voltage"] = 1e3 * record["Voltage"]
    record["Current"] = 1e3 * record["Current"]
    path = _savemat(tmp_path / "mv.mat", record)
    cell = sb.CellParameters.perez2015()
    with pytest.raises(sb.InputError, match="--voltage-unit mV"):
        sb.Measurement.from_file(path, sign="charge", cell=cell)
    meas = sb.Measurement.from_file(path, sign="charge", cell=cell,
                                    units={"voltage": "mV", "current": "mA"})
    np.testing.assert_allclose(meas.voltage, clean.voltage, rtol=1e-12)
    np.testing.assert_allclose(meas.current, clean.current, rtol=1e-12)
    result = CliRunner().invoke(app, ["estimate", str(path), "--sign", "charge",
                                      "--voltage-unit", "mV", "--current-unit", "mA",
                                      "--out", str(tmp_path / "o.csv")])
    assert result.exit_code == 0, result.output
    for units, fragment in (({"voltage": "parsec"}, "parsec"), ({"charge": "mAh"}, "unknown")):
        with pytest.raises(sb.InputError, match=fragment):
            sb.Measurement.from_file(path, sign="charge", units=units)


def test_a_mat_unit_option_that_cannot_be_right_is_refused(tmp_path: Path) -> None:
    """Volts stated as mV in a .mat file get the same check as a table."""
    path = _savemat(tmp_path / "v.mat", _cycler_record())
    with pytest.raises(sb.InputError, match="volts read as millivolts"):
        sb.Measurement.from_file(path, sign="charge", units={"voltage": "mV"})
