"""The catalogue of messy telemetry: each file has its documented rule (docs/telemetry.md).

Every case is a small file written into ``tmp_path`` from one clean simulated record,
read through the public reader (``Measurement.from_file``) and the command line
(``socbounds estimate``). A case's rule is one of:

* ``same``: the same record (and the same estimate) as the clean file;
* ``note``: the same, with a stated conversion (a ``TelemetryWarning``; ``note:`` on
  the command line);
* ``error``: a one-line :class:`~socbounds.errors.SocboundsError` that names the fix;
* ``warned``: a finite result (not the clean file's) with a warning naming the doubt.

None may end in a traceback, a NaN or a silently different SOC. A hypothesis test
adds generated CSV variants (separators, decimal commas, units and their label
forms, column order, sign conventions, extra columns, comment lines).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.io import savemat

import socbounds as sb
from socbounds.signals.notices import TelemetryWarning

CELL = sb.CellParameters.perez2015()
EPOCH = 1_714_557_600.0  # 2024-05-01 10:00:00 UTC


def _clean() -> dict[str, np.ndarray]:
    truth = sb.simulate(CELL, sb.Profile.pulse(duration=360.0), 0.6)
    return {"t": truth.time, "i": truth.current, "v": truth.voltage}


R = _clean()
N = R["t"].size
#: an hour of pulses, for the cases that need the voltage's answers to many steps
LONG = sb.simulate(CELL, sb.Profile.pulse(duration=3600.0), 0.6).measure(noise_std=2e-3,
                                                                         seed=5)


def _long(path: Path, scale: float, unit: str = "A") -> Path:
    return _csv(pd.DataFrame({"Time [s]": LONG.time, f"Current [{unit}]": scale * LONG.current,
                              "Voltage [V]": LONG.voltage}), path)


def _csv(frame: pd.DataFrame, path: Path, **kw: object) -> Path:
    frame.to_csv(path, index=False, **kw)  # type: ignore[arg-type]
    return path


def _bytes(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _text(path: Path, text: str, encoding: str = "utf-8") -> Path:
    path.write_bytes(text.encode(encoding))
    return path


def _table(t: object = None, i: object = None, v: object = None,
           names: tuple[str, str, str] = ("Time [s]", "Current [A]", "Voltage [V]"),
           **extra: object) -> pd.DataFrame:
    data = {names[0]: R["t"] if t is None else t, names[1]: R["i"] if i is None else i,
            names[2]: R["v"] if v is None else v}
    data.update(extra)  # type: ignore[arg-type]
    return pd.DataFrame(data)


def _grouping(values: np.ndarray, decimal: str, group: str, fmt: str = ",.3f") -> list[str]:
    """Numbers written with their thousands grouped (``1.000,000``, ``1,000.000``, ``1 000``)."""
    return [format(x, fmt).replace(",", "\0").replace(".", decimal).replace("\0", group)
            for x in values]


def _grouped_table(path: Path, decimal: str, group: str, sep: str,
                   quote: bool = False) -> Path:
    """The clean record, time in ms with its thousands grouped; the other numbers in full."""
    columns = [_grouping(1e3 * R["t"], decimal, group),
               *([repr(float(x)).replace(".", decimal) for x in R[k]] for k in "iv")]
    q = '"' if quote else ""
    lines = [sep.join(f"{q}{c}{q}" for c in ("Time [ms]", "Current [A]", "Voltage [V]"))]
    lines += [sep.join(f"{q}{c}{q}" for c in row) for row in zip(*columns, strict=True)]
    return _text(path, "\n".join(lines) + "\n")


def _hms(seconds: np.ndarray) -> list[str]:
    s = seconds.astype(int)
    return [f"{k // 3600}:{k // 60 % 60:02d}:{k % 60:02d}" for k in s]


def _dotnet(seconds: np.ndarray) -> list[str]:
    """Maccor's (.NET's) ``d.hh:mm:ss.fff``, the day left out below one."""
    return [(f"{int(x // 86400)}." if x >= 86400 else "")
            + f"{int(x // 3600 % 24):02d}:{int(x // 60 % 60):02d}:{x % 60:06.3f}" for x in seconds]


def _states() -> np.ndarray:
    return np.where(R["i"] > 0, "D", np.where(R["i"] < 0, "C", "R"))


def _maccor(path: Path, signed: bool = False, bad_state: bool = False,
            flip: bool = False) -> Path:
    states = _states()
    amps = R["i"].copy() if signed else np.abs(R["i"])
    if signed and not flip:
        amps = -amps
    if bad_state:
        states = states.copy()
        states[np.flatnonzero(R["i"] > 0)[0]] = "O"
    frame = pd.DataFrame({"Rec#": np.arange(1, N + 1), "Cyc#": 0, "Step": 1,
                          "Test Time (sec)": R["t"], "Step Time (sec)": R["t"] % 60,
                          "Amp-hr": 0.0, "Watt-hr": 0.0, "Amps": amps, "Volts": R["v"],
                          "State": states, "ES": 0,
                          "DPt Time": pd.to_datetime(EPOCH + R["t"], unit="s").astype(str)})
    return _csv(frame, path)


def _mpt(path: Path, both: bool = False, count: int = 6, three: bool = False) -> Path:
    frame = pd.DataFrame({"mode": 1, "ox/red": (R["i"] < 0).astype(int), "time/s": R["t"],
                          "control/V/mA": -1e3 * R["i"], "Ewe/V": R["v"],
                          "<I>/mA": -1e3 * R["i"], "(Q-Qo)/mA.h": 0.0})
    if both:
        frame.insert(5, "Ecell/V", R["v"])
        frame["Ewe/V"] = R["v"] - 3.2  # a reference-electrode potential, not the cell's
    if three:  # a three-electrode cell: the working and counter electrodes against a
        # reference, and the cell's voltage between them (Ewe/V was taken: SOC 0.98)
        frame["Ewe/V"] = R["v"] + 0.1
        frame.insert(5, "Ece/V", np.full(N, 0.1))
        frame.insert(6, "Ewe-Ece/V", R["v"])
    body = frame.to_csv(sep="\t", index=False).replace(".", ",")
    header = ["EC-Lab ASCII FILE", f"Nb header lines : {count}", "", "Chronopotentiometry",
              "Run on channel : 1"]
    return _text(path, "\n".join(header) + "\n" + body, "latin-1")


def _xlsx(path: Path, sheets: int = 1, other_layout: bool = False) -> Path:
    """An Arbin-style workbook: an info sheet, then the data sheet (or the channel split
    over ``sheets`` of one layout, as Arbin splits a long one; ``other_layout``: the
    second in other columns)."""
    pytest.importorskip("openpyxl")
    data = pd.DataFrame({"Data_Point": np.arange(N), "Test_Time(s)": R["t"], "Step_Index": 1,
                         "Current(A)": -R["i"], "Voltage(V)": R["v"]})
    with pd.ExcelWriter(path) as writer:
        pd.DataFrame({"Channel": [1], "Schedule": ["pulse"]}).to_excel(
            writer, sheet_name="Global_Info", index=False)
        for k, part in enumerate(np.array_split(np.arange(N), sheets)):
            sheet = data.iloc[part]
            if other_layout and k:
                sheet = sheet.assign(Aux_Temperature=25.0)
            sheet.to_excel(writer, sheet_name=f"Channel_1-00{6 + k}", index=False)
    return path


def _mat(path: Path, **fields: object) -> Path:
    savemat(path, {"meas": {"Time": R["t"], "Current": -R["i"], "Voltage": R["v"], **fields}})
    return path


def _stamps(fmt: str) -> np.ndarray:
    return np.array(pd.to_datetime(EPOCH + R["t"], unit="s").strftime(fmt), dtype=object)


def _gappy_temperature() -> np.ndarray:
    temperature = np.full(N, 25.0)
    temperature[N // 2:N // 2 + 10] = np.nan  # a thermocouple's drop-out
    return temperature


@dataclass(frozen=True)
class Case:
    """One messy file, its rule and, for errors and notes, what the message must name."""

    name: str
    write: Callable[[Path], Path]
    rule: str
    match: str = ""
    options: dict[str, object] = field(default_factory=dict)
    suffix: str = ".csv"


def _steps_only(p: Path) -> Path:
    return _csv(_table(t=R["t"] % 60, names=("Step Time [s]", "Current [A]", "Voltage [V]")), p)


CASES: list[Case] = [
    # -- separators, encodings, layout --------------------------------------------
    Case("clean", lambda p: _csv(_table(), p), "same"),
    Case("semicolon-decimal-comma", lambda p: _csv(_table(), p, sep=";", decimal=","), "same"),
    Case("tab", lambda p: _csv(_table(), p, sep="\t"), "same"),
    Case("tab-decimal-comma", lambda p: _csv(_table(), p, sep="\t", decimal=","), "same"),
    Case("parquet", lambda p: _table().to_parquet(p) or p, "same", suffix=".parquet"),
    Case("simulate-output-parquet",
         lambda p: sb.simulate(CELL, sb.Profile.pulse(duration=360.0), 0.6).to_frame()
         .to_parquet(p) or p, "same", suffix=".parquet"),
    Case("parquet-time-index", lambda p: _table().set_index("Time [s]").to_parquet(p) or p,
         "same", suffix=".parquet"),
    Case("parquet-time-index-picked", lambda p: _table(names=(
        "clock [s]", "Current [A]", "Voltage [V]")).set_index("clock [s]").to_parquet(p) or p,
         "same", options={"time_column": "clock [s]"}, suffix=".parquet"),
    Case("parquet-datetime-index", lambda p: _table().set_index(pd.DatetimeIndex(
        pd.to_datetime(EPOCH + R["t"], unit="s"))).drop(columns="Time [s]").to_parquet(p) or p,
         "note", "date-time", suffix=".parquet"),
    # a BMS's and Gamry's short names (were: no voltage column found)
    Case("bms-short-names", lambda p: _csv(pd.DataFrame({
        "timestamp_s": R["t"], "VBAT_mV": 1e3 * R["v"], "IBAT_mA": 1e3 * R["i"],
        "TBAT_C": 25.0}), p), "same"),
    Case("gamry-short-names", lambda p: _csv(pd.DataFrame({
        "Pt": np.arange(N), "T": R["t"], "Vf": R["v"], "Im": R["i"], "Vu": 0.0}), p,
        sep="\t"), "same"),
    # a channel split over two sheets: only the first was read (half the record, exit 0)
    Case("arbin-xlsx-split-sheets", lambda p: _xlsx(p, sheets=2), "note",
         "2 sheets hold data in the same columns", suffix=".xlsx"),
    Case("arbin-xlsx-sheets-of-two-layouts", lambda p: _xlsx(p, sheets=2, other_layout=True),
         "error", "several sheets hold data in different columns", suffix=".xlsx"),
    # Chinese names in GBK, read as Latin-1: "no time column", and naming it could not work
    Case("gbk-names", lambda p: _bytes(p, _table(names=("总时间(s)", "电流(A)", "电压(V)"))
                                       .to_csv(index=False).encode("gbk")), "error",
         "names look garbled.*save it as UTF-8"),
    # date-times re-saved to the minute: were blamed on float32 Unix times
    Case("date-times-to-the-minute", lambda p: _csv(_table(t=pd.to_datetime(
        EPOCH + R["t"], unit="s").strftime("%m/%d/%Y %H:%M"), names=(
        "Date_Time", "Current [A]", "Voltage [V]")), p), "error",
         "whole steps of 1 min and repeat: date-times without their seconds"),
    # joined logs: the step time beside the restarting test time was offered as the total
    Case("joined-logs-step-time-not-offered", lambda p: _csv(pd.DataFrame({
        "Test_Time(s)": np.r_[R["t"], R["t"]], "Step_Time(s)": np.r_[R["t"], R["t"]] % 60,
        "Current [A]": np.r_[R["i"], R["i"]], "Voltage [V]": np.r_[R["v"], R["v"]]}), p),
         "error", "it starts again: a per-step time, or logs joined"),
    # dictionary-encoded date-time text: "not a number at sample 0"
    Case("parquet-categorical-timestamps", lambda p: _table(t=pd.Categorical(pd.to_datetime(
        EPOCH + R["t"], unit="s").astype(str)), names=("Timestamp", "Current [A]",
                                                       "Voltage [V]")).to_parquet(p) or p,
         "note", "date-time", suffix=".parquet"),
    # hours under a seconds label: a 3.6 kHz log, read as stated (SOC 0.30, exit 0)
    Case("hours-under-seconds", lambda p: _csv(_table(t=R["t"] / 3600.0), p), "error",
         "says s and its median sample interval is 0.000278 s"),
    # a wall clock named by an abbreviation or in German (was: no time column found)
    Case("parquet-ts-tz-aware", lambda p: _table(t=pd.to_datetime(EPOCH + R["t"], unit="s",
                                                                   utc=True), names=(
        "ts", "Current [A]", "Voltage [V]")).to_parquet(p) or p, "note", "date-time",
         suffix=".parquet"),
    Case("german-datum-uhrzeit", lambda p: _csv(_table(t=pd.to_datetime(
        EPOCH + R["t"], unit="s").strftime("%d.%m.%Y %H:%M:%S"), names=(
        "Datum/Uhrzeit", "Strom [A]", "Spannung [V]")), p, sep=";", decimal=","), "note",
         "date-time"),
    Case("simulate-output-csv",
         lambda p: _csv(sb.simulate(CELL, sb.Profile.pulse(duration=360.0), 0.6).to_frame(),
                        p), "same"),
    Case("comment-lines", lambda p: _text(p, "# logged by rig 3\n# cell A1\n"
                                          + _table().to_csv(index=False)), "same"),
    Case("metadata-preamble", lambda p: _text(p, "Test name: pulse\nOperator: someone\n\n"
                                              + _table().to_csv(index=False)), "same"),
    # a preamble of key,value[,unit] lines as wide as the table, or wider (a cycler's
    # test information); a trailing tab on the data rows of a comma file
    Case("preamble-as-wide-as-the-table",
         lambda p: _text(p, "Nominal capacity,2.3,Ah\nChannel,7,\nCell ID,ABC,123\n"
                         + _table().to_csv(index=False)), "same"),
    # key, values lines whose values outnumber the key (a serial number, a channel pair)
    Case("preamble-of-numbers-after-keys",
         lambda p: _text(p, "Serial,12,34\nChannel,1,2\nStart,2026-01-01,10:00:00\n"
                         + _table().to_csv(index=False)), "same"),
    Case("preamble-wider-than-the-table",
         lambda p: _text(p, "Test name,cycle_test,v2,x,y\n\n" + _table().to_csv(index=False)),
         "same"),
    Case("preamble-over-a-units-row",
         lambda p: _text(p, "Cell ID,ABC,123\nTime,Current,Voltage\ns,A,V\n"
                         + _table().to_csv(index=False, header=False)), "note",
         "row under the header holds units"),
    # a units row naming a clock and the other columns' units (a Digatron export: `-`
    # where a column has none); a `Step` column first
    Case("units-row-with-a-clock-and-charge-and-temperature",
         lambda p: _text(p, "Step,Time,Current,Voltage,Charge,Temperature\n"
                         "-,h:mm:ss.fff,A,V,Ah,degC\n" + _table(
                             t=[h + ".000" for h in _hms(R["t"])], Charge=0.0,
                             Temperature=25.0).assign(Step=1)[
                             ["Step", "Time [s]", "Current [A]", "Voltage [V]", "Charge",
                              "Temperature"]].to_csv(index=False, header=False)), "note",
         "row under the header holds units"),
    Case("kilovolts-unlabelled", lambda p: _csv(_table(v=R["v"] / 1e3, names=(
        "Time [s]", "Current [A]", "Voltage")), p), "error", "kilovolts read as volts"),
    Case("milliamps-and-millivolts-spelled-out",
         lambda p: _csv(_table(i=1e3 * R["i"], v=1e3 * R["v"], names=(
             "Time [s]", "Current (milliamps)", "Voltage (millivolts)")), p), "same"),
    # text columns filled on the first row only (an event, a step name): the header is
    # not taken for a preamble, nor that row for the header
    Case("text-columns-on-the-first-row",
         lambda p: _csv(_table(Mode=["CC"] * N, **{"Step Name": ["Discharge"] * N,
                                                  "Event": ["Start"] + [""] * (N - 1)}), p),
         "same"),
    # a preamble line as wide as the table over a header some of whose names look like
    # values (a temperature ``T1``, cells ``1`` and ``2``)
    Case("preamble-over-names-that-look-like-values",
         lambda p: _text(p, "Start Time,2024-05-01 10:00:00,Channel,3,x\n"
                         + _table(T1=25.0, **{"1": 3.6}).to_csv(index=False)), "same"),
    Case("text-columns-on-the-first-row-under-a-preamble",
         lambda p: _text(p, "Nominal capacity,2.3,Ah,,\n" + _table(
             Mode=["CC"] * N, Event=["Start"] + [""] * (N - 1)).to_csv(index=False)), "same"),
    Case("trailing-tab-on-comma-rows",
         lambda p: _text(p, "\n".join([_table().to_csv(index=False).splitlines()[0]]
                                      + [line + "\t" for line in
                                         _table().to_csv(index=False).splitlines()[1:]])
                         + "\n"), "same"),
    Case("crlf-bom", lambda p: _text(p, "\ufeff" + _table().to_csv(index=False)
                                     .replace("\n", "\r\n")), "same"),
    Case("trailing-separator", lambda p: _text(p, "\n".join(
        line + "," for line in _table().to_csv(index=False).splitlines())), "same"),
    Case("trailing-separator-data-only", lambda p: _text(p, "\n".join(
        line + ("," if k else "") for k, line in enumerate(
            _table().to_csv(index=False).splitlines()))), "same"),
    Case("trailing-separator-some-rows", lambda p: _text(p, "\n".join(
        line + ("," if k % 3 == 2 else "") for k, line in enumerate(
            _table().to_csv(index=False).splitlines()))), "same"),
    Case("value-past-last-column", lambda p: _text(p, "\n".join(
        line + (",7" if k == 40 else "") for k, line in enumerate(
            _table().to_csv(index=False).splitlines()))), "error",
         r"line 41 has a value past the last column \('7'"),
    Case("padded-headers", lambda p: _csv(_table(names=(" Time [s] ", " Current [A]",
                                                         "Voltage [V] ")), p), "same"),
    # names equal once their padding is stripped: an unused pair is read, a signal's refused
    Case("padded-names-collide-unused", lambda p: _csv(_table(**{"Temp": 25.0, "Temp ": 26.0}),
                                                       p), "same"),
    Case("padded-names-collide-unused-parquet", lambda p: _table(**{
        "Temp": 25.0, "Temp ": 26.0}).to_parquet(p) or p, "same", suffix=".parquet"),
    Case("padded-current-repeated", lambda p: _csv(_table(**{"Current [A] ": R["i"]}), p),
         "error", "'Current \\[A\\]', 'Current \\[A\\].1' look like one header repeated"),
    Case("tab-padded-time-repeated", lambda p: _csv(_table(**{"Time [s]\t": R["t"]}), p),
         "error", "look like one header repeated.*--time-column"),
    Case("padded-current-repeated-parquet", lambda p: _table(**{
        "Current [A] ": R["i"]}).to_parquet(p) or p, "error", "look like one header repeated",
         suffix=".parquet"),
    Case("padded-current-repeated-picked", lambda p: _csv(_table(**{"Current [A] ": R["i"]}),
                                                          p), "same",
         options={"current_column": "Current [A]"}),
    Case("latin1-micro-amps", lambda p: _text(p, _table(
        i=1e6 * R["i"], names=("Time [s]", "Current [µA]", "Voltage [V]"))
        .to_csv(index=False), "latin-1"), "same"),
    Case("utf16-excel-unicode-text", lambda p: _text(p, "\ufeff" + _table().to_csv(
        index=False, sep="\t").replace("\n", "\r\n"), "utf-16-le"), "same", suffix=".txt"),
    Case("utf32-bom", lambda p: _text(p, _table().to_csv(index=False), "utf-32"), "same"),
    Case("utf16-without-bom", lambda p: _text(p, _table().to_csv(index=False), "utf-16-le"),
         "error", "UTF-16"),
    Case("thousands-dot-decimal-comma", lambda p: _grouped_table(p, ",", ".", ";"), "same"),
    Case("thousands-comma-quoted", lambda p: _grouped_table(p, ".", ",", ",", quote=True),
         "same"),
    Case("thousands-comma-semicolon", lambda p: _grouped_table(p, ".", ",", ";"), "same"),
    Case("thousands-thin-space", lambda p: _grouped_table(p, ",", "\u202f", ";"), "same"),
    Case("thousands-space-quoted", lambda p: _grouped_table(p, ".", " ", ",", quote=True),
         "same"),
    Case("quoted-decimal-comma", lambda p: _text(p, _table().map(
        lambda x: repr(float(x)).replace(".", ",")).to_csv(index=False, quoting=1)), "same"),
    Case("thousands-ambiguous", lambda p: _text(p, "Time [ms],Current [A],Voltage [V]\n"
                                                + "".join(f'"{k},000",2,3\n' for k in range(1, 9))),
         "error", "Time \\[ms\\].*sample 0.*'1,000'.*decimal mark or a thousands"),
    Case("units-row-thousands-ambiguous", lambda p: _text(
        p, "Time,Current,Voltage\nms,A,V\n" + "".join(f'"{k},000",2,3\n' for k in range(1, 9))),
         "error", "'Time', sample 0 \\('1,000'\\).*decimal mark or a thousands"),
    Case("decimal-mark-per-column", lambda p: _table(t=[repr(float(x)).replace(".", ",")
                                                        for x in R["t"]]).to_csv(p, sep=";",
                                                                                index=False) or p,
         "same"),
    Case("decimal-marks-mixed", lambda p: _text(p, _table().to_csv(index=False, sep=";")
                                                .replace("3.", "3,")), "error", "mix"),
    # -- cyclers --------------------------------------------------------------------
    Case("maccor-rec#-state", _maccor, "note", "state column"),
    Case("maccor-test-sec-beside-a-coarse-clock", lambda p: _text(p, "Today's Date\t05/01/2024\n"
         "Filename:\tC:\\Data\\cell1.001\n\n" + pd.DataFrame({
             "Rec#": np.arange(1, N + 1), "Test (Sec)": R["t"], "Step (Sec)": R["t"] % 60,
             "Amps": np.abs(R["i"]), "Volts": R["v"], "State": _states(),
             "DPt Time": pd.to_datetime(EPOCH + 2 * (R["t"] // 2), unit="s").strftime(
                 "%m/%d/%Y %I:%M:%S %p")}).to_csv(sep="\t", index=False)), "note",
         "state column", suffix=".txt"),
    Case("maccor-signed", lambda p: _maccor(p, signed=True), "note", "state column"),
    # signed the other way (positive on discharge) beside its state column: the state says
    Case("maccor-signed-positive-on-discharge",
         lambda p: _maccor(p, signed=True, flip=True), "note", "state column"),
    Case("maccor-unknown-state", lambda p: _maccor(p, bad_state=True), "error",
         "neither charge"),
    Case("arbin", lambda p: _csv(pd.DataFrame({
        "Data_Point": np.arange(N), "Date_Time": pd.to_datetime(EPOCH + R["t"], unit="s")
        .astype(str), "Test_Time(s)": R["t"], "Step_Time(s)": R["t"] % 60, "Step_Index": 1,
        "Cycle_Index": 1, "Current(A)": -R["i"], "Voltage(V)": R["v"],
        "Charge_Capacity(Ah)": 0.0, "dV/dt(V/s)": 0.0}), p), "note", "Arbin"),
    Case("neware-hms", lambda p: _csv(pd.DataFrame({
        "Record ID": np.arange(1, N + 1), "Realtime": pd.to_datetime(EPOCH + R["t"], unit="s")
        .astype(str), "Step Type": np.where(R["i"] > 0, "CC DChg", "CC Chg"),
        "Time": _hms(R["t"] % 60), "Total Time": _hms(R["t"]),
        "Current(mA)": -1e3 * R["i"], "Voltage(V)": R["v"]}), p), "note", "Neware"),
    Case("neware-unit-clock", lambda p: _csv(pd.DataFrame({
        "Time(h:min:s.ms)": [h + ".000" for h in _hms(R["t"])],
        "Current(mA)": 1e3 * R["i"], "Voltage(V)": R["v"]}), p), "same"),
    Case("biologic-mpt", _mpt, "note", "BioLogic", suffix=".mpt"),
    Case("biologic-mpt-ecell", lambda p: _mpt(p, both=True), "note", "BioLogic",
         suffix=".mpt"),
    Case("biologic-mpt-three-electrode", lambda p: _mpt(p, three=True), "note", "BioLogic",
         suffix=".mpt"),
    Case("biologic-mpt-header-count-high", lambda p: _mpt(p, count=7), "note",
         "'Nb header lines' says 7, but the column names are on line 6", suffix=".mpt"),
    Case("biologic-mpt-header-count-low", lambda p: _mpt(p, count=5), "note",
         "'Nb header lines' says 5", suffix=".mpt"),
    Case("biologic-mpr-binary", lambda p: _bytes(p, b"BIO-LOGIC MODULAR FILE\x1a" * 8),
         "error", "galvani|mpr", suffix=".mpr"),
    Case("pipe-separated", lambda p: _csv(_table(), p, sep="|"), "same"),
    Case("pipe-decimal-comma", lambda p: _csv(_table(), p, sep="|", decimal=","), "same"),
    Case("nul-padding", lambda p: _text(p, _table().to_csv(index=False) + "\x00" * 4096),
         "error", "(not|neither) a number.* at sample .*4096 characters"),
    Case("full-width-digits", lambda p: _text(p, _table().to_csv(index=False).replace(
        "\n3.", "\n\uff13.", 1)), "error", "not a number at sample"),
    Case("arabic-indic-digits", lambda p: _text(p, _table().to_csv(index=False).replace(
        "\n1.0,", "\n\u0661.0,", 1)), "error", "not a number at sample"),
    Case("excel-garbage", lambda p: _bytes(p, b"PK\x03\x04 not really"), "error",
         "Excel|openpyxl", suffix=".xlsx"),
    Case("excel-arbin", _xlsx, "note", "Arbin", suffix=".xlsx"),
    Case("xls-old-excel", lambda p: _bytes(p, b"\xd0\xcf\x11\xe0 old"), "error",
         "export the data sheet", suffix=".xls"),
    Case("epoch-us-unlabelled", lambda p: _csv(_table(t=1e6 * (EPOCH + R["t"]), names=(
        "timestamp", "Current [A]", "Voltage [V]")), p), "note", "unix us"),
    Case("arbin-spaced-names", lambda p: _csv(pd.DataFrame({
        "Test Time (s)": R["t"], "Step Index": 1, "Current (A)": -R["i"],
        "Voltage (V)": R["v"]}), p), "note", "Arbin"),
    Case("potential-column", lambda p: _csv(_table(names=(
        "Elapsed Time (s)", "Current (A)", "Cell Potential (V)")), p), "same"),
    Case("bdf-labels", lambda p: _csv(pd.DataFrame({
        "Test Time / s": R["t"], "Current / A": -R["i"], "Voltage / V": R["v"],
        "Unix Time / s": EPOCH + R["t"], "Cycle Count / 1": 1}), p), "note",
        "Battery Data Format"),
    Case("bdf-machine", lambda p: _csv(pd.DataFrame({
        "test_time_second": R["t"], "current_ampere": -R["i"], "voltage_volt": R["v"],
        "unix_time_second": EPOCH + R["t"]}), p), "note", "Battery Data Format"),
    Case("bdf-sign-stated", lambda p: _csv(pd.DataFrame({
        "Test Time / s": R["t"], "Current / A": -R["i"], "Voltage / V": R["v"]}), p),
        "same", options={"sign": "charge"}),
    Case("bdf-sign-contradicted", lambda p: _csv(pd.DataFrame({
        "Test Time / s": R["t"], "Current / A": -R["i"], "Voltage / V": R["v"]}), p),
        "error", "--sign charge", options={"sign": "discharge"}),
    Case("panasonic-mat", _mat, "same", options={"sign": "charge"}, suffix=".mat"),
    # its time in hours or as MATLAB's datenums was read as seconds (SOC 0.30, exit 0)
    Case("mat-time-hours", lambda p: _mat(p, Time=R["t"] / 3600.0), "error",
         "--time-unit h", options={"sign": "charge"}, suffix=".mat"),
    Case("mat-time-datenum", lambda p: _mat(p, Time=739373.0 + R["t"] / 86400.0), "error",
         "MATLAB's datenums.*--time-unit d", options={"sign": "charge"}, suffix=".mat"),
    # an optional field that could not be read refused the whole file
    Case("mat-datestr-timestamps", lambda p: _mat(p, TimeStamp=_stamps("%d-%b-%Y %H:%M:%S")),
         "same", options={"sign": "charge"}, suffix=".mat"),
    Case("mat-fractional-timestamps", lambda p: _mat(
        p, TimeStamp=_stamps("%Y-%m-%d %H:%M:%S.%f")), "same", options={"sign": "charge"},
         suffix=".mat"),
    Case("mat-unknown-timestamps", lambda p: _mat(p, TimeStamp=np.array(
        ["day one"] * N, dtype=object)), "note", "no format known",
         options={"sign": "charge"}, suffix=".mat"),
    Case("mat-temperature-gaps", lambda p: _mat(p, Battery_Temp_degC=_gappy_temperature()),
         "note", "10 temperature samples are missing", options={"sign": "charge"},
         suffix=".mat"),
    Case("pybamm-headerless-3", lambda p: _csv(_table(), p, header=False), "note", "header"),
    Case("pybamm-headerless-2", lambda p: _csv(_table()[["Time [s]", "Current [A]"]], p,
                                               header=False), "error", "voltage"),
    Case("headerless-4", lambda p: _csv(_table(x=0.0), p, header=False), "error",
         "header row"),
    # time, voltage, a held current: both last columns read as volts (it was read as
    # current, voltage: a silently wrong SOC, no flag); which is which cannot be told,
    # held or noisy, either way round (a voltage in 10 mV steps is held too)
    Case("headerless-t-v-held-i", lambda p: _csv(_table(
        i=R["v"], v=np.full_like(R["v"], 2.5)), p, header=False), "error",
         "which is the current"),
    Case("headerless-held-i-coarse-v", lambda p: _csv(_table(
        i=np.full_like(R["i"], 2.3), v=np.round(R["v"], 2)), p, header=False), "error",
         "which is the current"),
    Case("headerless-t-coarse-v-noisy-i", lambda p: _csv(_table(
        i=np.round(R["v"], 2),
        v=2.3 + 1e-3 * np.random.default_rng(0).standard_normal(N)), p, header=False),
         "error", "which is the current"),
    # -- sign ------------------------------------------------------------------------
    Case("positive-on-charge-unstated", lambda p: _csv(_table(i=-R["i"]), p), "error",
         "--sign charge"),
    Case("positive-on-charge-stated", lambda p: _csv(_table(i=-R["i"]), p), "same",
         options={"sign": "charge"}),
    # -- time axis -------------------------------------------------------------------
    Case("unix-first", lambda p: _csv(pd.DataFrame({
        "Unix Time / s": EPOCH + R["t"], "Test Time / s": R["t"], "Current [A]": R["i"],
        "Voltage [V]": R["v"]}), p), "same"),
    Case("unix-only", lambda p: _csv(_table(t=EPOCH + R["t"], names=(
        "Unix Time / s", "Current [A]", "Voltage [V]")), p), "note", "absolute"),
    Case("epoch-s-under-time-s", lambda p: _csv(_table(t=EPOCH + R["t"]), p), "note",
         "absolute"),
    Case("epoch-ms-labelled", lambda p: _csv(_table(t=1e3 * (EPOCH + R["t"]), names=(
        "Time [ms]", "Current [A]", "Voltage [V]")), p), "note", "unix ms"),
    Case("epoch-ms-under-s", lambda p: _csv(_table(t=1e3 * (EPOCH + R["t"])), p), "error",
         "--time-unit ms"),
    Case("epoch-ms-under-s-fixed", lambda p: _csv(_table(t=1e3 * (EPOCH + R["t"])), p),
         "note", "unix ms", options={"units": {"time": "ms"}}),
    Case("epoch-ms-unlabelled", lambda p: _csv(_table(t=1e3 * (EPOCH + R["t"]), names=(
        "timestamp", "Current [A]", "Voltage [V]")), p), "note", "unix ms"),
    Case("iso-timestamps", lambda p: _csv(_table(
        t=pd.to_datetime(EPOCH + R["t"], unit="s").strftime("%Y-%m-%dT%H:%M:%S"),
        names=("Timestamp", "Current [A]", "Voltage [V]")), p), "note", "date-time"),
    Case("iso-with-zone", lambda p: _csv(_table(
        t=[s + "+02:00" for s in pd.to_datetime(EPOCH + R["t"], unit="s")
           .strftime("%Y-%m-%d %H:%M:%S.%f")],
        names=("Date Time", "Current [A]", "Voltage [V]")), p), "note", "date-time"),
    Case("step-time-first", lambda p: _csv(pd.DataFrame({
        "Step Time [s]": R["t"] % 60, "Test Time [s]": R["t"], "Current [A]": R["i"],
        "Voltage [V]": R["v"]}), p), "same"),
    Case("step-time-only", _steps_only, "error", "per-step"),
    Case("time-restarting-per-step", lambda p: _csv(_table(
        t=R["t"] % 60, Step=R["t"] // 60), p), "error", "starts again.*--time-column"),
    Case("local-clock-set-back-an-hour", lambda p: _csv(_table(
        t=(pd.Timestamp("2024-10-27 00:57:00", tz="UTC") + pd.to_timedelta(R["t"], unit="s"))
        .tz_convert("Europe/Berlin").strftime("%Y-%m-%d %H:%M:%S"),
        names=("Timestamp", "Current [A]", "Voltage [V]")), p), "error",
         "sample 180 .*daylight saving"),
    Case("time-h-suffix", lambda p: _csv(_table(t=R["t"] / 3600, names=(
        "time_h", "current_A", "voltage_V")), p), "same"),
    Case("time-min", lambda p: _csv(_table(t=R["t"] / 60, names=(
        "Time (min)", "Current (A)", "Voltage (V)")), p), "same"),
    # (``min`` after a hyphen or a colon is the unit, not "minimum": no setting)
    Case("time-hyphen-min", lambda p: _csv(_table(t=R["t"] / 60, names=(
        "Time-min", "Current [A]", "Voltage [V]")), p), "same"),
    Case("time-colon-min", lambda p: _csv(_table(t=R["t"] / 60, names=(
        "Time:min", "Current [A]", "Voltage [V]")), p), "same"),
    Case("time-hyphen-min-picked", lambda p: _csv(_table(t=R["t"] / 60, names=(
        "Time-min", "Current [A]", "Voltage [V]")), p), "same",
         options={"time_column": "Time-min"}),
    Case("time-sec", lambda p: _csv(_table(names=("Test Time (sec)", "Amps", "Volts")), p),
         "same"),
    Case("time-hr", lambda p: _csv(_table(t=R["t"] / 3600, names=(
        "Test Time (Hr)", "Current (A)", "Voltage (V)")), p), "same"),
    Case("time-ms-elapsed-under-s", lambda p: _csv(_table(t=1e3 * R["t"]), p), "error",
         "time span"),
    Case("time-hours-unlabelled", lambda p: _csv(_table(t=R["t"] / 3600, names=(
        "time", "current", "voltage")), p), "error", "--time-unit h"),
    Case("time-hours-unlabelled-stated", lambda p: _csv(_table(t=R["t"] / 3600, names=(
        "time", "current", "voltage")), p), "same", options={"units": {"time": "h"}}),
    Case("mat-with-column-option", _mat, "error", "apply to tables",
         options={"sign": "charge", "time_column": "Time"}, suffix=".mat"),
    Case("excel-serial-dates", lambda p: _csv(_table(t=45413.5 + R["t"] / 86400, names=(
        "Date", "Current [A]", "Voltage [V]")), p), "error", "Excel.*--time-unit d"),
    # 2-minute samples step by 1.4e-3 d, more than a millisecond: read as seconds they
    # gave a wrong SOC without a word
    Case("excel-serial-dates-2-min", lambda p: _csv(_table(
        t=45413.5 + np.arange(N) * 120.0 / 86400, names=("Date", "Current [A]", "Voltage [V]")),
        p), "error", "Excel.*--time-unit d"),
    Case("excel-serial-dates-stated", lambda p: _csv(_table(t=45413.5 + R["t"] / 86400, names=(
        "Date", "Current [A]", "Voltage [V]")), p), "note", "excel date",
        options={"units": {"time": "d"}}),
    Case("excel-mm-ss-elapsed", lambda p: _csv(_table(
        t=[f"{int(x // 60):02d}:{x % 60:04.1f}" for x in R["t"]], names=(
            "Elapsed", "Current [A]", "Voltage [V]")), p), "note", "minutes:seconds"),
    Case("time-unit-option", lambda p: _csv(_table(t=R["t"] / 60, names=(
        "Time", "Current", "Voltage")), p), "same", options={"units": {"time": "min"}}),
    Case("another-cells-charge", lambda p: _csv(_table(t=np.arange(N) * 120.0, names=(
        "Time [s]", "Current [A]", "Voltage [V]")), p), "warned", "another cell"),
    Case("unknown-time-unit", lambda p: _csv(_table(names=(
        "Time [fortnights]", "Current [A]", "Voltage [V]")), p), "error", "fortnights"),
    Case("bad-unit-option", lambda p: _csv(_table(), p), "error", "furlong",
         options={"units": {"current": "furlong"}}),
    # -- current and voltage units ---------------------------------------------------
    Case("current-dead-channel", lambda p: _long(p, 0.0), "error", "current channel dead"),
    Case("amperes-under-ma", lambda p: _long(p, 1.0, "mA"), "error", "1000x too small"),
    Case("current-ua", lambda p: _csv(_table(i=1e6 * R["i"], names=(
        "Time [s]", "Current [uA]", "Voltage [V]")), p), "same"),
    Case("current-ma-slash", lambda p: _csv(_table(i=1e3 * R["i"], names=(
        "time/s", "I/mA", "Ewe/V")), p), "same", options={"sign": "discharge"}),
    Case("current-ma-unlabelled", lambda p: _csv(_table(i=1e3 * R["i"], names=(
        "time", "current", "voltage")), p), "error", "mA"),
    Case("small-current-ma-unlabelled", lambda p: _csv(_table(i=1e3 * R["i"] / 9.0, v=R["v"],
                                                              names=("time", "current",
                                                                     "voltage")), p),
         "error", "100C|--current-unit mA"),
    Case("current-ma-option", lambda p: _csv(_table(i=1e3 * R["i"], names=(
        "time", "current", "voltage")), p), "same", options={"units": {"current": "mA"}}),
    Case("voltage-mv-under-v", lambda p: _csv(_table(v=1e3 * R["v"]), p), "error",
         "--voltage-unit mV"),
    Case("voltage-mv-unlabelled", lambda p: _csv(_table(v=1e3 * R["v"], names=(
        "t", "I", "V")), p), "error", "millivolts"),
    Case("voltage-mv-labelled", lambda p: _csv(_table(v=1e3 * R["v"], names=(
        "Time [s]", "Current [A]", "Voltage [mV]")), p), "same"),
    Case("voltage-v-under-mv", lambda p: _csv(_table(names=(
        "Time [s]", "Current [A]", "Voltage [mV]")), p), "error", "--voltage-unit V"),
    # -- column choice ---------------------------------------------------------------
    Case("voltage-limit-beside-cell-voltage", lambda p: _csv(pd.DataFrame({
        "Time [s]": R["t"], "Current [A]": R["i"], "Charge voltage limit [V]": 3.6,
        "Cell voltage [V]": R["v"]}), p), "error", "--voltage-column"),
    Case("voltage-column-picked", lambda p: _csv(pd.DataFrame({
        "Time [s]": R["t"], "Current [A]": R["i"], "Charge voltage limit [V]": 3.6,
        "Cell voltage [V]": R["v"]}), p), "same",
        options={"voltage_column": "Cell voltage [V]"}),
    Case("only-a-voltage-limit", lambda p: _csv(pd.DataFrame({
        "Time [s]": R["t"], "Current [A]": R["i"], "Charge voltage limit [V]": 3.6}), p),
         "error", "limit or a setting"),
    Case("current-limit-beside-current", lambda p: _csv(pd.DataFrame({
        "Time [s]": R["t"], "Current limit [A]": 10.0, "Current [A]": R["i"],
        "Voltage [V]": R["v"]}), p), "same"),
    Case("two-currents", lambda p: _csv(pd.DataFrame({
        "Time [s]": R["t"], "Current limit [A]": 10.0, "Current setpoint [A]": R["i"],
        "Voltage [V]": R["v"]}), p), "error", "--current-column"),
    Case("no-voltage-column", lambda p: _csv(_table()[["Time [s]", "Current [A]"]], p),
         "error", "--voltage-column"),
    Case("column-option-missing", lambda p: _csv(_table(), p), "error", "has no column",
         options={"current_column": "Amps"}),
    # -- more layouts ----------------------------------------------------------------
    Case("units-row", lambda p: _text(p, "Time,Current,Voltage\ns,mA,V\n" + _table(
        i=1e3 * R["i"]).to_csv(index=False, header=False)), "note", "units"),
    Case("units-in-cells", lambda p: _csv(_table(
        t=[f"{float(x)!r}s" for x in R["t"]], i=[f"{float(1e3 * x)!r} mA" for x in R["i"]],
        v=[f"{float(x)!r}V" for x in R["v"]], names=("Time", "Current", "Voltage")), p), "note",
         "carry their unit"),
    Case("units-in-cells-and-another-in-the-name", lambda p: _csv(_table(
        v=[f"{float(1e3 * x)!r} mV" for x in R["v"]]), p), "error",
         "'Voltage \\[V\\]' states a unit in its name and its cells another"),
    Case("whitespace-aligned", lambda p: _text(p, _table(names=("t", "I", "V")).to_csv(
        sep=" ", index=False)), "same"),
    Case("parquet-datetime", lambda p: _table(
        t=pd.to_datetime(EPOCH + R["t"], unit="s"), names=("Timestamp", "Current [A]",
                                                          "Voltage [V]")).to_parquet(p) or p,
         "note", "date-time", suffix=".parquet"),
    Case("parquet-timedelta", lambda p: _table(t=pd.to_timedelta(R["t"], unit="s")).to_parquet(
        p) or p, "same", suffix=".parquet"),
    Case("maccor-day-clock", lambda p: _csv(_table(
        t=[f"0d {h}.00" for h in _hms(R["t"])], names=("Test Time", "Current [A]",
                                                      "Voltage [V]")), p), "same"),
    Case("maccor-dotnet-clock-past-a-day", lambda p: _csv(pd.DataFrame({
        "Rec#": np.arange(1, N + 1), "Test Time": _dotnet(86300.0 + R["t"]),
        "Step Time": _dotnet(R["t"] % 60), "Amps": np.abs(R["i"]), "Volts": R["v"],
        "State": _states(), "ES": 0}), p), "note", "state column"),
    Case("clock-text-under-s", lambda p: _csv(_table(t=_hms(R["t"])), p), "same"),
    Case("step-time-beside-realtime", lambda p: _csv(pd.DataFrame({
        "Record ID": np.arange(N), "Realtime": pd.to_datetime(EPOCH + R["t"], unit="s")
        .astype(str), "Time": _hms(R["t"] % 60), "Current(mA)": 1e3 * R["i"],
        "Voltage(V)": R["v"]}), p), "error", "--time-column"),
    Case("step-time-beside-realtime-picked", lambda p: _csv(pd.DataFrame({
        "Record ID": np.arange(N), "Realtime": pd.to_datetime(EPOCH + R["t"], unit="s")
        .astype(str), "Time": _hms(R["t"] % 60), "Current(mA)": 1e3 * R["i"],
        "Voltage(V)": R["v"]}), p), "note", "date-time",
        options={"time_column": "Realtime", "sign": "discharge"}),
    Case("header-repeated-mid-file", lambda p: _text(p, "\n".join(
        line if k not in (150, 300) else _table().to_csv(sep=";", index=False).splitlines()[0]
        + "\n" + line for k, line in enumerate(_table().to_csv(
            sep=";", decimal=",", index=False).splitlines())) + "\n"), "note",
         "line 151 repeats the header"),
    Case("logs-joined-each-with-a-bom", lambda p: _text(p, "\ufeff" + _table().iloc[:150]
         .to_csv(index=False) + "\ufeff" + _table().iloc[150:].to_csv(index=False)), "note",
         "line 152 repeats the header"),
    Case("units-row-repeated-with-the-header", lambda p: _text(p, "\n".join(
        (lambda rows: [*rows[:150], *rows[:2], *rows[150:]])(
            ["Time,Current,Voltage", "s,mA,V", *_table(i=1e3 * R["i"]).to_csv(
                index=False, header=False).splitlines()])) + "\n"), "note",
         "line 151 repeats the header"),
    Case("time-zone-names", lambda p: _csv(_table(
        t=(pd.Timestamp("2024-10-27 00:57:00", tz="UTC") + pd.to_timedelta(R["t"], unit="s"))
        .tz_convert("Europe/Berlin").strftime("%Y-%m-%d %H:%M:%S %Z"),
        names=("Timestamp", "Current [A]", "Voltage [V]")), p), "error",
         "time-zone name \\('CEST'\\).*UTC offset"),
    Case("trailing-empty-rows", lambda p: _text(p, _table().to_csv(index=False) + ",,\n,,\n"),
         "same"),
    Case("negative-voltage", lambda p: _csv(_table(v=-R["v"]), p), "error", "negative"),
    Case("pybamm-drive-cycle-commented", lambda p: _text(p, "# Time [s],Current [A],Voltage [V]\n"
                                                         + _table().to_csv(index=False,
                                                                           header=False)),
         "note", "PyBaMM"),
    Case("bdf-parquet", lambda p: pd.DataFrame({
        "Test Time / s": R["t"], "Current / A": -R["i"], "Voltage / V": R["v"]}).to_parquet(p)
         or p, "note", "Battery Data Format", suffix=".parquet"),
    # -- broken files ---------------------------------------------------------------
    Case("empty", lambda p: _text(p, ""), "error", "cannot read"),
    Case("header-only", lambda p: _text(p, "Time [s],Current [A],Voltage [V]\n"), "error",
         "no data rows"),
    Case("binary", lambda p: _bytes(p, b"\xff\xfe\x00\x81\x00garbage" * 20),
         "error", "cannot read"),
    Case("text-in-current", lambda p: _csv(_table(i=np.where(np.arange(N) == 7, "two",
                                                             R["i"].astype(str))), p),
         "error", "sample 7"),
    Case("nan-voltage", lambda p: _csv(_table(v=np.where(np.arange(N) == 9, np.nan, R["v"])),
                                       p), "error", "sample 9"),
    Case("repeated-time", lambda p: _csv(_table(t=np.where(np.arange(N) == 5, 4.0, R["t"])),
                                         p), "error", "not increasing"),
    Case("missing-file", lambda p: p.parent / "nothere.csv", "error", "no such file"),
    Case("repeated-voltage-header", lambda p: _text(p, "Time [s],Current [A],Voltage [V],"
                                                 "Voltage [V]\n" + "\n".join(
        # (float(): a NumPy 2 scalar's repr is np.float64(...), not a number)
        f"{float(t)!r},{float(i)!r},{float(v)!r},{float(v) + 0.5!r}"
        for t, i, v in zip(R["t"], R["i"], R["v"], strict=True))),
         "error", "look like one header repeated"),
    Case("boolean-current-parquet", lambda p: _table(i=R["i"] > 0).to_parquet(p) or p,
         "error", "booleans", suffix=".parquet"),
    Case("positive-on-charge-with-a-glitch", lambda p: _csv(_table(
        i=np.where(np.arange(N) == N // 2, 8.0 * CELL.Q_nom, -R["i"])), p), "error",
         "--sign charge"),
]


def _reader_options(case: Case) -> dict[str, object]:
    return dict(case.options)


def _cli_args(case: Case) -> list[str]:
    args: list[str] = []
    for key, value in case.options.items():
        if key == "units":
            assert isinstance(value, dict)
            for signal, unit in value.items():
                args += [f"--{signal}-unit", str(unit)]
        else:
            args += ["--" + key.replace("_", "-"), str(value)]
    return args


def _assert_same(meas: sb.Measurement) -> None:
    assert len(meas) == N
    np.testing.assert_allclose(meas.time - meas.time[0], R["t"] - R["t"][0], rtol=1e-9,
                               atol=1e-6)
    np.testing.assert_allclose(meas.current, R["i"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(meas.voltage, R["v"], rtol=1e-9, atol=1e-12)


def _one_line(message: str) -> None:
    assert message and "\n" not in message and "nan" not in message.lower().split()


def test_the_catalogue_is_large_and_named_uniquely() -> None:
    assert len(CASES) >= 45
    assert len({c.name for c in CASES}) == len(CASES)
    assert {c.rule for c in CASES} == {"same", "note", "error", "warned"}


#: one case per class runs in the fast lane; the whole catalogue in the slow one
FAST = {"clean", "semicolon-decimal-comma", "maccor-rec#-state", "bdf-labels", "neware-hms",
        "biologic-mpt", "epoch-ms-under-s", "voltage-limit-beside-cell-voltage",
        "positive-on-charge-unstated", "voltage-mv-under-v", "step-time-first",
        "iso-timestamps", "thousands-dot-decimal-comma", "thousands-comma-quoted",
        "trailing-separator-data-only", "value-past-last-column", "current-dead-channel",
        "padded-names-collide-unused", "padded-current-repeated", "time-hyphen-min"}


@pytest.mark.parametrize("case", [
    pytest.param(c, marks=() if c.name in FAST else pytest.mark.slow) for c in CASES
], ids=lambda c: c.name)
def test_reader_follows_the_rule(case: Case, tmp_path: Path) -> None:
    path = case.write(tmp_path / f"{case.name}{case.suffix}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if case.rule == "error":
            with pytest.raises(sb.SocboundsError) as info:
                sb.Measurement.from_file(path, cell=CELL, **_reader_options(case))  # type: ignore[arg-type]
            _one_line(str(info.value))
            assert pd.Series([str(info.value)]).str.contains(case.match).all(), str(info.value)
            return
        meas = sb.Measurement.from_file(path, cell=CELL, **_reader_options(case))  # type: ignore[arg-type]
    notes = [str(w.message) for w in caught if issubclass(w.category, TelemetryWarning)]
    if case.rule == "warned":  # a record unlike the clean one: finite, and warned
        assert any(pd.Series(notes).str.contains(case.match)), notes
        assert np.isfinite(sb.estimate(CELL, meas, soc0=0.5).soc).all()
        return
    _assert_same(meas)
    if case.rule == "note":
        assert any(pd.Series(notes).str.contains(case.match)), notes
    else:
        assert not notes, notes


@pytest.fixture(scope="module")
def clean_estimate(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    folder = tmp_path_factory.mktemp("clean")
    return _cli(_csv(_table(), folder / "clean.csv"), folder / "out.csv", [])[1]


def _cli(path: Path, out: Path, args: list[str]) -> tuple[object, pd.DataFrame | None]:
    from typer.testing import CliRunner

    from socbounds.cli import app

    result = CliRunner().invoke(app, ["estimate", str(path), "--out", str(out), *args])
    frame = pd.read_csv(out) if result.exit_code == 0 else None
    return result, frame


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_cli_follows_the_rule(case: Case, tmp_path: Path, clean_estimate: pd.DataFrame) -> None:
    path = case.write(tmp_path / f"{case.name}{case.suffix}")
    _check_cli(case, *_cli(path, tmp_path / "out.csv", _cli_args(case)), clean_estimate)


def _check_cli(case: Case, result: object, frame: pd.DataFrame | None,
               clean_estimate: pd.DataFrame) -> None:
    """The command line's run of a case followed its rule."""
    output = getattr(result, "output", "")
    if case.rule == "error":
        exc = getattr(result, "exception", None)
        assert isinstance(exc, sb.SocboundsError), (exc, output)
        _one_line(str(exc))
        assert pd.Series([str(exc)]).str.contains(case.match).all(), str(exc)
        return
    assert getattr(result, "exit_code", 1) == 0, (getattr(result, "exception", None), output)
    assert frame is not None
    soc = frame["Paper SOC"].to_numpy()
    assert np.isfinite(soc).all()
    if case.rule == "warned":
        assert "note:" in output and case.match in output, output
        return
    np.testing.assert_allclose(soc, clean_estimate["Paper SOC"].to_numpy(), rtol=0, atol=1e-9)
    assert ("note:" in output) == (case.rule == "note"), output


# -- generated variants -----------------------------------------------------------------

_TIME_UNITS = {"s": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0, "sec": 1.0, "hr": 3600.0}
_CURRENT_UNITS = {"A": 1.0, "mA": 1e-3, "uA": 1e-6}
_VOLTAGE_UNITS = {"V": 1.0, "mV": 1e-3}
_LABELS = ("{} [{}]", "{} ({})", "{} / {}", "{}_{}")


@st.composite
def _variants(draw: st.DrawFn) -> dict[str, object]:
    return {
        "sep": draw(st.sampled_from([",", ";", "\t"])),
        "comma": draw(st.booleans()),
        "t_unit": draw(st.sampled_from(sorted(_TIME_UNITS))),
        "i_unit": draw(st.sampled_from(sorted(_CURRENT_UNITS))),
        "v_unit": draw(st.sampled_from(sorted(_VOLTAGE_UNITS))),
        "label": draw(st.sampled_from(_LABELS)),
        "names": draw(st.sampled_from([("Time", "Current", "Voltage"),
                                       ("Test Time", "Current", "Voltage"),
                                       ("time", "I", "V")])),
        "order": draw(st.permutations([0, 1, 2])),
        "charge": draw(st.booleans()),
        "extras": draw(st.lists(st.sampled_from(["Step Time [s]", "Temperature [degC]",
                                                 "Unix Time / s", "Cycle"]), unique=True)),
        "comments": draw(st.integers(0, 2)),
        "offset": draw(st.sampled_from([0.0, 1234.5])),
    }


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(variant=_variants())
# a file in the Battery Data Format's own labels, its sign unstated (found by hypothesis)
@example(variant={"sep": ",", "comma": False, "t_unit": "s", "i_unit": "A", "v_unit": "V",
                  "label": "{} / {}", "names": ("Test Time", "Current", "Voltage"),
                  "order": [0, 1, 2], "charge": False, "extras": [], "comments": 0,
                  "offset": 0.0})
def test_generated_csv_variants_read_as_the_clean_file(variant: dict, tmp_path: Path) -> None:
    names = variant["names"]
    label = variant["label"]
    time_label = label.format(names[0], variant["t_unit"])
    current_label = label.format(names[1], variant["i_unit"])
    # labelled as the Battery Data Format labels its columns, the file is that format:
    # positive on charge, converted (with a notice) when no sign is stated
    bdf = {time_label.lower(), current_label.lower()} == {"test time / s", "current / a"}
    charge = variant["charge"] or bdf
    signals = [
        (time_label, (R["t"] + variant["offset"]) / _TIME_UNITS[variant["t_unit"]]),
        (current_label, (-1.0 if charge else 1.0) * R["i"] / _CURRENT_UNITS[variant["i_unit"]]),
        (label.format(names[2], variant["v_unit"]), R["v"] / _VOLTAGE_UNITS[variant["v_unit"]]),
    ]
    frame = pd.DataFrame({signals[k][0]: signals[k][1] for k in variant["order"]})
    for extra in variant["extras"]:
        frame[extra] = {"Step Time [s]": R["t"] % 60, "Temperature [degC]": 25.0,
                        "Unix Time / s": EPOCH + R["t"], "Cycle": 1}[extra]
    comma = variant["comma"] and variant["sep"] != ","
    text = frame.to_csv(sep=variant["sep"], index=False, decimal="," if comma else ".")
    path = _text(tmp_path / "variant.csv", "# generated\n" * variant["comments"] + text)
    if bdf and not variant["charge"]:  # the format's own sign, unstated
        with pytest.warns(TelemetryWarning, match="Battery Data Format"):
            meas = sb.Measurement.from_file(path, cell=CELL)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("error", TelemetryWarning)
            meas = sb.Measurement.from_file(path, sign="charge" if charge else None, cell=CELL)
    np.testing.assert_allclose(meas.time, R["t"] + variant["offset"], rtol=1e-12, atol=1e-6)
    np.testing.assert_allclose(meas.current, R["i"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(meas.voltage, R["v"], rtol=1e-9, atol=1e-12)


# -- profiles (``socbounds simulate --profile FILE``) -------------------------------------


def test_pybamm_drive_cycle_without_header_is_a_profile(tmp_path: Path) -> None:
    path = _csv(_table()[["Time [s]", "Current [A]"]], tmp_path / "US06.csv", header=False)
    with pytest.warns(TelemetryWarning, match="PyBaMM"):
        profile = sb.Profile.from_csv(path)
    np.testing.assert_array_equal(profile.time, R["t"])
    np.testing.assert_allclose(profile.current, R["i"], rtol=1e-15)


@pytest.mark.slow
def test_simulate_states_a_converted_profile(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from socbounds.cli import app

    bdf = _csv(pd.DataFrame({"Test Time / s": R["t"], "Current / A": -R["i"],
                             "Voltage / V": R["v"]}), tmp_path / "bdf.csv")
    out = tmp_path / "truth.csv"
    result = CliRunner().invoke(app, ["simulate", "--profile", str(bdf), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "note:" in result.output and "positive on charge" in result.output
    np.testing.assert_allclose(pd.read_csv(out)["Current [A]"], R["i"], rtol=1e-12)


#: a defect and the fragment its one-line error must carry
_DEFECTS = {
    "millivolts under V": "--voltage-unit mV",
    "epoch ms under s": "--time-unit ms",
    "positive on charge, unstated": "--sign charge",
    "voltage limit beside the voltage": "--voltage-column",
    "only step times": "--time-column",
    "milliamperes unlabelled": "--current-unit mA",
}


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(variant=_variants(), defect=st.sampled_from(sorted(_DEFECTS)))
def test_generated_defective_files_are_refused_naming_the_fix(variant: dict, defect: str,
                                                              tmp_path: Path) -> None:
    sep = variant["sep"]
    comma = variant["comma"] and sep != ","
    t, i, v = R["t"] + variant["offset"], R["i"], R["v"]
    names = {"t": "Time [s]", "i": "Current [A]", "v": "Voltage [V]"}
    extra: dict[str, object] = {}
    if defect == "millivolts under V":
        v = 1e3 * v
    elif defect == "epoch ms under s":
        t = 1e3 * (EPOCH + R["t"])
    elif defect == "positive on charge, unstated":
        i = -i
    elif defect == "voltage limit beside the voltage":
        names["v"] = "Cell voltage [V]"
        extra["Charge voltage limit [V]"] = 3.6
    elif defect == "only step times":
        t, names["t"] = R["t"] % 60, "Step Time [s]"
    else:
        i, names["i"] = 1e3 * i, "Current"
    columns = [(names["t"], t), (names["i"], i), (names["v"], v)]
    frame = pd.DataFrame({columns[k][0]: columns[k][1] for k in variant["order"]})
    for key, value in extra.items():
        frame[key] = value
    text = frame.to_csv(sep=sep, index=False, decimal="," if comma else ".")
    path = _text(tmp_path / "defect.csv", "# generated\n" * variant["comments"] + text)
    with pytest.raises(sb.SocboundsError) as info:
        sb.Measurement.from_file(path, cell=CELL)
    _one_line(str(info.value))
    assert _DEFECTS[defect] in str(info.value), str(info.value)


# -- the same rules in chunks (socbounds estimate FILE --checkpoint) --------------------------


def _chunked(path: Path, case: Case, chunk: int, skip: int = 0) -> tuple[np.ndarray, ...]:
    from socbounds.signals.chunks import read_chunks

    options = _reader_options(case)
    columns = {s: options.get(f"{s}_column") for s in ("time", "current", "voltage")}
    parts = list(read_chunks(path, chunk=chunk, sign=options.get("sign"),  # type: ignore[arg-type]
                             columns=columns, units=options.get("units"),  # type: ignore[arg-type]
                             skip=skip))
    out = tuple(np.concatenate([getattr(p, k) for p in parts])
                for k in ("time", "current", "voltage"))
    # rows consumed: the data rows, and any empty ones among them
    assert out[0].size == N - skip <= sum(p.rows for p in parts)
    return out


_CHUNKED = [c for c in CASES if c.rule != "error" and c.suffix in (".csv", ".parquet", ".mpt",
                                                                     ".txt", ".tsv")]


@pytest.mark.parametrize("case", [
    pytest.param(c, marks=() if c.name in FAST else pytest.mark.slow) for c in _CHUNKED
], ids=lambda c: c.name)
def test_chunked_reading_equals_the_whole_file(case: Case, tmp_path: Path) -> None:
    path = case.write(tmp_path / f"{case.name}{case.suffix}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TelemetryWarning)
        whole = sb.Measurement.from_file(path, **_reader_options(case))  # type: ignore[arg-type]
        time, current, voltage = _chunked(path, case, chunk=37)
        # resumed part way (a kill after three chunks): the same samples, same times
        later = _chunked(path, case, chunk=37, skip=111)
    np.testing.assert_array_equal(time, whole.time)
    np.testing.assert_array_equal(current, whole.current)
    np.testing.assert_array_equal(voltage, whole.voltage)
    for got, full in zip(later, (time, current, voltage), strict=True):
        np.testing.assert_array_equal(got, full[111:])


@pytest.mark.slow
@pytest.mark.parametrize("case", [c for c in CASES if c.suffix in (".csv", ".parquet", ".mpt",
                                                                 ".txt", ".tsv")],
                         ids=lambda c: c.name)
def test_cli_in_chunks_follows_the_rule(case: Case, tmp_path: Path,
                                        clean_estimate: pd.DataFrame) -> None:
    path = case.write(tmp_path / f"{case.name}{case.suffix}")
    args = [*_cli_args(case), "--checkpoint", str(tmp_path / "ck.json"), "--chunk", "50"]
    _check_cli(case, *_cli(path, tmp_path / "out.csv", args), clean_estimate)
