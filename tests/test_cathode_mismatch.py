"""The reduced model's one blind spot: a cathode diffusing on another time scale than the
anode. Its size is predicted from the cell's parameters, checked against the SPM plant,
and a cell where it exceeds the model-error band is warned about."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import socbounds as sb
from socbounds.cell.parameters import FARADAY
from socbounds.cell.reduced import ReducedModel

PEREZ = sb.CellParameters.perez2015()


def _slow_cathode(tau_p: float) -> sb.CellParameters:
    """The paper's cell with its cathode particle given the diffusion time ``tau_p``."""
    return PEREZ.replace(D_p=PEREZ.R_p**2 / tau_p, name=f"slow cathode {tau_p:g} s")


def _steady_run(cell: sb.CellParameters) -> sb.SimulationResult:
    return sb.simulate(cell, sb.Profile.constant(cell.Q_nom, 1200.0), 0.7)


def _misplaced(cell: sb.CellParameters) -> float:
    """The predicted misplacement of the cathode surface at 1C (stoichiometry)."""
    model = ReducedModel(cell)
    x_p = model.cathode_stoichiometry(np.linspace(*model.soc_window, 101))
    return model.cathode_mismatch(cell.Q_nom) / float(np.median(np.abs(
        cell.ocp_p.derivative(x_p))))


def _whole_gap(cell: sb.CellParameters) -> float:
    """The cathode's steady surface-minus-bulk gap at 1C, ``I tau_p / (15 Q_p)``."""
    return cell.Q_nom * cell.tau_p / (15.0 * FARADAY * cell.cathode_capacity)


@pytest.mark.parametrize("factor", [0.2, 3.0, 5.0])
def test_the_cathode_misplacement_is_the_plants(factor: float) -> None:
    """Steady at 1C, the SPM's cathode surface minus the one ``h`` places by conservation
    from the SPM's anode surface is the predicted misplacement (to 1 %), and the voltage
    error it makes is of the predicted size (the slope's linearisation and the cathode
    kinetics at another stoichiometry aside: within a factor 1.6)."""
    cell = _slow_cathode(PEREZ.tau_n * factor)
    run = _steady_run(cell)
    model = ReducedModel(cell)
    placed = model.cathode_stoichiometry(run.x_surf_n[-1])
    assert abs(run.x_surf_p[-1] - placed) == pytest.approx(_misplaced(cell), rel=0.01)
    # from the anode's bulk, the whole cathode gap (what the certified mode's voltage
    # model carries, tests/test_cathode_gap.py)
    assert abs(run.x_surf_p[-1] - run.x_bulk_p[-1]) == pytest.approx(_whole_gap(cell),
                                                                     rel=0.01)
    if factor > 1:
        error = abs(run.voltage[-1] - model.h(run.x_surf_n[-1] * cell.c_max_n, cell.Q_nom))
        local = abs(cell.ocp_p.derivative(run.x_surf_p[-1])) * _misplaced(cell)
        assert local / 1.6 < error < local * 1.6


def test_equal_diffusion_times_leave_no_mismatch() -> None:
    cell = PEREZ.replace(D_p=PEREZ.R_p**2 / PEREZ.tau_n)
    assert ReducedModel(cell).cathode_mismatch(cell.Q_nom) == pytest.approx(0.0, abs=1e-12)
    run = _steady_run(cell)
    error = run.voltage - ReducedModel(cell).h(run.x_surf_n * cell.c_max_n, run.current)
    assert np.max(np.abs(error)) < 1e-6


def test_a_cell_beyond_the_band_is_warned_about_and_the_papers_is_not() -> None:
    """Paper and hull modes warn of a slow cathode; the certified mode, whose voltage
    model carries the cathode's own gap, does not."""
    meas = sb.simulate(PEREZ, sb.Profile.pulse(duration=120.0), 0.6).measure(
        noise_std=1e-3, seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", sb.ModelWarning)
        for mode in ("paper", "certified"):
            sb.estimate(PEREZ, meas, mode=mode)
    slow = _slow_cathode(745.0 * 40)
    assert ReducedModel(slow).cathode_mismatch(slow.Q_nom) > 5e-3
    for mode in ("paper", "hull"):
        with pytest.warns(sb.ModelWarning, match=r"leaves out its cathode's diffusion.*"
                                                 r"certified mode carries.*socbounds fit"):
            sb.estimate(slow, meas, mode=mode)
    with pytest.warns(sb.ModelWarning):
        sb.IntervalObserver(slow)
    with warnings.catch_warnings():
        warnings.simplefilter("error", sb.ModelWarning)
        sb.estimate(slow, meas, mode="certified")


def test_a_slow_anode_biases_the_paper_mode_only() -> None:
    """The anode 30x slower: ``h`` mirrors its large gap onto the fast cathode (paper and
    hull modes are warned about); the certified mode places the cathode from the
    anode's bulk plus its own gap (not warned)."""
    cell = PEREZ.replace(D_n=PEREZ.D_n / 30.0, name="slow anode")
    meas = sb.simulate(PEREZ, sb.Profile.pulse(duration=120.0), 0.6).measure(
        noise_std=1e-3, seed=1)
    with pytest.warns(sb.ModelWarning, match="biased under load"):
        sb.estimate(cell, meas, mode="paper")
    with warnings.catch_warnings():
        warnings.simplefilter("error", sb.ModelWarning)
        sb.estimate(cell, meas, mode="certified")


def test_a_fleet_warns_once(tmp_path) -> None:
    from socbounds.studies.fleet import run_fleet, write_demo_fleet

    write_demo_fleet(tmp_path / "fleet", 3, seed=2, duration=60.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_fleet(tmp_path / "fleet", tmp_path / "out", _slow_cathode(745.0 * 40),
                  workers=0, progress=False)
    assert sum(issubclass(w.category, sb.ModelWarning) for w in caught) == 1


def test_the_command_line_prints_the_warning_once(tmp_path) -> None:
    from typer.testing import CliRunner

    from socbounds.cli import app

    slow = _slow_cathode(745.0 * 40)
    cell_file = slow.save(tmp_path / "slow.json")
    meas = sb.simulate(slow, sb.Profile.pulse(duration=120.0), 0.6).measure(
        noise_std=1e-3, seed=1)
    meas.to_frame().to_csv(tmp_path / "log.csv", index=False)
    result = CliRunner().invoke(app, ["estimate", str(tmp_path / "log.csv"), "--cell",
                                      str(cell_file), "--out", str(tmp_path / "o.csv")])
    assert result.exit_code == 0, result.output
    assert result.output.count("warning: cell") == 1


def test_tied_diffusion_times_are_not_warned_about_in_any_mode() -> None:
    """A fitted cell ties tau_n = tau_p: ``h`` is exact (nothing to warn of), and the
    certified mode places the cathode by the anode's surface."""
    cell = PEREZ.replace(D_p=PEREZ.R_p**2 / PEREZ.tau_n * (1 + 1e-12), name="tied")
    fitted_band = sb.UncertaintyModel(model_error_voltage=0.02, model_error_resistance=0.0,
                                      model_error_reverse=0.0)
    meas = sb.simulate(PEREZ, sb.Profile.pulse(duration=120.0), 0.6).measure(
        noise_std=1e-3, seed=1)
    assert ReducedModel(cell).cathode_mismatch(cell.Q_nom) < 1e-9
    with warnings.catch_warnings():
        warnings.simplefilter("error", sb.ModelWarning)
        sb.estimate(cell, meas, mode="certified", uncertainty=fitted_band)
        sb.estimate(cell, meas, mode="paper")
