"""The paper's experiments (``spec/MODEL.md`` §8) and their metrics.

Settings, fixed here and never tuned to match the paper: the plant is the full SPM
of the nominal cell starting at rest at paper SOC 0.6; the observer starts at 0.3
with ``lambda = -5``, the paper's parameter box and 2 mV Gaussian voltage noise
(seed 0).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from socbounds.bounds import Bounds
from socbounds.dataio import find_shared_data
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

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "metrics": out / "metrics.json",
        "figure": out / f"{exp.name}.png",
        "table": out / "table.md",
    }
    paths["metrics"].write_text(json.dumps(exp.metrics, indent=2) + "\n")
    plot_reproduction(exp, paths["figure"])
    header = f"# Reproduction: {exp.name}\n\nCurrent: {exp.source}.\n\n"
    paths["table"].write_text(header + metrics_table([exp]))
    return paths
