"""Figures of a fit: the OCV fit, the pulse fit and the unfitted check."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from socbounds.cell.reduced import ReducedModel
from socbounds.plotting import new_axes, save_figure
from socbounds.signals.plausibility import counted_charge

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from socbounds.studies.fitting import CellFit


def plot_ocv_fit(fit: CellFit) -> Figure:
    """Measured discharge and charge branches, the fitted OCV, and the residual."""
    ax = new_axes(2, 1, figsize=(8, 6.5), sharex=True)
    test, cell = fit.ocv_test, fit.cell
    reduced = ReducedModel(cell)
    q = np.linspace(0.0, test.capacity, 600)
    ocv = reduced.ocv(reduced.paper_soc(1.0 - q / test.capacity))
    ax[0].plot(test.discharge.charge, test.discharge.voltage, color="0.55", lw=1,
               label="measured, discharge")
    if test.charge is not None:
        ax[0].plot(test.charge.charge, test.charge.voltage, color="0.75", lw=1, ls="--",
                   label="measured, charge (hysteresis)")
    ax[0].plot(test.discharge.charge, fit.pseudo_ocv, color="tab:blue", lw=0.8,
               label="pseudo-OCV (discharge + instantaneous overpotential)")
    ax[0].plot(q, ocv, color="tab:red", lw=1.2, label="fitted cell OCV")
    ax[0].set_ylabel("Voltage [V]")
    ax[0].legend(fontsize=7)
    model = reduced.ocv(reduced.paper_soc(1.0 - test.discharge.charge / test.capacity))
    ax[1].plot(test.discharge.charge, 1e3 * (model - fit.pseudo_ocv), color="tab:red", lw=0.8)
    ax[1].set_ylim(-30, 30)
    ax[1].axhline(0, color="k", lw=0.5)
    ax[1].set_xlabel("Charge discharged [Ah]")
    ax[1].set_ylabel("Fitted - pseudo-OCV [mV]")
    ax[0].set_title(f"OCV fit: {fit.report['ocv']['rms_V'] * 1e3:.2f} mV RMS in the fitted range")
    return ax[0].figure


def plot_pulse_fit(fit: CellFit) -> Figure:
    """The pulse test, measured and fitted, and the residual of the voltage changes."""
    rec = fit.pulse_record
    ax = new_axes(2, 1, figsize=(9, 6.5), sharex=True)
    hours = rec.time / 3600.0
    ax[0].plot(hours, rec.voltage, color="0.5", lw=0.6, label="measured")
    ax[0].plot(hours, fit.pulse_model, color="tab:red", lw=0.6, label="fitted plant")
    ax[0].set_ylabel("Voltage [V]")
    ax[0].legend(fontsize=7)
    from socbounds.studies.fitting.pulses import event_path

    res = (fit.pulse_model - event_path(fit.pulse_model, rec.on, rec.charge, rec.segments)) - (
        rec.voltage - rec.reference)
    ax[1].plot(hours, 1e3 * res, color="tab:red", lw=0.5)
    ax[1].set_ylabel("Residual about the rests [mV]")
    ax[1].set_xlabel("Time [h]")
    ax[0].set_title(f"Pulse fit: {fit.report['pulses']['rms_V'] * 1e3:.1f} mV RMS")
    return ax[0].figure


def plot_check(fit: CellFit) -> Figure:
    """The unfitted check (1C discharge), measured and simulated from full."""
    meas, model = fit.check, fit.check_model
    assert meas is not None and model is not None
    ax = new_axes(1, 1, figsize=(8, 4))
    charge = counted_charge(meas.time, meas.current)
    ax[0].plot(charge, meas.voltage, color="0.5", label="measured")
    ax[0].plot(charge[: model.size], model, color="tab:red", label="fitted plant (not fitted)")
    ax[0].set_xlabel("Charge discharged [Ah]")
    ax[0].set_ylabel("Voltage [V]")
    ax[0].legend(fontsize=7)
    ax[0].set_title(f"Check: {fit.report['check']['rms_V'] * 1e3:.1f} mV RMS")
    return ax[0].figure


def write_fit_figures(fit: CellFit, out_dir: str | Path) -> dict[str, Path]:
    """``ocv_fit.png``, ``pulse_fit.png`` (and ``check.png``) in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"ocv_fit": save_figure(plot_ocv_fit(fit), out / "ocv_fit.png"),
             "pulse_fit": save_figure(plot_pulse_fit(fit), out / "pulse_fit.png")}
    if fit.check is not None:
        paths["check"] = save_figure(plot_check(fit), out / "check.png")
    return paths
