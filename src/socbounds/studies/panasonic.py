"""A real cell, end to end: fit the Panasonic 18650PF to its own tests, then estimate.

Data: Kollmeyer, P. (2018), *Panasonic 18650PF Li-ion Battery Data*, Mendeley Data,
v1, doi:10.17632/wykht8y7tg.1 (CC BY 4.0), at 25 degC, read from
``../shared/data/panasonic-18650pf/25degC/`` (not part of socbounds; the study is
skipped without it). Current is positive on charge in these files.

1. **Fit** (characterisation only): the C/20 OCV test, the HPPC test (the pulse file
   joined with the file of the discharges between the pulse sets), the first 1C
   discharge as an unfitted check (:func:`socbounds.studies.fitting.fit_cell`).
2. **Estimate** on each drive cycle: ``mode="certified"`` with the fit's uncertainty
   model and observer gain, from an initial cell SOC of 0.5 (the cell is full). The
   uncertainty model comes from the characterisation tests and the tester only
   (:mod:`socbounds.studies.fitting.uncertainty`): the model-error band is the HPPC
   test's residual quantile, its charge axis aligned to the C/20 test's first (the
   mismatch widens ``q``); the drive cycles set nothing.
3. **Score** against the reference ``1 + Ah(t)/Q_C20`` (the tester's counter,
   ``Q_C20`` the C/20 discharge capacity), from :data:`socbounds.defaults.BURN_IN`
   on: cell-SOC RMS and largest error, coverage (reference inside the interval),
   mean width, the time until the error first falls below 2 % and the time after
   which it stays below (``null`` when it never does: slow convergence is reported).

The temperature is not an input: the plant and the observer are isothermal at the
characterisation temperature (the cell warms by several kelvin on the cycles; each
cycle's range is in the table). Activation energies cannot be identified from tests
at one chamber temperature.
"""

from __future__ import annotations

import time as _time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from socbounds import defaults
from socbounds.errors import InputError
from socbounds.estimation.estimate import Estimate, estimate
from socbounds.signals.join import join_records
from socbounds.signals.measurement import Measurement
from socbounds.signals.notices import TelemetryWarning
from socbounds.studies.fitting import CellFit, fit_cell
from socbounds.studies.fitting.report import fit_table, summary_text
from socbounds.studies.shared_data import find_shared_data

#: the dataset's folder under the shared data
DATASET = Path("panasonic-18650pf") / "25degC"
#: the six drive cycles
CYCLES = ("Cycle_1", "Cycle_2", "Cycle_3", "Cycle_4", "US06", "HWFTa")
#: the characterisation files
OCV_FILE = "C20_OCV.mat"
PULSE_FILES = ("HPPC_5pulse.mat", "HPPC_discharges_between_pulses.mat")
CHECK_FILE = "Dis1C_1.mat"
#: what a positive current means in these files
SIGN = "charge"
#: the observer's initial cell SOC (the cell starts full)
CELL_SOC0 = 0.5
#: an error below this [cell SOC] counts as converged
CONVERGED = 0.02
CITATION = ("Kollmeyer, P. (2018), Panasonic 18650PF Li-ion Battery Data, Mendeley Data, v1, "
            "doi:10.17632/wykht8y7tg.1, CC BY 4.0")
#: the issue's levels: what must hold, and what is aimed at
MUST = {"rmse": 0.03, "coverage": 0.90, "mean_width": 0.15}
AIM = {"rmse": 0.015, "max_error": 0.04, "coverage": 0.95, "mean_width": 0.08}


def dataset_folder(folder: str | Path | None = None) -> Path:
    """The Panasonic data folder, or an :class:`InputError` saying where it was looked for."""
    if folder is None:
        shared = find_shared_data()
        folder = shared / DATASET if shared is not None else None
    if folder is None or not (Path(folder) / OCV_FILE).is_file():
        raise InputError(
            "the Panasonic study needs Kollmeyer's 18650PF data in "
            f"../shared/data/{DATASET.as_posix()}/ (C20_OCV.mat, HPPC_5pulse.mat, ...); it is "
            "not shipped with socbounds"
        )
    return Path(folder)


def read(folder: Path, file: str) -> Measurement:
    """One of the dataset's files (positive on charge). The tester logs a few instants
    twice (at step boundaries): the reader keeps the later row, and its note on that is
    not repeated for every file of this known dataset."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*logged again on the next row",
                                category=TelemetryWarning)
        return Measurement.from_file(folder / file, sign=SIGN)


def fit_panasonic(folder: str | Path | None = None) -> CellFit:
    """The fit on the characterisation tests (OCV, joined HPPC, 1C check)."""
    path = dataset_folder(folder)
    pulses = join_records([read(path, f) for f in PULSE_FILES], name="HPPC")
    return fit_cell(read(path, OCV_FILE), pulses, check=read(path, CHECK_FILE),
                    name="Panasonic18650PF")


def reference_soc(meas: Measurement, capacity: float) -> np.ndarray:
    """``1 + Ah(t)/Q_C20``: the tester's counter, from full at the record's start."""
    if meas.discharge_capacity is None:
        raise InputError(f"record {meas.name!r} has no charge counter (Ah) for the reference")
    return meas.counted_soc(1.0, capacity)


def score(time: np.ndarray, reference: np.ndarray, est: Estimate,
          burn_in: float = defaults.BURN_IN) -> dict[str, Any]:
    """The study's metrics of one estimate (see the module notes)."""
    elapsed = time - time[0]
    err = est.cell_soc - reference
    after = elapsed >= burn_in
    inside = (reference >= est.cell_soc_lower) & (reference <= est.cell_soc_upper)
    width = est.cell_soc_upper - est.cell_soc_lower
    within = np.abs(err) < CONVERGED
    first = np.flatnonzero(within)
    outside = np.flatnonzero(~within)
    if outside.size == 0:
        settled: float | None = 0.0
    elif outside[-1] + 1 < time.size:
        settled = float(elapsed[outside[-1] + 1])
    else:
        settled = None
    v_err = est.voltage - est.measured_voltage
    return {
        "rmse": float(np.sqrt(np.mean(err[after] ** 2))),
        "max_error": float(np.max(np.abs(err[after]))),
        "mean_error": float(np.mean(err[after])),
        "coverage": float(np.mean(inside[after])),
        "mean_width": float(np.mean(width[after])),
        "first_within_2pct_s": float(elapsed[first[0]]) if first.size else None,
        "settled_within_2pct_s": settled,
        "error_at_burn_in": float(err[np.flatnonzero(after)[0]]) if after.any() else None,
        "voltage_rms_V": float(np.sqrt(np.mean(v_err[after] ** 2))),
        "final_reference_soc": float(reference[-1]),
    }


def verdict(metrics: dict[str, Any]) -> dict[str, bool]:
    """Which of the issue's levels a cycle meets."""
    return {
        "must_rmse": metrics["rmse"] <= MUST["rmse"],
        "must_coverage": metrics["coverage"] >= MUST["coverage"],
        "must_width": metrics["mean_width"] <= MUST["mean_width"],
        "aim_rmse": metrics["rmse"] <= AIM["rmse"],
        "aim_max_error": metrics["max_error"] <= AIM["max_error"],
        "aim_coverage": metrics["coverage"] >= AIM["coverage"],
        "aim_width": metrics["mean_width"] <= AIM["mean_width"],
    }


def run_cycle(fit: CellFit, meas: Measurement, *, cell_soc0: float = CELL_SOC0) -> dict[str, Any]:
    """The certified estimate of one drive cycle, scored."""
    options = fit.estimate_options(cell_soc0)
    start = _time.perf_counter()
    est = estimate(fit.cell, meas, mode="certified", **options)
    seconds = _time.perf_counter() - start
    ref = reference_soc(meas, fit.cell.Q_nom)
    metrics = score(meas.time, ref, est)
    metrics.update(verdict(metrics))
    temp = meas.temperature
    metrics.update({
        "samples": len(meas), "duration_h": float((meas.time[-1] - meas.time[0]) / 3600.0),
        "estimate_s": seconds,
        "temperature_K": [float(temp.min()), float(temp.max())] if temp is not None else None,
    })
    return {"metrics": metrics, "estimate": est, "reference": ref, "measurement": meas}


def run_panasonic(
    folder: str | Path | None = None,
    cycles: Sequence[str] = CYCLES,
    *,
    cell_soc0: float = CELL_SOC0,
    fit: CellFit | None = None,
    progress: Callable[[str], None] = lambda _: None,
) -> dict[str, Any]:
    """Fit (unless ``fit`` is given) and estimate every cycle (see the module notes)."""
    path = dataset_folder(folder)
    if fit is None:
        progress("fitting")
        fit = fit_panasonic(path)
    results = {}
    for name in cycles:
        progress(name)
        results[name] = run_cycle(fit, read(path, f"{name}.mat"), cell_soc0=cell_soc0)
    return {"fit": fit, "cycles": results, "cell_soc0": cell_soc0, "citation": CITATION}


def summarise(study: dict[str, Any]) -> dict[str, Any]:
    """The JSON-able part of a study."""
    fit: CellFit = study["fit"]
    return {
        "citation": study["citation"],
        "cell_soc0": study["cell_soc0"],
        "burn_in_s": defaults.BURN_IN,
        "must": MUST, "aim": AIM,
        "fit": fit.report,
        "uncertainty": fit.uncertainty.to_dict(),
        "cycles": {name: r["metrics"] for name, r in study["cycles"].items()},
    }


def _min(value: float | None) -> str:
    return "never" if value is None else f"{value / 60:.1f} min"


def panasonic_table(summary: dict[str, Any]) -> str:
    """Markdown: one row per cycle."""
    lines = [
        "| cycle | RMSE | max error | coverage | mean width | error < 2 % first / for good "
        "| battery temperature |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, m in summary["cycles"].items():
        temp = m["temperature_K"]
        trange = "-" if temp is None else f"{temp[0] - 273.15:.0f}-{temp[1] - 273.15:.0f} degC"
        lines.append(
            f"| {name} | {100 * m['rmse']:.2f} % | {100 * m['max_error']:.2f} % | "
            f"{100 * m['coverage']:.1f} % | {100 * m['mean_width']:.1f} % | "
            f"{_min(m['first_within_2pct_s'])} / {_min(m['settled_within_2pct_s'])} | {trange} |"
        )
    return "\n".join(lines) + "\n"


def write_panasonic(study: dict[str, Any], out_dir: str | Path) -> dict[str, Path]:
    """``cell.json``, ``panasonic.json``, ``panasonic.md``, the fit's and each cycle's figure."""
    from socbounds.plotting import save_figure
    from socbounds.studies.figures import plot_panasonic_cycle
    from socbounds.studies.reporting import write_report

    out = Path(out_dir)
    fit: CellFit = study["fit"]
    summary = summarise(study)
    text = (f"## A real cell: Panasonic 18650PF (25 degC)\n\nData: {CITATION}.\n\n"
            f"Fit (characterisation tests only):\n\n```\n{summary_text(fit.report)}\n```\n\n"
            f"{fit_table(fit.report)}\nEstimates (certified, from cell SOC "
            f"{study['cell_soc0']:g}; scored after {defaults.BURN_IN / 60:.0f} min):\n\n"
            f"{panasonic_table(summary)}")
    first = next(iter(study["cycles"]))
    paths = write_report(
        out, {"json": "panasonic.json", "table": "panasonic.md", "figure": "panasonic.png"},
        summary, text,
        lambda path: save_figure(plot_panasonic_cycle(study["cycles"][first], first), path),
    )
    paths["cell"] = fit.save(out / "cell.json")
    paths.update(fit.plot(out / "fit"))
    for name, result in study["cycles"].items():
        paths[name] = save_figure(plot_panasonic_cycle(result, name), out / f"{name}.png")
    return paths
