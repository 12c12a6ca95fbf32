"""Benchmarks of the plant (pytest-benchmark).

Run with ``pytest benchmarks --benchmark-enable`` (the project's pytest options
disable benchmarking by default, so a plain run executes each benchmark once).
"""

from __future__ import annotations

import math

import pytest

from socbounds import CellParameters, simulate
from socbounds.studies.bench import bench_plant, drive_profile


def test_bench_socbounds_simulate(benchmark) -> None:
    cell = CellParameters.perez2015()
    profile = drive_profile(3600.0, cell.Q_nom)
    result = benchmark(simulate, cell, profile, 0.75)
    assert len(result) == len(profile)


@pytest.mark.pybamm
def test_bench_plant_against_pybamm() -> None:
    pytest.importorskip("pybamm")
    report = bench_plant(duration=3600.0, repeats=3)
    print(
        f"\nplant on a 1 h 1 Hz drive-like profile ({report['samples']} samples, "
        f"{report['n_radial']} volumes per particle): "
        f"socbounds {report['socbounds_s'] * 1e3:.1f} ms, "
        f"PyBaMM SPM solve {report['pybamm_solve_s']:.3f} s (first solve "
        f"{report['pybamm_first_solve_s']:.3f} s, build {report['pybamm_build_s']:.3f} s), "
        f"ratio pybamm/socbounds = {report['ratio']:.0f}; voltage RMS difference "
        f"{report['voltage_rms_diff_mV']:.4f} mV"
    )
    assert math.isfinite(report["ratio"]) and report["ratio"] > 0
