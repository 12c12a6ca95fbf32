"""``CellParameters.from_pybamm``: PyBaMM's parameter sets as socbounds cells.

The strongest check runs PyBaMM's own SPM on the *published* parameter values (not
on values socbounds wrote) and socbounds' plant on the converted cell: the voltages
agree to under 1 mV RMS on a pulse profile, which checks every conversion at once
(areas, inventory, the exchange-current form, function parameters, the OCP tables).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybamm")

import pybamm

import socbounds as sb
from socbounds.interop.pybamm import (
    build_pybamm,
    cell_from_pybamm,
    initial_stoichiometries,
    parameter_values,
)

pytestmark = pytest.mark.pybamm

SETS = ("NCA_Kim2011", "Chen2020", "Prada2013")
RMS_LIMIT = 1e-3  # V, the issue's


@pytest.mark.parametrize("name", SETS)
def test_from_pybamm_reads_the_set(name: str) -> None:
    values = pybamm.ParameterValues(name)
    cell = sb.CellParameters.from_pybamm(name)
    assert cell.name == name
    area = values["Electrode height [m]"] * values["Electrode width [m]"]
    assert cell.A == pytest.approx(area, rel=1e-15)
    assert cell.V_max == values["Open-circuit voltage at 100% SOC [V]"]
    assert cell.Q_nom == values["Nominal cell capacity [A.h]"]
    lithium = sum(values[f"{e} electrode active material volume fraction"]
                  * values[f"{e} electrode thickness [m]"] * area
                  * values[f"Initial concentration in {e.lower()} electrode [mol.m-3]"]
                  for e in ("Negative", "Positive"))
    assert cell.n_Li == pytest.approx(lithium, rel=1e-12)
    reduced = sb.ReducedModel(cell)
    x0, x100 = reduced.soc_window
    assert 0 < x0 < x100 < 1
    print(f"\n{name}: OCPs {cell.ocp_n!r}, {cell.ocp_p!r}; window {x0:.4f}..{x100:.4f}, "
          f"{reduced.capacity_window():.3f} Ah; E_D {cell.E_D_n:.0f}/{cell.E_D_p:.0f}, "
          f"E_k {cell.E_k_n:.0f}/{cell.E_k_p:.0f} J/mol")


def test_function_parameters_are_evaluated_at_the_reference_state() -> None:
    cell = sb.CellParameters.from_pybamm("NCA_Kim2011")
    # Kim 2011: D_n = 9e-14 exp(E/R (1/298.15 - 1/T)), E = 4 kJ/mol, at T = 298.15 K
    assert cell.D_n == pytest.approx(9e-14, rel=1e-12)
    assert cell.E_D_n == pytest.approx(4e3, rel=1e-4)  # local fit; R differs by 1e-6
    assert cell.E_D_p == pytest.approx(2e4, rel=1e-4)
    # the built-in NCA curve is recognised, the Kim graphite is tabulated
    assert cell.ocp_p is sb.cell.ocp.nca_kim2011()
    assert isinstance(cell.ocp_n, sb.TabulatedOCP)
    chen = sb.CellParameters.from_pybamm("Chen2020")
    assert chen.ocp_n is sb.cell.ocp.graphite_chen2020()
    assert chen.k_n == pytest.approx(6.48e-7, rel=1e-12)


@pytest.mark.parametrize("name", SETS)
def test_round_trip_through_pybamm_is_exact(name: str) -> None:
    cell = sb.CellParameters.from_pybamm(name)
    assert cell_from_pybamm(parameter_values(cell, 0.5), name=name) == cell
    perez = sb.CellParameters.perez2015()
    assert cell_from_pybamm(parameter_values(perez, 0.4), name="Perez2015") == perez


@pytest.mark.slow
@pytest.mark.parametrize("name", ("Chen2020", "NCA_Kim2011"))
def test_pybamm_spm_on_the_published_set_agrees_with_the_plant(name: str) -> None:
    cell = sb.CellParameters.from_pybamm(name)
    reduced = sb.ReducedModel(cell)
    soc0 = float(reduced.paper_soc(0.6))
    profile = sb.Profile.pulse(capacity=cell.Q_nom, duration=1800.0)
    values = pybamm.ParameterValues(name)
    x_n, x_p = initial_stoichiometries(cell, soc0)
    values.update({
        "Initial concentration in negative electrode [mol.m-3]": x_n * cell.c_max_n,
        "Initial concentration in positive electrode [mol.m-3]": x_p * cell.c_max_p,
        "Lower voltage cut-off [V]": 0.0, "Upper voltage cut-off [V]": 5.0,
    })
    theirs = build_pybamm(cell, profile, soc0, n_radial=40, values=values).solve()
    ours = sb.simulate(cell, profile, soc0=soc0)
    diff = ours.voltage - theirs["Voltage [V]"].to_numpy()
    rms = float(np.sqrt(np.mean(diff**2)))
    print(f"\n{name}: plant on from_pybamm cell vs PyBaMM SPM on the published set: RMS "
          f"{rms * 1e3:.3f} mV, max {np.max(np.abs(diff)) * 1e3:.3f} mV")
    assert rms <= RMS_LIMIT


def _variant(change: dict) -> pybamm.ParameterValues:
    values = pybamm.ParameterValues("Chen2020")
    values.update(change, check_already_exists=False)
    return values


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"Positive electrode charge transfer coefficient": 0.6}, "different charge-transfer"),
        ({"Primary: Negative electrode OCP [V]": 0.1}, "composite electrodes"),
        ({"Negative electrode lithiation OCP [V]": 0.1}, "hysteresis"),
        ({"Negative electrode exchange-current density [A.m-2]":
          lambda c_e, c_s, c_max, T: 1e-6 * c_s**0.8}, "not of socbounds' form"),
        ({"Positive electrode OCP [V]": lambda sto: 3.0 + 0.5 * sto}, "increases with"),
        ({"Negative electrode thickness [m]": lambda x: 1e-4 + 0 * x}, "is a function"),
        ({"Number of cells connected in series to make a battery": 2.0}, "must be 1"),
    ],
)
def test_what_cannot_be_represented_is_named(change: dict, fragment: str) -> None:
    with pytest.raises(sb.ParameterError) as info:
        sb.CellParameters.from_pybamm(_variant(change))
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("ambient", [298.15, 318.15])
def test_an_entropic_term_is_folded_in_at_the_ambient_temperature(ambient: float) -> None:
    """The cell is isothermal: its OCPs are PyBaMM's ``U_ref + (T - T_ref) dU/dT`` at the
    set's ambient temperature (exactly ``U_ref`` at the reference one)."""
    slope = lambda sto: -1e-4 * sto  # noqa: E731 [V/K]
    values = _variant({"Negative electrode OCP entropic change [V.K-1]": slope,
                       "Positive electrode OCP entropic change [V.K-1]": 2e-4,
                       "Reference temperature [K]": 298.15,
                       "Ambient temperature [K]": ambient})
    cell = sb.CellParameters.from_pybamm(values)
    plain = sb.CellParameters.from_pybamm(_variant({"Ambient temperature [K]": ambient}))
    x = np.linspace(0.05, 0.95, 19)
    shift = ambient - 298.15
    np.testing.assert_allclose(cell.ocp_n(x), plain.ocp_n(x) + shift * slope(x), atol=1e-9)
    np.testing.assert_allclose(cell.ocp_p(x), plain.ocp_p(x) + shift * 2e-4, atol=1e-9)


def test_an_ocp_wiggle_below_a_tenth_of_a_millivolt_is_levelled() -> None:
    base = pybamm.ParameterValues("Chen2020")["Positive electrode OCP [V]"]
    bump = lambda sto: base(sto) + 5e-5 * pybamm.exp(-(((sto - 0.5) / 0.002) ** 2))  # noqa: E731
    cell = sb.CellParameters.from_pybamm(_variant({"Positive electrode OCP [V]": bump}))
    x = np.linspace(0.0, 1.0, 4001)
    assert np.all(np.diff(cell.ocp_p(x)) <= 0.0)
    with pytest.raises(sb.ParameterError, match="increases with"):
        sb.CellParameters.from_pybamm(_variant({"Positive electrode OCP [V]": lambda sto:
                                                base(sto) + 5e-3 * pybamm.exp(
                                                    -(((sto - 0.5) / 0.002) ** 2))}))
    # a rise of 60 mV in steps far below 0.1 mV is a rise of 60 mV
    ramp = lambda sto: 4.3 - sto + 1.15 * (pybamm.maximum(pybamm.minimum(sto, 0.7), 0.3)  # noqa: E731
                                           - 0.3)
    with pytest.raises(sb.ParameterError, match="increases with"):
        sb.CellParameters.from_pybamm(_variant({"Positive electrode OCP [V]": ramp}))


@pytest.mark.parametrize("name, fragment", [("Chen2020_composite", "composite electrodes"),
                                            ("ECM_Example", "equivalent-circuit"),
                                            ("Sulzer2019", "equivalent-circuit or lead-acid"),
                                            ("Xu2019", "half-cell"), ("MSMR_Example", "MSMR")])
def test_sets_of_other_models_are_named(name: str, fragment: str) -> None:
    with pytest.raises(sb.ParameterError, match=fragment) as info:
        sb.CellParameters.from_pybamm(name)
    assert "\n" not in str(info.value)


def test_from_pybamm_needs_parameter_values() -> None:
    with pytest.raises(sb.ParameterError, match="no parameter set"):
        sb.CellParameters.from_pybamm("NoSuchSet2099")
    with pytest.raises(sb.ParameterError, match="ParameterValues"):
        sb.CellParameters.from_pybamm({"a": 1})
