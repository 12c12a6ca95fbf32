r"""Parameterise an SPM from a cell's own tests: :func:`fit_cell`.

From a low-rate OCV test, the stoichiometry windows, capacities and the cathode OCP
(:mod:`~socbounds.studies.fitting.ocv`); from a pulse test, the film resistance,
kinetics and diffusion (:mod:`~socbounds.studies.fitting.pulses`), with
:func:`scipy.optimize.least_squares` on the project's plant; a 1C discharge as a
check that is not fitted; confidence intervals and identifiability
(:mod:`~socbounds.studies.fitting.confidence`); the observer gain
(:mod:`~socbounds.studies.fitting.tuning`) and the certified mode's uncertainty model
(:mod:`~socbounds.studies.fitting.uncertainty`), all from the characterisation tests.

The order: windows and cathode OCP from the raw low-rate discharge; pulses; the
OCV table again from the discharge corrected by the fitted model's instantaneous
overpotential at its current; the checks; the gain; the uncertainty.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import norm

from socbounds.cell.ocp import OCP, graphite_chen2020, nca_kim2011
from socbounds.cell.parameters import CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.checks import plain, real_number, whole_number
from socbounds.errors import InputError, ModelWarning
from socbounds.plant import simulate
from socbounds.signals.measurement import Measurement
from socbounds.signals.plausibility import counted_charge
from socbounds.signals.profile import Profile
from socbounds.studies.fitting.confidence import (
    AT_BOUND_NOTE,
    CONFIDENCE,
    ParameterEstimate,
    intervals,
)
from socbounds.studies.fitting.ocv import (
    FIT_RANGE,
    TEMPLATE_GEOMETRY,
    OCVTest,
    at_rest,
    cathode_table,
    cell_from_windows,
    check_limits,
    fit_windows,
    split_ocv_test,
)
from socbounds.studies.fitting.pulses import (
    PulseRecord,
    fit_pulses,
    prepare_pulses,
    pulse_residual,
    simulate_record,
    with_dynamics,
)
from socbounds.studies.fitting.tuning import (
    LAMBDAS,
    GainChoice,
    choose_gain,
    errors_after_burn_in,
)
from socbounds.studies.fitting.uncertainty import (
    SensorAccuracy,
    UncertaintyModel,
    estimate_options,
    uncertainty_model,
)

__all__ = [
    "CellFit", "SensorAccuracy", "UncertaintyModel", "default_template", "estimate_options",
    "fit_cell",
]

#: z of the reported intervals
_Z95 = float(norm.ppf(0.5 + CONFIDENCE / 2))
#: the pulse test's start SOC its rests give may differ from the one stated by this much
#: before the fit says so
START_MISMATCH = 0.05
#: a rest counts for the rest check when it lasted at least this long [s]
REST_CHECK_MIN = 600.0
#: rest samples used for the noise estimate start this long after a load [s]
NOISE_AFTER = 60.0


def default_template(
    ocp_n: OCP | None = None, ocp_p: OCP | None = None, name: str = "fitted"
) -> CellParameters:
    """Starting point of a fit: NCA_Kim2011 geometry, Chen 2020 graphite, Kim 2011 NCA.

    The geometry's numbers do not matter to the fitted cell (only capacities, time
    constants and kinetic scales do); the OCPs are the literature starting points.
    """
    g = TEMPLATE_GEOMETRY
    return CellParameters(
        L_n=g["L_n"], L_sep=g["L_sep"], L_p=g["L_p"], R_n=g["R_n"], R_p=g["R_p"],
        eps_s_n=g["eps_s_n"], eps_s_p=0.41, D_n=9e-14, D_p=3e-15, c_max_n=g["c_max_n"],
        c_max_p=g["c_max_p"], c_e=g["c_e"], k_n=7.5e-5, k_p=4.8e-6, alpha=g["alpha"],
        R_f_n=0.0, A=0.1, T=298.15, n_Li=0.2, Q_nom=3.0, V_min=2.5, V_max=4.2,
        ocp_n=ocp_n or graphite_chen2020(), ocp_p=ocp_p or nca_kim2011(), name=name,
    )


@dataclass(frozen=True)
class CellFit:
    """A fitted cell, its report and its uncertainty model.

    Attributes
    ----------
    cell : CellParameters
    report : dict
        JSON-able: residual RMS per test, each parameter with its 95 % interval and
        whether the data identify it, the checks, the observer gain.
    uncertainty : UncertaintyModel
        For the certified mode (:func:`estimate_options`).
    """

    cell: CellParameters
    report: dict[str, Any]
    uncertainty: UncertaintyModel
    ocv_test: OCVTest = field(repr=False)
    pseudo_ocv: np.ndarray = field(repr=False)
    pulse_record: PulseRecord = field(repr=False)
    pulse_model: np.ndarray = field(repr=False)
    check: Measurement | None = field(default=None, repr=False)
    check_model: np.ndarray | None = field(default=None, repr=False)
    gain: GainChoice | None = field(default=None, repr=False)

    def save(self, path: str | Path) -> Path:
        """``cell.json``: the cell, the fit report and the uncertainty model."""
        return self.cell.save(path, fit=self.report, uncertainty=self.uncertainty.to_dict())

    def estimate_options(self, cell_soc0: float) -> dict[str, Any]:
        """:func:`socbounds.estimate` keywords for the certified mode from ``cell_soc0``."""
        return estimate_options(self.uncertainty, self.cell, cell_soc0=cell_soc0)

    def plot(self, out_dir: str | Path) -> dict[str, Path]:
        """Write the OCV-fit and pulse-fit figures (and the check's) into ``out_dir``."""
        from socbounds.studies.fitting.figures import write_fit_figures

        return write_fit_figures(self, out_dir)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if np.size(values) else float("nan")


def _instantaneous_overpotential(cell: CellParameters, charge: np.ndarray,
                                 current: np.ndarray) -> np.ndarray:
    """``h(x, 0) - h(x, I)`` at the bulk state of each sample [V] (>0 on discharge)."""
    reduced = ReducedModel(cell)
    x = reduced.paper_soc(1.0 - charge / cell.Q_nom)
    c = x * cell.c_max_n
    return reduced.h(c, np.zeros_like(c)) - reduced.h(c, current)


def _rest_check(cell: CellParameters, meas: Measurement, record: PulseRecord,
                charge: np.ndarray, start_soc: float) -> tuple[float, np.ndarray]:
    """Voltages at the end of rests of at least REST_CHECK_MIN, against the fitted OCV."""
    on = ~at_rest(meas.current)
    starts = np.flatnonzero(on & ~np.r_[False, on[:-1]])
    ends = np.flatnonzero(~on & np.r_[False, on[:-1]])
    rows = []
    soc_min = record.soc.min()
    for s in starts[starts > 0]:
        before = ends[ends < s]
        rest = meas.time[s - 1] - (meas.time[before[-1]] if before.size else meas.time[0])
        soc = start_soc - charge[s - 1] / cell.Q_nom
        if rest >= REST_CHECK_MIN and soc >= soc_min:
            rows.append((soc, meas.voltage[s - 1]))
    if not rows:
        return float("nan"), np.empty((0, 3))
    data = np.array(rows)
    reduced = ReducedModel(cell)
    model = reduced.ocv(reduced.paper_soc(data[:, 0]))
    return _rms(model - data[:, 1]), np.column_stack([data, model])


def _voltage_noise(meas: Measurement) -> float:
    """Std of successive rest-voltage differences / sqrt 2, from NOISE_AFTER s after loads."""
    on = ~at_rest(meas.current)  # (a current sensor reads a few mA at rest)
    last_on = np.maximum.accumulate(np.where(on, meas.time, -np.inf))
    rest = ~on & (meas.time - last_on >= NOISE_AFTER)
    pairs = rest[1:] & rest[:-1] & (np.diff(meas.time) <= 10.0)
    diffs = np.diff(meas.voltage)[pairs]
    return float(np.std(diffs) / np.sqrt(2.0)) if diffs.size > 10 else 0.0


def _check_run(cell: CellParameters, meas: Measurement) -> tuple[np.ndarray, dict[str, Any]]:
    """The plant, open loop from full, over the check record (stops at a cut-off)."""
    result = simulate(cell, Profile(meas.time, meas.current, meas.name), cell_soc0=1.0,
                      stop_at_cutoff=True)
    n = len(result)
    err = result.voltage - meas.voltage[:n]
    charge = np.sum(meas.current[1:] * np.diff(meas.time)) / 3600.0
    model_charge = np.sum(result.current[1:] * np.diff(result.time)) / 3600.0
    return result.voltage, {
        "rms_V": _rms(err), "max_V": float(np.max(np.abs(err))), "mean_V": float(np.mean(err)),
        "charge_Ah": float(charge), "model_charge_to_cutoff_Ah": float(model_charge),
        "stopped": result.stop_reason,
    }


def _check_options(template: object, check: object, name: object, sensor: object,
                   max_evaluations: object, plot_dir: object, *flags: object) -> None:
    """:func:`fit_cell`'s options, before any fitting (a bad one had surfaced after it)."""
    kinds = {"template": (template, CellParameters), "check": (check, Measurement),
             "sensor": (sensor, SensorAccuracy)}
    for what, (value, kind) in kinds.items():
        if value is not None and not isinstance(value, kind):
            raise InputError(f"{what} must be a {kind.__name__} or None, got "
                             f"{type(value).__name__}")
    if not isinstance(name, str):
        raise InputError(f"name must be text, got {plain(name)}")
    whole_number(max_evaluations, "max_evaluations")
    if any(not isinstance(flag, bool) for flag in flags):
        raise InputError("tie_diffusion and choose_lambda must be True or False")
    if plot_dir is not None:
        if not isinstance(plot_dir, str | Path):
            raise InputError(f"plot_dir must be a path, got {type(plot_dir).__name__}")
        if Path(plot_dir).exists() and not Path(plot_dir).is_dir():
            raise InputError(f"plot_dir {plot_dir} is a file, not a folder")


def fit_cell(
    ocv: Measurement,
    pulses: Measurement,
    *,
    check: Measurement | None = None,
    template: CellParameters | None = None,
    name: str = "fitted",
    pulses_start_soc: float = 1.0,
    tie_diffusion: bool = True,
    sensor: SensorAccuracy | None = None,
    choose_lambda: bool = True,
    max_evaluations: int = 60,
    plot_dir: str | Path | None = None,
) -> CellFit:
    """Fit an SPM to a cell's OCV and pulse tests (see the module notes).

    Parameters
    ----------
    ocv : Measurement
        Low-rate (C/20) OCV test: discharge from full to ``V_min`` (and charge).
    pulses : Measurement
        Pulse (HPPC) test from ``pulses_start_soc``; with the charge counter when its
        log has gaps (join split files with :func:`socbounds.signals.join.join_records`).
    check : Measurement, optional
        A discharge from full (1C) run open loop as a check; not fitted.
    template : CellParameters, optional
        Geometry, anode OCP and cathode starting OCP, voltage limits; default
        :func:`default_template` (its ``V_min``, ``V_max``: 2.5 V, 4.2 V).
    name : str
        The fitted cell's name.
    pulses_start_soc : float
        Cell SOC at the start of the pulse test.
    tie_diffusion : bool
        One diffusion time for both particles (see :mod:`.pulses`).
    sensor : SensorAccuracy, optional
        The tester's accuracy, for the uncertainty model.
    choose_lambda : bool
        Choose the observer gain on the pulse test (else the default ``lambda``; the
        observer runs on the pulse test either way, for the model-error allowance).
    max_evaluations : int
        Budget of the pulse fit's least squares.
    plot_dir : path, optional
        Also write the fit's figures there.

    Returns
    -------
    CellFit
    """
    from socbounds import defaults

    _check_options(template, check, name, sensor, max_evaluations, plot_dir,
                   tie_diffusion, choose_lambda)
    template = template or default_template(name=name)
    if not isinstance(ocv, Measurement) or not isinstance(pulses, Measurement):
        raise InputError("fit_cell needs the OCV and pulse tests as Measurements")
    pulses_start_soc = real_number(pulses_start_soc, "pulses_start_soc")
    if not 0.0 < pulses_start_soc <= 1.0:
        raise InputError(f"pulses_start_soc is the cell SOC at the pulse test's start, in "
                         f"(0, 1], got {plain(pulses_start_soc)}")
    v_min, v_max = template.V_min, template.V_max
    test = split_ocv_test(ocv)
    check_limits(ocv, test, v_min, v_max)
    cap = test.capacity
    branch = test.discharge
    # stage 1 and 2 on the raw discharge branch
    stage1 = fit_windows(test, branch.voltage, template.ocp_n, template.ocp_p)
    table, _ = cathode_table(test, branch.voltage, stage1.windows, template.ocp_n,
                             template.ocp_p, v_min, v_max)
    base = cell_from_windows(template, stage1.windows, table, cap, v_min, v_max, name)
    # pulses
    record = prepare_pulses(pulses, cap, start_soc=pulses_start_soc)
    fit = fit_pulses(base, record, tie_diffusion=tie_diffusion, max_evaluations=max_evaluations)
    dyn_est, dyn_corr = intervals(
        fit.names, np.log([fit.values[n] for n in fit.names]), fit.residual, fit.jacobian,
        fit.log_lower, fit.log_upper, log_scale=True,
        units=tuple({"R_f": "Ohm", "k_n": "A m^-2 (m^3/mol)^1.5",
                     "k_p": "A m^-2 (m^3/mol)^1.5"}.get(n, "s") for n in fit.names),
    )
    tau_name = "tau" if tie_diffusion else "tau_n"
    tau_index = fit.names.index(tau_name)
    _check_diffusion_found(dyn_est, tau_index, fit)
    # the OCV table again, corrected by the instantaneous overpotential at the test's rate
    pseudo = branch.voltage + _instantaneous_overpotential(fit.cell, branch.charge,
                                                            branch.current)
    stage1 = fit_windows(test, pseudo, template.ocp_n, template.ocp_p)
    table, levelled = cathode_table(test, pseudo, stage1.windows, template.ocp_n,
                                    template.ocp_p, v_min, v_max)
    cell = with_dynamics(cell_from_windows(template, stage1.windows, table, cap, v_min, v_max,
                                           name), fit.values)
    # residuals and checks with the final cell
    reduced = ReducedModel(cell)
    model_ocv = reduced.ocv(reduced.paper_soc(1.0 - branch.charge / cap))
    inside = (branch.charge > FIT_RANGE[0] * cap) & (branch.charge < FIT_RANGE[1] * cap)
    ocv_rms = _rms((model_ocv - pseudo)[inside])
    pulse_model = simulate_record(cell, record)
    pulse_res = pulse_residual(cell, record)
    charge = (pulses.discharge_capacity - pulses.discharge_capacity[0]
              if pulses.discharge_capacity is not None
              else counted_charge(pulses.time, pulses.current))
    rest_rms, rest_points = _rest_check(cell, pulses, record, charge, pulses_start_soc)
    noise = _voltage_noise(pulses)
    check_model = None
    check_report = None
    if check is not None:
        check_model, check_report = _check_run(cell, check)
    gain = choose_gain(cell, record, lambdas=LAMBDAS if choose_lambda else (defaults.LAMBDA,))
    lam = gain.lam
    # parameter intervals
    win_names = ("x100", "Q_n", "y100", "Q_p")
    win_est, win_corr = intervals(win_names, stage1.windows.as_array(), stage1.residual,
                                  stage1.jacobian, stage1.lower, stage1.upper,
                                  units=("", "Ah", "", "Ah"))
    sd_log = _log_sd(dyn_est[tau_index])
    observer_error = float(np.max(np.abs(errors_after_burn_in(record, gain.estimates))))
    alignment = _align_record(cell, rest_points, pulses_start_soc)
    if abs(alignment[0] - pulses_start_soc) > START_MISMATCH:
        warnings.warn(ModelWarning(
            f"the pulse test's rests put its start at cell SOC {alignment[0]:.3f}, not at "
            f"{pulses_start_soc:g} (--pulses-start-soc): the model-error band widens to "
            f"cover it; if the test started there, pass --pulses-start-soc "
            f"{alignment[0]:.3f}"), stacklevel=2)
    aligned = replace(record, current=record.current * alignment[1],
                      charge=record.charge * alignment[1], start_soc=alignment[0])
    aligned_error = np.abs(record.voltage - simulate_record(cell, aligned))
    uncertainty = uncertainty_model(
        cell, tau_log_sd=sd_log, ocv_error=ocv_rms,
        pulse_band=_time_quantile(aligned_error, record.weight**2, defaults.CONFIDENCE),
        # the band was measured where the pulse test went (on the aligned charge axis)
        calibrated=(float(np.clip(aligned.soc.min(), 0.0, 1.0)),
                    float(np.clip(aligned.soc.max(), 0.0, 1.0))),
        capacity_mismatch=abs(alignment[1] - 1.0),
        observer_error=observer_error, noise_std=noise, lam=lam, sensor=sensor,
    )
    x0, x100 = reduced.soc_window
    hysteresis = None
    if test.charge is not None:
        q_lo = max(branch.charge.min(), test.charge.charge.min())
        q_hi = min(branch.charge.max(), test.charge.charge.max())
        grid = np.linspace(q_lo, q_hi, 200)[1:-1]
        order = np.argsort(test.charge.charge)
        gap = (np.interp(grid, test.charge.charge[order], test.charge.voltage[order])
               - np.interp(grid, branch.charge, branch.voltage))
        hysteresis = {"mean_gap_V": float(np.mean(gap)), "max_gap_V": float(np.max(gap)),
                      "overlap_Ah": [float(q_lo), float(q_hi)]}
    estimates: list[ParameterEstimate] = [*win_est, *dyn_est]
    report: dict[str, Any] = {
        "ocv": {
            "capacity_Ah": cap,
            "branch": "discharge (the OCV); the charge branch only measures the hysteresis",
            "stage1_literature_rms_V": _rms(stage1.residual),
            "rms_V": ocv_rms,
            "table_levelled_V": levelled,
            "fit_range": list(FIT_RANGE),
            "hysteresis": hysteresis,
            "windows": {"x0": float(x0), "x100": float(x100),
                        "y0": float(reduced.cathode_stoichiometry(np.array(x0))),
                        "y100": float(reduced.cathode_stoichiometry(np.array(x100)))},
            "correlation": win_corr.tolist(),
        },
        "pulses": {
            "rms_V": _rms(pulse_res),
            "max_V": float(np.max(np.abs(pulse_res / record.weight))),
            "samples": int(record.time.size),
            "evaluations": fit.evaluations,
            "tie_diffusion": tie_diffusion,
            "start_soc": pulses_start_soc,
            "lowest_soc": float(record.soc.min()),
            "segments": int(record.segments.size),
            "correlation": dyn_corr.tolist(),
        },
        "rest_check": {"rms_V": rest_rms, "points": int(rest_points.shape[0]),
                       "aligned_start_soc": alignment[0], "aligned_charge_scale": alignment[1],
                       "aligned_rms_V": _aligned_rest_rms(cell, rest_points, alignment,
                                                        pulses_start_soc),
                       "model_error_band_V": uncertainty.voltage_band},
        "check": check_report,
        "noise_std_V": noise,
        "parameters": {e.name: e.to_dict() for e in estimates},
        "unidentified": [e.name for e in estimates if not e.identified],
        "derived": {"R_f_Ohm": cell.R_f, "tau_n_s": cell.tau_n, "tau_p_s": cell.tau_p,
                    "D_n": cell.D_n, "D_p": cell.D_p, "capacity_window_Ah":
                    reduced.capacity_window()},
        "observer": {**gain.to_dict(), "max_error_after_burn_in": observer_error},
    }
    result = CellFit(cell, report, uncertainty, test, pseudo, record, pulse_model, check,
                     check_model, gain)
    if plot_dir is not None:
        result.plot(plot_dir)
    return result


def _align_record(cell: CellParameters, rest_points: np.ndarray,
                  start: float) -> tuple[float, float]:
    """The pulse test's own charge axis against the fitted OCV: ``(start SOC, scale)``.

    The relaxed rest voltages (``rest_points``: reference SOC, voltage, model OCV)
    are matched by the OCV at ``start' - scale (start - soc)``, least squares in
    voltage: the test's start state and its charge per unit of cell SOC (ageing
    between the tests, another full charge), not the OCV model. ``(1, 1)`` without
    rest points.
    """
    if rest_points.shape[0] < 3:
        return 1.0, 1.0
    reduced = ReducedModel(cell)
    soc, voltage = rest_points[:, 0], rest_points[:, 1]

    def residual(p: np.ndarray) -> np.ndarray:
        aligned = np.clip(p[0] - p[1] * (start - soc), 0.0, 1.0)
        return reduced.ocv(reduced.paper_soc(aligned)) - voltage

    fit = least_squares(residual, np.array([start, 1.0]),
                        bounds=([0.5 * start, 0.5], [start, 1.5]))
    return float(fit.x[0]), float(fit.x[1])


def _aligned_rest_rms(cell: CellParameters, rest_points: np.ndarray,
                      alignment: tuple[float, float], start: float) -> float:
    if rest_points.shape[0] == 0:
        return float("nan")
    reduced = ReducedModel(cell)
    soc = alignment[0] - alignment[1] * (start - rest_points[:, 0])
    return _rms(reduced.ocv(reduced.paper_soc(np.clip(soc, 0.0, 1.0))) - rest_points[:, 1])


def _time_quantile(values: np.ndarray, weights: np.ndarray, level: float) -> float:
    """The ``level`` quantile of ``values``, each sample weighing ``weights`` (time)."""
    order = np.argsort(values)
    cumulative = np.cumsum(weights[order]) / np.sum(weights)
    return float(values[order][min(int(np.searchsorted(cumulative, level)), values.size - 1)])


def _check_diffusion_found(estimates: list[ParameterEstimate], index: int, fit: Any) -> None:
    """A diffusion time at a bound of the search is refused: the pulse test did not
    determine it, and the observer's dynamics (and the certified mode's range of
    ``eps`` around it) would rest on the search's edge, not on the cell."""
    tau = estimates[index]
    if AT_BOUND_NOTE not in tau.note:
        return
    lo, hi = np.exp(fit.log_lower[index]), np.exp(fit.log_upper[index])
    others = [e.name for e in estimates if e is not tau and AT_BOUND_NOTE in e.note]
    raise InputError(
        f"the pulse test does not determine the diffusion time: the fit put {tau.name} at "
        f"{tau.value:.3g} s, the edge of its search [{lo:.3g}, {hi:.3g}] s"
        + (f" (and {', '.join(others)} at the edge of theirs)" if others else "")
        + "; the pulses' relaxations do not look like this template's single particle "
        "(an electrolyte-limited cell?), or the pulse test is damaged: check its rests "
        "after each pulse (minutes, logged) and the file's last rows")


def _log_sd(estimate: ParameterEstimate) -> float:
    """Log-scale sd behind a log-scale 95 % interval (inf where a side is unbounded)."""
    if not 0.0 < estimate.lower <= estimate.upper < np.inf:
        return float("inf")
    return float((np.log(estimate.upper) - np.log(estimate.lower)) / (2 * _Z95))
