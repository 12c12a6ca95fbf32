"""``socbounds fit`` / ``fit_cell`` on a synthetic cell: the fit must recover what made the data.

The "cell" is the plant itself with known parameters (template geometry, Chen 2020
graphite, Kim 2011 NCA, stated windows and dynamics); its C/20 OCV test and its pulse
test (pulses of 0.5-4C at four SOC levels, 20 % discharges at C/2 between them, 0.5 mV
noise) are written as MATLAB files positive on charge, as a cycler exports them, and
fitted through the command line; the estimate command then runs on the result.

Tolerances (what an SPM fit of these tests can recover; the fit cannot see the
C/20 test's own polarisation at the cut-off, so the capacity is that of the test):

- cell-SOC window stoichiometries ``x0``, ``x100``: within 0.01;
- capacity: within 1.5 % of the true window's;
- OCV: within 8 mV of the truth from 15 to 95 % SOC, 3 mV from 35 to 85 %;
- diffusion time within 15 %, film resistance within 20 %, cathode rate constant
  within 30 %; the anode rate constant within 50 % or reported as not identified
  (with a 20 mOhm film resistance its charge-transfer drop is small);
- the pulse-fit residual below 2 mV RMS (noise 0.5 mV).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.io import savemat
from typer.testing import CliRunner

import socbounds as sb
from socbounds.cell.parameters import FARADAY
from socbounds.cell.serialization import read_cell_file
from socbounds.cli import app
from socbounds.studies.fitting import default_template
from socbounds.studies.fitting.pulses import with_dynamics
from socbounds.studies.fitting.uncertainty import UncertaintyModel, estimate_options

TRUE_DYNAMICS = {"R_f": 0.02, "k_n": 5e-7, "k_p": 3e-7, "tau": 3000.0}
NOISE = 5e-4


def true_cell() -> sb.CellParameters:
    """The template with windows x 0.9 -> 0.067, y 0.30 -> 0.95 over 3.0 Ah."""
    template = default_template(name="truth")
    q_n, q_p, x100, y100, capacity = 3.6, 4.6, 0.90, 0.30, 3.0
    c_n, c_p = q_n * 3600 / FARADAY, q_p * 3600 / FARADAY
    area = c_n / (template.eps_s_n * template.L_n * template.c_max_n)
    cell = template.replace(A=area, eps_s_p=c_p / (template.L_p * area * template.c_max_p),
                            n_Li=c_n * x100 + c_p * y100, Q_nom=capacity)
    reduced = sb.ReducedModel(cell)
    cell = cell.replace(V_max=float(reduced.ocv(x100)),
                        V_min=float(reduced.ocv(x100 - capacity / q_n)))
    return with_dynamics(cell, TRUE_DYNAMICS)


def _noisy(result: sb.SimulationResult, n: int, seed: int) -> np.ndarray:
    return result.voltage[:n] + np.random.default_rng(seed).normal(0.0, NOISE, n)


def ocv_test(cell: sb.CellParameters) -> sb.Measurement:
    """C/20 from full to V_min, 60 s samples."""
    t = np.arange(0.0, 0.99 * 20 * 3600, 60.0)
    run = sb.simulate(cell, sb.Profile(t, np.r_[0.0, np.full(t.size - 1, cell.Q_nom / 20)]),
                      cell_soc0=1.0)
    below = np.flatnonzero(run.voltage < cell.V_min)
    n = int(below[0]) + 1 if below.size else len(run)
    return sb.Measurement(run.time[:n], run.current[:n], _noisy(run, n, 1), "ocv")


def pulse_test(cell: sb.CellParameters) -> sb.Measurement:
    """Four SOC levels: 10 s pulses of 0.5, 1, 2, 4C with rests, then 20 % at C/2."""
    times, currents = [0.0], [0.0]

    def hold(duration: float, c_rate: float, dt: float) -> None:
        for _ in range(round(duration / dt)):
            times.append(times[-1] + dt)
            currents.append(c_rate * cell.Q_nom)

    hold(600, 0.0, 10.0)
    for _level in range(4):
        for rate in (0.5, 1.0, 2.0, 4.0):
            hold(10, rate, 1.0)
            hold(60, 0.0, 1.0)
            hold(540, 0.0, 10.0)
        hold(0.2 * 3600 / 0.5, 0.5, 10.0)
        hold(1800, 0.0, 10.0)
    run = sb.simulate(cell, sb.Profile(np.array(times), np.array(currents)), cell_soc0=1.0)
    return sb.Measurement(run.time, run.current, _noisy(run, len(run), 2), "pulses")


def write_mat(meas: sb.Measurement, path: Path) -> Path:
    """As Kollmeyer's tester exports: struct ``meas``, current and Ah positive on charge."""
    charge = np.r_[0.0, np.cumsum(meas.current[1:] * np.diff(meas.time))] / 3600
    savemat(path, {"meas": {"Time": meas.time, "Current": -meas.current,
                            "Voltage": meas.voltage, "Ah": -charge,
                            "Battery_Temp_degC": np.full(meas.time.size, 25.0)}})
    return path


@pytest.fixture(scope="module")
def fitted(tmp_path_factory) -> dict:
    """One fit, through the command line: ``socbounds fit --ocv ... --pulses ... --plot``."""
    folder = tmp_path_factory.mktemp("fit")
    truth = true_cell()
    ocv = write_mat(ocv_test(truth), folder / "C20_OCV.mat")
    pulses = write_mat(pulse_test(truth), folder / "HPPC.mat")
    out, plots, page = folder / "cell.json", folder / "figures", folder / "fit.html"
    result = CliRunner().invoke(app, [
        "fit", "--ocv", str(ocv), "--pulses", str(pulses), "--sign", "charge",
        "--out", str(out), "--plot", str(plots), "--name", "synthetic", "--report", str(page),
        "--v-min", repr(truth.V_min), "--v-max", repr(truth.V_max)])
    assert result.exit_code == 0, result.output
    file = read_cell_file(out)
    return {"truth": truth, "cell": file.cell, "report": file.sections["fit"],
            "uncertainty": UncertaintyModel.from_dict(file.sections["uncertainty"]),
            "cell_file": out, "plots": plots, "folder": folder, "pulses": pulses, "page": page,
            "output": result.output}


@pytest.mark.slow
def test_fit_recovers_the_windows_and_the_ocv(fitted) -> None:
    truth, cell = fitted["truth"], fitted["cell"]
    (tx0, tx100), (fx0, fx100) = sb.ReducedModel(truth).soc_window, sb.ReducedModel(cell).soc_window
    print(f"\nwindow: truth {tx0:.4f}..{tx100:.4f}, fitted {fx0:.4f}..{fx100:.4f}; capacity "
          f"{cell.Q_nom:.4f} Ah (truth {truth.Q_nom})")
    assert abs(fx0 - tx0) < 0.01 and abs(fx100 - tx100) < 0.01
    assert cell.Q_nom == pytest.approx(truth.Q_nom, rel=0.015)
    assert sb.ReducedModel(cell).capacity_window() == pytest.approx(cell.Q_nom, rel=1e-9)
    soc = np.linspace(0.15, 0.95, 33)
    diff = (sb.ReducedModel(cell).ocv(sb.ReducedModel(cell).paper_soc(soc))
            - sb.ReducedModel(truth).ocv(sb.ReducedModel(truth).paper_soc(soc)))
    print("OCV error [mV]:", np.round(1e3 * diff, 2))
    assert np.max(np.abs(diff)) < 8e-3
    assert np.max(np.abs(diff[(soc >= 0.35) & (soc <= 0.85)])) < 3e-3


@pytest.mark.slow
def test_fit_recovers_the_dynamics(fitted) -> None:
    truth, cell, report = fitted["truth"], fitted["cell"], fitted["report"]
    for name, p in report["parameters"].items():
        print(f"{name}: {p['value']:.4g} {p['ci95']} {p['note']}")
    assert cell.tau_n == pytest.approx(truth.tau_n, rel=0.15)
    assert cell.tau_p == pytest.approx(truth.tau_p, rel=0.15)
    assert cell.R_f == pytest.approx(truth.R_f, rel=0.2)
    assert cell.k_p == pytest.approx(truth.k_p, rel=0.3)
    assert (cell.k_n == pytest.approx(truth.k_n, rel=0.5)) or "k_n" in report["unidentified"]
    assert report["pulses"]["rms_V"] < 2e-3
    assert report["ocv"]["rms_V"] < 2e-3
    for p in report["parameters"].values():
        assert p["ci95"][0] <= p["value"] <= p["ci95"][1]
    # the command printed the report
    assert "pulse fit" in fitted["output"] and "parameters (95 % intervals)" in fitted["output"]


@pytest.mark.slow
def test_fit_uncertainty_and_figures(fitted) -> None:
    u, cell = fitted["uncertainty"], fitted["cell"]
    # q: the current gain, or the pulse test's charge-axis mismatch against the OCV test,
    # whichever is larger; the same cell here, so the mismatch is the fit's own capacity
    # error (within the 1.5 % stated above)
    scale = fitted["report"]["rest_check"]["aligned_charge_scale"]
    print(f"\npulse test aligned: start {fitted['report']['rest_check']['aligned_start_soc']:.4f}"
          f", scale {scale:.4f}; band {u.voltage_band * 1e3:.2f} mV, q {u.q}")
    assert abs(scale - 1.0) < 0.015
    assert u.q == (1.0 - max(1e-3, abs(scale - 1.0)), 1.0 + max(1e-3, abs(scale - 1.0)))
    assert u.eps[0] < 1 < u.eps[1]
    # the band is measured from the pulse test's lowest SOC (four levels, 20 % apart) to
    # its start: the certified mode makes no promise outside that
    lo, hi = u.calibrated
    assert 0.05 < lo < 0.4 and hi == pytest.approx(1.0, abs=0.015)
    # the model-error band: the pulse test's residual at 99.7 % of the time plus the 1 mV
    # repeatability; more than the noise (0.5 mV), less than the OCV tolerance plus the
    # polarisation the fit misses
    assert 2e-3 < u.voltage_band < 0.02
    assert u.noise_std == pytest.approx(NOISE, rel=0.2)  # measured on the rests
    options = estimate_options(u, cell, cell_soc0=0.5)
    box = options["uncertainty"].bounds
    assert box.lower[3] < 1 < box.upper[3]
    assert options["soc0"] == pytest.approx(float(sb.ReducedModel(cell).paper_soc(0.5)))
    for name in ("ocv_fit.png", "pulse_fit.png"):
        assert (fitted["plots"] / name).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_estimate_command_with_a_fitted_cell(fitted) -> None:
    """``socbounds estimate FILE.mat --cell cell.json --sign charge --cell-soc0 0.5 ...``."""
    out = fitted["folder"] / "est.csv"
    result = CliRunner().invoke(app, [
        "estimate", str(fitted["pulses"]), "--cell", str(fitted["cell_file"]), "--sign",
        "charge", "--cell-soc0", "0.5", "--mode", "certified", "--out", str(out)])
    assert result.exit_code == 0, result.output
    est = pd.read_csv(out)
    for column in ("Cell SOC", "Cell SOC lower", "Cell SOC upper"):
        assert column in est.columns
    time, current = est["Time [s]"].to_numpy(), est["Current [A]"].to_numpy()
    truth = sb.simulate(fitted["truth"], sb.Profile(time, current), cell_soc0=1.0)
    after = time >= 600
    err = est["Cell SOC"].to_numpy()[after] - truth.cell_soc[after]
    # the cell SOC of the fit counts charge against its Q_C20 (the reference,
    # 1 + Ah/Q_C20), which stops short of the true window at the cut-off
    reference = 1.0 - np.r_[0.0, np.cumsum(current[1:] * np.diff(time))] / 3600 / (
        fitted["cell"].Q_nom)
    inside = ((reference >= est["Cell SOC lower"] - 1e-12)
              & (reference <= est["Cell SOC upper"] + 1e-12))[after]
    print(f"\nsynthetic estimate: RMSE against the truth {np.sqrt(np.mean(err**2)):.4f}, "
          f"reference inside {inside.mean():.3f}")
    assert np.sqrt(np.mean(err**2)) < 0.01
    assert inside.mean() > 0.95
    # a wrong sign on the same file is refused, with the fix in the message
    bad = CliRunner().invoke(app, ["estimate", str(fitted["pulses"]), "--cell",
                                   str(fitted["cell_file"]), "--out", str(out)])
    assert bad.exit_code != 0
    assert "--sign charge" in str(bad.exception)


def test_a_pulse_log_with_gaps_is_split_and_each_segment_starts_from_the_counter() -> None:
    """The HPPC pulse file alone logs no current between the pulse sets: the counter does."""
    from socbounds.studies.fitting.pulses import prepare_pulses, pulse_residual

    truth = true_cell()
    full = pulse_test(truth)
    counter = np.r_[0.0, np.cumsum(full.current[1:] * np.diff(full.time))] / 3600
    # drop the samples of the 20 % discharges (and the first 10 min of the rests after them)
    keep = np.ones(len(full), dtype=bool)
    at_half_c = np.r_[0, np.isclose(full.current, 0.5 * truth.Q_nom).astype(int), 0]
    edges = np.flatnonzero(np.diff(at_half_c))
    for a, b in zip(edges[0::2], edges[1::2], strict=True):
        if b - a > 100:  # a discharge, not a 10 s pulse at C/2
            keep[a:b + 60] = False
    gapped = sb.Measurement(full.time[keep], full.current[keep], full.voltage[keep], "gapped",
                            discharge_capacity=counter[keep])
    record = prepare_pulses(gapped, truth.Q_nom)
    assert record.segments.size == 5  # four gaps, one after each SOC level
    assert record.segments[0] == 0 and (np.diff(record.segments) > 0).all()
    # at the true parameters the model explains the gapped log to the noise (the rests
    # before each pulse set are long enough for the cell to relax)
    rms = float(np.sqrt(np.mean(pulse_residual(truth, record) ** 2)))
    assert rms < 3 * NOISE
    # while ignoring the gaps (no counter: the integral of the current) cannot
    with pytest.raises(sb.InputError, match="no charge counter"):
        prepare_pulses(sb.Measurement(gapped.time, gapped.current, gapped.voltage), truth.Q_nom)


@pytest.mark.slow
def test_fit_page_shows_the_fits_and_the_numbers_of_the_cell_file(fitted) -> None:
    """`fit --report`: the OCV and pulse fits with residuals; the header equals cell.json."""
    from _report_data import page_metrics

    html = fitted["page"].read_text()
    shown = page_metrics(html)
    report = fitted["report"]
    for key in ("ocv.rms_V", "pulses.rms_V", "rest_check.rms_V", "ocv.capacity_Ah",
                "unidentified"):
        value = report
        for part in key.split("."):
            value = value[part]
        assert shown[key] == value, key
    for section in ("OCV fit", "Pulse fits", "Fitted parameters", "Residual (model"):
        assert section in html, section
    # one set of pulses per SOC level of the synthetic test (four), picked by a menu
    assert html.count("(from cell SOC") >= 4
    for name in report["parameters"]:
        assert f"<td>{name}</td>" in html, name


# -- the tests' own consistency: refused before a fit rests on a wrong test -----------------


def _charge_from_empty(cell: sb.CellParameters, start: float) -> sb.Measurement:
    """A C/20 charge from empty to V_max, 60 s samples, from ``start`` s on."""
    t = np.arange(0.0, 1.1 * 20 * 3600, 60.0)
    run = sb.simulate(cell, sb.Profile(t, np.r_[0.0, np.full(t.size - 1, -cell.Q_nom / 20)]),
                      cell_soc0=0.0, stop_at_cutoff=True)
    return sb.Measurement(run.time + start, run.current, run.voltage, "charge")


def _joined(*parts: sb.Measurement) -> sb.Measurement:
    return sb.Measurement(np.concatenate([p.time for p in parts]),
                          np.concatenate([p.current for p in parts]),
                          np.concatenate([p.voltage for p in parts]), "ocv")


@pytest.mark.parametrize("case, message", [
    ("stopped at 60 %", "its discharge ends at .* above the lower limit"),
    ("--v-min above the test's", "goes down to .* below the lower limit"),
    ("--v-min below the test's", "its discharge ends at .* above the lower limit"),
    ("--v-max below the charge", "rests at .* above the upper limit"),
    ("started at 80 %", "did not start from a full charge"),
    ("--v-max above the charge", "full charge stops at .* below the upper limit"),
])
def test_an_ocv_test_that_misses_the_cells_limits_is_refused(case: str, message: str) -> None:
    """The C/20 test sets the capacity and both ends of the OCV: one that stops early, or
    limits that are not the test's, would give a wrong cell without a word."""
    from socbounds.studies.fitting.ocv import check_limits, split_ocv_test

    cell = true_cell()
    full = ocv_test(cell)
    v_min, v_max = cell.V_min, cell.V_max
    test_record = full
    if case == "stopped at 60 %":
        keep = full.time <= 0.6 * 20 * 3600
        test_record = sb.Measurement(full.time[keep], full.current[keep], full.voltage[keep])
    elif case == "--v-min above the test's":
        v_min += 0.3
    elif case == "--v-min below the test's":
        v_min -= 0.3
    elif case == "--v-max below the charge":
        v_max -= 0.1
    elif case == "started at 80 %":
        late = full.time >= 0.2 * 20 * 3600
        test_record = _joined(
            sb.Measurement(full.time[late], full.current[late], full.voltage[late]),
            _charge_from_empty(cell, full.time[-1] + 60.0))
    elif case == "--v-max above the charge":  # 4.3 V given for a test charged to 4.2 V
        v_max += 0.1
        full = test_record = _joined(full, _charge_from_empty(cell, full.time[-1] + 60.0))
    clean = split_ocv_test(full)
    check_limits(full, clean, cell.V_min, cell.V_max)  # the clean test passes
    with pytest.raises(sb.InputError, match=message):
        check_limits(test_record, split_ocv_test(test_record), v_min, v_max)


def test_a_pulse_test_given_as_the_ocv_test_is_named() -> None:
    from socbounds.studies.fitting.ocv import split_ocv_test

    with pytest.raises(sb.InputError, match="is it the pulse test"):
        split_ocv_test(pulse_test(true_cell()))


def test_an_unbounded_interval_has_an_infinite_log_spread_not_a_division_by_zero() -> None:
    from socbounds.studies.fitting import _log_sd
    from socbounds.studies.fitting.confidence import ParameterEstimate

    assert _log_sd(ParameterEstimate("tau", 3.0, 0.0, 5.0, False, "")) == np.inf
    assert _log_sd(ParameterEstimate("tau", 3.0, 1.0, np.inf, False, "")) == np.inf
    assert _log_sd(ParameterEstimate("tau", 3.0, 1.0, np.e**2, True, "")) == pytest.approx(
        1.0 / 1.959963984540054)


def test_a_linear_interval_is_cut_at_the_search_bounds_a_log_one_is_not() -> None:
    """A capacity interval of [-24.8, 44.3] Ah (a held-out LFP fit) is not printed."""
    from socbounds.studies.fitting.confidence import intervals

    rng = np.random.default_rng(0)
    residual = rng.normal(0.0, 1.0, 50)
    jacobian = np.column_stack([np.full(50, 0.05), np.linspace(0.0, 0.05, 50)])
    lower, upper = np.array([0.3, 1.0]), np.array([0.98, 5.0])
    values = np.array([0.9, 3.0])
    linear, _ = intervals(("x100", "Q_n"), values, residual, jacobian, lower, upper)
    for est, lo, hi in zip(linear, lower, upper, strict=True):
        assert lo <= est.lower <= est.value <= est.upper <= hi
        assert not est.identified  # wide: said by the note, not by an impossible value
    logged, _ = intervals(("tau",), np.log([3.0]), residual, jacobian[:, :1],
                          np.log([2.9]), np.log([3.1]), log_scale=True)
    assert logged[0].lower < 2.9 and logged[0].upper > 3.1  # the spread the model uses


def test_a_diffusion_time_at_the_edge_of_its_search_is_refused() -> None:
    from types import SimpleNamespace

    from socbounds.studies.fitting import _check_diffusion_found
    from socbounds.studies.fitting.confidence import ParameterEstimate

    fit = SimpleNamespace(names=("R_f", "tau"), log_lower=np.log([1e-4, 0.36]),
                          log_upper=np.log([1.0, 3.6e7]))
    found = [ParameterEstimate("R_f", 0.02, 0.01, 0.03, True, "identified"),
             ParameterEstimate("tau", 3000.0, 2500.0, 3500.0, True, "identified")]
    _check_diffusion_found(found, 1, fit)
    edge = [found[0], ParameterEstimate("tau", 0.36, 0.0, np.inf, False,
                                        "at a bound of the search")]
    with pytest.raises(sb.InputError, match="does not determine the diffusion time"):
        _check_diffusion_found(edge, 1, fit)


def test_the_voltage_noise_is_measured_at_rest_with_a_current_sensor_offset() -> None:
    """A current sensor reads a few mA at rest: the rests are still rests."""
    from socbounds.studies.fitting import _voltage_noise

    rng = np.random.default_rng(4)
    t = np.arange(0.0, 3600.0, 1.0)
    current = np.where((t > 600) & (t < 660), 10.0, 0.0)  # 2 mA of noise: 1e-3 of it
    voltage = 3.7 + rng.normal(0.0, 1e-3, t.size)
    clean = _voltage_noise(sb.Measurement(t, current, voltage))
    offset = _voltage_noise(sb.Measurement(t, current + rng.normal(0.0, 2e-3, t.size),
                                           voltage))
    assert clean == pytest.approx(1e-3, rel=0.1) and offset == pytest.approx(clean, rel=1e-9)


def test_a_check_from_full_does_not_stop_at_the_upper_limit_at_rest() -> None:
    """At rest at full the plant sits at V_max up to round-off: not a cut-off."""
    cell = true_cell()
    t = np.arange(0.0, 60.0, 10.0)
    run = sb.simulate(cell, sb.Profile(t, np.zeros_like(t)), cell_soc0=1.0, stop_at_cutoff=True)
    assert run.stop_reason is None and len(run) == t.size


def test_a_cathode_too_large_for_the_templates_geometry_is_made_thicker() -> None:
    """The SPM sees only eps_p L_p (its capacity; a_p L_p = 3 eps_p L_p / R_p in the
    kinetics): a cathode whose capacity the template's thickness cannot hold gets a
    thicker one and holds the fitted capacity per unit stoichiometry."""
    from socbounds.studies.fitting.ocv import MAX_ACTIVE_FRACTION, Windows, cell_from_windows

    template = default_template()
    small, large = (cell_from_windows(template, Windows(0.9, 3.6, 0.3, q_p), template.ocp_p,
                                      3.0, 2.5, 4.2, "c") for q_p in (4.6, 40.0))
    assert small.L_p == template.L_p and small.eps_s_p < MAX_ACTIVE_FRACTION
    assert large.L_p > template.L_p and large.eps_s_p <= MAX_ACTIVE_FRACTION
    for cell, q_p in ((small, 4.6), (large, 40.0)):
        held = cell.eps_s_p * cell.L_p * cell.A * cell.c_max_p * FARADAY / 3600.0
        assert held == pytest.approx(q_p, rel=1e-12)


@pytest.mark.slow
def test_a_pulse_test_that_did_not_start_full_is_said(fitted) -> None:
    """A pulse test started at cell SOC 0.8 and fitted as if from full: the fit says where
    its rests put it and how to state it (the clean fit said nothing of the kind)."""
    from socbounds.studies.fitting import fit_cell

    assert "pulse test's rests put its start" not in fitted["output"]
    truth = true_cell()
    full = pulse_test(truth)
    run = sb.simulate(truth, sb.Profile(full.time, full.current), cell_soc0=0.8,
                      stop_at_cutoff=True)
    late = sb.Measurement(run.time, run.current, run.voltage, "pulses")
    with pytest.warns(sb.ModelWarning, match=r"put its start at cell SOC 0\.[78]\d\d, not at 1 "
                      r".*--pulses-start-soc 0\.[78]"):
        fit_cell(ocv_test(truth), late, max_evaluations=10,
                 template=default_template().replace(V_min=truth.V_min, V_max=truth.V_max))


@pytest.mark.slow
def test_the_summary_says_what_was_levelled_and_where_the_check_stopped(fitted) -> None:
    import copy

    from socbounds.studies.fitting.report import summary_text

    report = copy.deepcopy(fitted["report"])
    assert "levelled" not in summary_text(report)
    report["ocv"]["table_levelled_V"] = 0.105
    report["check"] = {"rms_V": 0.07, "max_V": 0.7, "stopped": "lower voltage cut-off reached"}
    text = summary_text(report)
    assert "levelled by up to 105.00 mV" in text
    assert "(the model stopped: lower voltage cut-off reached)" in text
    assert "OCV fit: " in text and "against the C/20 pseudo-OCV" in text
    params = list(report["parameters"].values())
    assert sum(not p["identified"] for p in params) <= len(params) // 2
    assert "parameters are not identified" not in text  # most are, in the fixture's fit
    for p in params[:5]:
        p["identified"] = False
    count = sum(not p["identified"] for p in params)
    assert f"{count} of {len(params)} parameters are not identified" in summary_text(report)


def test_gamma_is_not_set_by_the_flattest_stretch_of_the_ocv() -> None:
    """``gamma`` carries the OCV table's misfit as a constant gain on the inversion, each
    point weighted by how much its voltage says: on the paper's LFP cell (a plateau
    where the OCV falls 20 mV per unit of stoichiometry, against 120 mV typically) a
    2 mV misfit makes it +-2.1 %. The RMS of ``sigma / (slope x)`` taken before made it
    +-23 % (and +-32 % on a held-out fitted cell: its interval the whole range)."""
    from socbounds.studies.fitting.uncertainty import ocv_slope_profile, uncertainty_model

    cell = sb.CellParameters.perez2015()
    u = uncertainty_model(cell, tau_log_sd=0.05, ocv_error=2e-3, pulse_band=5e-3,
                          calibrated=(0.1, 1.0), observer_error=0.01, noise_std=1e-3,
                          lam=-5.0)
    _, slope = ocv_slope_profile(cell)
    assert np.min(slope) < 0.25 * np.median(slope)  # the premise: a flat stretch
    assert 0.015 < u.gamma[1] - 1.0 < 0.03
    assert u.gamma[0] == pytest.approx(2.0 - u.gamma[1])
