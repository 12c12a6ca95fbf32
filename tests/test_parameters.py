"""Cell parameters: the Perez2015 set (docs/model.md §2), validation, I/O."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from socbounds import CellParameters, ParameterError
from socbounds.cell.ocp import AnalyticOCP
from socbounds.cell.parameters import FARADAY, GAS_CONSTANT, PYBAMM_NAMES

# docs/model.md §2, typed again here (not imported from the package)
PEREZ2015 = {
    "L_n": 2.885e-5,
    "L_sep": 1.697e-5,
    "L_p": 6.521e-5,
    "R_n": 3.596e-6,
    "R_p": 1.637e-7,
    "eps_s_n": 0.3810,
    "eps_s_p": 0.4800,
    "D_n": 1.736e-14,
    "D_p": 8.256e-14,
    "c_max_n": 29480.0,
    "c_max_p": 10350.0,
    "c_e": 1000.0,
    "k_n": 8.696e-7,
    "k_p": 1.127e-7,
    "alpha": 0.5,
    "R_f_n": 3.391e-3,
    "A": 0.3108,
    "T": 298.15,
    "n_Li": 0.100687787424,
    "Q_nom": 2.3,
    "V_min": 2.0,
    "V_max": 3.6,
}


@pytest.fixture
def cell() -> CellParameters:
    return CellParameters.perez2015()


# -- the published values ------------------------------------------------------------


@pytest.mark.parametrize("attr", sorted(PEREZ2015))
def test_perez2015_values_exact(cell, attr):
    assert getattr(cell, attr) == PEREZ2015[attr]


def test_constants():
    assert FARADAY == 96487.0
    assert GAS_CONSTANT == 8.314472


def test_default_ocps_and_name(cell):
    assert cell.name == "Perez2015"
    assert isinstance(cell.ocp_n, AnalyticOCP)
    assert isinstance(cell.ocp_p, AnalyticOCP)
    assert "graphite" in cell.ocp_n.name.lower()
    assert "lfp" in cell.ocp_p.name.lower()


def test_derived_quantities(cell):
    p = PEREZ2015
    # formulas
    assert cell.a_n == pytest.approx(3 * p["eps_s_n"] / p["R_n"], rel=1e-14)
    assert cell.a_p == pytest.approx(3 * p["eps_s_p"] / p["R_p"], rel=1e-14)
    # the figures printed in docs/model.md
    assert cell.a_n == pytest.approx(3.1785e5, rel=1e-4)
    assert cell.a_p == pytest.approx(8.7966e6, rel=1e-4)
    assert cell.R_f == pytest.approx(p["R_f_n"] / (cell.a_n * p["L_n"] * p["A"]), rel=1e-14)
    assert cell.R_f == pytest.approx(1.19e-3, abs=0.005e-3)
    assert cell.tau_n == pytest.approx(744.9, abs=0.05)
    assert cell.tau_p == pytest.approx(0.325, abs=0.0005)
    assert cell.rho == pytest.approx(753.26, abs=0.01)
    assert cell.thermal_voltage == pytest.approx(
        GAS_CONSTANT * p["T"] / (p["alpha"] * FARADAY), rel=1e-14
    )


def test_lithium_inventory_fills_the_cathode(cell):
    # n_Li = eps_s_p L_p A c_max_p (docs/model.md §2)
    expected = PEREZ2015["eps_s_p"] * PEREZ2015["L_p"] * PEREZ2015["A"] * PEREZ2015["c_max_p"]
    assert cell.n_Li == pytest.approx(expected, rel=1e-9)
    assert cell.cathode_capacity == pytest.approx(expected, rel=1e-12)
    assert cell.anode_capacity == pytest.approx(
        PEREZ2015["eps_s_n"] * PEREZ2015["L_n"] * PEREZ2015["A"] * PEREZ2015["c_max_n"], rel=1e-12
    )


def test_exchange_current_density_at_half_stoichiometry(cell):
    # "i0_n ~ 0.405 A/m^2 at theta 0.5"
    c = 0.5 * cell.c_max_n
    i0_n = cell.k_n * math.sqrt(cell.c_e * c * (cell.c_max_n - c))
    assert i0_n == pytest.approx(0.405, abs=0.001)


# -- lookup by name --------------------------------------------------------------------


@pytest.mark.parametrize("name", ["Perez2015", "perez2015", "PEREZ2015", "pErEz2015"])
def test_from_name_case_insensitive(cell, name):
    other = CellParameters.from_name(name)
    assert other.to_dict() == cell.to_dict()
    assert other.name == "Perez2015"


def test_from_name_unknown():
    with pytest.raises(ParameterError, match=r"Chen2020") as info:
        CellParameters.from_name("Chen2020")
    assert "Perez2015" in str(info.value)  # says what is available


# -- replace, immutability -------------------------------------------------------------


def test_replace_returns_modified_copy(cell):
    other = cell.replace(R_n=4.0e-6, T=308.15)
    assert isinstance(other, CellParameters)
    assert other is not cell
    assert other.R_n == 4.0e-6 and other.T == 308.15
    assert cell.R_n == PEREZ2015["R_n"] and cell.T == PEREZ2015["T"]
    assert other.tau_n == pytest.approx(4.0e-6**2 / PEREZ2015["D_n"])
    unchanged = set(PEREZ2015) - {"R_n", "T"}
    assert all(getattr(other, a) == getattr(cell, a) for a in unchanged)


def test_replace_validates(cell):
    with pytest.raises(ParameterError, match=r"R_n.*-1e-06"):
        cell.replace(R_n=-1e-6)
    with pytest.raises(ParameterError, match="not_a_parameter"):
        cell.replace(not_a_parameter=1.0)


def test_immutable(cell):
    with pytest.raises(dataclasses.FrozenInstanceError):
        cell.R_n = 1.0  # type: ignore[misc]
    assert cell.R_n == PEREZ2015["R_n"]


# -- PyBaMM-style dictionaries ---------------------------------------------------------


def test_to_dict_pybamm_names(cell):
    values = cell.to_dict()
    assert values["Negative particle radius [m]"] == PEREZ2015["R_n"]
    assert values["Positive particle radius [m]"] == PEREZ2015["R_p"]
    assert values["Negative particle diffusivity [m2.s-1]"] == PEREZ2015["D_n"]
    assert values["Positive particle diffusivity [m2.s-1]"] == PEREZ2015["D_p"]
    assert values["Maximum concentration in negative electrode [mol.m-3]"] == 29480.0
    assert values["Maximum concentration in positive electrode [mol.m-3]"] == 10350.0
    assert values["Electrode area [m2]"] == PEREZ2015["A"]
    assert values["Nominal cell capacity [A.h]"] == 2.3
    assert values["Lower voltage cut-off [V]"] == 2.0
    assert values["Upper voltage cut-off [V]"] == 3.6
    assert values["Contact resistance [Ohm]"] == pytest.approx(cell.R_f)
    # every numerical attribute appears under its name, as a float
    assert set(PYBAMM_NAMES) == set(PEREZ2015)
    for attr, name in PYBAMM_NAMES.items():
        assert isinstance(values[name], float)
        assert values[name] == PEREZ2015[attr]


def test_dict_round_trip(cell):
    again = CellParameters.from_dict(cell.to_dict())
    assert again.to_dict() == cell.to_dict()
    for attr in PEREZ2015:
        assert getattr(again, attr) == getattr(cell, attr)
    named = CellParameters.from_dict(cell.to_dict(), name="copy")
    assert named.name == "copy"


def test_from_dict_missing_entry_named(cell):
    values = cell.to_dict()
    del values["Negative particle radius [m]"]
    with pytest.raises(ParameterError, match=r"Negative particle radius \[m\]"):
        CellParameters.from_dict(values)


def test_from_dict_cut_offs_optional(cell):
    values = cell.to_dict()
    del values["Lower voltage cut-off [V]"], values["Upper voltage cut-off [V]"]
    again = CellParameters.from_dict(values)
    assert (again.V_min, again.V_max) == (2.0, 3.6)


# -- validation ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("attr", "value", "pattern"),
    [
        ("R_n", -3.596e-6, r"R_n .*positive.*-3\.596e-06"),
        ("R_p", 0.0, r"R_p .*positive.*0\.0"),
        ("A", 0.0, r"\bA \(Electrode area.*positive.*0\.0"),
        ("D_n", float("nan"), r"D_n .*finite.*nan"),
        ("c_max_p", float("inf"), r"c_max_p .*finite.*inf"),
        ("eps_s_n", 1.2, r"eps_s_n .*\(0, 1\).*1\.2"),
        ("alpha", 0.0, r"alpha .*0\.0"),
        ("R_f_n", -1e-3, r"R_f_n .*non-negative.*-0\.001"),
        ("T", "298", r"T .*finite number.*'298'"),
    ],
)
def test_invalid_value_named(cell, attr, value, pattern):
    with pytest.raises(ParameterError, match=pattern):
        cell.replace(**{attr: value})


def test_zero_film_resistance_allowed(cell):
    assert cell.replace(R_f_n=0.0).R_f == 0.0


@pytest.mark.parametrize(("v_min", "v_max"), [(3.6, 3.6), (3.7, 3.6), (2.0, 1.5)])
def test_cut_offs_out_of_order(cell, v_min, v_max):
    with pytest.raises(ParameterError, match=rf"V_min={v_min!r}.*V_max={v_max!r}"):
        cell.replace(V_min=v_min, V_max=v_max)


def test_ocp_must_be_an_ocp(cell):
    with pytest.raises(ParameterError, match="ocp_n"):
        cell.replace(ocp_n=lambda x: x)


@given(
    attr=st.sampled_from(sorted(set(PEREZ2015) - {"R_f_n"})),
    value=st.floats(max_value=0.0, allow_nan=False, allow_infinity=False),
)
def test_non_positive_values_rejected(attr, value):
    cell = CellParameters.perez2015()
    with pytest.raises(ParameterError) as info:
        cell.replace(**{attr: value})
    assert attr in str(info.value)


@given(factor=st.floats(min_value=0.2, max_value=5.0))
def test_positive_rescaling_accepted(factor):
    cell = CellParameters.perez2015()
    other = cell.replace(R_n=cell.R_n * factor, D_p=cell.D_p * factor)
    assert other.tau_n == pytest.approx(cell.tau_n * factor**2, rel=1e-12)
    assert other.tau_p == pytest.approx(cell.tau_p / factor, rel=1e-12)
