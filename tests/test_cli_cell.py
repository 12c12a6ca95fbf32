"""``socbounds estimate --cell cell.json --cell-soc0 ...`` and the fit command's errors (quick)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.io import savemat
from typer.testing import CliRunner

import socbounds as sb
from socbounds.cli import app
from socbounds.studies.fitting.uncertainty import UncertaintyModel, estimate_options


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("cli")
    cell = sb.CellParameters.perez2015()
    truth = sb.simulate(cell, sb.Profile.pulse(duration=1200.0), soc0=0.5)
    record = folder / "record.mat"
    savemat(record, {"meas": {"Time": truth.time, "Current": -truth.current,
                              "Voltage": truth.voltage}})
    model = UncertaintyModel(eps=(0.9, 1.1), q=(0.99, 1.01), gamma=(0.99, 1.01),
                             noise_std=1e-3, lam=-12.0, voltage_band=0.01,
                             observer_error=0.02, ocv_error=1e-3, current_gain=1e-3,
                             confidence=0.997, calibrated=(0.1, 1.0))
    fitted = cell.save(folder / "cell.json", uncertainty=model.to_dict(), fit={})
    plain = cell.save(folder / "plain.json")
    return {"record": record, "fitted": fitted, "plain": plain, "folder": folder,
            "model": model, "truth": truth}


def _run(*args: object) -> object:
    return CliRunner().invoke(app, [str(a) for a in args])


def test_estimate_uses_the_cell_file_and_its_uncertainty(files) -> None:
    out = files["folder"] / "est.csv"
    result = _run("estimate", files["record"], "--cell", files["fitted"], "--sign", "charge",
                  "--cell-soc0", "0.5", "--mode", "certified", "--out", out)
    assert result.exit_code == 0, result.output
    frame = pd.read_csv(out)
    cell = sb.CellParameters.perez2015()
    meas = sb.Measurement(files["truth"].time, files["truth"].current, files["truth"].voltage)
    direct = sb.estimate(cell, meas, mode="certified",
                         **estimate_options(files["model"], cell, cell_soc0=0.5))
    assert direct.lam == -12.0
    for column, values in (("Cell SOC", direct.cell_soc), ("Cell SOC lower",
                           direct.cell_soc_lower), ("Cell SOC upper", direct.cell_soc_upper)):
        np.testing.assert_allclose(frame[column], values, rtol=1e-12, atol=1e-12)
    assert "final cell SOC" in result.output or "final cell SOC" in (result.stderr or "")


def test_a_cell_file_without_uncertainty_uses_the_defaults(files) -> None:
    out = files["folder"] / "plain.csv"
    result = _run("estimate", files["record"], "--cell", files["plain"], "--sign", "charge",
                  "--cell-soc0", "0.4", "--out", out)
    assert result.exit_code == 0, result.output
    cell = sb.CellParameters.perez2015()
    soc0 = float(sb.ReducedModel(cell).paper_soc(0.4))
    meas = sb.Measurement(files["truth"].time, files["truth"].current, files["truth"].voltage)
    direct = sb.estimate(cell, meas, soc0=soc0)
    np.testing.assert_allclose(pd.read_csv(out)["Paper SOC"], direct.soc, rtol=1e-12)


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["estimate", "{record}", "--sign", "charge", "--cell-soc0", "1.5"], "--cell-soc0"),
        (["estimate", "{record}", "--sign", "charge", "--cell", "missing.json"],
         "no such cell file"),
        (["estimate", "{record}"], "--sign charge"),
        (["fit", "--ocv", "missing.mat", "--pulses", "{record}"], "no such file"),
        # outputs are checked before the fit (which takes minutes on a real cell)
        (["fit", "--ocv", "{record}", "--pulses", "{record}", "--report", "/proc/fit.html"],
         "--report"),
        (["fit", "--ocv", "{record}", "--pulses", "{record}", "--out", "cell.txt"], "--out"),
    ],
)
def test_errors_are_one_line(files, args: list[str], fragment: str) -> None:
    result = _run(*[a.format(record=files["record"]) for a in args])
    assert result.exit_code != 0
    assert isinstance(result.exception, sb.SocboundsError)
    assert fragment in str(result.exception) and "\n" not in str(result.exception)
