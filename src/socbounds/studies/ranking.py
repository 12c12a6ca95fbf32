"""The paper's sensitivity ranking over six drive cycles (Fig. 5, eq. 57).

For each cycle the plant (full SPM, nominal cell, paper SOC 0.6) is simulated, its
voltage measured with 2 mV noise, and the interval observer run from 0.3 with
``lambda = -5``. The ranking metric is ``S_rank_i = (1/T) int_0^T |dSOC/dtheta_i| dt``
on the paper SOC; per cycle it is normalised by its largest entry (the top
parameter scores 1), then averaged across cycles with the standard deviation, as
in the paper's Fig. 5.

The cycles are the paper's own per-cell currents (``shared/data/paper-currents``)
when present; otherwise the product's own EPA cycles through the vehicle model,
rescaled to remove 40 % of capacity net as the authors did, clearly labelled as
substitutes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.drivecycles.catalogue import drive_cycle
from socbounds.estimation.estimate import estimate
from socbounds.estimation.observer import THETA_NAMES
from socbounds.plant import simulate
from socbounds.signals.profile import Profile
from socbounds.studies.reporting import write_report
from socbounds.studies.shared_data import find_shared_data

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

PAPER_CYCLES = ("UDDSx2", "US06x3", "SC04x4", "LA92x2", "DC1", "DC2")
PAPER_ORDER = ["gamma", "q", "eps", "delta"]
#: what stands in for the paper's cycles without the reference data (cycle, repeats)
SUBSTITUTES = (("UDDS", 2), ("US06", 3), ("HWFET", 3))


@dataclass
class RankingResult:
    """Per-cycle S_rank values and their normalised summary."""

    cycles: dict[str, dict[str, Any]] = field(default_factory=dict)
    source: str = ""
    mode: str = "paper"

    def normalised(self) -> dict[str, dict[str, float]]:
        return {name: c["normalised"] for name, c in self.cycles.items()}

    @property
    def title(self) -> str:
        title = "Normalised sensitivity ranking (dSOC/dtheta)"
        return title + (" - substitute cycles" if self.source.startswith("SUBSTITUTES") else "")

    def plot(self, ax: Axes | None = None) -> Figure:
        """The paper's Fig. 5 equivalent (:func:`~socbounds.studies.figures.plot_ranking`)."""
        from socbounds.studies.figures import plot_ranking

        return plot_ranking(self.normalised(), self.title, ax=ax)

    def summary(self) -> dict[str, Any]:
        values = np.array([[c["normalised"][n] for n in THETA_NAMES]
                           for c in self.cycles.values()])
        mean, std = values.mean(0), values.std(0)
        order = [THETA_NAMES[i] for i in np.argsort(-mean)]
        return {
            "mean_normalised": dict(zip(THETA_NAMES, map(float, mean), strict=True)),
            "std_normalised": dict(zip(THETA_NAMES, map(float, std), strict=True)),
            "order": order,
            "gamma_first_on_every_cycle": all(c["order"][0] == "gamma"
                                              for c in self.cycles.values()),
            "cycles_matching_paper_order": [n for n, c in self.cycles.items()
                                            if c["order"] == PAPER_ORDER],
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "cycles": self.cycles,
            "paper_order": PAPER_ORDER,
            "source": self.source,
            "mode": self.mode,
            "sensitivity_variable": "paper SOC (dSOC/dtheta_i)",
            "normalisation": "per cycle, divided by the largest S_rank of that cycle",
            **self.summary(),
        }


def ranking_profiles(cell: CellParameters) -> tuple[list[Profile], str]:
    """The six paper currents when present, else the labelled substitutes."""
    shared = find_shared_data()
    folder = shared / "paper-currents" if shared else None
    if folder is not None and all((folder / f"{n}.csv").is_file() for n in PAPER_CYCLES):
        profiles = [
            Profile.from_csv(folder / f"{n}.csv", "t_s", "I_A_positive_discharge", name=n)
            for n in PAPER_CYCLES
        ]
        return profiles, "the paper's per-cell currents (shared/data/paper-currents)"
    profiles = [
        drive_cycle(name, repeats=k, net_fraction=0.4, capacity_Ah=cell.Q_nom)
        for name, k in SUBSTITUTES
    ]
    return profiles, (
        "SUBSTITUTES for the paper's cycles (reference data absent): shipped EPA "
        "schedules through the vehicle model, each rescaled to 40 % of capacity net"
    )


def rank_cycle(cell: CellParameters, profile: Profile, mode: str = "paper") -> dict[str, Any]:
    """S_rank of one cycle under the paper's experiment settings."""
    truth = simulate(cell, profile, defaults.PLANT_SOC0, stop_at_cutoff=True)
    meas = truth.measure(noise_std=defaults.NOISE_STD, seed=defaults.SEED)
    est = estimate(cell, meas, soc0=defaults.OBSERVER_SOC0, lam=defaults.LAMBDA, mode=mode)
    ranking = est.ranking()
    top = float(ranking.iloc[0])
    return {
        "S_rank": {n: float(ranking[n]) for n in THETA_NAMES},
        "normalised": {n: float(ranking[n]) / top for n in THETA_NAMES},
        "order": list(ranking.index),
        "duration_s": float(truth.time[-1] - truth.time[0]),
        "stop_reason": truth.stop_reason,
    }


def run_ranking(cell: CellParameters | None = None, mode: str = "paper") -> RankingResult:
    """Rank the four parameters over the six cycles (or the substitutes)."""
    cell = cell or CellParameters.perez2015()
    profiles, source = ranking_profiles(cell)
    result = RankingResult(source=source, mode=mode)
    for profile in profiles:
        result.cycles[profile.name] = rank_cycle(cell, profile, mode)
    return result


def ranking_table(result: RankingResult) -> str:
    """Markdown: per-cycle S_rank and order, the mean, and the paper's order (no heading)."""
    head = "| cycle | " + " | ".join(f"S_rank {n}" for n in THETA_NAMES) + " | order |"
    lines = [f"Cycles: {result.source}.", "",
             head, "|---" * (len(THETA_NAMES) + 2) + "|"]
    for name, c in result.cycles.items():
        vals = " | ".join(f"{c['S_rank'][n]:.4g}" for n in THETA_NAMES)
        lines.append(f"| {name} | {vals} | {' > '.join(c['order'])} |")
    summary = result.summary()
    mean = " | ".join(f"{summary['mean_normalised'][n]:.3f} +- {summary['std_normalised'][n]:.3f}"
                      for n in THETA_NAMES)
    lines.append(f"| **mean normalised** | {mean} | {' > '.join(summary['order'])} |")
    lines += ["", f"Paper's order: {' > '.join(PAPER_ORDER)}. Measured mean order: "
              f"{' > '.join(summary['order'])}. gamma first on every cycle: "
              f"{summary['gamma_first_on_every_cycle']}.", ""]
    return "\n".join(lines)


def write_ranking(result: RankingResult, out_dir: str | Path) -> dict[str, Path]:
    """Write ``ranking.json``, ``ranking.md`` and the Fig. 5 equivalent ``ranking.png``."""
    from socbounds.plotting import save_figure

    return write_report(
        out_dir, {"json": "ranking.json", "table": "ranking.md", "figure": "ranking.png"},
        result.to_json(), ranking_table(result), lambda path: save_figure(result.plot(), path),
    )
