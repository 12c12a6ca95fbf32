"""Figures: simulations, estimates and the paper's Fig. 3-5 equivalents (PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from socbounds.observer import THETA_NAMES

if TYPE_CHECKING:
    from socbounds.estimate import Estimate
    from socbounds.experiments import Experiment
    from socbounds.plant import SimulationResult

SYMBOLS = {"eps": r"$\varepsilon$ (S1)", "q": "$q$ (S2)", "gamma": r"$\gamma$ (S3)",
           "delta": r"$\delta$ (S4)"}
COLORS = {"eps": "tab:blue", "q": "tab:orange", "gamma": "tab:green", "delta": "tab:red"}


def _save(fig: plt.Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_simulation(result: SimulationResult, path: str | Path) -> Path:
    """Current, voltage and SOC of a plant simulation."""
    minutes = (result.time - result.time[0]) / 60
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(minutes, result.current / result.cell.Q_nom, lw=0.8)
    axes[0].set_ylabel("current [C-rate]\n(+ discharge)")
    axes[1].plot(minutes, result.voltage, lw=0.8)
    axes[1].set_ylabel("voltage [V]")
    axes[2].plot(minutes, result.soc, label="paper SOC (bulk anode stoichiometry)")
    axes[2].plot(minutes, result.cell_soc, label="cell SOC")
    axes[2].set_ylabel("SOC [-]")
    axes[2].legend(loc="best", fontsize=8)
    axes[2].set_xlabel("time [min]")
    axes[0].set_title(f"SPM simulation: {result.name}")
    if result.stop_reason:
        axes[1].set_title(result.stop_reason, fontsize=8)
    return _save(fig, path)


def _estimate_axes(axes, est: Estimate, true_soc: np.ndarray | None) -> None:
    minutes = (est.time - est.time[0]) / 60
    ax_soc, ax_v = axes
    ax_soc.fill_between(minutes, est.soc_lower, est.soc_upper, color="tab:blue", alpha=0.2,
                        label=f"interval ({est.mode})")
    if true_soc is not None:
        ax_soc.plot(minutes, true_soc, "k", lw=1.2, label="true SOC")
    ax_soc.plot(minutes, est.soc, "tab:blue", lw=1, label="estimate")
    ax_soc.set_ylabel("bulk SOC [-]")
    ax_soc.legend(loc="best", fontsize=8)
    ax_v.plot(minutes, est.measured_voltage, color="0.6", lw=0.6, label="measured (noisy)")
    ax_v.plot(minutes, est.voltage, "tab:blue", lw=0.9, label="estimate")
    ax_v.plot(minutes, est.voltage_lower, "tab:blue", lw=0.6, ls="--", label="bounds")
    ax_v.plot(minutes, est.voltage_upper, "tab:blue", lw=0.6, ls="--")
    ax_v.set_ylabel("voltage [V]")
    ax_v.legend(loc="best", fontsize=8)
    lo, hi = np.percentile(est.measured_voltage, [0.5, 99.5])
    pad = 0.1 * (hi - lo) + 0.01
    ax_v.set_ylim(lo - pad, hi + pad)


def _sensitivity_axis(ax, est: Estimate) -> None:
    minutes = (est.time - est.time[0]) / 60
    for name in THETA_NAMES:
        ax.plot(minutes, est.sensitivity[name], color=COLORS[name], lw=0.9, label=SYMBOLS[name])
    ax.set_ylabel(r"$\partial$SOC/$\partial\theta_i$")
    ax.legend(loc="best", fontsize=8, ncol=4)


def plot_estimate(
    est: Estimate, path: str | Path, true_soc: np.ndarray | None = None
) -> Path:
    """Sensitivities, SOC with bounds and voltage with bounds of an estimate."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    _sensitivity_axis(axes[0], est)
    _estimate_axes(axes[1:], est, true_soc)
    axes[-1].set_xlabel("time [min]")
    axes[0].set_title(f"Interval SOC estimate: {est.name}")
    return _save(fig, path)


def plot_reproduction(exp: Experiment, path: str | Path) -> Path:
    """The paper's Fig. 3 / Fig. 4 equivalent: current, sensitivities, SOC, voltage."""
    est, truth = exp.estimate, exp.truth
    minutes = (est.time - est.time[0]) / 60
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    axes[0].plot(minutes, truth.current / truth.cell.Q_nom, lw=0.8, color="k")
    axes[0].set_ylabel("current [C-rate]\n(+ discharge)")
    axes[0].set_title(f"(a) input current: {exp.profile.name}", fontsize=9, loc="left")
    _sensitivity_axis(axes[1], est)
    axes[1].set_title("(b) SOC sensitivities", fontsize=9, loc="left")
    _estimate_axes(axes[2:], est, truth.soc)
    axes[2].set_title("(c) bulk SOC: truth, estimate, interval", fontsize=9, loc="left")
    axes[3].set_title("(d) output voltage", fontsize=9, loc="left")
    axes[3].set_xlabel("time [min]")
    return _save(fig, path)


def plot_ranking(
    normalised: dict[str, dict[str, float]], path: str | Path, title: str = ""
) -> Path:
    """The paper's Fig. 5 equivalent: normalised S_rank, mean and std across cycles.

    Parameters
    ----------
    normalised : dict
        Per cycle, ``{parameter: normalised S_rank}``.
    """
    values = np.array([[cycle[name] for name in THETA_NAMES] for cycle in normalised.values()])
    x = np.arange(len(THETA_NAMES))
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.bar(x - 0.2, values.mean(0), 0.4, color="tab:blue", label="mean across cycles")
    ax.bar(x + 0.2, values.std(0), 0.4, color="tab:red", label="standard deviation")
    ax.set_xticks(x, [SYMBOLS[n] for n in THETA_NAMES])
    ax.set_ylabel("normalised $S_{rank}$")
    ax.set_title(title or f"Sensitivity ranking over {len(normalised)} cycles", fontsize=10)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_validation(summary: dict, path: str | Path) -> Path:
    """Coverage and width (relative to the sampled hull) per interval mode."""
    modes = list(summary["modes"])
    coverage = [100 * summary["modes"][m]["coverage"] for m in modes]
    worst = [100 * summary["modes"][m]["worst_trial_coverage"] for m in modes]
    ratio = [summary["modes"][m]["width_ratio_to_sampled_hull"] for m in modes]
    x = np.arange(len(modes))
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    axes[0].bar(x - 0.2, coverage, 0.4, label="pooled")
    axes[0].bar(x + 0.2, worst, 0.4, label="worst trial")
    axes[0].axhline(99, color="k", ls="--", lw=0.8, label="99 %")
    axes[0].set_xticks(x, modes)
    axes[0].set_ylabel("true SOC inside the interval [%]")
    axes[0].set_ylim(min(min(worst), 90) - 2, 100.5)
    axes[0].legend(fontsize=8)
    axes[1].bar(x, ratio, 0.5, color="tab:gray")
    axes[1].axhline(1.0, color="k", lw=0.8)
    axes[1].axhline(1.5, color="tab:red", ls="--", lw=0.8, label="aim 1.5x")
    axes[1].set_xticks(x, modes)
    axes[1].set_ylabel("mean width / sampled hull width")
    axes[1].legend(fontsize=8)
    fig.suptitle("Do the intervals contain the truth?", fontsize=10)
    return _save(fig, path)


def plot_study(study: dict, path: str | Path, title: str) -> Path:
    """Reference SOC against the interval estimate of each mode, and the measured voltage."""
    minutes = (study["time"] - study["time"][0]) / 60
    results = study["results"]
    fig, axes = plt.subplots(len(results) + 1, 1, figsize=(8, 3 + 2.2 * len(results)),
                             sharex=True)
    for ax, (mode, r) in zip(axes, results.items(), strict=False):
        est = r["estimate"]
        ax.fill_between(minutes, est.soc_lower, est.soc_upper, color="tab:blue", alpha=0.2,
                        label=f"interval ({mode})")
        ax.plot(minutes, study["truth"], "k", lw=1.2, label="reference")
        ax.plot(minutes, est.soc, "tab:blue", lw=0.9, label="estimate")
        cov = r["metrics"]["coverage_after_10min"]
        ax.set_title(f"{mode}: reference inside {100 * cov:.1f} % after 10 min, RMS error "
                     f"{100 * r['metrics']['rmse_after_10min']:.2f} %", fontsize=9, loc="left")
        ax.set_ylabel("paper SOC [-]")
        ax.legend(fontsize=7, loc="upper right")
    est = next(iter(results.values()))["estimate"]
    axes[-1].plot(minutes, est.measured_voltage, color="0.5", lw=0.6, label="measured")
    axes[-1].plot(minutes, est.voltage, "tab:blue", lw=0.8, label="estimate")
    axes[-1].set_ylabel("voltage [V]")
    axes[-1].set_xlabel("time [min]")
    axes[-1].legend(fontsize=7)
    axes[0].figure.suptitle(title, fontsize=10)
    return _save(fig, path)
