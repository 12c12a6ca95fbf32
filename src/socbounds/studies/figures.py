"""Figures of the studies: the paper's Fig. 3-5 equivalents, validation and reference studies.

Each function draws into the axes it is given (``ax=``) or a new figure and returns the
figure (see :mod:`socbounds.plotting`); :func:`~socbounds.plotting.save_figure` writes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from socbounds.estimation.observer import THETA_NAMES
from socbounds.plotting import (
    SYMBOLS,
    axes_or_new,
    figure_of,
    new_axes,
    sensitivity_axis,
    soc_axis,
    voltage_axis,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from socbounds.studies.paper import Experiment


def plot_reproduction(exp: Experiment, ax: Sequence[Axes] | None = None) -> Figure:
    """The paper's Fig. 3 / Fig. 4 equivalent: current, sensitivities, SOC, voltage (4 axes)."""
    est, truth = exp.estimate, exp.truth
    minutes = (est.time - est.time[0]) / 60
    axes = axes_or_new(ax, 4, figsize=(8, 10))
    axes[0].plot(minutes, truth.current / truth.cell.Q_nom, lw=0.8, color="k")
    axes[0].set_ylabel("current [C-rate]\n(+ discharge)")
    axes[0].set_title(f"(a) input current: {exp.profile.name}", fontsize=9, loc="left")
    sensitivity_axis(axes[1], est)
    axes[1].set_title("(b) SOC sensitivities", fontsize=9, loc="left")
    soc_axis(axes[2], est, truth.soc)
    voltage_axis(axes[3], est)
    axes[2].set_title("(c) bulk SOC: truth, estimate, interval", fontsize=9, loc="left")
    axes[3].set_title("(d) output voltage", fontsize=9, loc="left")
    axes[3].set_xlabel("time [min]")
    return figure_of(axes[0])


def plot_ranking(
    normalised: dict[str, dict[str, float]], title: str = "", ax: Axes | None = None
) -> Figure:
    """The paper's Fig. 5 equivalent: normalised S_rank, mean and std across cycles.

    Parameters
    ----------
    normalised : dict
        Per cycle, ``{parameter: normalised S_rank}``.
    """
    values = np.array([[cycle[name] for name in THETA_NAMES] for cycle in normalised.values()])
    x = np.arange(len(THETA_NAMES))
    (ax,) = axes_or_new(ax, 1, figsize=(7, 4))
    ax.bar(x - 0.2, values.mean(0), 0.4, color="tab:blue", label="mean across cycles")
    ax.bar(x + 0.2, values.std(0), 0.4, color="tab:red", label="standard deviation")
    ax.set_xticks(x, [SYMBOLS[n] for n in THETA_NAMES])
    ax.set_ylabel("normalised $S_{rank}$")
    ax.set_title(title or f"Sensitivity ranking over {len(normalised)} cycles", fontsize=10)
    ax.legend(fontsize=8)
    return figure_of(ax)


def plot_validation(summary: dict[str, Any], ax: Sequence[Axes] | None = None) -> Figure:
    """Coverage (pooled and worst trial) and width / sampled hull per condition (two axes).

    ``summary`` maps each condition to its per-mode summary
    (:meth:`socbounds.studies.validation.ValidationResult.summary`).
    """
    names = list(summary)
    y = np.arange(len(names))
    if ax is None:
        axes = list(new_axes(1, 2, figsize=(11, 0.32 * len(names) + 1.6)))
    else:
        axes = axes_or_new(ax, 2)
    fig = figure_of(axes[0])
    for offset, mode, color in ((-0.2, "certified", "tab:blue"), (0.2, "paper", "tab:orange")):
        pooled = [100 * summary[n][mode]["coverage"] for n in names]
        worst = [100 * summary[n][mode]["worst_trial_coverage"] for n in names]
        axes[0].barh(y + offset, pooled, 0.4, color=color, label=f"{mode} (pooled)")
        axes[0].plot(worst, y + offset, "k|", ms=8)
        ratio = [summary[n][mode]["width_ratio_to_sampled_hull"] for n in names]
        axes[1].barh(y + offset, ratio, 0.4, color=color, label=mode)
    axes[0].plot([], [], "k|", ms=8, label="worst trial")
    axes[0].axvline(99, color="k", ls="--", lw=0.8)
    axes[0].set_yticks(y, names, fontsize=8)
    axes[0].invert_yaxis()
    axes[0].set_xlim(0, 101)
    axes[0].set_xlabel("true SOC inside the interval [%]")
    axes[0].legend(fontsize=7, loc="lower left")
    axes[1].axvline(1.0, color="k", lw=0.8)
    axes[1].axvline(1.5, color="tab:red", ls="--", lw=0.8)
    axes[1].set_yticks(y, [])
    axes[1].invert_yaxis()
    axes[1].set_xlabel("mean width / sampled hull width")
    axes[1].legend(fontsize=7)
    fig.suptitle("Do the intervals contain the truth? (per condition, after the burn-in)",
                 fontsize=10)
    return fig


def plot_study(
    study: dict[str, Any], title: str, ax: Sequence[Axes] | None = None
) -> Figure:
    """Reference SOC against the interval estimate of each mode, and the measured voltage."""
    minutes = (study["time"] - study["time"][0]) / 60
    results = study["results"]
    axes = axes_or_new(ax, len(results) + 1, figsize=(8, 3 + 2.2 * len(results)))
    for panel, (mode, r) in zip(axes, results.items(), strict=False):
        est = r["estimate"]
        panel.fill_between(minutes, est.soc_lower, est.soc_upper, color="tab:blue", alpha=0.2,
                           label=f"interval ({mode})")
        panel.plot(minutes, study["truth"], "k", lw=1.2, label="reference")
        panel.plot(minutes, est.soc, "tab:blue", lw=0.9, label="estimate")
        cov = r["metrics"]["coverage_after_10min"]
        panel.set_title(f"{mode}: reference inside {100 * cov:.1f} % after 10 min, RMS error "
                        f"{100 * r['metrics']['rmse_after_10min']:.2f} %", fontsize=9, loc="left")
        panel.set_ylabel("paper SOC [-]")
        panel.legend(fontsize=7, loc="upper right")
    est = next(iter(results.values()))["estimate"]
    axes[-1].plot(minutes, est.measured_voltage, color="0.5", lw=0.6, label="measured")
    axes[-1].plot(minutes, est.voltage, "tab:blue", lw=0.8, label="estimate")
    axes[-1].set_ylabel("voltage [V]")
    axes[-1].set_xlabel("time [min]")
    axes[-1].legend(fontsize=7)
    figure_of(axes[0]).suptitle(title, fontsize=10)
    return figure_of(axes[0])


def plot_panasonic_cycle(
    result: dict[str, Any], name: str, ax: Sequence[Axes] | None = None
) -> Figure:
    """One drive cycle of the Panasonic study: cell SOC with its interval and the reference,
    measured and model voltage, and the error (:mod:`socbounds.studies.panasonic`)."""
    from socbounds import defaults

    est, ref, m = result["estimate"], result["reference"], result["metrics"]
    minutes = (est.time - est.time[0]) / 60
    axes = axes_or_new(ax, 3, figsize=(8, 8))
    axes[0].fill_between(minutes, 100 * est.cell_soc_lower, 100 * est.cell_soc_upper,
                         color="tab:blue", alpha=0.25, lw=0, label="certified interval")
    axes[0].plot(minutes, 100 * ref, "k", lw=1.1, label="reference 1 + Ah/Q_C20")
    axes[0].plot(minutes, 100 * est.cell_soc, "tab:blue", lw=0.9, label="estimate")
    axes[0].set_ylabel("cell SOC [%]")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(
        f"{name}: RMSE {100 * m['rmse']:.2f} %, max {100 * m['max_error']:.2f} %, coverage "
        f"{100 * m['coverage']:.1f} %, width {100 * m['mean_width']:.1f} % (after "
        f"{defaults.BURN_IN / 60:.0f} min)", fontsize=9, loc="left")
    axes[1].plot(minutes, est.measured_voltage, color="0.55", lw=0.4, label="measured")
    axes[1].plot(minutes, est.voltage, "tab:red", lw=0.4, label="model (observer)")
    axes[1].set_ylabel("voltage [V]")
    axes[1].legend(fontsize=7, loc="upper right")
    err = 100 * (est.cell_soc - ref)
    axes[2].fill_between(minutes, 100 * (est.cell_soc_lower - ref),
                         100 * (est.cell_soc_upper - ref), color="tab:blue", alpha=0.2, lw=0)
    axes[2].plot(minutes, err, "tab:blue", lw=0.8)
    axes[2].axhline(0, color="k", lw=0.5)
    axes[2].axvline(defaults.BURN_IN / 60, color="0.5", lw=0.6, ls=":")
    axes[2].set_ylim(-15, 15)
    axes[2].set_ylabel("error [% cell SOC]")
    axes[2].set_xlabel("time [min]")
    return figure_of(axes[0])
