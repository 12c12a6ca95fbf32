"""Benchmarks of the plant (pytest-benchmark).

Run with ``pytest benchmarks --benchmark-enable`` (the project's pytest options
disable benchmarking by default, so a plain run executes each benchmark once). The
ratios against PyBaMM are ``socbounds bench``'s (``tests/test_bench.py`` runs its
short form).
"""

from __future__ import annotations

from socbounds import CellParameters, simulate
from socbounds.studies.bench import bench_profile


def test_bench_socbounds_simulate(benchmark) -> None:
    cell = CellParameters.perez2015()
    profile = bench_profile(cell, 3600.0)
    result = benchmark(simulate, cell, profile, 0.6)
    assert len(result) == len(profile)
