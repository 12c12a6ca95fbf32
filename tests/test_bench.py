"""``socbounds bench``: the short form runs and reports; speed itself is never asserted."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from socbounds import CellParameters
from socbounds.cli import app
from socbounds.errors import SocboundsError
from socbounds.studies import bench

ROWS = ("plant", "batch_paper", "batch_hull", "certified", "streaming", "fleet", "fleet_batch",
        "dask", "import")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, str, str]:
    pytest.importorskip("pybamm")
    out = tmp_path_factory.mktemp("bench")
    result = CliRunner().invoke(
        app, ["bench", "--quick", "--json", str(out / "bench.json"), "--table",
              str(out / "bench.md")]
    )
    assert result.exit_code == 0, (result.output, result.exception)
    report = json.loads((out / "bench.json").read_text())
    return report, (out / "bench.md").read_text(), result.stdout


@pytest.mark.slow
@pytest.mark.pybamm
def test_quick_bench_json_structure(quick_run: tuple[dict, str, str]) -> None:
    report, _, _ = quick_run
    assert report["quick"] is True
    machine = report["machine"]
    for key in ("platform", "cpu", "cores", "python", "numpy", "pybamm"):
        assert machine[key], key
    assert "pinned to 1 thread" in report["blas"]
    config = report["baseline"]["configuration"]
    assert "IDAKLUSolver()" in config["solver"]
    assert "t_eval=[t0, tend], t_interp=t" in config["solve"]
    assert "pybamm.Interpolant(t, I, pybamm.t)" in config["current"]
    assert report["profile"]["samples"] == 601
    assert [row["name"] for row in report["rows"]] == list(ROWS)
    assert report["baseline"]["build_s"] > 0 and report["baseline"]["first_solve_s"] > 0


@pytest.mark.slow
@pytest.mark.pybamm
def test_quick_bench_ratios_positive_finite(quick_run: tuple[dict, str, str]) -> None:
    report, _, _ = quick_run
    for row in report["rows"]:
        for key in ("ours", "baseline", "ratio"):
            assert math.isfinite(row[key]) and row[key] > 0, (row["name"], key, row[key])
        rule = row["ratio_definition"]
        expected = (row["baseline"] / row["ours"] if rule == "baseline/ours"
                    else row["ours"] / row["baseline"])
        assert row["ratio"] == pytest.approx(expected)
        assert (row["aim"] is None) == (row["name"] == "plant")
        assert row["aim_met"] in (None, True, False)
    streaming = next(r for r in report["rows"] if r["name"] == "streaming")
    assert streaming["ours_p99"] >= streaming["ours"]
    # the two plants solve the same cell on the same current (linear vs held between samples)
    assert report["voltage_rms_diff_mV"] < 5.0


@pytest.mark.slow
@pytest.mark.pybamm
def test_quick_bench_table_printed_and_written(quick_run: tuple[dict, str, str]) -> None:
    report, table, stdout = quick_run
    assert table == bench.bench_table(report)
    assert table in stdout
    assert table.startswith("Measured by `socbounds bench --quick` on ")
    assert report["machine"]["cpu"] in table
    lines = [line for line in table.splitlines() if line.startswith("| ")]
    assert len(lines) == 1 + len(ROWS)


def test_aims_are_evaluated_not_asserted() -> None:
    slow = bench._row("batch_paper", "x", 1.0, "s", 2.0, "b", "baseline/ours")
    fast = bench._row("batch_paper", "x", 0.05, "s", 2.0, "b", "baseline/ours")
    assert slow["ratio"] == 2.0 and slow["aim_met"] is False
    assert fast["ratio"] == 40.0 and fast["aim_met"] is True
    alone = bench._row("certified", "x", 1.0, "s", None, "b", "baseline/ours")
    assert alone["ratio"] is None and alone["aim_met"] is None
    stream = bench._row("streaming", "x", 10e-6, "s", 1e-3, "b", "baseline/ours",
                        ours_p99=60e-6)
    assert stream["aim_met"] is False  # median within, p99 not
    fleet = bench._row("fleet", "x", 3e6, "cell-samples/s", 1e3, "b", "ours/baseline")
    assert fleet["ratio"] == 3000.0 and fleet["aim_met"] is True


def test_bench_profile_is_udds_like_and_fixed() -> None:
    cell = CellParameters.perez2015()
    profile = bench.bench_profile(cell, 3600.0)
    assert len(profile) == 3601 and profile.duration == 3600.0
    assert np.all(np.diff(profile.time) == 1.0)
    assert profile.current.max() > 3 * cell.Q_nom and profile.current.min() < 0  # regen
    again = bench.bench_profile(cell, 3600.0)
    np.testing.assert_array_equal(profile.current, again.current)
    with pytest.raises(SocboundsError):
        bench.bench_profile(cell, 0.0)


def test_import_time_subprocess_reports_failure() -> None:
    assert 0 < bench.import_time("json", 1) < 10
    with pytest.raises(SocboundsError, match="no_such_module"):
        bench.import_time("no_such_module", 1)


def test_table_without_baseline(tmp_path: Path) -> None:
    report = {
        "machine": {"cpu": "cpu", "cores": 1, "platform": "p", "python": "3", "numpy": "2",
                    "pybamm": None},
        "blas": "not pinned", "quick": False, "settings": {"repeats": 3},
        "profile": {"name": "prof", "samples": 10},
        "baseline": {"skipped": "PyBaMM is not installed"},
        "rows": [bench._row("batch_paper", "batch", 0.1, "s", None, "PyBaMM", "baseline/ours")],
    }
    table = bench.bench_table(report)
    assert "Baseline not run: PyBaMM is not installed" in table
    assert "| batch | 100 ms | - (PyBaMM) | - | >= 10x PyBaMM |" in table
