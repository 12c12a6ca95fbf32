"""Model mismatch: the estimator on voltage simulated by PyBaMM's DFN of the same cell.

The DFN (electrolyte transport, particles distributed across each electrode) is the
true cell on UDDS x2 (the paper's current from ``../shared/data`` when present, else
the built-in substitute); the observer is built on the SPM. The study must run, its
truth must conserve charge, and the estimate must stay sane under the mismatch.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybamm")

from conftest import SHARED_DATA, recomputed_coverage
from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.studies import paper as ex
from socbounds.studies.mismatch import run_dfn_mismatch
from socbounds.studies.reporting import summarise_study
from socbounds.studies.scoring import COMPARED_MODES

pytestmark = [pytest.mark.pybamm, pytest.mark.slow]

#: PyBaMM's Faraday constant (CODATA); the DFN's lithium balance uses it
FARADAY_CODATA = 96485.33212


@pytest.fixture(scope="module")
def study() -> dict:
    """``run_dfn_mismatch()`` on the paper's UDDSx2 current, or on the substitute."""
    paper = SHARED_DATA / "paper-currents" / "UDDSx2.csv"
    with pytest.MonkeyPatch.context() as mp:
        if paper.is_file():
            mp.setenv("SOCBOUNDS_SHARED_DATA", str(SHARED_DATA))
        else:  # a fresh clone: the built-in EPA UDDS x2 through the vehicle model
            mp.setattr(ex, "find_shared_data", lambda: None)
        return run_dfn_mismatch()


def test_study_runs_and_reports_the_voltage_mismatch(study: dict) -> None:
    print(f"\nprofile {study['profile']}: {study['profile_source']}; "
          f"DFN solve {study['dfn_solve_s']:.1f} s")
    if (SHARED_DATA / "paper-currents" / "UDDSx2.csv").is_file():
        assert study["profile"] == "UDDSx2"
    time, truth = study["time"], study["truth"]
    assert truth.shape == time.shape and time.size > 1000
    assert np.all(np.isfinite(truth))
    assert truth[0] == pytest.approx(defaults.PLANT_SOC0, abs=1e-9)
    dv = study["voltage_dfn_minus_spm_mV"]
    print(f"DFN - SPM voltage: RMS {dv['rms']:.3f} mV, max {dv['max']:.3f} mV")
    assert np.isfinite(dv["rms"]) and np.isfinite(dv["max"])
    # a real but moderate mismatch: electrolyte and distribution effects of mV size
    assert 0.1 < dv["rms"] <= dv["max"] < 100.0
    for mode in COMPARED_MODES:
        est = study["results"][mode]["estimate"]
        for arr in (est.soc, est.soc_lower, est.soc_upper, est.voltage):
            assert np.all(np.isfinite(arr)), mode


def test_soc_error_and_coverage_per_mode(study: dict) -> None:
    assert set(study["results"]) == set(COMPARED_MODES)
    print()
    for mode in COMPARED_MODES:
        m = study["results"][mode]["metrics"]
        print(f"{mode:>9}: SOC RMSE after 10 min {m['rmse_after_10min']:.4f}, "
              f"coverage after 10 min {m['coverage_after_10min']:.3f}, "
              f"first within 1 % at {m['soc_within_1pct_s']} s, "
              f"mean width {m['mean_width_after']}")
        assert np.isfinite(m["rmse_after_10min"]) and m["rmse_after_10min"] < 0.2
        assert m["coverage_after_10min"] == recomputed_coverage(study, mode)
    summary = summarise_study(study)
    assert set(summary["modes"]) == set(COMPARED_MODES)
    assert "truth" not in summary and "voltage_dfn_minus_spm_mV" in summary


def test_dfn_truth_conserves_charge(study: dict) -> None:
    """Bulk anode stoichiometry drop = int I dt / (F eps_s_n L_n A c_max_n), within 1 %."""
    cell = CellParameters.perez2015()
    est = study["results"]["hull"]["estimate"]
    time, current, truth = est.time, est.current, study["truth"]
    # sample k's current flows over (t_{k-1}, t_k]
    charge = np.concatenate([[0.0], np.cumsum(current[1:] * np.diff(time))])
    expected = charge / (FARADAY_CODATA * cell.anode_capacity)
    drop = truth[0] - truth
    print(f"\nbulk anode stoichiometry drop {drop[-1]:.6f}, int I dt / (F Q_n) "
          f"{expected[-1]:.6f}; worst sample {np.max(np.abs(drop - expected)):.2e}")
    assert abs(expected[-1]) > 0.05
    assert drop[-1] == pytest.approx(expected[-1], rel=1e-2)
    assert np.max(np.abs(drop - expected)) < 1e-2 * np.max(np.abs(expected))
