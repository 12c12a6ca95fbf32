"""``socbounds bench``: speed, as ratios against PyBaMM's SPM run the way its users run it.

Every row is measured in one process, on one profile: a 1 h UDDS-like current at
1 Hz (:func:`bench_profile`, the shipped EPA UDDS through the vehicle model, no
data files needed). The baseline is PyBaMM's single particle model of the same cell
as a PyBaMM user simulates a drive cycle (:func:`pybamm_baseline`):

- ``pybamm.lithium_ion.SPM`` with the option ``{"contact resistance": "true"}`` (the
  cell's film resistance ``R_f``; without it the model is not the same cell) and
  :func:`socbounds.interop.pybamm.parameter_values` of the cell;
- the current as ``pybamm.Interpolant(t, I, pybamm.t)`` of the samples as
  ``"Current function [A]"`` (PyBaMM's drive-cycle recipe; linear between the
  samples, where socbounds holds each sample's current over its interval);
- ``pybamm.Simulation(model, parameter_values=..., solver=pybamm.IDAKLUSolver())``
  with the solver's default tolerances and PyBaMM's default mesh, solved with
  ``sim.solve(t_eval=[t0, tend], t_interp=t)``: the solver steps freely and the
  outputs are interpolated at the sample times;
- timed after ``sim.build()`` and a first solve (which sets the solver up), as the
  best and median of ``repeats`` further solves.

socbounds' rows follow the same protocol: a first call (which fills the
discretisation caches) excluded, then the best and median of ``repeats``. When threadpoolctl
is installed, BLAS is pinned to one thread inside every timed region, socbounds' and
PyBaMM's alike (default OpenBLAS threads only add contention on a shared machine).
``import`` times are taken in fresh subprocesses. The fleet rows: one
:class:`~socbounds.IntervalObserver` over many cells; :func:`~socbounds.estimate_fleet`
over many cells in batch; and ``socbounds fleet`` on a Dask ``LocalCluster`` of two
one-thread workers over a synthetic fleet (:func:`socbounds.studies.fleet.write_demo_fleet`),
the cluster's start-up apart, files read and written, checked equal to the in-process run.

The aims are those of issue 12 (:data:`AIMS`); they are reported, never asserted.
"""

from __future__ import annotations

import contextlib
import functools
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.drivecycles.catalogue import drive_cycle
from socbounds.errors import SocboundsError
from socbounds.signals.profile import Profile


@dataclass(frozen=True)
class BenchSettings:
    """How long and how often each row is measured."""

    duration: float = 3600.0
    repeats: int = 5
    stream_samples: int = 2000
    stream_warmup: int = 20
    fleet_cells: int = 10_000
    fleet_steps: int = 20
    import_runs: int = 3
    batch_cells: int = 10_000
    batch_samples: int = 60
    dask_workers: int = 2
    dask_cells: int = 16
    dask_duration: float = 600.0


#: the full benchmark (``socbounds bench``)
FULL = BenchSettings()
#: the short form (``socbounds bench --quick``, run by the test suite)
QUICK = BenchSettings(duration=600.0, repeats=2, stream_samples=200, stream_warmup=5,
                      fleet_cells=1000, fleet_steps=5, import_runs=1, batch_cells=20,
                      dask_cells=2, dask_duration=60.0)

#: issue 12's aims, per row: (text, test of the row); reported, never asserted
AIMS: dict[str, tuple[str, Callable[[dict[str, Any]], bool | None]]] = {
    "batch_paper": (">= 10x PyBaMM", lambda r: None if r["ratio"] is None else r["ratio"] >= 10),
    "batch_hull": (">= 10x PyBaMM", lambda r: None if r["ratio"] is None else r["ratio"] >= 10),
    "certified": (">= 2x PyBaMM", lambda r: None if r["ratio"] is None else r["ratio"] >= 2),
    "streaming": ("median <= 20 us, p99 <= 50 us",
                  lambda r: r["ours"] <= 20e-6 and r["ours_p99"] <= 50e-6),
    "fleet": (">= 2e6 cell-samples/s", lambda r: r["ours"] >= 2e6),
    "import": ("<= 0.3 s", lambda r: r["ours"] <= 0.3),
    "fleet_batch": ("supported; >= 2e6 cell-samples/s", lambda r: r["ours"] >= 2e6),
    "dask": ("Dask, identical to one machine", lambda r: r["identical"]),
}


# -- the profile ------------------------------------------------------------------------


def bench_profile(cell: CellParameters, duration: float = 3600.0) -> Profile:
    """A UDDS-like per-cell current at 1 Hz, ``duration`` seconds long.

    The shipped EPA UDDS twice through the vehicle model, scaled so that the pair
    removes 40 % of capacity net (the authors' rescaling of their UDDS x2), driven
    again and again and cut after ``duration`` s. The hour removes about 53 % net:
    from paper SOC 0.6 the plant stays inside its range.
    """
    if not 1.0 <= duration <= 4000.0:
        raise SocboundsError(f"bench duration must be in [1, 4000] s, got {duration!r}")
    pair = drive_cycle("udds", repeats=2, net_fraction=0.4, capacity_Ah=cell.Q_nom)
    long = pair.repeat(int(np.ceil(duration / pair.duration)))
    keep = long.time - long.time[0] <= duration + 1e-9
    return Profile(long.time[keep], long.current[keep],
                   f"UDDS-like {duration / 60:g} min at 1 Hz")


# -- timing -----------------------------------------------------------------------------


@contextlib.contextmanager
def blas_pinned() -> Iterator[None]:
    """BLAS limited to one thread (threadpoolctl), or nothing when it is missing."""
    try:
        from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1):
        yield


def _blas_note() -> str:
    try:
        import threadpoolctl
    except ImportError:
        return "not pinned (threadpoolctl not installed): BLAS default threads"
    version = threadpoolctl.__version__
    return f"pinned to 1 thread inside the timed regions (threadpoolctl {version})"


def timed(fn: Callable[[], Any], repeats: int) -> dict[str, Any]:
    """A first call (timed apart, excluded), then ``repeats`` more: best and median [s]."""
    with blas_pinned():
        start = time.perf_counter()
        out = fn()
        first = time.perf_counter() - start
        times = []
        for _ in range(max(1, repeats)):
            start = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - start)
    return {"first_s": first, "best_s": min(times), "median_s": statistics.median(times),
            "result": out}


def import_time(module: str, runs: int) -> float:
    """Best wall time [s] of ``import module`` in a fresh interpreter (this one's paths).

    As a user's installed package imports: from its compiled bytecode. An environment
    that forbids writing bytecode (``PYTHONDONTWRITEBYTECODE``, common in containers and
    CI) would recompile every module at every import, a quarter of a second here that
    no installed package pays; a first, unmeasured import writes it.
    """
    code = ("import time; t = time.perf_counter(); import " + module +
            "; print(time.perf_counter() - t)")
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    here = str(Path(__file__).resolve().parents[2])  # the folder holding socbounds/
    env["PYTHONPATH"] = os.pathsep.join(p for p in (here, env.get("PYTHONPATH")) if p)
    subprocess.run([sys.executable, "-c", "import " + module], capture_output=True,
                   env=env, check=False)
    best = np.inf
    for _ in range(max(1, runs)):
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              env=env, check=False)
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["failed"])[-1]
            raise SocboundsError(f"import {module} failed in a subprocess: {last}")
        best = min(best, float(done.stdout.strip().splitlines()[-1]))
    return float(best)


# -- the baseline -----------------------------------------------------------------------


def pybamm_baseline(
    cell: CellParameters, profile: Profile, soc0: float, repeats: int
) -> dict[str, Any]:
    """PyBaMM's SPM on ``profile`` as its users run a drive cycle (see the module notes).

    Returns
    -------
    dict
        ``build_s`` (``Simulation.build``), ``first_solve_s``, ``best_s``,
        ``median_s`` (of ``repeats`` further solves), ``voltage`` at the sample
        times, and ``configuration`` (what was run, in words).

    Raises
    ------
    SocboundsError
        If PyBaMM is missing or its solve fails.
    """
    from socbounds.interop.pybamm import _import_pybamm, parameter_values

    pybamm = _import_pybamm()
    t = profile.time - profile.time[0]
    options = {"contact resistance": "true"}
    model_text = f"pybamm.lithium_ion.SPM(options={options!r})"  # PyBaMM adds to options
    values = parameter_values(cell, soc0)
    values["Current function [A]"] = pybamm.Interpolant(t, profile.current, pybamm.t)
    model = pybamm.lithium_ion.SPM(options=options)
    solver = pybamm.IDAKLUSolver()
    sim = pybamm.Simulation(model, parameter_values=values, solver=solver)

    def solve() -> Any:
        try:
            return sim.solve(t_eval=[t[0], t[-1]], t_interp=t)
        except pybamm.SolverError as exc:
            raise SocboundsError(f"PyBaMM's SPM failed: {str(exc).splitlines()[0]}") from None

    with blas_pinned():
        start = time.perf_counter()
        sim.build()
        build_s = time.perf_counter() - start
    runs = timed(solve, repeats)
    voltage = np.asarray(runs["result"]["Voltage [V]"].entries)
    if voltage.shape != t.shape:
        raise SocboundsError(f"PyBaMM returned {voltage.size} voltages for {t.size} samples")
    var_pts = {str(k): int(v) for k, v in model.default_var_pts.items()}
    mesh = ", ".join(f"{k} = {var_pts[k]}" for k in ("r_n", "r_p") if k in var_pts)
    return {
        "build_s": build_s,
        "first_solve_s": runs["first_s"],
        "best_s": runs["best_s"],
        "median_s": runs["median_s"],
        "voltage": voltage,
        "configuration": {
            "pybamm_version": pybamm.__version__,
            "model": model_text,
            "parameters": "socbounds.interop.pybamm.parameter_values(cell, soc0)",
            "current": "pybamm.Interpolant(t, I, pybamm.t) of the samples as "
                       "'Current function [A]' (linear between samples)",
            "solver": f"pybamm.IDAKLUSolver() defaults: rtol={solver.rtol:g}, "
                      f"atol={solver.atol:g}",
            "mesh": f"PyBaMM's default ({mesh} volumes per particle)",
            "solve": "pybamm.Simulation(model, parameter_values=..., solver=...)"
                     ".solve(t_eval=[t0, tend], t_interp=t)",
            "timed": f"after sim.build() and a first solve; best and median of {repeats} "
                     "further solves",
        },
    }


# -- the rows ---------------------------------------------------------------------------


def _row(name: str, label: str, ours: float, unit: str, baseline: float | None,
         baseline_label: str, ratio_rule: str, baseline_unit: str | None = None,
         **extra: Any) -> dict[str, Any]:
    """One row; ``ratio`` is how many times better socbounds is than the baseline."""
    if baseline is None:
        ratio = None
    elif ratio_rule == "baseline/ours":
        ratio = baseline / ours
    else:
        ratio = ours / baseline
    row = {"name": name, "figure": label, "ours": ours, "unit": unit,
           "baseline": baseline, "baseline_unit": baseline_unit or unit,
           "baseline_figure": baseline_label, "ratio": ratio,
           "ratio_definition": ratio_rule, **extra}
    aim = AIMS.get(name)
    row["aim"] = aim[0] if aim else None
    met = aim[1](row) if aim else None
    row["aim_met"] = None if met is None else bool(met)
    return row


def _stream(cell: CellParameters, meas: Any, settings: BenchSettings) -> dict[str, float]:
    from socbounds.estimation.streaming import IntervalObserver

    observer = IntervalObserver(cell)
    count = min(settings.stream_samples + settings.stream_warmup, len(meas) - 1)
    dts = np.diff(meas.time)
    times = np.empty(count)
    with blas_pinned():
        observer.update(meas.current[0], meas.voltage[0])
        for k in range(1, count + 1):
            start = time.perf_counter()
            observer.update(meas.current[k], meas.voltage[k], dts[k - 1])
            times[k - 1] = time.perf_counter() - start
    kept = times[settings.stream_warmup:] if count > settings.stream_warmup else times
    return {"median_s": float(np.median(kept)), "p99_s": float(np.percentile(kept, 99)),
            "updates": int(kept.size)}


def _fleet(cell: CellParameters, meas: Any, settings: BenchSettings) -> dict[str, float]:
    from socbounds.estimation.streaming import IntervalObserver

    cells, steps = settings.fleet_cells, min(settings.fleet_steps, len(meas) - 2)
    jitter = np.random.default_rng(defaults.SEED).normal(0.0, defaults.NOISE_STD, cells)
    fleet = IntervalObserver(cell)
    dts = np.diff(meas.time)
    with blas_pinned():
        fleet.update(np.full(cells, meas.current[0]), meas.voltage[0] + jitter)
        fleet.update(np.full(cells, meas.current[1]), meas.voltage[1] + jitter, dts[0])
        start = time.perf_counter()
        for k in range(2, steps + 2):
            fleet.update(np.full(cells, meas.current[k]), meas.voltage[k] + jitter, dts[k - 1])
        elapsed = time.perf_counter() - start
    return {"cell_samples_per_s": cells * steps / elapsed, "cells": cells, "steps": steps}


def _fleet_batch(cell: CellParameters, meas: Any, settings: BenchSettings) -> dict[str, Any]:
    """``estimate_fleet`` over many cells: each the profile's start with its own noise and SOC."""
    from socbounds.estimation.fleet import estimate_fleet
    from socbounds.signals.fleet import FleetMeasurement
    from socbounds.signals.measurement import Measurement

    cells, samples = settings.batch_cells, min(settings.batch_samples, len(meas))
    rng = np.random.default_rng(defaults.SEED)
    jitter = rng.normal(0.0, defaults.NOISE_STD, (cells, samples))
    fleet = FleetMeasurement(tuple(
        Measurement(meas.time[:samples], meas.current[:samples],
                    meas.voltage[:samples] + jitter[k], f"cell-{k}") for k in range(cells)))
    soc0 = rng.uniform(0.2, 0.4, cells)
    with blas_pinned():
        estimate_fleet(cell, FleetMeasurement(fleet.measurements[:1]), soc0=soc0[:1])
        start = time.perf_counter()
        estimate_fleet(cell, fleet, soc0=soc0)
        elapsed = time.perf_counter() - start
    return {"cell_samples_per_s": fleet.samples / elapsed, "cells": cells, "samples": samples}


def _dask(cell: CellParameters, settings: BenchSettings) -> dict[str, Any]:
    """``socbounds fleet`` on a LocalCluster: cell-samples/s (start-up apart), vs in process."""
    import tempfile

    from dask.distributed import LocalCluster

    from socbounds.studies.fleet import read_results, run_fleet, write_demo_fleet

    with tempfile.TemporaryDirectory(prefix="socbounds-bench-") as tmp:
        root = Path(tmp)
        write_demo_fleet(root / "telemetry", settings.dask_cells, seed=defaults.SEED,
                         cell=cell, duration=settings.dask_duration)
        for _ in range(2):
            local = run_fleet(root / "telemetry", root / "local", cell, workers=0,
                              progress=False)
        start = time.perf_counter()
        with LocalCluster(n_workers=settings.dask_workers, threads_per_worker=1,
                          processes=True, dashboard_address=None) as cluster:
            startup = time.perf_counter() - start
            for _ in range(2):  # the first run fills the workers' caches and imports
                run = run_fleet(root / "telemetry", root / "dask", cell,
                                scheduler=cluster.scheduler_address, progress=False)
        identical = read_results(root / "local").equals(read_results(root / "dask"))
    return {"cell_samples_per_s": run.throughput, "in_process_per_s": local.throughput,
            "startup_s": startup, "identical": bool(identical), "cells": settings.dask_cells,
            "samples": run.samples, "workers": settings.dask_workers}


def machine() -> dict[str, Any]:
    """What the benchmark ran on: platform, CPU model, cores, load and library versions."""
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    versions: dict[str, str | None] = {}
    for name in ("numpy", "scipy", "pybamm", "threadpoolctl"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    info: dict[str, Any] = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        **versions,
    }
    if hasattr(os, "getloadavg"):
        info["load_average_1min"] = round(os.getloadavg()[0], 2)
    return info


def run_bench(*, quick: bool = False, settings: BenchSettings | None = None) -> dict[str, Any]:
    """Every row of the benchmark: socbounds against PyBaMM's SPM, in this process.

    Parameters
    ----------
    quick : bool
        The short form (:data:`QUICK`: 10 min of profile, fewer repeats and cells).
    settings : BenchSettings, optional
        Instead of :data:`FULL` / :data:`QUICK`.

    Returns
    -------
    dict
        ``machine``, ``blas``, ``settings``, ``profile``, ``baseline`` (PyBaMM's
        configuration and times, or ``skipped`` with the reason), ``rows`` (one dict per
        figure: ``ours``, ``baseline`` in ``unit``, ``ratio``, ``aim``, ``aim_met``)
        and ``voltage_rms_diff_mV`` between the two plants.
    """
    from socbounds.estimation.estimate import estimate
    from socbounds.plant import simulate

    settings = settings or (QUICK if quick else FULL)
    report: dict[str, Any] = {"machine": machine(), "blas": _blas_note(), "quick": quick,
                              "settings": asdict(settings)}
    cell = CellParameters.perez2015()
    profile = bench_profile(cell, settings.duration)
    soc0 = defaults.PLANT_SOC0
    report["profile"] = {"name": profile.name, "samples": len(profile),
                         "duration_s": profile.duration, "plant_soc0": soc0,
                         "noise_std_V": defaults.NOISE_STD, "seed": defaults.SEED}
    try:
        base: dict[str, Any] | None = pybamm_baseline(cell, profile, soc0, settings.repeats)
    except SocboundsError as exc:
        base = None
        report["baseline"] = {"skipped": str(exc)}
    if base is not None:
        report["baseline"] = {k: v for k, v in base.items() if k != "voltage"}

    reps = settings.repeats
    plant = timed(lambda: simulate(cell, profile, soc0), reps)
    truth = plant["result"]
    meas = truth.measure(noise_std=defaults.NOISE_STD, seed=defaults.SEED)
    if base is not None:
        diff = truth.voltage - base["voltage"]
        report["voltage_rms_diff_mV"] = float(np.sqrt(np.mean(diff**2)) * 1e3)
    solve_s = None if base is None else base["best_s"]
    pybamm_label = "PyBaMM SPM solve"
    rows = [_row("plant", f"plant (`simulate`), {len(profile)} samples", plant["best_s"], "s",
                 solve_s, pybamm_label, "baseline/ours", ours_median=plant["median_s"])]
    for mode, label in (("paper", "batch estimate, paper"), ("hull", "batch estimate, hull"),
                        ("certified", "certified batch estimate")):
        noise = defaults.NOISE_STD if mode == "certified" else None
        run = timed(functools.partial(estimate, cell, meas, mode=mode, noise_std=noise), reps)
        name = "certified" if mode == "certified" else f"batch_{mode}"
        rows.append(_row(name, label, run["best_s"], "s", solve_s, pybamm_label,
                         "baseline/ours", ours_median=run["median_s"]))
    per_sample = None if solve_s is None else solve_s / (len(profile) - 1)
    stream = _stream(cell, meas, settings)
    rows.append(_row("streaming", "streaming update, one cell (median)", stream["median_s"],
                     "s", per_sample, "PyBaMM SPM solve per sample", "baseline/ours",
                     ours_p99=stream["p99_s"], updates=stream["updates"]))
    fleet = _fleet(cell, meas, settings)
    rows.append(_row("fleet", f"fleet, one observer over {fleet['cells']} cells",
                     fleet["cell_samples_per_s"], "cell-samples/s",
                     None if per_sample is None else 1.0 / per_sample,
                     "PyBaMM SPM, one cell", "ours/baseline", baseline_unit="samples/s",
                     cells=fleet["cells"], steps=fleet["steps"]))
    per_cell = None if per_sample is None else 1.0 / per_sample
    batch = _fleet_batch(cell, meas, settings)
    rows.append(_row("fleet_batch", f"fleet in batch (`estimate_fleet`), {batch['cells']} "
                     f"cells x {batch['samples']} samples", batch["cell_samples_per_s"],
                     "cell-samples/s", per_cell, "PyBaMM SPM, one cell", "ours/baseline",
                     baseline_unit="samples/s", cells=batch["cells"], samples=batch["samples"]))
    dask = _dask(cell, settings)
    rows.append(_row("dask", f"`socbounds fleet` on Dask, {dask['workers']} local workers, "
                     f"{dask['cells']} cells (files read and written)",
                     dask["cell_samples_per_s"], "cell-samples/s", per_cell,
                     "PyBaMM SPM, one cell", "ours/baseline", baseline_unit="samples/s",
                     **{k: v for k, v in dask.items() if k != "cell_samples_per_s"}))
    ours_import = import_time("socbounds", settings.import_runs)
    try:
        pybamm_import: float | None = import_time("pybamm", settings.import_runs)
    except SocboundsError:
        pybamm_import = None
    rows.append(_row("import", "`import socbounds` (fresh process)", ours_import, "s",
                     pybamm_import, "`import pybamm`", "baseline/ours"))
    report["rows"] = rows
    return report


# -- the table --------------------------------------------------------------------------


def _fmt_seconds(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.0f} us" if seconds >= 10e-6 else f"{seconds * 1e6:.1f} us"
    if seconds < 1.0:
        return f"{seconds * 1e3:.3g} ms"
    return f"{seconds:.3g} s"


def _fmt(value: float | None, unit: str) -> str:
    if value is None:
        return "-"
    if unit == "s":
        return _fmt_seconds(value)
    return f"{value:.2e} {unit}"


def bench_table(report: dict[str, Any]) -> str:
    """Markdown: the machine, the baseline, and one line per figure with its ratio and aim."""
    m, p, s = report["machine"], report["profile"], report["settings"]
    base = report["baseline"]
    lines = [
        f"Measured by `socbounds bench{' --quick' if report['quick'] else ''}` on "
        f"{m['cpu']}, {m['cores']} cores ({m['platform']}; 1-minute load average "
        f"{m.get('load_average_1min', '-')} at the start), Python {m['python']}, "
        f"numpy {m['numpy']}, PyBaMM {m['pybamm'] or '-'}; BLAS {report['blas']}. "
        f"Profile: {p['name']} ({p['samples']} samples). Times: best of {s['repeats']} "
        "after a warm-up call.",
        "",
    ]
    if "skipped" in base:
        lines += [f"Baseline not run: {base['skipped']}", ""]
    else:
        c = base["configuration"]
        lines += [
            f"Baseline: {c['model']}, the same cell, current {c['current']}, {c['solver']}, "
            f"mesh {c['mesh']}, "
            f"`{c['solve']}`, timed {c['timed']} (build {_fmt_seconds(base['build_s'])}, "
            f"first solve {_fmt_seconds(base['first_solve_s'])}, median "
            f"{_fmt_seconds(base['median_s'])}); voltage {report['voltage_rms_diff_mV']:.2f} mV "
            "RMS from socbounds' plant.",
            "",
        ]
    lines += ["| figure | socbounds | PyBaMM | ratio | aim |",
              "|---|---|---|---|---|"]
    for r in report["rows"]:
        ours = _fmt(r["ours"], r["unit"])
        if "ours_p99" in r:
            ours += f", p99 {_fmt(r['ours_p99'], r['unit'])}"
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.3g}x"
        aim = "-" if r["aim"] is None else (
            r["aim"] + ("" if r["aim_met"] is None else
                        (": met" if r["aim_met"] else ": not met")))
        lines.append(f"| {r['figure']} | {ours} | {_fmt(r['baseline'], r['baseline_unit'])} "
                     f"({r['baseline_figure']}) | {ratio} | {aim} |")
    lines += ["", "Ratio: PyBaMM's figure over socbounds' (fleet: socbounds' cell-samples/s "
              "over PyBaMM's samples/s of one cell); above 1, socbounds is faster.", ""]
    return "\n".join(lines)
