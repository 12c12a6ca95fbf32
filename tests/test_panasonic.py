"""A real cell, end to end (Panasonic 18650PF, Kollmeyer 2018, CC BY 4.0).

Fit on the characterisation tests only, then the certified estimate of one drive
cycle (US06, the shortest and the hardest: peaks of 7C) from cell SOC 0.5, scored
against ``1 + Ah/Q_C20`` after 10 minutes: the issue's "must" levels. Reads the data
from ``../shared/data`` (:func:`socbounds.studies.shared_data.find_shared_data`) and
skips without it: the data is not part of the repository.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import socbounds as sb
from socbounds.studies import panasonic
from socbounds.studies.shared_data import find_shared_data

CYCLE = "US06"


@pytest.fixture(scope="module")
def folder():
    shared = find_shared_data()
    if shared is None or not (shared / panasonic.DATASET / panasonic.OCV_FILE).is_file():
        pytest.skip("Kollmeyer's Panasonic 18650PF data (../shared/data/panasonic-18650pf/25degC)"
                    " is absent: skipped")
    return shared / panasonic.DATASET


@pytest.fixture(scope="module")
def study(folder):
    return panasonic.run_panasonic(folder, cycles=(CYCLE,))


@pytest.mark.slow
def test_fit_uses_the_characterisation_tests_only(study) -> None:
    fit = study["fit"]
    report = fit.report
    print("\n" + panasonic.summary_text(report))
    # the cell's SOC window is the C/20 discharge: 0 % at V_min, 100 % at V_max
    assert sb.ReducedModel(fit.cell).capacity_window() == pytest.approx(fit.cell.Q_nom, rel=1e-9)
    assert 2.8 < fit.cell.Q_nom < 3.2
    assert report["ocv"]["rms_V"] < 5e-3
    assert report["pulses"]["rms_V"] < 0.03
    assert report["check"] is not None  # the 1C discharge, simulated, not fitted
    assert set(report["parameters"]) == {"x100", "Q_n", "y100", "Q_p", "R_f", "k_n", "k_p", "tau"}
    # the certified model from the characterisation tests: the HPPC test's charge axis
    # aligned to the C/20 test's explains its rests better than the raw counter, the
    # mismatch widens q, and the band is the HPPC residual's (not a drive cycle's)
    rest, u = report["rest_check"], fit.uncertainty
    assert rest["aligned_rms_V"] < rest["rms_V"]
    assert u.q[1] - 1.0 == pytest.approx(max(1e-3, abs(rest["aligned_charge_scale"] - 1.0)))
    assert u.voltage_band == rest["model_error_band_V"]
    assert fit.estimate_options(0.5)["uncertainty"].model_error_voltage == u.voltage_band


@pytest.mark.slow
def test_one_drive_cycle_meets_the_must_levels(study) -> None:
    m = study["cycles"][CYCLE]["metrics"]
    print(f"\n{CYCLE}: " + json.dumps({k: v for k, v in m.items() if not k.startswith(("must",
                                                                                  "aim"))}))
    assert m["rmse"] <= panasonic.MUST["rmse"]
    assert m["coverage"] >= panasonic.MUST["coverage"]
    assert m["mean_width"] <= panasonic.MUST["mean_width"]
    assert m["must_rmse"] and m["must_coverage"] and m["must_width"]


@pytest.mark.slow
def test_reference_and_outputs(study, tmp_path) -> None:
    result = study["cycles"][CYCLE]
    meas, ref = result["measurement"], result["reference"]
    # 1 + Ah/Q_C20 with the tester's counter (positive on charge in the file)
    assert ref[0] == 1.0 and 0.0 < ref[-1] < 0.3
    assert np.all(np.diff(meas.time) > 0)
    paths = panasonic.write_panasonic(study, tmp_path)
    assert sb.CellParameters.load(paths["cell"]) == study["fit"].cell
    assert paths[CYCLE].read_bytes()[:4] == b"\x89PNG"
    table = paths["table"].read_text()
    assert "Kollmeyer" in table and CYCLE in table


@pytest.mark.slow
def test_study_page_numbers_equal_the_json(study, tmp_path) -> None:
    """`reproduce panasonic --report`: the page's per-cycle numbers are panasonic.json's."""
    from _report_data import page_metrics
    from socbounds.studies.report import panasonic_report

    paths = panasonic.write_panasonic(study, tmp_path)
    saved = json.loads(paths["json"].read_text())
    html = panasonic_report(study).write(tmp_path / "panasonic.html").read_text()
    shown = page_metrics(html)
    for key in ("rmse", "coverage", "mean_width"):
        assert shown[f"cycles.{CYCLE}.{key}"] == saved["cycles"][CYCLE][key], key
    for section in (CYCLE, "coulomb-counted reference", "OCV fit", "Pulse fits",
                    "Fitted parameters", "Temperature [degC]"):
        assert section in html, section
