"""Figures of the core results: a simulation and an interval estimate (matplotlib).

Every function draws into the axes it is given (``ax=``) or into a new figure, and
returns the :class:`~matplotlib.figure.Figure`; :func:`save_figure` writes one to disk.
No pyplot state and no backend switch: figures are plain
:class:`~matplotlib.figure.Figure` objects, so this works headless and inside notebooks
alike. ``SimulationResult.plot`` and ``Estimate.plot`` call these.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from socbounds.errors import InputError

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from socbounds.estimation.estimate import Estimate
    from socbounds.plant import SimulationResult

#: parameter symbols and colours of the sensitivity panels (the paper's S1..S4)
SYMBOLS = {"eps": r"$\varepsilon$ (S1)", "q": "$q$ (S2)", "gamma": r"$\gamma$ (S3)",
           "delta": r"$\delta$ (S4)"}
COLORS = {"eps": "tab:blue", "q": "tab:orange", "gamma": "tab:green", "delta": "tab:red"}
#: image formats :func:`save_figure` writes
FORMATS = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def new_axes(rows: int, cols: int = 1, **kwargs: Any) -> np.ndarray:
    """A new figure's axes as an array of shape ``(rows * cols,)``."""
    from matplotlib.figure import Figure

    sharex = kwargs.pop("sharex", False)
    fig = Figure(**kwargs)
    return np.asarray(fig.subplots(rows, cols, squeeze=False, sharex=sharex)).ravel()


def axes_or_new(
    ax: Axes | Sequence[Axes] | None, count: int, **kwargs: Any
) -> list[Axes]:
    """The ``count`` axes a plot draws into: the given ones, or a new figure's."""
    if ax is None:
        return list(new_axes(count, 1, sharex=count > 1, **kwargs))
    axes = [ax] if not isinstance(ax, Sequence) and not isinstance(ax, np.ndarray) else list(ax)
    if len(axes) != count:
        raise InputError(f"this figure draws into {count} axes, got {len(axes)}")
    return axes


def figure_of(ax: Axes) -> Figure:
    """The (root) figure an axes belongs to."""
    return cast("Figure", ax.get_figure(root=True))


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (PNG, PDF, SVG or JPEG, by the suffix)."""
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise InputError(f"cannot write a figure as {path.name!r}: use one of {', '.join(FORMATS)}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=120, bbox_inches="tight")
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path


def _minutes(time: np.ndarray) -> np.ndarray:
    return (time - time[0]) / 60


def plot_simulation(
    result: SimulationResult, ax: Sequence[Axes] | None = None
) -> Figure:
    """Current, voltage and SOC of a plant simulation (three axes)."""
    axes = axes_or_new(ax, 3, figsize=(8, 7))
    minutes = _minutes(result.time)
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
    return figure_of(axes[0])


def soc_axis(ax: Axes, est: Estimate, true_soc: np.ndarray | None = None) -> None:
    """Paper SOC with its interval as a band, and the truth where known."""
    minutes = _minutes(est.time)
    ax.fill_between(minutes, est.soc_lower, est.soc_upper, color="tab:blue", alpha=0.2,
                    label=f"interval ({est.mode})")
    if true_soc is not None:
        ax.plot(minutes, true_soc, "k", lw=1.2, label="true SOC")
    ax.plot(minutes, est.soc, "tab:blue", lw=1, label="estimate")
    ax.set_ylabel("bulk SOC [-]")
    ax.legend(loc="best", fontsize=8)


def voltage_axis(ax: Axes, est: Estimate) -> None:
    """Measured against estimated voltage with its bounds."""
    minutes = _minutes(est.time)
    ax.plot(minutes, est.measured_voltage, color="0.6", lw=0.6, label="measured (noisy)")
    ax.plot(minutes, est.voltage, "tab:blue", lw=0.9, label="estimate")
    ax.plot(minutes, est.voltage_lower, "tab:blue", lw=0.6, ls="--", label="bounds")
    ax.plot(minutes, est.voltage_upper, "tab:blue", lw=0.6, ls="--")
    ax.set_ylabel("voltage [V]")
    ax.legend(loc="best", fontsize=8)
    lo, hi = np.percentile(est.measured_voltage, [0.5, 99.5])
    pad = 0.1 * (hi - lo) + 0.01
    ax.set_ylim(lo - pad, hi + pad)


def sensitivity_axis(ax: Axes, est: Estimate) -> None:
    """The four SOC sensitivities dSOC/dtheta."""
    minutes = _minutes(est.time)
    for name, values in est.sensitivity.items():
        ax.plot(minutes, values, color=COLORS[name], lw=0.9, label=SYMBOLS[name])
    ax.set_ylabel(r"$\partial$SOC/$\partial\theta_i$")
    ax.legend(loc="best", fontsize=8, ncol=4)


def plot_estimate(
    est: Estimate, true_soc: np.ndarray | None = None, ax: Sequence[Axes] | None = None
) -> Figure:
    """Sensitivities, SOC with bounds and voltage with bounds of an estimate (three axes)."""
    axes = axes_or_new(ax, 3, figsize=(8, 8))
    sensitivity_axis(axes[0], est)
    soc_axis(axes[1], est, true_soc)
    voltage_axis(axes[2], est)
    axes[-1].set_xlabel("time [min]")
    axes[0].set_title(f"Interval SOC estimate: {est.name}")
    return figure_of(axes[0])
