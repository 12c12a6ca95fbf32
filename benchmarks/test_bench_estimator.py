"""Benchmarks of the interval estimator (pytest-benchmark); ratios, not timed tests."""

from __future__ import annotations

from socbounds import CellParameters, IntervalObserver, estimate, simulate
from socbounds.studies.bench import bench_profile

CELL = CellParameters.perez2015()
MEAS = simulate(CELL, bench_profile(CELL, 3600.0), 0.6).measure()


def test_bench_estimate_one_hour(benchmark) -> None:
    est = benchmark(estimate, CELL, MEAS)
    assert len(est) == len(MEAS)


def test_bench_streaming_update(benchmark) -> None:
    observer = IntervalObserver(CELL)
    observer.update(MEAS.current[0], MEAS.voltage[0])
    out = benchmark(observer.update, MEAS.current[1], MEAS.voltage[1], 1.0)
    assert out.soc_lower <= out.soc <= out.soc_upper
