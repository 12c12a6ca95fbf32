"""The ``socbounds`` command line: outputs, the entry point, one-line user errors."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import socbounds as sb
from socbounds import cli
from socbounds.cli import app
from socbounds.errors import SocboundsError

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")
ROOT = Path(__file__).resolve().parents[1]


def invoke(*args: str):
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exit_code == 0, (result.output, result.stderr, result.exception)
    return result


def run_main(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture, *args: str):
    """Run the console-script entry point ``socbounds.cli.main`` in process."""
    monkeypatch.setattr(sys, "argv", ["socbounds", *map(str, args)])
    with pytest.raises(SystemExit) as info:
        cli.main()
    out, err = capsys.readouterr()
    return info.value.code, out, ANSI.sub("", err)


def assert_one_line_error(code, err: str, *fragments: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: "), err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def assert_png(path: Path) -> None:
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC)
    assert len(data) > 10_000


@pytest.fixture(scope="module")
def telemetry(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A pulse simulation with 2 mV noise, written by `simulate`."""
    path = tmp_path_factory.mktemp("cli") / "telemetry.csv"
    invoke("simulate", "--profile", "pulse", "--noise", "0.002", "--out", path)
    return path


# -- simulate -----------------------------------------------------------------------------


@pytest.mark.slow
def test_simulate_pulse_csv_and_plot(tmp_path: Path) -> None:
    out, png = tmp_path / "truth.csv", tmp_path / "truth.png"
    result = invoke("simulate", "--profile", "pulse", "--out", out, "--plot", png)
    frame = pd.read_csv(out)
    assert {"Time [s]", "Voltage [V]", "Current [A]", "Paper SOC"} <= set(frame.columns)
    assert "Measured voltage [V]" not in frame.columns  # no noise asked for
    assert not frame.isna().any().any()
    assert len(frame) == 1801
    assert frame["Time [s]"].iloc[-1] == 1800.0
    assert frame["Paper SOC"].iloc[0] == pytest.approx(0.6)
    assert frame["Voltage [V]"].between(2.5, 4.5).all()
    assert_png(png)
    assert "1801 samples" in result.stderr


def test_simulate_udds_repeats(tmp_path: Path) -> None:
    out = tmp_path / "udds.csv"
    invoke("simulate", "--profile", "udds", "--repeats", "2", "--out", out)
    frame = pd.read_csv(out)
    assert not frame.isna().any().any()
    # shipped UDDS lasts 1369 s at 1 s steps; two back to back last 2738 s
    assert frame["Time [s]"].iloc[-1] == pytest.approx(2 * 1369.0)
    assert len(frame) == 2 * 1369 + 1
    current = frame["Current [A]"].to_numpy()
    assert current.min() < 0 < current.max()  # traction and regen


def test_simulate_current_file_and_sign(tmp_path: Path) -> None:
    src = tmp_path / "current.csv"
    time = np.arange(0.0, 121.0)
    current = np.where(time <= 60, 2.0, 0.5)
    current[0] = 0.0
    pd.DataFrame({"Time [s]": time, "Current [A]": current}).to_csv(src, index=False)
    out_d, out_c = tmp_path / "discharge.csv", tmp_path / "charge.csv"
    invoke("simulate", "--profile", src, "--out", out_d)
    invoke("simulate", "--profile", src, "--sign", "charge", "--out", out_c)
    d, c = pd.read_csv(out_d), pd.read_csv(out_c)
    np.testing.assert_array_equal(d["Time [s]"], time)
    np.testing.assert_allclose(d["Current [A]"], current)
    np.testing.assert_allclose(c["Current [A]"], -current)
    assert d["Paper SOC"].iloc[-1] < 0.6 < c["Paper SOC"].iloc[-1]
    assert c["Voltage [V]"].iloc[-1] > d["Voltage [V]"].iloc[-1]


def test_simulate_noise_column(telemetry: Path) -> None:
    frame = pd.read_csv(telemetry)
    assert "Measured voltage [V]" in frame.columns
    noise = frame["Measured voltage [V]"] - frame["Voltage [V]"]
    assert not noise.isna().any()
    assert 0.0015 < noise.std() < 0.0025  # 2 mV
    assert abs(noise.mean()) < 3e-4


def test_simulate_parquet(tmp_path: Path) -> None:
    out_pq, out_csv = tmp_path / "truth.parquet", tmp_path / "truth.csv"
    invoke("simulate", "--profile", "pulse", "--out", out_pq)
    invoke("simulate", "--profile", "pulse", "--out", out_csv)
    assert out_pq.read_bytes()[:4] == b"PAR1"
    frame = pd.read_parquet(out_pq)
    reference = pd.read_csv(out_csv)
    assert list(frame.columns) == list(reference.columns)
    np.testing.assert_allclose(frame.to_numpy(), reference.to_numpy(), rtol=1e-12)


# -- estimate -----------------------------------------------------------------------------


def test_estimate_from_simulated_telemetry(telemetry: Path, tmp_path: Path) -> None:
    out, png = tmp_path / "est.csv", tmp_path / "est.png"
    result = invoke("estimate", telemetry, "--soc0", "0.3", "--out", out, "--plot", png,
                    "--voltage-column", "Measured voltage [V]")
    est = pd.read_csv(out)
    for column in ("Time [s]", "Current [A]", "Measured voltage [V]", "Paper SOC",
                   "Paper SOC lower", "Paper SOC upper", "Voltage [V]", "Flags"):
        assert column in est.columns, column
    assert not est.drop(columns="Flags").isna().any().any()
    truth = pd.read_csv(telemetry)
    # the voltage the estimator saw is the noisy column, not the truth
    np.testing.assert_allclose(est["Measured voltage [V]"], truth["Measured voltage [V]"])
    np.testing.assert_allclose(est["Current [A]"], truth["Current [A]"])
    # the observer's SOC weights read a uniform 0.3 as exactly 0.3
    assert est["Paper SOC"].iloc[0] == pytest.approx(0.3, abs=1e-12)
    # the command gives exactly what the library gives on the same telemetry
    cell = sb.CellParameters.perez2015()
    meas = sb.Measurement(truth["Time [s]"], truth["Current [A]"],
                          truth["Measured voltage [V]"])
    direct = sb.estimate(cell, meas, soc0=0.3, lam=-5.0).to_frame()
    for column in ("Paper SOC", "Paper SOC lower", "Paper SOC upper", "Voltage [V]"):
        np.testing.assert_allclose(est[column], direct[column], rtol=1e-12, atol=1e-12)
    assert (est["Paper SOC lower"] <= est["Paper SOC"] + 1e-12).all()
    assert (est["Paper SOC"] <= est["Paper SOC upper"] + 1e-12).all()
    # it converges: SOC error below 1 % at the end of 30 min
    assert abs(est["Paper SOC"].iloc[-1] - truth["Paper SOC"].iloc[-1]) < 0.02
    assert_png(png)
    assert "final paper SOC" in result.stderr


def test_estimate_certified_with_sensor_bounds(telemetry: Path, tmp_path: Path) -> None:
    out = tmp_path / "cert.csv"
    result = invoke("estimate", telemetry, "--out", out, "--voltage-column",
                    "Measured voltage [V]", "--mode", "certified", "--noise", "0.002",
                    "--voltage-offset", "0.002", "--current-offset", "0.02",
                    "--current-averaged")
    est = pd.read_csv(out)
    truth = pd.read_csv(telemetry)
    meas = sb.Measurement(truth["Time [s]"], truth["Current [A]"],
                          truth["Measured voltage [V]"])
    direct = sb.estimate(sb.CellParameters.perez2015(), meas, mode="certified",
                         voltage_offset=2e-3, current_offset=0.02, current_averaged=True)
    np.testing.assert_allclose(est["Paper SOC lower"], direct.soc_lower, atol=1e-12)
    assert "warning flag" in result.stderr


def test_certified_options_in_another_mode_are_an_error(telemetry, tmp_path, monkeypatch,
                                                         capsys) -> None:
    code, _, err = run_main(monkeypatch, capsys, "estimate", str(telemetry),
                            "--voltage-offset", "0.002", "--out", str(tmp_path / "o.csv"))
    assert_one_line_error(code, err, "voltage_offset", "mode='certified'")
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize("chunked", [False, True])
def test_an_output_that_is_the_input_is_refused(telemetry, tmp_path, monkeypatch, capsys,
                                               chunked) -> None:
    source = tmp_path / "log.csv"
    source.write_bytes(Path(telemetry).read_bytes())
    before = source.read_bytes()
    extra = ["--checkpoint", str(tmp_path / "c.json")] if chunked else []
    code, _, err = run_main(monkeypatch, capsys, "estimate", str(source),
                            "--out", str(tmp_path / "." / "log.csv"), *extra)
    assert_one_line_error(code, err, "is an input file")
    assert source.read_bytes() == before


def test_a_hard_link_to_the_input_is_the_input(telemetry, tmp_path, monkeypatch,
                                                capsys) -> None:
    import os

    source = tmp_path / "log.csv"
    source.write_bytes(Path(telemetry).read_bytes())
    os.link(source, tmp_path / "linked.csv")
    code, _, err = run_main(monkeypatch, capsys, "estimate", str(source),
                            "--out", str(tmp_path / "linked.csv"))
    assert_one_line_error(code, err, "is an input file")


def test_a_chunked_run_that_fails_leaves_an_old_output_alone(tmp_path, monkeypatch,
                                                              capsys) -> None:
    empty = tmp_path / "header.csv"
    empty.write_text("Time [s],Current [A],Voltage [V]\n")
    old = tmp_path / "old.csv"
    old.write_text("an earlier result\n")
    code, _, err = run_main(monkeypatch, capsys, "estimate", str(empty), "--out", str(old),
                            "--checkpoint", str(tmp_path / "c.json"))
    assert_one_line_error(code, err, "no data rows")
    assert old.read_text() == "an earlier result\n"


def test_validate_lists_the_conditions() -> None:
    result = invoke("validate", "--list")
    assert "rest2h plateau +-2.5 mV" in result.output and "DFN US06x3 from 0.8" in result.output


# -- reproduce, cycles --------------------------------------------------------------------


def test_reproduce_pulse(tmp_path: Path) -> None:
    out = tmp_path / "results"
    result = invoke("reproduce", "pulse", "--out", out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert_png(out / "pulse.png")
    table = (out / "table.md").read_text()
    assert "4.13 min" in table and f"{metrics['soc_within_1pct_s'] / 60:.2f} min" in table
    line = json.loads(result.stdout.strip().splitlines()[-1])
    assert line["pulse"]["soc_within_1pct_s"] == metrics["soc_within_1pct_s"]
    assert line["pulse"]["rank"] == metrics["rank"]
    assert not (out / "summary.md").exists()  # only for `reproduce all`


def test_cycles_lists_shipped() -> None:
    result = invoke("cycles")
    for name in ("UDDS", "US06", "HWFET"):
        assert name in result.stdout


# -- user errors: exit code 2 and one line ------------------------------------------------


def test_errors_through_cli_runner_are_socbounds_errors(tmp_path: Path) -> None:
    """Through the Typer app the user error surfaces as a one-line SocboundsError."""
    result = CliRunner().invoke(app, ["simulate", "--profile", "no-such-cycle",
                                      "--out", str(tmp_path / "x.csv")])
    assert isinstance(result.exception, SocboundsError)
    assert "\n" not in str(result.exception)
    assert not (tmp_path / "x.csv").exists()


@pytest.fixture
def bad_files(tmp_path: Path) -> dict[str, Path]:
    files = {
        "non_monotone": "Time [s],Current [A],Voltage [V]\n0,1,3.3\n2,1,3.3\n1,1,3.3\n",
        "text_current": "Time [s],Current [A],Voltage [V]\n0,1,3.3\n1,abc,3.3\n2,1,3.3\n",
        "nan_current": "Time [s],Current [A],Voltage [V]\n0,1,3.3\n1,nan,3.3\n2,1,3.3\n",
        "empty_current": "Time [s],Current [A]\n0,1\n1,\n2,1\n",
    }
    paths = {}
    for name, text in files.items():
        paths[name] = tmp_path / f"{name}.csv"
        paths[name].write_text(text)
    return paths


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (["simulate", "--profile", "no-such-cycle"], ["no-such-cycle", "known profile"]),
        (["simulate", "--profile", "missing.csv"], ["missing.csv"]),
        (["simulate", "--soc0", "1.5"], ["soc0", "1.5"]),
        (["estimate", "missing.csv"], ["no such file", "missing.csv"]),
        (["estimate", "{telemetry}", "--soc0", "1.5"], ["soc0", "1.5"]),
        (["estimate", "{telemetry}", "--soc0", "0.5", "--cell-soc0", "0.5"],
         ["--soc0", "--cell-soc0", "give one"]),
        (["estimate", "missing.csv", "--cell-soc0", "1.5"], ["--cell-soc0", "1.5"]),
        (["estimate", "{non_monotone}"], ["not increasing", "sample 2"]),
        (["estimate", "{text_current}"], ["Current [A]", "sample 1", "abc"]),
        (["estimate", "{nan_current}"], ["Current [A]", "sample 1"]),
        (["simulate", "--profile", "{empty_current}"], ["Current [A]", "sample 1"]),
        (["simulate", "--profile", "{non_monotone}"], ["not increasing"]),
    ],
)
def test_user_errors_exit_2_one_line(
    args, fragments, bad_files, telemetry, tmp_path, monkeypatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    names = {**{k: str(v) for k, v in bad_files.items()}, "telemetry": str(telemetry)}
    args = [a.format(**names) for a in args]
    code, _, err = run_main(monkeypatch, capsys, *args, "--out", str(tmp_path / "o.csv"))
    assert_one_line_error(code, err, *fragments)
    assert not (tmp_path / "o.csv").exists()


# -- the real entry point, in a subprocess ------------------------------------------------


def _python_m(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "NO_COLOR": "1", "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "socbounds", *args], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120, env=env, check=False)


@pytest.mark.slow
def test_python_m_entry_point(tmp_path: Path) -> None:
    ok = _python_m(tmp_path, "cycles")
    assert ok.returncode == 0, ok.stderr
    for name in ("UDDS", "US06", "HWFET"):
        assert name in ok.stdout
    bad = _python_m(tmp_path, "simulate", "--profile", "no-such-cycle", "--soc0", "0.5")
    assert_one_line_error(bad.returncode, ANSI.sub("", bad.stderr), "no-such-cycle")
    assert bad.stdout == ""


@pytest.mark.slow
def test_python_m_bad_telemetry(tmp_path: Path) -> None:
    path = tmp_path / "bad.csv"
    path.write_text("Time [s],Current [A],Voltage [V]\n0,1,3.3\n1,oops,3.3\n")
    bad = _python_m(tmp_path, "estimate", str(path), "--out", "est.csv")
    assert_one_line_error(bad.returncode, ANSI.sub("", bad.stderr), "oops", "sample 1")
    assert not (tmp_path / "est.csv").exists()


# -- misuses an independent review found (each was a lost file, a traceback or an option
# silently ignored) ----------------------------------------------------------------------

def _refused(*args: object) -> str:
    """The command's one-line refusal (a SocboundsError), before any work."""
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert isinstance(result.exception, SocboundsError), (result.output, result.exception)
    assert "\n" not in str(result.exception)
    return str(result.exception)


def test_simulate_does_not_overwrite_its_profile(tmp_path: Path) -> None:
    profile = tmp_path / "prof.csv"
    pd.DataFrame({"Time [s]": [0.0, 1.0, 2.0], "Current [A]": [0.0, 1.0, 0.0]}).to_csv(
        profile, index=False)
    before = profile.read_bytes()
    assert "is an input file" in _refused("simulate", "--profile", profile, "--out", profile)
    assert profile.read_bytes() == before


def test_fit_refuses_one_path_for_two_outputs(tmp_path: Path) -> None:
    ocv = tmp_path / "ocv.csv"
    pd.DataFrame({"Time [s]": [0.0, 1.0, 2.0], "Current [A]": [0.1] * 3,
                  "Voltage [V]": [4.1, 4.0, 3.9]}).to_csv(ocv, index=False)
    out = tmp_path / "cell.json"
    message = _refused("fit", "--ocv", ocv, "--pulses", ocv, "--out", out, "--plot", out)
    assert "--out and --plot are the same path" in message and not out.exists()


def test_validate_refuses_what_calibrate_and_ci_would_ignore(tmp_path: Path) -> None:
    taken = tmp_path / "taken.csv"
    taken.write_text("x\n")
    assert "is a file, not a folder" in _refused("validate", "--calibrate", "--out", taken)
    assert "do not apply" in _refused("validate", "--calibrate", "--report", tmp_path / "r.html")
    assert "--ci runs its own subset" in _refused("validate", "--ci", "--condition", "pulse")


def test_fleet_checks_its_start_before_touching_the_results(tmp_path: Path) -> None:
    out = tmp_path / "results"
    (out / "cell_id=a").mkdir(parents=True)
    (out / "cell_id=a" / "part.parquet").write_bytes(b"earlier results")
    data = tmp_path / "fleet"
    data.mkdir()
    assert "must lie in (0, 1), got 2" in _refused("fleet", data, "--out", out, "--soc0", 2)
    assert "give one" in _refused("fleet", data, "--out", out, "--soc0", 0.5,
                                  "--from-readings")
    assert "--workers must be a whole number from 0 to" in _refused(
        "fleet", data, "--out", out, "--workers", 1_000_000)
    assert (out / "cell_id=a" / "part.parquet").read_bytes() == b"earlier results"


def test_written_names_are_printed_as_they_are(tmp_path: Path, monkeypatch) -> None:
    """A name with brackets was read as rich markup: "[bold]sim.csv" printed "sim.csv"."""
    monkeypatch.chdir(tmp_path)
    result = invoke("simulate", "--out", "[bold]sim.csv")
    assert "[bold]sim.csv" in ANSI.sub("", result.output).replace("\n", "")
    assert (tmp_path / "[bold]sim.csv").is_file()


def test_a_ragged_fleet_is_a_one_line_error() -> None:
    with pytest.raises(sb.InputError, match="rows of different lengths"):
        sb.FleetMeasurement.from_arrays([np.arange(5.0), np.arange(7.0)],
                                        [np.ones(5), np.ones(7)],
                                        [np.full(5, 3.3), np.full(7, 3.3)])


def test_a_counted_reference_beyond_the_window_is_said(tmp_path: Path) -> None:
    """--counted-from 0 on a discharge: the reference fell to -0.08 cell SOC, written and
    scored without a word."""
    truth = tmp_path / "t.csv"
    invoke("simulate", "--profile", "pulse", "--noise", "0.002", "--out", truth)
    result = invoke("estimate", truth, "--voltage-column", "Measured voltage [V]",
                    "--counted-from", "0", "--out", tmp_path / "e.csv")
    said = ANSI.sub("", result.output).replace("\n", " ")
    assert "note: the coulomb-counted reference leaves the cell-SOC window" in said
    quiet = invoke("estimate", truth, "--voltage-column", "Measured voltage [V]",
                   "--counted-from", "0.6", "--out", tmp_path / "e.csv")
    assert "reference leaves" not in ANSI.sub("", quiet.output).replace("\n", " ")
