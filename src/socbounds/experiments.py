"""The paper's experiments (``spec/MODEL.md`` §8) and their metrics.

Settings, fixed here and never tuned to match the paper: the plant is the full SPM
of the nominal cell starting at rest at paper SOC 0.6; the observer starts at 0.3
with ``lambda = -5``, the paper's parameter box and 2 mV Gaussian voltage noise
(seed 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from socbounds.bounds import Bounds
from socbounds.dataio import find_shared_data, write_report
from socbounds.errors import InputError
from socbounds.estimate import Estimate, estimate
from socbounds.parameters import CellParameters
from socbounds.plant import SimulationResult, simulate
from socbounds.profiles import Profile

PLANT_SOC0 = 0.6
OBSERVER_SOC0 = 0.3
LAMBDA = -5.0
NOISE_STD = 2e-3
SEED = 0

#: the paper's own numbers (Perez & Moura 2015, Section VI)
PAPER = {
    "pulse": {
        "soc_within_1pct_s": round(4.13 * 60, 6),
        "voltage_within_3mV_s": round(1.19 * 60, 6),
        "rank": ["gamma", "q", "eps", "delta"],
        "coverage": "within reasonable bounds",
    },
    "udds": {
        "soc_within_1pct_s": round(4.25 * 60, 6),
        "voltage_within_3mV_s": round(1.17 * 60, 6),
        "rank": ["gamma", "q", "eps", "delta"],
        "coverage": "within reasonable bounds",
    },
}


@dataclass
class Experiment:
    """One reproduced experiment: the truth, the estimate and their metrics."""

    name: str
    profile: Profile
    truth: SimulationResult
    estimate: Estimate
    metrics: dict[str, Any] = field(default_factory=dict)
    source: str = ""


def _first_time(time: np.ndarray, mask: np.ndarray) -> float | None:
    k = np.flatnonzero(mask)
    return float(time[k[0]] - time[0]) if k.size else None


def convergence_metrics(
    time: np.ndarray, true_soc: np.ndarray, est: Estimate
) -> dict[str, Any]:
    """The metrics of ``spec/MODEL.md`` §8 for an estimate against the true SOC.

    ``soc_within_1pct_s``: first time ``|SOC_hat - SOC_true| < 0.01``;
    ``soc_settled_1pct_s``: earliest time after which it stays below 0.01 (None if
    never); ``voltage_within_3mV_s``: first time ``|V_hat - V_meas| < 3 mV``;
    ``coverage``: fraction of samples from ``soc_within_1pct_s`` on with the true
    SOC inside the bounds; ``soc_rmse_after``: RMS SOC error over those samples.
    """
    err = np.abs(est.soc - true_soc)
    within = err < 0.01
    first = _first_time(time, within)
    outside = np.flatnonzero(~within)
    if outside.size == 0:
        settled = 0.0
    elif outside[-1] + 1 < time.size:
        settled = float(time[outside[-1] + 1] - time[0])
    else:
        settled = None
    metrics: dict[str, Any] = {
        "soc_within_1pct_s": first,
        "soc_settled_1pct_s": settled,
        "voltage_within_3mV_s": _first_time(
            time, np.abs(est.voltage - est.measured_voltage) < 3e-3
        ),
    }
    if first is not None:
        after = time - time[0] >= first
        inside = (true_soc >= est.soc_lower) & (true_soc <= est.soc_upper)
        metrics["coverage"] = float(inside[after].mean())
        metrics["soc_rmse_after"] = float(np.sqrt(np.mean(err[after] ** 2)))
        metrics["mean_width_after"] = float(np.mean((est.soc_upper - est.soc_lower)[after]))
    else:
        metrics.update(coverage=None, soc_rmse_after=None, mean_width_after=None)
    ranking = est.ranking()
    metrics["rank"] = list(ranking.index)
    metrics["S_rank"] = {k: float(v) for k, v in ranking.items()}
    metrics["final_soc_error"] = float(est.soc[-1] - true_soc[-1])
    return metrics


def udds_profile(cell: CellParameters) -> tuple[Profile, str]:
    """The UDDS x2 current: the paper's own when ``shared/data`` is present.

    Otherwise the product's own UDDS x2 from the EPA speed trace through the vehicle
    model (``spec/MODEL.md`` §9), rescaled like the authors' (40 % of capacity net).
    """
    shared = find_shared_data()
    path = shared / "paper-currents" / "UDDSx2.csv" if shared else None
    if path is not None and path.is_file():
        profile = Profile.from_csv(path, "t_s", "I_A_positive_discharge", name="UDDSx2")
        return profile, f"paper's measured current ({path.name})"
    try:
        from socbounds.drivecycles import drive_cycle
    except ImportError:  # pragma: no cover - drive cycles ship with the package
        raise InputError(
            "reproduce udds needs ../shared/data/paper-currents/UDDSx2.csv or the "
            "built-in drive cycles (socbounds.drivecycles)"
        ) from None
    profile = drive_cycle("udds", repeats=2, net_fraction=0.4, capacity_Ah=cell.Q_nom)
    return profile, "substitute: EPA UDDS x2 through the vehicle model, 40 % net"


def run_experiment(
    name: str,
    cell: CellParameters | None = None,
    mode: str = "paper",
    profile: Profile | None = None,
    bounds: Bounds | None = None,
) -> Experiment:
    """Simulate the plant, measure with noise, estimate, and compute the metrics.

    Parameters
    ----------
    name : {"pulse", "udds"} or any label when ``profile`` is given
    cell : CellParameters, optional
        Default Perez2015.
    mode : {"paper", "hull"}
    profile : Profile, optional
        A profile to use instead of the named experiment's.
    """
    cell = cell or CellParameters.perez2015()
    if profile is not None:
        source = f"profile {profile.name!r}"
    elif name == "pulse":
        profile, source = Profile.pulse(cell.Q_nom), "pulse cycle of spec/MODEL.md section 8"
    elif name == "udds":
        profile, source = udds_profile(cell)
    else:
        raise InputError(f"unknown experiment {name!r}: use 'pulse' or 'udds'")
    truth = simulate(cell, profile, PLANT_SOC0)
    measurement = truth.measure(NOISE_STD, SEED)
    est = estimate(cell, measurement, OBSERVER_SOC0, bounds=bounds, lam=LAMBDA, mode=mode)
    metrics = convergence_metrics(truth.time, truth.soc, est)
    metrics["paper"] = PAPER.get(name, {})
    metrics["settings"] = {
        "plant_soc0": PLANT_SOC0,
        "observer_soc0": OBSERVER_SOC0,
        "lambda": LAMBDA,
        "noise_std_V": NOISE_STD,
        "seed": SEED,
        "mode": mode,
        "bounds": est.bounds.to_dict(),
        "profile": profile.name,
        "profile_source": source,
        "duration_s": profile.duration,
        "sensitivity_variable": "paper SOC (dSOC/dtheta)",
    }
    return Experiment(name, profile, truth, est, metrics, source)


def _fmt_minutes(seconds: float | None) -> str:
    return "never" if seconds is None else f"{seconds / 60:.2f} min"


def metrics_table(experiments: list[Experiment]) -> str:
    """Markdown table of the paper's numbers beside the measured ones."""
    lines = ["| metric | experiment | paper | measured |", "|---|---|---|---|"]
    for exp in experiments:
        m, p = exp.metrics, exp.metrics.get("paper", {})
        rows = [
            ("SOC error first below 1 %", _fmt_minutes(p.get("soc_within_1pct_s"))
             if p else "-", _fmt_minutes(m["soc_within_1pct_s"])),
            ("SOC error stays below 1 % from", "-", _fmt_minutes(m["soc_settled_1pct_s"])),
            ("voltage error vs measured first below 3 mV",
             _fmt_minutes(p.get("voltage_within_3mV_s")) if p else "-",
             _fmt_minutes(m["voltage_within_3mV_s"])),
            ("sensitivity order", " > ".join(p.get("rank", [])) or "-",
             " > ".join(m["rank"])),
            ("true SOC inside the interval (after 1 % reached)", p.get("coverage", "-"),
             "-" if m["coverage"] is None else f"{100 * m['coverage']:.1f} % of samples"),
            ("RMS SOC error after 1 % reached", "-",
             "-" if m["soc_rmse_after"] is None else f"{100 * m['soc_rmse_after']:.2f} %"),
            ("mean interval width after 1 % reached", "-",
             "-" if m["mean_width_after"] is None else f"{100 * m['mean_width_after']:.1f} %"),
        ]
        lines += [f"| {a} | {exp.name} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n"


def write_experiment(exp: Experiment, out_dir: str | Path) -> dict[str, Path]:
    """Write ``metrics.json``, the figure and the markdown table of one experiment."""
    from socbounds.figures import plot_reproduction

    header = f"# Reproduction: {exp.name}\n\nCurrent: {exp.source}.\n\n"
    return write_report(
        out_dir, {"metrics": "metrics.json", "figure": f"{exp.name}.png", "table": "table.md"},
        exp.metrics, header + metrics_table([exp]), lambda path: plot_reproduction(exp, path),
    )


# -- beyond the paper: model mismatch and measured data ----------------------------

COMPARED_MODES = ("paper", "hull", "certified")


def _mode_metrics(time, reference, measurement, cell) -> dict[str, dict[str, Any]]:
    results = {}
    for mode in COMPARED_MODES:
        est = estimate(cell, measurement, OBSERVER_SOC0, lam=LAMBDA, mode=mode)
        m = convergence_metrics(time, reference, est)
        after = time - time[0] >= 600.0
        inside = (reference >= est.soc_lower) & (reference <= est.soc_upper)
        m["coverage_after_10min"] = float(inside[after].mean())
        m["rmse_after_10min"] = float(np.sqrt(np.mean((est.soc - reference)[after] ** 2)))
        results[mode] = {"metrics": m, "estimate": est}
    return results


def run_dfn_mismatch(cell: CellParameters | None = None) -> dict[str, Any]:
    """The estimator on voltage simulated by PyBaMM's DFN of the same cell (UDDS x2).

    The DFN adds electrolyte transport and a distribution of particles across each
    electrode to the SPM the observer is built on; the true SOC is the DFN's average
    negative particle stoichiometry. The DFN is the same cell: every parameter
    socbounds has, PyBaMM's ``Prada2013`` values only for the electrolyte,
    porosities, Bruggeman exponents and electrode conductivities
    (:func:`socbounds.pybamm_interop.parameter_values`). Its voltage, with the
    experiments' 2 mV noise (seed 0), is what the observer measures. Needs PyBaMM
    (``pip install socbounds[pybamm]``); the DFN solve takes about 30 s.

    Returns
    -------
    dict
        ``profile``, ``profile_source``; ``time`` and ``truth`` (DFN average
        negative particle stoichiometry) per sample; ``voltage_dfn_minus_spm_mV``
        (``rms``, ``max`` of the DFN minus socbounds' SPM plant, noise-free);
        ``dfn_solve_s``; ``settings``; ``results[mode]`` for ``paper``, ``hull``,
        ``certified``: ``metrics`` (:func:`convergence_metrics` plus
        ``coverage_after_10min``, ``rmse_after_10min``) and the ``estimate``.
    """
    import time as _time

    from socbounds.errors import SocboundsError
    from socbounds.measurement import Measurement
    from socbounds.pybamm_interop import simulate_pybamm

    cell = cell or CellParameters.perez2015()
    profile, source = udds_profile(cell)
    start = _time.perf_counter()
    dfn = simulate_pybamm(cell, profile, PLANT_SOC0, model="DFN")
    dfn_solve_s = _time.perf_counter() - start
    time = profile.time
    truth = dfn["Average negative particle stoichiometry"].to_numpy()
    voltage = dfn["Voltage [V]"].to_numpy()
    if not (np.all(np.isfinite(truth)) and np.all(np.isfinite(voltage))):
        raise SocboundsError("PyBaMM's DFN returned a non-finite voltage or stoichiometry")
    noise = np.random.default_rng(SEED).normal(0.0, NOISE_STD, voltage.shape)
    meas = Measurement(time, profile.current, voltage + noise, f"{profile.name} (DFN)")
    spm = simulate(cell, profile, PLANT_SOC0)
    diff = voltage - spm.voltage
    results = _mode_metrics(time, truth, meas, cell)
    return {
        "profile": profile.name,
        "profile_source": source,
        "truth": truth,
        "time": time,
        "voltage_dfn_minus_spm_mV": {
            "rms": float(np.sqrt(np.mean(diff**2)) * 1e3),
            "max": float(np.abs(diff).max() * 1e3),
        },
        "dfn_solve_s": float(dfn_solve_s),
        "settings": {
            "plant": "PyBaMM DFN, contact resistance, 40 volumes per particle, "
                     "20 per electrode/separator, IDAKLU rtol=atol=1e-8",
            "plant_soc0": PLANT_SOC0,
            "observer_soc0": OBSERVER_SOC0,
            "lambda": LAMBDA,
            "noise_std_V": NOISE_STD,
            "seed": SEED,
        },
        "results": results,
    }


def run_measured(path: str | Path | None = None, cell: CellParameters | None = None):
    """The estimator on the paper's measured UDDS x2 cell voltage.

    The reference is coulomb counting from the paper SOC implied by the initial
    rest voltage (inverse OCV at zero current): ``SOC_cc(t) = x0 - int I dt /
    (F eps_s_n L_n A c_max_n)``.
    """
    from socbounds.measurement import Measurement
    from socbounds.parameters import FARADAY
    from socbounds.reduced import ReducedModel

    cell = cell or CellParameters.perez2015()
    if path is None:
        shared = find_shared_data()
        path = shared / "paper-currents" / "UDDSx2.csv" if shared else None
    if path is None or not Path(path).is_file():
        raise InputError(
            "the measured-data study needs ../shared/data/paper-currents/UDDSx2.csv "
            "(a measured cell voltage); it is not shipped with socbounds"
        )
    meas = Measurement.from_csv(path, "t_s", "I_A_positive_discharge", "V_V",
                                name="UDDSx2 measured")
    c0, clamped = ReducedModel(cell).phi(meas.voltage[:1], np.zeros(1))
    if clamped[0]:
        raise InputError(f"initial voltage {meas.voltage[0]:.4f} V is outside the OCV range")
    x0 = float(c0[0] / cell.c_max_n)
    charge = np.concatenate([[0.0], np.cumsum(meas.current[1:] * np.diff(meas.time))])
    reference = x0 - charge / (FARADAY * cell.anode_capacity)
    results = _mode_metrics(meas.time, reference, meas, cell)
    return {
        "path": str(path),
        "initial_rest_voltage_V": float(meas.voltage[0]),
        "initial_paper_soc_from_ocv": x0,
        "time": meas.time,
        "truth": reference,
        "results": results,
    }


def summarise_study(study: dict[str, Any]) -> dict[str, Any]:
    """The JSON-able part of :func:`run_dfn_mismatch` / :func:`run_measured`."""
    out = {k: v for k, v in study.items() if k not in ("truth", "time", "results")}
    out["modes"] = {mode: r["metrics"] for mode, r in study["results"].items()}
    return out


def write_study(study: dict[str, Any], name: str, out_dir: str | Path) -> dict[str, Path]:
    """Write ``<name>.json`` and ``<name>.png`` (truth or reference against the estimates)."""
    from socbounds.figures import plot_study

    summary = summarise_study(study)
    return write_report(
        out_dir, {"json": f"{name}.json", "figure": f"{name}.png", "table": f"{name}.md"},
        summary, study_table(summary, name),
        lambda path: plot_study(study, path, STUDY_TITLES.get(name, name)),
    )


STUDY_TITLES = {
    "measured": "Measured cell voltage (paper's UDDSx2) against coulomb counting",
    "mismatch": "PyBaMM DFN as the true cell (model mismatch)",
}


def study_table(summary: dict[str, Any], name: str) -> str:
    """Markdown: per mode, SOC error and how often the reference is inside the interval."""
    lines = [f"## {STUDY_TITLES.get(name, name)}", "",
             "| mode | SOC first within 1 % | RMS SOC error after 10 min | "
             "reference inside the interval after 10 min | mean width |",
             "|---|---|---|---|---|"]
    for mode, m in summary["modes"].items():
        width = m["mean_width_after"]
        lines.append(
            f"| {mode} | {_fmt_minutes(m['soc_within_1pct_s'])} | "
            f"{100 * m['rmse_after_10min']:.2f} % | {100 * m['coverage_after_10min']:.1f} % | "
            f"{'-' if width is None else f'{100 * width:.1f} %'} |"
        )
    return "\n".join(lines) + "\n"
