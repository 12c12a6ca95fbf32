"""Cells other than Perez2015: OCPs, temperature, and the cell file (``cell.json``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import socbounds as sb
from socbounds.cell.ocp import BUILTIN_OCPS, builtin_ocp, nca_kim2011, tabulate
from socbounds.cell.parameters import GAS_CONSTANT
from socbounds.cell.serialization import FORMAT, VERSION, read_cell_file, write_cell


def nca_formula(y: float) -> float:
    """PyBaMM's nca_ocp_Kim2011, typed again from its printed polynomial."""
    return (1.638 * y**10 - 2.222 * y**9 + 15.056 * y**8 - 23.488 * y**7 + 81.246 * y**6
            - 344.566 * y**5 + 621.3475 * y**4 - 554.774 * y**3 + 264.427 * y**2
            - 66.3691 * y + 11.8058 - 0.61386 * math.exp(5.8201 * y**136.4))


@pytest.mark.parametrize("y", [0.0, 0.1, 0.35, 0.5, 0.75, 0.9, 0.99])
def test_nca_matches_the_formula_and_its_slope(y: float) -> None:
    ocp = nca_kim2011()
    assert float(ocp(np.array(y))) == pytest.approx(nca_formula(y), abs=1e-12)
    if 0 < y < 1:
        h = 1e-6
        fd = (nca_formula(y + h) - nca_formula(y - h)) / (2 * h)
        assert float(ocp.derivative(np.array(y))) == pytest.approx(fd, rel=1e-6)


def test_nca_is_decreasing_on_the_unit_interval() -> None:
    x = np.linspace(0.0, 1.0, 20001)
    assert (np.diff(nca_kim2011()(x)) < 0).all()


def test_builtin_registry_by_name() -> None:
    assert set(BUILTIN_OCPS) == {"graphite_Chen2020", "LFP_Afshar2017", "NCA_Kim2011"}
    assert builtin_ocp("NCA_Kim2011") is nca_kim2011()
    with pytest.raises(sb.InputError, match="unknown built-in OCP"):
        builtin_ocp("LCO")


def test_tables_compare_by_value() -> None:
    x = np.linspace(0, 1, 11)
    a, b = tabulate(nca_kim2011(), x), tabulate(nca_kim2011(), x.copy())
    assert a == b and hash(a) == hash(b)
    assert a != tabulate(nca_kim2011(), np.linspace(0, 1, 12))
    assert a != sb.TabulatedOCP(x, a.potential, name="other")


def test_at_temperature_is_arrhenius() -> None:
    cell = sb.CellParameters.perez2015().replace(E_D_n=30e3, E_k_p=50e3, E_R_f=20e3)
    warm = cell.at_temperature(308.15)
    factor = lambda e: math.exp(-e / GAS_CONSTANT * (1 / 308.15 - 1 / 298.15))  # noqa: E731
    assert warm.D_n == pytest.approx(cell.D_n * factor(30e3), rel=1e-12)
    assert warm.D_p == cell.D_p and warm.k_n == cell.k_n
    assert warm.k_p == pytest.approx(cell.k_p * factor(50e3), rel=1e-12)
    assert warm.R_f == pytest.approx(cell.R_f / factor(20e3), rel=1e-12)
    assert warm.T == 308.15 and warm.D_n > cell.D_n and warm.R_f < cell.R_f
    # without activation energies only T changes
    plain = sb.CellParameters.perez2015().at_temperature(308.15)
    assert plain.D_n == cell.D_n and plain.thermal_voltage > cell.thermal_voltage
    with pytest.raises(sb.ParameterError, match="kelvin"):
        cell.at_temperature(-3.0)
    with pytest.raises(sb.ParameterError, match="E_D_n"):
        cell.replace(E_D_n=-1.0)


@pytest.fixture
def fitted_like() -> sb.CellParameters:
    """A cell with a tabulated cathode, a built-in anode and activation energies."""
    x = np.linspace(0.0, 1.0, 301)
    return sb.CellParameters.perez2015().replace(
        ocp_p=tabulate(nca_kim2011(), x, name="cathode (fitted)"), E_D_n=1234.5678,
        V_min=2.5, V_max=4.2, name="my cell",
    )


def test_cell_file_round_trip_is_exact(fitted_like, tmp_path: Path) -> None:
    path = fitted_like.save(tmp_path / "cell.json", fit={"rms_V": 1e-3},
                            uncertainty={"q": [0.99, 1.01]})
    again = sb.CellParameters.load(path)
    assert again == fitted_like
    for attr in ("n_Li", "A", "D_n", "E_D_n", "V_max"):
        assert getattr(again, attr) == getattr(fitted_like, attr)  # bit for bit
    assert np.array_equal(again.ocp_p.potential, fitted_like.ocp_p.potential)
    assert again.ocp_n is sb.CellParameters.perez2015().ocp_n
    sections = read_cell_file(path).sections
    assert sections == {"fit": {"rms_V": 1e-3}, "uncertainty": {"q": [0.99, 1.01]}}
    # and the model built on it gives the same numbers
    v = np.linspace(2.6, 4.1, 7)
    assert np.array_equal(sb.ReducedModel(again).phi(v, np.zeros(7))[0],
                          sb.ReducedModel(fitted_like).phi(v, np.zeros(7))[0])


def _document(cell: sb.CellParameters, tmp_path: Path) -> dict:
    return json.loads(write_cell(cell, tmp_path / "c.json").read_text())


def _write(tmp_path: Path, document: object) -> Path:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(document))
    return path


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        (lambda d: d.update(format="other"), "not a socbounds cell file"),
        (lambda d: d.update(version=VERSION + 1), "upgrade socbounds"),
        (lambda d: d.update(version="1"), "version must be a whole number"),
        (lambda d: d.pop("cell"), "no \"cell\" entry"),
        (lambda d: d["cell"]["parameters"].pop("D_n"), "missing parameter(s) D_n"),
        (lambda d: d["cell"]["parameters"].update(D_x=1.0), "unknown parameter(s) D_x"),
        (lambda d: d["cell"]["parameters"].update(D_n="fast"), "parameters.D_n must be a"),
        (lambda d: d["cell"]["parameters"].update(D_n=True), "parameters.D_n must be a"),
        (lambda d: d["cell"]["parameters"].update(D_n=-1.0), "D_n"),
        (lambda d: d["cell"]["ocp_n"].update(kind="spline"), "kind must be 'builtin' or 'table'"),
        (lambda d: d["cell"]["ocp_n"].update(name="LCO"), "unknown built-in OCP"),
        (lambda d: d["cell"]["ocp_p"]["potential"].reverse(), "must not increase"),
        (lambda d: d["cell"]["ocp_p"].pop("potential"), "table without potential"),
        (lambda d: d["cell"].update(extra=1), "unknown extra"),
    ],
)
def test_cell_file_is_validated(fitted_like, tmp_path: Path, change, fragment: str) -> None:
    document = _document(fitted_like, tmp_path)
    assert document["format"] == FORMAT and document["version"] == VERSION
    change(document)
    with pytest.raises(sb.InputError) as info:
        sb.CellParameters.load(_write(tmp_path, document))
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_cell_file_not_json_or_missing(tmp_path: Path) -> None:
    path = tmp_path / "x.json"
    path.write_text("{not json")
    with pytest.raises(sb.InputError, match="not JSON"):
        sb.CellParameters.load(path)
    with pytest.raises(sb.InputError, match="no such cell file"):
        sb.CellParameters.load(tmp_path / "missing.json")


def test_an_arbitrary_analytic_ocp_is_refused_on_writing(tmp_path: Path) -> None:
    curve = sb.AnalyticOCP(lambda x: 4.0 - x, lambda x: -np.ones_like(x), name="mine")
    cell = sb.CellParameters.perez2015().replace(ocp_p=curve)
    with pytest.raises(sb.ParameterError, match="tabulate it"):
        cell.save(tmp_path / "c.json")
    with pytest.raises(sb.ParameterError, match="reserved"):
        sb.CellParameters.perez2015().save(tmp_path / "c.json", cell={})


def test_a_section_with_unbounded_intervals_is_written_with_nulls(tmp_path: Path) -> None:
    """A fit report's interval unbounded above (a parameter at the search's bound) is
    JSON's null, not a failed write (JSON has no infinity); numbers keep their kind."""
    import numpy as np

    from socbounds.cell.serialization import read_cell_file, write_cell

    report = {"R_f": (0.01, [np.float64(0.0), float("inf")], "at a bound"),
              "count": np.int64(3), "flag": np.bool_(True), "profile": np.array([1.0, np.nan]),
              "nested": {"low": -np.inf, "ok": 2.5}}
    path = write_cell(sb.CellParameters.perez2015(), tmp_path / "cell.json", fit=report)
    back = read_cell_file(path).sections["fit"]
    assert back == {"R_f": [0.01, [0.0, None], "at a bound"], "count": 3, "flag": True,
                    "profile": [1.0, None], "nested": {"low": None, "ok": 2.5}}
    assert isinstance(back["count"], int)
