"""The paper's experiments (its section V; settings in ``docs/model.md``) and their metrics.

Settings, fixed here and never tuned to match the paper: the plant is the full SPM
of the nominal cell starting at rest at paper SOC 0.6; the observer starts at 0.3
with ``lambda = -5``, the paper's parameter box and 2 mV Gaussian voltage noise
(seed 0).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.drivecycles.catalogue import drive_cycle
from socbounds.errors import InputError
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.estimate import Estimate, estimate
from socbounds.plant import SimulationResult, simulate
from socbounds.signals.profile import Profile
from socbounds.studies.reporting import write_report
from socbounds.studies.scoring import convergence_metrics, fmt_minutes
from socbounds.studies.shared_data import find_shared_data

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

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

    def plot(self, ax: Sequence[Axes] | None = None) -> Figure:
        """The paper's Fig. 3 / 4 equivalent (four axes; see :mod:`socbounds.studies.figures`)."""
        from socbounds.studies.figures import plot_reproduction

        return plot_reproduction(self, ax=ax)


def udds_profile(cell: CellParameters) -> tuple[Profile, str]:
    """The UDDS x2 current: the paper's own when ``shared/data`` is present.

    Otherwise the product's own UDDS x2 from the EPA speed trace through the vehicle
    model (``docs/model.md``), rescaled like the authors' (40 % of capacity net).
    """
    shared = find_shared_data()
    path = shared / "paper-currents" / "UDDSx2.csv" if shared else None
    if path is not None and path.is_file():
        profile = Profile.from_csv(path, "t_s", "I_A_positive_discharge", name="UDDSx2")
        return profile, f"paper's measured current ({path.name})"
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
        profile, source = Profile.pulse(cell.Q_nom), "pulse cycle of docs/model.md"
    elif name == "udds":
        profile, source = udds_profile(cell)
    else:
        raise InputError(f"unknown experiment {name!r}: use 'pulse' or 'udds'")
    truth = simulate(cell, profile, defaults.PLANT_SOC0)
    measurement = truth.measure(noise_std=defaults.NOISE_STD, seed=defaults.SEED)
    est = estimate(
        cell, measurement, soc0=defaults.OBSERVER_SOC0, bounds=bounds, lam=defaults.LAMBDA,
        mode=mode,
    )
    metrics = convergence_metrics(truth.time, truth.soc, est)
    metrics["paper"] = PAPER.get(name, {})
    metrics["settings"] = {
        "cell": cell.name,
        "plant_soc0": defaults.PLANT_SOC0,
        "observer_soc0": defaults.OBSERVER_SOC0,
        "lambda": defaults.LAMBDA,
        "noise_std_V": defaults.NOISE_STD,
        "seed": defaults.SEED,
        "mode": mode,
        "bounds": est.bounds.to_dict(),
        "profile": profile.name,
        "profile_source": source,
        "duration_s": profile.duration,
        "sensitivity_variable": "paper SOC (dSOC/dtheta)",
    }
    return Experiment(name, profile, truth, est, metrics, source)


def metrics_table(experiments: list[Experiment]) -> str:
    """Markdown: the paper's figures beside the measured ones, two columns per experiment.

    The first line names each experiment's current (the paper's own or a substitute);
    the README's paper table is this function's output for ``[pulse, udds]``.
    """
    sources = "; ".join(f"{exp.profile.name}: {exp.source}" for exp in experiments)
    head = "| metric |" + "".join(f" paper, {exp.profile.name} | measured, {exp.profile.name} |"
                                  for exp in experiments)
    labels = ("SOC error first below 1 %", "SOC error stays below 1 % from",
              "voltage error vs measured first below 3 mV", "sensitivity order",
              "true SOC inside the interval (after 1 % reached)",
              "RMS SOC error after 1 % reached", "mean interval width after 1 % reached")
    columns = []
    for exp in experiments:
        m, p = exp.metrics, exp.metrics.get("paper", {})
        columns.append([
            (fmt_minutes(p.get("soc_within_1pct_s")) if p else "-",
             fmt_minutes(m["soc_within_1pct_s"])),
            ("-", fmt_minutes(m["soc_settled_1pct_s"])),
            (fmt_minutes(p.get("voltage_within_3mV_s")) if p else "-",
             fmt_minutes(m["voltage_within_3mV_s"])),
            (" > ".join(p.get("rank", [])) or "-", " > ".join(m["rank"])),
            (p.get("coverage", "-"),
             "-" if m["coverage"] is None else f"{100 * m['coverage']:.1f} % of samples"),
            ("-", "-" if m["soc_rmse_after"] is None else f"{100 * m['soc_rmse_after']:.2f} %"),
            ("-", "-" if m["mean_width_after"] is None
             else f"{100 * m['mean_width_after']:.1f} %"),
        ])
    lines = [f"Currents: {sources}.", "", head, "|---" * (1 + 2 * len(experiments)) + "|"]
    for i, label in enumerate(labels):
        cells = "".join(f" {paper} | {measured} |" for paper, measured in
                        (column[i] for column in columns))
        lines.append(f"| {label} |{cells}")
    return "\n".join(lines) + "\n"


def write_experiment(exp: Experiment, out_dir: str | Path) -> dict[str, Path]:
    """Write ``metrics.json``, the figure and the markdown table of one experiment."""
    from socbounds.plotting import save_figure

    header = f"# Reproduction: {exp.name}\n\n"
    return write_report(
        out_dir, {"metrics": "metrics.json", "figure": f"{exp.name}.png", "table": "table.md"},
        exp.metrics, header + metrics_table([exp]), lambda path: save_figure(exp.plot(), path),
    )
