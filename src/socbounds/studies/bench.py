"""Speed of the plant: socbounds' exact-hold SPM against PyBaMM's SPM on one profile.

:func:`drive_profile` builds a deterministic, drive-like 1 Hz current (trips of
acceleration, cruise, regenerative braking and idle, within +-3C) in code, so the
benchmark needs no data files. :func:`bench_plant` times both plants on it in the
same process. PyBaMM is optional; :func:`bench_plant` needs it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from socbounds.cell.parameters import CellParameters
from socbounds.errors import SocboundsError
from socbounds.plant import simulate
from socbounds.signals.profile import Profile

#: (name, probability, C-rate range, duration range [s]) of the trip phases
_PHASES = (
    ("idle", 0.2, (0.0, 0.0), (5, 40)),
    ("accelerate", 0.25, (0.8, 3.0), (4, 12)),
    ("cruise", 0.3, (0.1, 0.6), (10, 40)),
    ("brake", 0.25, (-2.5, -0.3), (4, 15)),
)


def drive_profile(duration: float = 3600.0, capacity: float = 2.3, seed: int = 2015) -> Profile:
    """A deterministic drive-like current profile at 1 Hz.

    Phases (idle, acceleration, cruise, regenerative braking) of random length and
    level follow each other; within a phase the current wanders by a few percent
    of 1C per second. The result is clipped to +-3C.

    Parameters
    ----------
    duration : float
        Length [s]; samples at 0, 1, ..., ``duration``.
    capacity : float
        Nominal capacity [Ah]; 1C is ``capacity`` amperes.
    seed : int
        Seed of the pseudo-random generator (same seed, same profile).

    Returns
    -------
    Profile
        Net discharge of roughly 0.1-0.2C on average (0.17C for the default seed).
    """
    rng = np.random.default_rng(seed)
    n = round(duration) + 1
    probabilities = np.array([p for _, p, _, _ in _PHASES])
    current = np.empty(0)
    while current.size < n:
        _, _, (lo, hi), (d_lo, d_hi) = _PHASES[rng.choice(len(_PHASES), p=probabilities)]
        length = int(rng.integers(d_lo, d_hi + 1))
        level = rng.uniform(lo, hi)
        wander = np.cumsum(rng.normal(0.0, 0.03, length)) if hi > lo else np.zeros(length)
        current = np.concatenate([current, (level + wander) * capacity])
    current = np.clip(current[:n], -3.0 * capacity, 3.0 * capacity)
    return Profile(np.arange(n, dtype=float), current, name="drive-like 1 Hz")


def _best_of(repeats: int, fn: Callable[[], Any]) -> tuple[float, Any]:
    best, out = np.inf, None
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def bench_plant(
    duration: float = 3600.0,
    repeats: int = 3,
    n_radial: int = 20,
    soc0: float = 0.75,
    pybamm_rtol: float = 1e-6,
    pybamm_atol: float = 1e-8,
) -> dict[str, Any]:
    """Time socbounds' :func:`~socbounds.simulate` and PyBaMM's SPM on one profile.

    Both use ``n_radial`` finite volumes per particle on :func:`drive_profile`.
    PyBaMM's model creation, parametrisation and discretisation are timed once as
    ``pybamm_build_s``; its first solve (which sets the IDAKLU solver up) as
    ``pybamm_first_solve_s``; ``pybamm_solve_s`` is the best of ``repeats`` further
    solves with the set-up solver. ``socbounds_s`` is the best of ``repeats`` whole
    :func:`~socbounds.simulate` calls (model construction included).

    Parameters
    ----------
    duration : float
        Profile length [s] at 1 Hz.
    repeats : int
        Timed repetitions; the best is kept.
    n_radial : int
        Finite volumes per particle in both codes.
    soc0 : float
        Initial paper SOC.
    pybamm_rtol, pybamm_atol : float
        IDAKLU tolerances.

    Returns
    -------
    dict
        ``socbounds_s``, ``pybamm_build_s``, ``pybamm_first_solve_s``,
        ``pybamm_solve_s``, ``ratio`` (= ``pybamm_solve_s / socbounds_s``),
        ``voltage_rms_diff_mV`` between the two, and the settings used.

    Raises
    ------
    SocboundsError
        If PyBaMM is not installed.
    """
    from socbounds.interop.pybamm import build_pybamm

    cell = CellParameters.perez2015()
    profile = drive_profile(duration, cell.Q_nom)
    socbounds_s, ours = _best_of(repeats, lambda: simulate(cell, profile, soc0, n_radial=n_radial))

    run = build_pybamm(cell, profile, soc0, model="SPM", n_radial=n_radial)
    solver = run.make_solver(rtol=pybamm_rtol, atol=pybamm_atol)
    first_solve_s, _ = _best_of(1, lambda: run.solve(solver))
    pybamm_solve_s, theirs = _best_of(repeats, lambda: run.solve(solver))
    diff = ours.voltage - theirs["Voltage [V]"].to_numpy()
    return {
        "samples": len(profile),
        "duration_s": profile.duration,
        "n_radial": n_radial,
        "repeats": repeats,
        "pybamm_solver": f"IDAKLU rtol={pybamm_rtol:g} atol={pybamm_atol:g}",
        "socbounds_s": socbounds_s,
        "pybamm_build_s": run.build_s,
        "pybamm_first_solve_s": first_solve_s,
        "pybamm_solve_s": pybamm_solve_s,
        "ratio": pybamm_solve_s / socbounds_s,
        "voltage_rms_diff_mV": float(np.sqrt(np.mean(diff**2)) * 1e3),
    }


def bench_estimator(
    duration: float = 3600.0,
    repeats: int = 5,
    n_radial: int = 30,
    stream_samples: int = 2000,
    fleet_cells: int = 1000,
) -> dict[str, Any]:
    """Time the whole interval estimate, batch and streaming, on a 1 Hz drive profile.

    The batch estimate covers the output inversion, the observer, its four
    sensitivities and the bounds. Baselines run in the same process: the plant
    simulation of the same profile, and, against the propagation of the stacked
    system alone (``propagate_s``), a per-sample loop over its dense discrete maps
    (what one would write without the block structure).

    Returns
    -------
    dict
        ``batch_s`` (best of ``repeats``), ``stream_update_us`` (mean per update),
        ``fleet_update_us_per_cell`` (one observer following ``fleet_cells`` cells),
        ``propagate_s``, ``naive_loop_s`` and the ratios ``naive_loop_over_propagate``
        and ``batch_over_plant``.
    """
    from socbounds.estimation.estimate import estimate
    from socbounds.estimation.observer import ObserverModel, parse_theta
    from socbounds.estimation.streaming import IntervalObserver

    cell = CellParameters.perez2015()
    profile = drive_profile(duration, cell.Q_nom)
    truth = simulate(cell, profile, 0.75)
    meas = truth.measure(noise_std=2e-3, seed=0)
    plant_s, _ = _best_of(repeats, lambda: simulate(cell, profile, 0.75))
    estimate(cell, meas, n_radial=n_radial)  # discretise once (cached)
    batch_s, _ = _best_of(repeats, lambda: estimate(cell, meas, n_radial=n_radial))

    model = ObserverModel(cell, -5.0, n_radial)
    system = model.sensitivity_system(parse_theta(None))
    ad, bd = system(1.0)
    inputs = np.stack([meas.current, meas.voltage], axis=1)
    x0 = model.initial_sensitivities(0.3)
    dts = np.diff(meas.time)
    propagate_s, _ = _best_of(repeats, lambda: system.propagate(x0, inputs[1:], dts))

    def naive_loop() -> np.ndarray:
        x = x0
        for k in range(1, len(meas)):
            x = ad @ x + bd @ inputs[k]
        return x

    naive_s, _ = _best_of(repeats, naive_loop)
    observer = IntervalObserver(cell, n_radial=n_radial)
    count = min(stream_samples, len(meas))
    observer.update(meas.current[0], meas.voltage[0])
    start = time.perf_counter()
    for k in range(1, count):
        observer.update(meas.current[k], meas.voltage[k], 1.0)
    stream_us = (time.perf_counter() - start) / (count - 1) * 1e6
    fleet = IntervalObserver(cell, n_radial=n_radial)
    rng = np.random.default_rng(0)
    jitter = rng.normal(0.0, 2e-3, fleet_cells)
    fleet.update(np.full(fleet_cells, meas.current[0]), meas.voltage[0] + jitter)
    steps = min(50, len(meas) - 1)
    start = time.perf_counter()
    for k in range(1, steps + 1):
        fleet.update(np.full(fleet_cells, meas.current[k]), meas.voltage[k] + jitter, 1.0)
    fleet_us = (time.perf_counter() - start) / steps / fleet_cells * 1e6
    return {
        "samples": len(meas),
        "n_radial": n_radial,
        "batch_s": batch_s,
        "plant_s": plant_s,
        "propagate_s": propagate_s,
        "naive_loop_s": naive_s,
        "stream_update_us": stream_us,
        "fleet_cells": fleet_cells,
        "fleet_update_us_per_cell": fleet_us,
        "naive_loop_over_propagate": naive_s / propagate_s,
        "batch_over_plant": batch_s / plant_s,
    }


def run_all(duration: float = 3600.0, repeats: int = 5, pybamm: bool = True) -> dict[str, Any]:
    """Every benchmark; PyBaMM's baseline only when asked for and installed."""
    report: dict[str, Any] = {"estimator": bench_estimator(duration, repeats)}
    if pybamm:
        try:
            report["plant"] = bench_plant(duration, max(1, repeats // 2))
        except SocboundsError as exc:
            report["plant"] = {"skipped": str(exc)}
    return report
