"""The fit report as text: residual RMS per test and each parameter with its interval."""

from __future__ import annotations

from typing import Any

#: how each fitted parameter is described in the report
DESCRIPTIONS = {
    "x100": "anode stoichiometry at full charge (stage 1)",
    "Q_n": "anode charge per unit stoichiometry",
    "y100": "cathode stoichiometry at full charge (stage 1)",
    "Q_p": "cathode charge per unit stoichiometry",
    "R_f": "lumped film resistance",
    "k_n": "anode rate constant",
    "k_p": "cathode rate constant",
    "tau": "diffusion time R^2/D (both particles)",
    "tau_n": "anode diffusion time R_n^2/D_n",
    "tau_p": "cathode diffusion time R_p^2/D_p",
}


#: a levelled rise of the fitted OCP at least this large [V] is said in the summary
LEVELLED_SHOWN = 1e-3
#: more than this share of the parameters not identified is said in one overall line
MOSTLY_UNIDENTIFIED = 0.5


def _mv(value: Any) -> str:
    return "-" if value is None or value != value else f"{1e3 * float(value):.2f} mV"


def summary_text(report: dict[str, Any]) -> str:
    """Plain-text summary of :attr:`socbounds.studies.fitting.CellFit.report`."""
    ocv, pulses = report["ocv"], report["pulses"]
    lines = [
        f"capacity (C/20 discharge): {ocv['capacity_Ah']:.4f} Ah",
        f"OCV fit: {_mv(ocv['rms_V'])} RMS against the C/20 pseudo-OCV (literature OCPs alone: "
        f"{_mv(ocv['stage1_literature_rms_V'])}); windows x {ocv['windows']['x0']:.4f}.."
        f"{ocv['windows']['x100']:.4f}, y {ocv['windows']['y100']:.4f}.."
        f"{ocv['windows']['y0']:.4f}",
        *([f"  the fitted cathode OCP was levelled by up to {_mv(ocv['table_levelled_V'])} "
           "where the test's OCV rose with discharge (the model's OCPs fall monotonically)"]
          if (ocv.get("table_levelled_V") or 0.0) >= LEVELLED_SHOWN else []),
        f"pulse fit: {_mv(pulses['rms_V'])} RMS over {pulses['samples']} samples",
        *([f"  the pulse log has {pulses['segments'] - 1} gaps where the charge counter moves "
           "without a logged current: each segment starts from rest, and what happened in the "
           "gaps is not fitted (join the test's other files: --pulses FILE --pulses FILE)"]
          if pulses.get("segments", 1) > 1 else []),
        f"rest check (relaxed pulse-test voltages vs fitted OCV): "
        f"{_mv(report['rest_check']['rms_V'])} RMS",
    ]
    rest = report["rest_check"]
    if "aligned_charge_scale" in rest:
        lines.append(
            f"  with the pulse test's charge axis aligned to the OCV test (start SOC "
            f"{rest['aligned_start_soc']:.4f}, charge scale {rest['aligned_charge_scale']:.4f}, "
            f"into q): {_mv(rest['aligned_rms_V'])} RMS")
        lines.append(f"certified model-error band m0 (pulse test, 99.7 % of the time, + "
                     f"repeatability): {_mv(rest['model_error_band_V'])}")
    if ocv.get("hysteresis"):
        lines.append(f"hysteresis (charge above discharge branch): mean "
                     f"{_mv(ocv['hysteresis']['mean_gap_V'])}")
    if report.get("check"):
        check = report["check"]
        lines.append(f"check (not fitted): {_mv(check['rms_V'])} RMS, {_mv(check['max_V'])} max"
                     + (f" (the model stopped: {check['stopped']})" if check.get("stopped")
                        else ""))
    lines.append(f"observer lambda: {report['observer']['lambda']:g}")
    lines.append("parameters (95 % intervals):")
    for name, p in report["parameters"].items():
        lo, hi = p["ci95"]
        flag = "" if p["identified"] else f"  NOT IDENTIFIED: {p['note']}"
        lines.append(f"  {name:6s} {p['value']:.5g} [{lo:.4g}, {hi:.4g}] {p['unit']}"
                     f"  ({DESCRIPTIONS.get(name, '')}){flag}")
    unidentified = sum(not p["identified"] for p in report["parameters"].values())
    if unidentified > MOSTLY_UNIDENTIFIED * len(report["parameters"]):
        lines.append(
            f"  {unidentified} of {len(report['parameters'])} parameters are not identified: "
            "these tests do not determine this cell with the graphite/NCA starting OCPs (a "
            "cell unlike them, or tests too short); the values are a fit of these records, "
            "not the cell's physics, and the certified mode's bands measure how well it fits")
    return "\n".join(lines)


def fit_table(report: dict[str, Any]) -> str:
    """Markdown: the parameters with their intervals and identifiability."""
    rows = ["| parameter | value | 95 % interval | identified |", "|---|---|---|---|"]
    for name, p in report["parameters"].items():
        lo, hi = p["ci95"]
        ident = "yes" if p["identified"] else f"no ({p['note']})"
        rows.append(f"| {name} ({DESCRIPTIONS.get(name, '')}) | {p['value']:.4g} {p['unit']} "
                    f"| {lo:.4g} .. {hi:.4g} | {ident} |")
    return "\n".join(rows) + "\n"
