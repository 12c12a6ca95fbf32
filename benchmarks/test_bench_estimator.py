"""Benchmarks of the interval estimator (pytest-benchmark); ratios, not timed tests."""

from __future__ import annotations

import math

from socbounds import CellParameters, IntervalObserver, estimate, simulate
from socbounds.studies.bench import bench_estimator, drive_profile

CELL = CellParameters.perez2015()
MEAS = simulate(CELL, drive_profile(3600.0, CELL.Q_nom), 0.75).measure()


def test_bench_estimate_one_hour(benchmark) -> None:
    est = benchmark(estimate, CELL, MEAS)
    assert len(est) == len(MEAS)


def test_bench_streaming_update(benchmark) -> None:
    observer = IntervalObserver(CELL)
    observer.update(MEAS.current[0], MEAS.voltage[0])
    out = benchmark(observer.update, MEAS.current[1], MEAS.voltage[1], 1.0)
    assert out.soc_lower <= out.soc <= out.soc_upper


def test_bench_estimator_ratios() -> None:
    report = bench_estimator(repeats=3, stream_samples=500)
    print(
        f"\nestimate 1 h at 1 Hz: {report['batch_s'] * 1e3:.1f} ms batch "
        f"({report['batch_over_plant']:.2f}x the plant simulation; its propagation "
        f"{report['naive_loop_over_propagate']:.1f}x faster than a dense per-sample loop); "
        f"streaming "
        f"{report['stream_update_us']:.0f} us per update"
    )
    assert math.isfinite(report["naive_loop_over_propagate"]) and report["batch_s"] > 0
