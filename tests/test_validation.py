"""The coverage study: its condition matrix, the sampled hull, and the CI subset."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import socbounds as sb
from socbounds.studies import validation as va

CELL = sb.CellParameters.perez2015()
ROOT = Path(__file__).resolve().parents[1]


def test_matrix_covers_the_issue_conditions() -> None:
    names = {c.name for c in va.MATRIX}
    profiles = {c.profile for c in va.MATRIX}
    assert {"pulse", "UDDSx2", "US06x3", "SC04x4", "LA92x2", "DC1", "DC2", "const1C",
            "rest2h"} <= profiles
    assert {c.sampling for c in va.MATRIX} == {"1Hz", "0.1Hz", "0.1Hz-averaged"}
    assert {c.noise_std for c in va.MATRIX} == {2e-3, 5e-3}
    assert {c.lam for c in va.MATRIX} == {-2.0, -5.0, -10.0}
    dfn = {(c.profile, c.dfn_soc0) for c in va.MATRIX if c.truth == "dfn"}
    assert dfn == {("UDDSx2", 0.6), ("UDDSx2", 0.8), ("US06x3", 0.6), ("US06x3", 0.8)}
    assert set(va.CI_SUBSET) <= names
    groups = {c.group for c in va.MATRIX}
    assert {c.group for c in va.select(va.CI_SUBSET)} == groups - {"profiles"} | {"profiles"}
    with pytest.raises(sb.SocboundsError, match="unknown condition"):
        va.select(["nope"])


def test_true_initial_soc_spans_the_range_and_redraws_are_counted() -> None:
    condition = va.select(["pulse"])[0]
    profile = va.load_profile("pulse", CELL)
    rng = np.random.default_rng(0)
    trials = [va.make_trial(CELL, condition, profile, rng, k) for k in range(12)]
    socs = np.array([t.soc0 for t in trials])
    window = sb.ReducedModel(CELL).soc_window
    assert socs.min() < 0.3 and socs.max() > 0.7
    assert np.all((socs >= window[0]) & (socs <= 0.99))
    assert all(t.redraws >= 0 for t in trials)
    # sensor errors drawn within their bounds
    for t in trials:
        assert abs(t.sensors["voltage_offset"]) <= condition.voltage_offset
        assert abs(t.sensors["voltage_gain"]) <= condition.voltage_gain


def test_sampled_hull_run_is_the_observer_on_the_corrected_log() -> None:
    truth = sb.simulate(CELL, sb.Profile.pulse(CELL.Q_nom, duration=300.0), 0.5)
    meas = truth.measure(noise_std=2e-3, seed=1)
    unc = sb.UncertaintyModel(voltage_offset=2e-3)
    r = {"eps": 1.05, "q": 0.95, "gamma": 1.04, "delta": 1.6, "voltage_offset": 1e-3,
         "voltage_gain": 0.0, "current_offset": 0.01, "model_error": 0.0}
    run = va.sampled_hull(CELL, meas, [r], unc)[0]
    corrected = sb.Measurement(meas.time, 0.95 * meas.current + 0.01, meas.voltage - 1e-3)
    direct = sb.estimate(CELL, corrected, soc0=0.3,
                         theta={"eps": 1.05, "gamma": 1.04, "delta": 1.6})
    np.testing.assert_allclose(run, direct.soc, atol=1e-9)


def test_averaged_log_averages_the_current_over_each_interval() -> None:
    t = np.arange(31, dtype=float)
    current = np.arange(31, dtype=float)
    rows, logged = va._resample(t, current, current, "0.1Hz-averaged")
    np.testing.assert_array_equal(rows, [0, 10, 20, 30])
    np.testing.assert_allclose(logged, [0.0, 5.5, 15.5, 25.5])
    rows, logged = va._resample(t, current, current, "0.1Hz")
    np.testing.assert_allclose(logged, [0, 10, 20, 30])


@pytest.mark.slow
def test_ci_subset_certified_coverage(tmp_path) -> None:
    """One fixed-seed trial of each CI condition: certified coverage >= 0.99 in each."""
    result = va.run_validation(va.select(va.CI_SUBSET, trials=1), hull_samples=16)
    print("\n" + va.validation_table(result))
    ran = [n for n, e in result.conditions.items() if "summary" in e]
    assert "rest2h plateau +-2.5 mV" in ran and "UDDSx2 0.1 Hz averaged" in ran
    for name, entry in result.conditions.items():
        if "summary" not in entry:
            print(f"{name}: skipped ({entry['skipped']})")
            continue
        certified = entry["summary"]["certified"]
        assert certified["coverage"] >= 0.99, name
        assert np.isfinite(certified["width_ratio_to_sampled_hull"])
    paths = va.write_validation(result, tmp_path)
    data = json.loads(paths["json"].read_text())
    assert set(data["conditions"]) == set(va.CI_SUBSET)
    assert paths["figure"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_readme_table_is_the_committed_study() -> None:
    """The README's coverage table is ``validation_table`` of ``docs/validation.json``."""
    data = json.loads((ROOT / "docs" / "validation.json").read_text())
    result = va.ValidationResult(conditions=data["conditions"], settings=data["settings"])
    rows = [line for line in va.validation_table(result).splitlines() if line.startswith("| ")]
    readme = (ROOT / "README.md").read_text()
    for row in rows:
        assert row in readme, row
    assert set(data["conditions"]) == {c.name for c in va.MATRIX}
