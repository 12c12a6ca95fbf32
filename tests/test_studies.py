"""Beyond the paper: the estimator on the paper's measured cell voltage."""

from __future__ import annotations

import json

import numpy as np
import pytest

import socbounds as sb
from conftest import recomputed_coverage
from socbounds.cell.parameters import FARADAY
from socbounds.studies.measured import run_measured
from socbounds.studies.reporting import summarise_study, write_study


@pytest.fixture(scope="module")
def measured():
    from conftest import shared_data_path

    path = shared_data_path("paper-currents", "UDDSx2.csv")
    return run_measured(path)


@pytest.mark.slow
def test_measured_study_reports_every_mode(measured) -> None:
    summary = summarise_study(measured)
    assert set(summary["modes"]) == {"paper", "hull", "certified"}
    for mode, m in summary["modes"].items():
        print(f"\n{mode}: RMS {m['rmse_after_10min']:.4f}, inside "
              f"{m['coverage_after_10min']:.3f}, width {m['mean_width_after']:.3f}")
        assert m["coverage_after_10min"] == recomputed_coverage(measured, mode)
        assert np.isfinite(m["rmse_after_10min"])
    # the certified interval is wider and contains the reference at least as often
    modes = summary["modes"]
    assert modes["certified"]["mean_width_after"] > modes["hull"]["mean_width_after"]
    assert modes["certified"]["coverage_after_10min"] >= modes["hull"]["coverage_after_10min"]


@pytest.mark.slow
def test_reference_is_coulomb_counting_from_the_rest_voltage(measured) -> None:
    cell = sb.CellParameters.perez2015()
    x0 = measured["initial_paper_soc_from_ocv"]
    assert float(sb.ReducedModel(cell).ocv(x0)) == pytest.approx(
        measured["initial_rest_voltage_V"], abs=1e-8)
    est = measured["results"]["hull"]["estimate"]
    charge = np.sum(est.current[1:] * np.diff(est.time))
    drop = measured["truth"][0] - measured["truth"][-1]
    assert drop == pytest.approx(charge / (FARADAY * cell.anode_capacity), rel=1e-12)


def test_measured_study_needs_the_data(tmp_path) -> None:
    with pytest.raises(sb.SocboundsError, match="UDDSx2"):
        run_measured(tmp_path / "missing.csv")


@pytest.mark.slow
def test_study_files(measured, tmp_path) -> None:
    paths = write_study(measured, "measured", tmp_path)
    assert paths["figure"].read_bytes()[:4] == b"\x89PNG"
    table = paths["table"].read_text()
    for mode in ("paper", "hull", "certified"):
        assert f"| {mode} |" in table
    saved = json.loads(paths["json"].read_text())
    assert set(saved["modes"]) == {"paper", "hull", "certified"}
