"""Figures draw into the axes they are given and return the figure; nothing global changes."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

import socbounds as sb
from socbounds.plotting import save_figure
from socbounds.studies.figures import plot_ranking


def test_importing_the_figures_leaves_the_backend_alone() -> None:
    code = ("import matplotlib; before = matplotlib.get_backend(); "
            "import socbounds.plotting, socbounds.studies.figures; "
            "assert matplotlib.get_backend() == before, (before, matplotlib.get_backend())")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_result_plots_draw_into_given_axes(truth, measurement) -> None:
    est = sb.estimate(sb.CellParameters.perez2015(), measurement, soc0=0.3)
    fig = Figure()
    axes = fig.subplots(3, 1)
    assert est.plot(truth.soc, ax=axes) is fig
    assert len(axes[1].collections) == 1  # the interval band
    assert truth.plot() is not fig and isinstance(truth.plot(), Figure)
    with pytest.raises(sb.InputError, match="3 axes"):
        est.plot(ax=axes[:2])


def test_single_axes_figure_and_saving(tmp_path) -> None:
    fig = Figure()
    ax = fig.subplots()
    normalised = {"A": {"eps": 0.1, "q": 0.0, "gamma": 1.0, "delta": 0.05}}
    assert plot_ranking(normalised, "t", ax=ax) is fig
    assert len(ax.patches) == 8  # mean and std bars of four parameters
    assert save_figure(fig, tmp_path / "r.png").stat().st_size > 0
    with pytest.raises(sb.InputError, match="cannot write a figure"):
        save_figure(fig, tmp_path / "r.xyz")
    assert np.isfinite(ax.get_ylim()).all()
