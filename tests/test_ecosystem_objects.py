"""PyBaMM's objects in: BPX files, ``pybamm.Solution`` and ``pybamm.Experiment`` round trips."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import socbounds as sb

pytestmark = [pytest.mark.slow, pytest.mark.pybamm]


@pytest.fixture(scope="module")
def pybamm():  # imported here, not at collection: the fast lane never pays for it
    return pytest.importorskip("pybamm")

CELL = sb.CellParameters.perez2015()


def _bpx_file(path: Path, cell: sb.CellParameters = CELL) -> Path:
    """A BPX (v0.4, DFN) file holding ``cell``'s geometry, transport and tabulated OCPs."""
    x = np.linspace(0.0, 1.0, 41)

    def table(ocp: sb.OCP) -> dict[str, list[float]]:
        return {"x": x.tolist(), "y": [float(u) for u in ocp(x)]}

    def electrode(thickness: float, radius: float, diffusivity: float, ocp: sb.OCP,
                  eps: float, c_max: float, window: tuple[float, float]) -> dict:
        return {"Particle radius [m]": radius, "Thickness [m]": thickness,
                "Diffusivity [m2.s-1]": diffusivity, "OCP [V]": table(ocp),
                "Entropic change coefficient [V.K-1]": 0.0,
                "Surface area per unit volume [m-1]": 3.0 * eps / radius,
                "Reaction rate constant [mol.m-2.s-1]": 1e-6,
                "Minimum stoichiometry": window[0], "Maximum stoichiometry": window[1],
                "Maximum concentration [mol.m-3]": c_max, "Porosity": 0.3,
                "Transport efficiency": 0.16, "Conductivity [S.m-1]": 100.0}

    data = {
        "Header": {"BPX": 0.4, "Title": "socbounds test cell", "Model": "DFN"},
        "Parameterisation": {
            "Cell": {"Ambient temperature [K]": cell.T, "Initial temperature [K]": cell.T,
                     "Reference temperature [K]": cell.T,
                     "Lower voltage cut-off [V]": cell.V_min,
                     "Upper voltage cut-off [V]": cell.V_max,
                     "Nominal cell capacity [A.h]": cell.Q_nom,
                     "Specific heat capacity [J.K-1.kg-1]": 900.0,
                     "Thermal conductivity [W.m-1.K-1]": 2.0, "Density [kg.m-3]": 2000.0,
                     "Electrode area [m2]": cell.A,
                     "Number of electrode pairs connected in parallel to make a cell": 1,
                     "External surface area [m2]": 0.01, "Volume [m3]": 1e-4},
            "Electrolyte": {"Initial concentration [mol.m-3]": cell.c_e,
                            "Cation transference number": 0.36, "Conductivity [S.m-1]": 1.0,
                            "Diffusivity [m2.s-1]": 3e-10,
                            "Conductivity activation energy [J.mol-1]": 0.0,
                            "Diffusivity activation energy [J.mol-1]": 0.0},
            "Negative electrode": electrode(cell.L_n, cell.R_n, cell.D_n, cell.ocp_n,
                                            cell.eps_s_n, cell.c_max_n, (0.01, 0.8)),
            "Separator": {"Thickness [m]": cell.L_sep, "Porosity": 0.5,
                          "Transport efficiency": 0.35},
            "Positive electrode": electrode(cell.L_p, cell.R_p, cell.D_p, cell.ocp_p,
                                            cell.eps_s_p, cell.c_max_p, (0.1, 0.9)),
        },
    }
    path.write_text(json.dumps(data))
    return path


def test_bpx_file_becomes_the_cell_it_describes(pybamm, tmp_path: Path) -> None:
    cell = sb.CellParameters.from_bpx(_bpx_file(tmp_path / "cell.json"))
    for attr in ("L_n", "L_sep", "L_p", "R_n", "R_p", "D_n", "D_p", "c_max_n", "c_max_p",
                 "c_e", "A", "T", "Q_nom", "V_min", "V_max", "eps_s_n", "eps_s_p"):
        assert getattr(cell, attr) == pytest.approx(getattr(CELL, attr), rel=1e-12), attr
    assert cell.alpha == 0.5 and cell.name == "cell"
    x = np.linspace(0.05, 0.95, 19)
    for mine, theirs in ((cell.ocp_n, CELL.ocp_n), (cell.ocp_p, CELL.ocp_p)):
        np.testing.assert_allclose(mine(x), theirs(x), atol=2e-3)  # a 41-point table
    # and it estimates
    meas = sb.simulate(cell, sb.Profile.pulse(duration=180.0), 0.5).measure()
    assert np.isfinite(sb.estimate(cell, meas, soc0=0.4).soc).all()


def test_cli_takes_a_bpx_file_as_the_cell(pybamm, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from socbounds.cli import app

    bpx = _bpx_file(tmp_path / "cell.json")
    truth = tmp_path / "truth.csv"
    runner = CliRunner()
    first = runner.invoke(app, ["simulate", "--cell", str(bpx), "--out", str(truth)])
    assert first.exit_code == 0, first.output
    result = runner.invoke(app, ["estimate", str(truth), "--cell", str(bpx), "--out",
                                 str(tmp_path / "est.csv")])
    assert result.exit_code == 0, (result.exception, result.output)
    assert "final paper SOC" in result.output


def test_bad_bpx_file_is_one_line_error(pybamm, tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    data = json.loads(_bpx_file(tmp_path / "good.json").read_text())
    del data["Parameterisation"]["Negative electrode"]["Thickness [m]"]
    path.write_text(json.dumps(data))
    with pytest.raises(sb.ParameterError) as info:
        sb.CellParameters.from_bpx(path)
    assert "BPX" in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(("section", "key", "factor", "fragment"), [
    ("Cell", "Electrode area [m2]", 1e4, "negative electrode holds"),  # cm2 for m2
    ("Negative electrode", "Maximum concentration [mol.m-3]", 1e-3, "negative electrode holds"),
    ("Negative electrode", "Thickness [m]", 1e6, "negative electrode holds"),  # um for m
    ("Cell", "Nominal cell capacity [A.h]", 1e3, "Nominal cell capacity"),  # mA.h for A.h
    ("Negative electrode", "Particle radius [m]", 1e6, "volume fraction is"),
])
def test_a_bpx_unit_slip_is_named(pybamm, tmp_path: Path, section: str, key: str,
                                  factor: float, fragment: str) -> None:
    """Unit slips that load as numbers (they gave a silently wrong SOC, or an error on a
    field the file does not have) are refused naming the file and the likely slip."""
    data = json.loads(_bpx_file(tmp_path / "good.json").read_text())
    data["Parameterisation"][section][key] *= factor
    path = tmp_path / "slip.json"
    path.write_text(json.dumps(data))
    with pytest.raises(sb.ParameterError, match="unit slip") as info:
        sb.CellParameters.from_bpx(path)
    assert fragment in str(info.value) and str(path) in str(info.value)


def test_a_bpx_ocp_table_in_millivolts_is_named(pybamm, tmp_path: Path) -> None:
    """It was refused with PyBaMM's message on the other electrode's exchange current."""
    data = json.loads(_bpx_file(tmp_path / "good.json").read_text())
    table = data["Parameterisation"]["Positive electrode"]["OCP [V]"]
    table["y"] = [1e3 * v for v in table["y"]]
    path = tmp_path / "mv.json"
    path.write_text(json.dumps(data))
    with pytest.raises(sb.ParameterError, match=r"positive electrode's 'OCP \[V\]' table "
                                                r"reaches .* millivolts"):
        sb.CellParameters.from_bpx(path)


def _solve(pybamm, experiment: object) -> object:
    from socbounds.interop.pybamm import parameter_values

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = pybamm.Simulation(pybamm.lithium_ion.SPM(),
                                parameter_values=parameter_values(CELL, soc0=0.6),
                                experiment=experiment)
        return sim.solve()


def test_experiment_and_solution_round_trip(pybamm) -> None:
    experiment = pybamm.Experiment(
        ["Discharge at 2 A for 2 minutes", "Rest for 1 minute", "Charge at C/2 for 1 minute",
         "Rest for 30 seconds"], period="5 seconds")
    profile = sb.Profile.from_experiment(experiment, capacity=CELL.Q_nom)
    solution = _solve(pybamm, experiment)
    meas = sb.Measurement.from_pybamm(solution)
    np.testing.assert_allclose(meas.time, profile.time, atol=1e-6)
    np.testing.assert_allclose(meas.current, profile.current, atol=1e-9)
    assert profile.charge_throughput() == pytest.approx(
        (2.0 * 120 - 0.5 * CELL.Q_nom * 60) / 3600, rel=1e-12)
    assert meas.temperature is not None and (meas.temperature > 0).all()
    # socbounds' plant on the same profile sees the voltage PyBaMM's SPM does
    ours = sb.simulate(CELL, profile, 0.6)
    assert np.max(np.abs(ours.voltage - meas.voltage)) < 0.02
    est = sb.estimate(CELL, meas, soc0=0.5)
    assert np.isfinite(est.soc).all()
    # the solution itself is a measurement: the same estimate, number for number
    direct = sb.estimate(CELL, solution, soc0=0.5)
    np.testing.assert_array_equal(direct.soc, est.soc)
    np.testing.assert_array_equal(direct.flags, est.flags)
    assert direct.name == est.name == "pybamm"


@pytest.mark.parametrize(("step", "fragment"), [
    ("Hold at 3.5 V for 10 minutes", "voltage control"),
    ("Discharge at 2 W for 1 minute", "power control"),
    ("Discharge at 1 A until 2.5 V", "ends on a condition"),
    ("Discharge at 1C for 1 minute", "capacity"),
])
def test_steps_a_profile_cannot_represent_are_named(pybamm, step: str, fragment: str) -> None:
    with pytest.raises(sb.InputError) as info:
        sb.Profile.from_experiment(pybamm.Experiment([step]))
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_a_step_of_a_pybamm_expression(pybamm) -> None:
    """A constant expression (``pybamm.Scalar``) is its number; an input parameter or a
    function of time is named as not fixed (it was a TypeError traceback)."""
    profile = sb.Profile.from_experiment(pybamm.Experiment(
        [pybamm.step.current(pybamm.Scalar(1.5), duration=60)]))
    assert profile.current[-1] == 1.5
    for value in (pybamm.InputParameter("I"), 1 + pybamm.t):
        with pytest.raises(sb.InputError, match="not a fixed number") as info:
            sb.Profile.from_experiment(pybamm.Experiment(
                [pybamm.step.current(value, duration=60)]))
        assert "\n" not in str(info.value)


def test_a_step_at_another_temperature_is_named(pybamm) -> None:
    experiment = pybamm.Experiment([pybamm.step.current(1.0, duration=60, temperature="35oC")])
    with pytest.raises(sb.InputError, match="temperature"):
        sb.Profile.from_experiment(experiment)


def test_spm_form_bpx_is_named(pybamm, tmp_path: Path) -> None:
    data = json.loads(_bpx_file(tmp_path / "good.json").read_text())
    data["Header"]["Model"] = "SPM"
    path = tmp_path / "spm.json"
    path.write_text(json.dumps(data))
    with pytest.raises(sb.ParameterError, match="SPM-form"):
        sb.CellParameters.from_bpx(path)


def test_not_pybamm_objects() -> None:
    with pytest.raises(sb.InputError, match=r"pybamm\.Experiment"):
        sb.Profile.from_experiment(["Rest for 1 minute"])
    with pytest.raises(sb.InputError, match=r"pybamm\.Solution"):
        sb.Measurement.from_pybamm({"Time [s]": 1})
    with pytest.raises(sb.InputError, match=r"Measurement or a pybamm\.Solution, got dict"):
        sb.estimate(CELL, {"Time [s]": [0, 1]})


def test_solution_times_within_a_microsecond_move_on() -> None:
    """Times each within a microsecond of the one before are one sample per microsecond,
    not one for the whole run (they were compared with the sample before, not the one
    kept: a 12-point run over 3.3 us became one sample)."""
    from types import SimpleNamespace

    time = np.r_[0.0, 1.0, 1.0, 2.0 + np.arange(12) * 0.3e-6, 3.0]
    values = {"Time [s]": time, "Current [A]": np.ones_like(time),
              "Voltage [V]": np.linspace(3.3, 3.2, time.size)}

    class Solution:
        t = time

        def __getitem__(self, key: str) -> SimpleNamespace:
            return SimpleNamespace(entries=values[key])

    meas = sb.Measurement.from_pybamm(Solution())
    np.testing.assert_allclose(meas.time, [0.0, 1.0, 2.0, 2.0 + 1.2e-6, 2.0 + 2.4e-6, 3.0],
                               rtol=1e-12)
