"""Held-out edge cases: huge lambda, hand-edited checkpoints, resumes on other settings or
another file, output paths that are folders, BPX windows, experiments with terminations."""

from __future__ import annotations

import base64
import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import socbounds as sb
from socbounds.cli import app
from socbounds.estimation.chunked import run_chunked
from socbounds.signals.notices import TelemetryWarning

CELL = sb.CellParameters.perez2015()


@pytest.mark.parametrize("lam", [-1e10, -1e154, -1e300])
def test_a_huge_lambda_is_refused_not_a_traceback(lam: float) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warning either
        with pytest.raises(sb.ParameterError, match="beyond what the observer"):
            sb.IntervalObserver(CELL, lam=lam)


@pytest.mark.parametrize("n_radial", [4, 5, 10])
def test_a_coarse_grid_asks_for_a_finer_one_not_a_smaller_lambda(n_radial: int) -> None:
    """At the default lam the grid is the problem: the message says so and names the
    coarsest grid that realises it (not "a smaller |lam|, the paper's -5": it is -5)."""
    truth = sb.simulate(CELL, sb.Profile.pulse(duration=60.0), 0.6).measure()
    with pytest.raises(sb.ParameterError) as info:
        sb.estimate(CELL, truth, n_radial=n_radial)
    message = str(info.value)
    assert message.startswith(f"the observer's grid of {n_radial} intervals is too coarse "
                              "for any lam (at lam = -5 "), message
    assert message.endswith("use n_radial >= 16") and "smaller |lam|" not in message
    sb.IntervalObserver(CELL, n_radial=16)  # which it does


def test_a_large_lambda_is_told_both_fixes() -> None:
    with pytest.raises(sb.ParameterError, match=r"lam = -90 is beyond what the observer's "
                       r"grid of 20 intervals realises .*; use a smaller \|lam\| \(this grid "
                       r"realises lam down to about -6\d\) or n_radial >= 29$"):
        sb.IntervalObserver(CELL, lam=-90.0, n_radial=20)
    sb.IntervalObserver(CELL, lam=-60.0, n_radial=20)
    sb.IntervalObserver(CELL, lam=-90.0, n_radial=29)


def _state() -> dict:
    obs = sb.IntervalObserver(CELL)
    obs.update(0.0, 3.3)
    obs.update(2.3, 3.25, 1.0)
    return json.loads(json.dumps(obs.state_dict()))


def _nan_x(s: dict) -> None:
    x = s["state"]["x"]
    x[2] = base64.b64encode(np.full(x[1], np.nan).tobytes()).decode()


@pytest.mark.parametrize("corrupt, message", [
    (_nan_x, "NaN"),
    (lambda s: s["state"]["x"].__setitem__(0, "int64"), "dtype 'int64'"),
    (lambda s: s["state"].update(samples="12"), "samples"),
    (lambda s: s["state"].update(samples=-1), "samples"),
    (lambda s: s["state"].update(time=float("nan")), "time"),
    (lambda s: s["state"]["screen"].update(started="no"), "started"),
    (lambda s: s["settings"].update(soc0="0.5"), "soc0"),
])
def test_an_edited_state_is_a_one_line_error(corrupt, message: str) -> None:
    state = _state()
    corrupt(state)
    _one_line_error(state, message)


@pytest.mark.parametrize("doubt, message", [
    ([0.1, "0.2"], "doubted band"), ([0.1], "doubted band"), ([0.1, float("nan")], "doubted"),
    ([0.9, 0.2], "low then high"),
])
def test_an_edited_certified_doubt_is_a_one_line_error(doubt, message: str) -> None:
    obs = sb.IntervalObserver(CELL, mode="certified")
    obs.update(0.0, 3.3)
    state = json.loads(json.dumps(obs.state_dict()))
    state["state"]["certified"]["doubt"] = doubt
    _one_line_error(state, message)


def _one_line_error(state: dict, message: str) -> None:
    with pytest.raises(sb.ParameterError, match=message) as info:
        sb.IntervalObserver.from_state_dict(state, CELL)
    assert "\n" not in str(info.value) and str(info.value).count("checkpoint:") == 1


def _log(path: Path, rows: int) -> Path:
    meas = sb.simulate(CELL, sb.Profile.pulse(duration=300.0), 0.6).measure(noise_std=2e-3,
                                                                          seed=0)
    pd.DataFrame({"Time [s]": meas.time[:rows], "Current [A]": meas.current[:rows],
                  "Voltage [V]": meas.voltage[:rows]}).to_csv(path, index=False)
    return path


@pytest.fixture(scope="module")
def done_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path, str]:
    """A finished chunked run: its input, output, checkpoint and the checkpoint's text."""
    root = tmp_path_factory.mktemp("chunked")
    data, out, ckpt = _log(root / "log.csv", 200), root / "out.csv", root / "ck.json"
    run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})
    return data, out, ckpt, ckpt.read_text()


@pytest.mark.slow
@pytest.mark.parametrize("edit, field", [
    (lambda d: d.update(rows_in="128"), "rows_in"),
    (lambda d: d.update(out_bytes=-1), "out_bytes"),
    (lambda d: d.pop("rows_out"), "rows_out"),
    (lambda d: d.update(last_time=float("nan")), "last_time"),
    (lambda d: d.update(final={}), "final"),
    (lambda d: d.pop("observer"), "observer"),
])
def test_an_edited_chunked_checkpoint_is_a_one_line_error(done_run, tmp_path, edit,
                                                          field: str) -> None:
    data, out, _, text = done_run
    saved = json.loads(text)
    edit(saved)
    ckpt = tmp_path / "ck.json"
    ckpt.write_text(json.dumps(saved))
    with pytest.raises(sb.ParameterError, match=f"damaged checkpoint.*{field}"):
        run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})


@pytest.mark.slow
@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(rows_in=10**9, rows_out=10**9), "counts 1000000000 estimated samples"),
    (lambda d: d.update(rows_out=d["rows_out"] - 5), "estimated samples, .* holds 200"),
    (lambda d: d.update(rows_in=10**9), "counts 1000000000 rows of .* the file has fewer"),
])
def test_a_checkpoint_whose_counts_the_files_contradict_is_refused(done_run, tmp_path, edit,
                                                                 message: str) -> None:
    """Valid JSON, counts beyond the files (a held-out review: rows_in and rows_out set to
    1e9 were taken, and 18761 samples were missing from the output without a word)."""
    data, out, _, text = done_run
    saved = json.loads(text)
    edit(saved)
    ckpt = tmp_path / "ck.json"
    ckpt.write_text(json.dumps(saved))
    size = out.stat().st_size
    with pytest.raises(sb.ParameterError, match=f"damaged checkpoint.*{message}"):
        run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})
    assert out.stat().st_size == size  # the output is left as it was


@pytest.mark.slow
def test_a_resume_on_a_shrunk_or_changed_file_is_refused(tmp_path: Path) -> None:
    data, out, ckpt = _log(tmp_path / "log.csv", 200), tmp_path / "o.csv", tmp_path / "c.json"
    run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})
    before = out.read_bytes()
    text = data.read_text()
    data.write_text(text[: len(text) // 2])
    with pytest.raises(sb.InputError, match="shorter"):
        run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})
    data.write_text(text.replace("Current [A]", "Current [A] ", 1))  # same length or longer
    with pytest.raises(sb.InputError, match="has changed"):
        run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})
    assert out.read_bytes() == before  # the output is left as it was


@pytest.mark.slow
def test_a_resume_on_an_appended_file_continues(tmp_path: Path) -> None:
    data, out, ckpt = _log(tmp_path / "log.csv", 192), tmp_path / "o.csv", tmp_path / "c.json"
    ref_data = _log(tmp_path / "ref.csv", 280)
    ref = tmp_path / "ref_out.csv"
    run_chunked(CELL, ref_data, ref, tmp_path / "ref.json", chunk=64, options={"soc0": 0.5})
    run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})
    _log(data, 280)  # the log grew: rows appended
    done = run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})
    assert done.resumed_at == 192 and done.rows == 280
    assert out.read_bytes() == ref.read_bytes()  # chunk boundaries kept: bit for bit



@pytest.mark.slow
def test_a_checkpoint_of_an_older_version_is_named_as_such(tmp_path: Path) -> None:
    data, out, ckpt = _log(tmp_path / "log.csv", 100), tmp_path / "o.csv", tmp_path / "c.json"
    run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})
    saved = json.loads(ckpt.read_text())
    saved["version"] = 1
    ckpt.write_text(json.dumps(saved))
    from socbounds.estimation.chunked import CHECKPOINT_VERSION

    with pytest.raises(sb.ParameterError, match="checkpoint of version 1, this socbounds "
                                                f"resumes version {CHECKPOINT_VERSION}; "
                                                "remove it"):
        run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})

@pytest.mark.slow
def test_a_resume_read_otherwise_is_refused(tmp_path: Path) -> None:
    data, out, ckpt = _log(tmp_path / "log.csv", 200), tmp_path / "o.csv", tmp_path / "c.json"
    run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5})
    for kw in ({"sign": "charge"}, {"units": {"voltage": "mV"}},
               {"columns": {"time": "Time [s]", "current": None, "voltage": None}}):
        with pytest.raises(sb.ParameterError, match="another run"):
            run_chunked(CELL, data, out, ckpt, chunk=64, options={"soc0": 0.5}, **kw)


def test_a_folder_as_an_output_is_refused_before_any_work(tmp_path: Path) -> None:
    data = tmp_path / "log.csv"
    data.write_text("Time [s],Current [A],Voltage [V]\n0,1.0,3.3\n1,1.0,3.3\n")
    folder = tmp_path / "d.csv"
    folder.mkdir()
    for args in (["--out", str(folder)],
                 ["--out", str(tmp_path / "o.csv"), "--checkpoint", str(folder)]):
        result = CliRunner().invoke(app, ["estimate", str(data), *args])
        assert isinstance(result.exception, sb.SocboundsError), result.exception
        assert "is a folder" in str(result.exception)
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.slow
def test_a_checkpoint_in_a_new_folder_is_written(tmp_path: Path) -> None:
    data = _log(tmp_path / "log.csv", 50)
    ckpt = tmp_path / "new" / "deeper" / "ck.json"
    result = CliRunner().invoke(app, ["estimate", str(data), "--out", str(tmp_path / "o.csv"),
                                      "--checkpoint", str(ckpt), "--chunk", "20"])
    assert result.exit_code == 0, result.exception
    assert json.loads(ckpt.read_text())["rows_in"] == 50


# -- PyBaMM objects ------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.pybamm
@pytest.mark.parametrize("electrode, window", [
    ("Negative electrode", (0.8, 0.01)),
    ("Negative electrode", (0.5, 0.5)),
    ("Positive electrode", (-0.2, 0.9)),
    ("Positive electrode", (0.1, 1.5)),
])
def test_a_bpx_window_out_of_order_or_range_is_named(tmp_path: Path, electrode: str,
                                                     window: tuple[float, float]) -> None:
    pytest.importorskip("pybamm")
    from test_ecosystem_objects import _bpx_file

    data = json.loads(_bpx_file(tmp_path / "good.json").read_text())
    data["Parameterisation"][electrode].update({"Minimum stoichiometry": window[0],
                                                "Maximum stoichiometry": window[1]})
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(sb.ParameterError, match="stoichiometry window"):
        sb.CellParameters.from_bpx(path)


@pytest.mark.slow
@pytest.mark.pybamm
def test_experiments_a_profile_cannot_follow_are_named() -> None:
    pybamm = pytest.importorskip("pybamm")
    with pytest.raises(sb.InputError, match=r"experiment ends on a condition \(capacity 80 %\)"):
        sb.Profile.from_experiment(pybamm.Experiment(["Discharge at 1 A for 2 minutes"],
                                                     termination="80% capacity"))
    with pytest.raises(sb.InputError, match="positive duration"):
        sb.Profile.from_experiment(pybamm.Experiment(["Discharge at 1 A for 0 minutes"]))
    cycle = pybamm.step.current(np.column_stack([np.arange(60.0), np.ones(60)]))
    with pytest.raises(sb.InputError, match=r"step Current\(<drive cycle>\) is a drive") as info:
        sb.Profile.from_experiment(pybamm.Experiment([cycle]))
    assert "None" not in str(info.value)
    with pytest.raises(sb.InputError, match=r"step Voltage\(4.1, duration=60\)"):
        sb.Profile.from_experiment(pybamm.Experiment([pybamm.step.voltage(4.1, duration=60)]))



@pytest.mark.slow
@pytest.mark.pybamm
def test_an_experiment_with_a_time_limit_ends_there() -> None:
    """A termination on time alone does not depend on the cell: the profile is cut."""
    pybamm = pytest.importorskip("pybamm")
    steps = ["Discharge at 1 A for 10 minutes", "Rest for 10 minutes"]
    whole = sb.Profile.from_experiment(pybamm.Experiment(steps))
    cut = sb.Profile.from_experiment(pybamm.Experiment(steps, termination="15 minutes"))
    assert cut.time[-1] == 900.0 and whole.time[-1] == 1200.0
    np.testing.assert_array_equal(cut.time, whole.time[whole.time <= 900.0])
    np.testing.assert_array_equal(cut.current, whole.current[: cut.time.size])
    late = sb.Profile.from_experiment(pybamm.Experiment(steps, termination="1 hour"))
    np.testing.assert_array_equal(late.time, whole.time)

# -- fleet datasets and report pages ---------------------------------------------------------


@pytest.mark.slow
def test_fleet_results_never_overwrite_the_telemetry(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    from socbounds.studies.fleet import run_fleet, write_demo_fleet

    fleet = tmp_path / "fleet"
    write_demo_fleet(fleet, 1, duration=60.0)
    before = {p: p.read_bytes() for p in fleet.rglob("*.parquet")}
    for out in (fleet, fleet / "results"):
        with pytest.raises(sb.ParameterError, match=r"separate folders.*overwrite"):
            run_fleet(fleet, out, CELL, workers=0, progress=False)
    with pytest.raises(sb.ParameterError, match=r"separate folders.*holds the telemetry"):
        run_fleet(fleet, tmp_path, CELL, workers=0, progress=False)
    assert {p: p.read_bytes() for p in fleet.rglob("*.parquet")} == before
    with pytest.raises(sb.ParameterError, match="connect_timeout"):
        run_fleet(fleet, tmp_path / "r", CELL, scheduler="tcp://127.0.0.1:1",
                  connect_timeout=-1.0, progress=False)
    a_file = tmp_path / "taken.csv"
    a_file.write_text("x\n")
    with pytest.raises(sb.ParameterError, match="is a file"):
        run_fleet(fleet, a_file, CELL, workers=0, progress=False)


def test_a_demo_fleet_onto_a_file_is_one_line_error(tmp_path: Path) -> None:
    from socbounds.studies.fleet import write_demo_fleet

    a_file = tmp_path / "taken.csv"
    a_file.write_text("x\n")
    with pytest.raises(sb.ParameterError, match="is a file"):
        write_demo_fleet(a_file, 1, duration=60.0)


def test_a_demo_fleet_of_a_hundred_million_cells_is_refused_before_any_work(
        tmp_path: Path) -> None:
    from socbounds.studies.fleet import write_demo_fleet

    with pytest.raises(sb.ParameterError, match="from 1 to 100000"):
        write_demo_fleet(tmp_path / "fleet", 10**8, duration=60.0)
    assert not (tmp_path / "fleet").exists()


def test_report_refuses_a_page_name_before_reading(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["report", str(tmp_path / "missing.csv"), "--out",
                                      str(tmp_path / "page.txt")])
    assert isinstance(result.exception, sb.SocboundsError)
    assert "suffix" in str(result.exception) and not (tmp_path / "page.txt").exists()


@pytest.mark.parametrize("args, fragment", [
    (["validate", "--ci", "--trials", "0"], "--trials"),
    (["validate", "--ci", "--burn-in", "nan"], "--burn-in"),
    (["validate", "--ci", "--burn-in", "-1"], "--burn-in"),
    (["validate", "--ci", "--report", "{d}/page.txt"], "suffix"),
    (["validate", "--ci", "--out", "{d}/taken.csv"], "is a file"),
    (["reproduce", "pulse", "--out", "{d}/taken.csv"], "is a file"),
    (["reproduce", "pulse", "--report", "{d}/page.txt"], "suffix"),
    (["bench", "--quick", "--json", "{d}/folder"], "is a folder"),
    (["bench", "--quick", "--table", "{d}/folder"], "is a folder"),
    (["bench", "--quick", "--json", "{d}/taken.csv"], "suffix must be one of .json"),
    pytest.param(["fit", "--ocv", "{d}/log.csv", "--pulses", "{d}/log.csv",
                  "--pulses-start-soc", "2", "--out", "{d}/cell.json"], "pulses_start_soc",
                 marks=pytest.mark.slow),  # imports the fitting stack (~2 s)
    (["fit", "--ocv", "{d}/log.csv", "--pulses", "{d}/log.csv", "--plot", "{d}/taken.csv",
      "--out", "{d}/cell.json"], "is a file"),
])
def test_study_commands_refuse_bad_options_before_any_work(tmp_path: Path, args: list[str],
                                                           fragment: str) -> None:
    (tmp_path / "taken.csv").write_text("x\n")
    (tmp_path / "folder").mkdir()
    (tmp_path / "log.csv").write_text("Time [s],Current [A],Voltage [V]\n0,1.0,3.3\n"
                                      "1,1.0,3.3\n2,1.0,3.3\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    result = CliRunner().invoke(app, [a.format(d=tmp_path) for a in args])
    assert isinstance(result.exception, sb.SocboundsError), repr(result.exception)
    assert fragment in str(result.exception) and "\n" not in str(result.exception)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


@pytest.mark.parametrize("args, fragment", [
    (["--rest", "inf"], "--rest must be a finite"),
    (["--rest", "nan"], "--rest must be a finite"),
    (["--n-radial", "100000"], "--n-radial 100000"),
])
def test_simulate_names_the_option_that_is_too_much(tmp_path: Path, args: list[str],
                                                    fragment: str) -> None:
    result = CliRunner().invoke(app, ["simulate", *args, "--out", str(tmp_path / "t.csv")])
    assert isinstance(result.exception, sb.SocboundsError), repr(result.exception)
    assert fragment in str(result.exception) and "inf samples" not in str(result.exception)
    assert not (tmp_path / "t.csv").exists()


# -- edges a later review found --------------------------------------------------------


@pytest.mark.parametrize("kelvin", [25.0, -10.0, 0.5, 1000.0])
def test_a_temperature_that_is_not_a_cell_temperature_in_kelvin_is_refused(kelvin: float
                                                                          ) -> None:
    with pytest.raises(sb.ParameterError, match="kelvin") as info:
        CELL.at_temperature(kelvin)
    if 0 < kelvin < 100:
        assert f"{kelvin:g} degC is {kelvin + 273.15:g} K" in str(info.value)
    with pytest.raises(sb.ParameterError, match=r"T \(Ambient temperature \[K\]\) must be"):
        CELL.replace(T=kelvin)
    assert CELL.at_temperature(233.15).T == 233.15  # -40 degC is a cell's


@pytest.mark.parametrize("attr", ["D_n", "Q_nom", "T"])
def test_a_boolean_is_not_a_cell_parameter(attr: str) -> None:
    with pytest.raises(sb.ParameterError, match="finite number, got True"):
        CELL.replace(**{attr: True})


def test_an_observer_state_for_no_cell_or_an_impossible_profile_is_refused() -> None:
    from socbounds.estimation.checkpoint import _array

    state = _state()
    with pytest.raises(sb.ParameterError, match="must be a CellParameters, got NoneType"):
        sb.IntervalObserver.from_state_dict(state, None)  # type: ignore[arg-type]
    x = np.frombuffer(base64.b64decode(state["state"]["x"][2])).reshape(state["state"]["x"][1])
    for factor in (5.0, -2.0):
        bad = json.loads(json.dumps(state))
        bad["state"]["x"] = _array(factor * x)
        with pytest.raises(sb.ParameterError, match="anode stoichiometry spans"):
            sb.IntervalObserver.from_state_dict(bad, CELL)
    late = json.loads(json.dumps(state))
    late["state"]["time"] = -5.0
    with pytest.raises(sb.ParameterError, match="time must be >= 0"):
        sb.IntervalObserver.from_state_dict(late, CELL)
    resumed = sb.IntervalObserver.from_state_dict(state, CELL)  # the true one still loads
    assert resumed.samples == 2


@pytest.mark.parametrize("field, value, message", [
    ("current", np.array([1.0 + 1j, 1.0, 1.0]), "current must be numbers, got complex"),
    ("name", 7, "name must be text, got 7"),
    ("start_time", "yesterday", "start_time .POSIX seconds. must be a number"),
    ("start_time", float("nan"), "start_time .POSIX seconds. must be finite"),
])
def test_a_measurement_of_complex_current_or_a_bad_label_or_start_is_refused(
        field: str, value: object, message: str) -> None:
    fields = {"time": np.arange(3.0), "current": np.ones(3),
              "voltage": np.full(3, 3.3), field: value}
    with pytest.raises(sb.SocboundsError, match=message):
        sb.Measurement(**fields)


def test_one_column_read_as_two_signals_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "plain.csv"
    path.write_text("t,i,v\n0,1,3.30\n1,1,3.29\n2,1,3.28\n")
    with pytest.raises(sb.InputError, match="column 'v' would be read as both the current "
                                            "and the voltage"):
        sb.Measurement.from_file(path, current_column="v", voltage_column="v")
    result = CliRunner().invoke(app, ["estimate", str(path), "--time-column", "i",
                                      "--current-column", "i", "--out",
                                      str(tmp_path / "o.csv")])
    assert isinstance(result.exception, sb.InputError)  # main() prints it in one line
    assert "both the time and the current" in str(result.exception)
    assert not (tmp_path / "o.csv").exists()


def _rows(count: int) -> list[str]:
    t = np.arange(float(count))
    v = 3.30 - 1e-4 * t
    return [f"{a:.1f},1.0,{b:.4f}" for a, b in zip(t, v, strict=True)]


HEADER = "Time [s],Current [A],Voltage [V]"


@pytest.mark.parametrize("cut", ["99.0,1.0,3.", "99.0,1.0", "99", "99.0,1.0,", "99.0,1.0,3.2e",
                                 "99.0,1.0,-", '99.0,"1.0'])
def test_a_cut_last_line_is_not_read_as_a_sample(tmp_path: Path, cut: str) -> None:
    path = tmp_path / "live.csv"
    rows = _rows(100)
    path.write_text("\n".join([HEADER, *rows[:-1], cut]))
    with pytest.warns(TelemetryWarning, match="last line has no line end and looks cut"):
        meas = sb.Measurement.from_file(path)
    assert meas.time.size == 99 and meas.voltage[-1] == 3.30 - 98e-4  # not 3.0 V at 99 s
    path.write_text("\n".join([HEADER, *rows]))  # complete, only the line end missing: kept
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert sb.Measurement.from_file(path).time.size == 100


@pytest.mark.parametrize("state", ["Discharge", "Charge", "Pause", "True", "None"])
def test_a_complete_last_row_ending_in_text_is_kept(tmp_path: Path, state: str) -> None:
    path = tmp_path / "steps.csv"
    path.write_text("\n".join([HEADER + ",Step", *(r + f",{state}" for r in _rows(50))]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert sb.Measurement.from_file(path).time.size == 50


@pytest.mark.parametrize("cut", ["99.0,1.0,3.", "99", "99.0,1.0,"])
def test_a_cut_last_line_in_chunks_is_left_for_the_resume(tmp_path: Path, cut: str) -> None:
    """In chunks as whole: the cut row is not estimated (it had been read as 3.0 V, or
    stopped the run as not a number); once the logger ends it, a resume estimates it and
    the output equals the whole file's."""
    path, out, ckpt = tmp_path / "live.csv", tmp_path / "o.csv", tmp_path / "c.json"
    rows = _rows(100)
    path.write_text("\n".join([HEADER, *rows[:-1], cut]))
    options = {"soc0": 0.5, "lam": -5.0, "mode": "paper"}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first = run_chunked(CELL, path, out, ckpt, chunk=30, options=options)
    assert first.rows == 99 and len(pd.read_csv(out)) == 99
    assert sum("looks cut" in str(w.message) for w in caught) == 1  # said once
    path.write_text("\n".join([HEADER, *rows]) + "\n")
    again = run_chunked(CELL, path, out, ckpt, chunk=30, options=options)
    assert again.rows == 100
    whole = sb.estimate(CELL, sb.Measurement.from_file(path), soc0=0.5)
    np.testing.assert_allclose(pd.read_csv(out)["Paper SOC"].to_numpy(), whole.soc, rtol=1e-12)


def test_a_finished_parquet_run_resumes_on_the_same_command(tmp_path: Path) -> None:
    """A Parquet file has no lines to count: the resume check reads its rows."""
    frame = pd.DataFrame({"Time [s]": np.arange(900.0), "Current [A]": np.ones(900),
                          "Voltage [V]": 3.3 - 1e-4 * np.arange(900.0)})
    path = tmp_path / "log.parquet"
    frame.to_parquet(path, compression="zstd")
    args = ["estimate", str(path), "--out", str(tmp_path / "o.csv"), "--checkpoint",
            str(tmp_path / "c.json"), "--chunk", "200"]
    for _ in range(2):
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 0, result.exception
    assert len(pd.read_csv(tmp_path / "o.csv")) == 900


@pytest.mark.parametrize("capacity", [0.0, -2.3, float("inf"), "2.3", True])
def test_an_experiment_s_capacity_must_be_a_positive_number(capacity: object) -> None:
    from types import SimpleNamespace

    experiment = SimpleNamespace(steps=[SimpleNamespace(value=1.0)], termination=None)
    with pytest.raises(sb.SocboundsError, match="capacity"):
        sb.Profile.from_experiment(experiment, capacity=capacity)  # type: ignore[arg-type]


@pytest.mark.slow
@pytest.mark.pybamm
def test_a_bpx_boolean_or_a_celsius_temperature_is_refused(tmp_path: Path) -> None:
    pytest.importorskip("pybamm")
    from test_ecosystem_objects import _bpx_file

    good = json.loads(_bpx_file(tmp_path / "good.json").read_text())
    boolean = json.loads(json.dumps(good))
    boolean["Parameterisation"]["Negative electrode"]["Diffusivity [m2.s-1]"] = True
    path = tmp_path / "bool.json"
    path.write_text(json.dumps(boolean))
    with pytest.raises(sb.ParameterError, match=r"Diffusivity \[m2.s-1\] is true, not a number"):
        sb.CellParameters.from_bpx(path)
    celsius = json.loads(json.dumps(good))
    celsius["Parameterisation"]["Cell"].update({"Ambient temperature [K]": 25.0,
                                                "Initial temperature [K]": 25.0,
                                                "Reference temperature [K]": 25.0})
    path = tmp_path / "celsius.json"
    path.write_text(json.dumps(celsius))
    with pytest.raises(sb.ParameterError, match=r"25 degC is 298\.15 K"):
        sb.CellParameters.from_bpx(path)


def test_a_charge_swing_beyond_the_first_rows_is_refused_in_chunks_too(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The whole-file check sees the whole record; chunks had only judged their first
    rows (a held-out review: a tiled record refused whole was estimated in chunks)."""
    import socbounds.signals.chunks as chunks

    monkeypatch.setattr(chunks, "CHECK_ROWS", 50)
    rows = 400
    time = 60.0 * np.arange(rows)
    frame = pd.DataFrame({"Time [s]": time, "Current [A]": np.full(rows, 10.0),
                          "Voltage [V]": 3.3 - 1e-4 * np.arange(rows)})
    path = tmp_path / "long.csv"
    frame.to_csv(path, index=False)
    with pytest.raises(sb.InputError, match="Ah between the record's fullest and emptiest"):
        sb.Measurement.from_file(path, cell=CELL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TelemetryWarning)
        with pytest.raises(sb.InputError, match=r"samples \d+ to \d+\): the current moves"):
            run_chunked(CELL, path, tmp_path / "o.csv", tmp_path / "c.json", chunk=100,
                        options={"soc0": 0.5, "lam": -5.0, "mode": "paper"})


@pytest.mark.parametrize("second", ["Current [A],Time [s],Voltage [V]",
                                    "Time [ms],Current [mA],Voltage [V]"])
def test_a_header_of_another_layout_mid_file_is_named(tmp_path: Path, second: str) -> None:
    """Logs of two layouts joined: the second header had been refused as 'not a number'
    (or read in the first layout's columns)."""
    rows = _rows(20)
    path = tmp_path / "joined.csv"
    path.write_text("\n".join([HEADER, *rows[:10], second, *rows[10:]]) + "\n")
    with pytest.raises(sb.InputError, match=r"line 12 is a header other than the file's"):
        sb.Measurement.from_file(path)


@pytest.mark.parametrize("header", ["Zeit [s],Strom [A],Spannung [V]",
                                    "Gesamtzeit [s],Strom [mA],Spannung [V]",
                                    "Temps total (s),Courant (A),Tension (V)",
                                    "Time [s],Temps [degC],Current [A],Voltage [V]"])
def test_german_and_french_headers_are_read(tmp_path: Path, header: str) -> None:
    """Digatron, BaSyTec and Neware-DE exports name their columns in German; a
    ``Temps`` beside ``Time`` in an English export is temperatures, not time."""
    scale = 1000.0 if "[mA]" in header else 1.0
    extra = "25," if "degC" in header else ""
    lines = [header] + [f"{t:.1f},{extra}{scale:g},{3.3 - 1e-4 * t:.4f}" for t in range(20)]
    path = tmp_path / "de.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    meas = sb.Measurement.from_file(path)
    np.testing.assert_array_equal(meas.current, np.ones(20))
    np.testing.assert_array_equal(meas.time, np.arange(20.0))


def test_a_record_of_another_cell_is_refused_not_estimated(tmp_path: Path) -> None:
    """A 4.2 V NCA record estimated with the default 3.6 V LiFePO4 cell (--cell forgotten)
    had been given cell SOC 0.97 for 0.14 with exit 0."""
    from socbounds.cell.ocp import graphite_chen2020, nca_kim2011

    nca = CELL.replace(ocp_n=graphite_chen2020(), ocp_p=nca_kim2011(), V_min=2.5, V_max=4.2)
    time = np.arange(0.0, 1200.0)
    run = sb.simulate(nca, sb.Profile(time, np.full(time.size, nca.Q_nom)), cell_soc0=0.9)
    path = tmp_path / "nca.csv"
    run.measure(seed=0).to_frame().to_csv(path, index=False)
    result = CliRunner().invoke(app, ["estimate", str(path), "--out", str(tmp_path / "o.csv")])
    assert isinstance(result.exception, sb.InputError)
    assert "outside the cell's window" in str(result.exception) and "--cell" in str(
        result.exception)
    assert not (tmp_path / "o.csv").exists()


def test_the_observer_settings_are_checked_before_the_file_is_read(tmp_path: Path) -> None:
    """A bad setting is said before a (long) file is read: here the file is garbage, and
    the setting's error comes first."""
    path = tmp_path / "garbage.csv"
    path.write_bytes(b"\x00\x01 not a table")
    for args, fragment in ((["--soc0", "1.5"], "soc0"), (["--lam", "-1e4"], "lam"),
                           (["--voltage-offset", "0.002"], "only to mode='certified'")):
        result = CliRunner().invoke(app, ["estimate", str(path), "--out",
                                          str(tmp_path / "o.csv"), *args])
        assert isinstance(result.exception, sb.SocboundsError), result.exception
        assert fragment in str(result.exception), (args, str(result.exception))


def test_chunk_without_a_checkpoint_is_said_not_ignored(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    path.write_text("\n".join([HEADER, *_rows(20)]) + "\n")
    result = CliRunner().invoke(app, ["estimate", str(path), "--chunk", "50", "--out",
                                      str(tmp_path / "o.csv")])
    assert isinstance(result.exception, sb.SocboundsError)
    assert "--chunk applies with --checkpoint" in str(result.exception)
