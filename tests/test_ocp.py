"""Open-circuit potentials: analytic fits (docs/model.md §3) and tables."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from conftest import shared_data_path
from socbounds import CellParameters, InputError, ReducedModel, TabulatedOCP
from socbounds.cell.ocp import graphite_chen2020, lfp_afshar2017


# docs/model.md §3, typed again here, scalar, from the printed formulas
def u_graphite(x: float) -> float:
    return (
        1.9793 * math.exp(-39.3631 * x)
        + 0.2482
        - 0.0909 * math.tanh(29.8538 * (x - 0.1234))
        - 0.04478 * math.tanh(14.9159 * (x - 0.2769))
        - 0.0205 * math.tanh(30.4444 * (x - 0.6103))
    )


def u_lfp(y: float) -> float:
    return 3.4077 - 0.020269 * y + 0.5 * math.exp(-150 * y) - 0.9 * math.exp(-30 * (1 - y))


POINTS = [0.0, 0.01, 0.1234, 0.2769, 0.5, 0.6103, 0.9, 0.99, 1.0]


@pytest.mark.parametrize("x", POINTS)
def test_graphite_matches_formula(x):
    assert float(graphite_chen2020()(np.array(x))) == pytest.approx(u_graphite(x), abs=1e-13)


@pytest.mark.parametrize("y", POINTS)
def test_lfp_matches_formula(y):
    assert float(lfp_afshar2017()(np.array(y))) == pytest.approx(u_lfp(y), abs=1e-13)


def test_hand_computed_values():
    # a few values worked out by hand from the formulas
    assert float(lfp_afshar2017()(0.5)) == pytest.approx(3.4077 - 0.0101345, abs=1e-6)
    expected = 3.4077 + 0.5 - 0.9 * math.exp(-30)
    assert float(lfp_afshar2017()(0.0)) == pytest.approx(expected, abs=1e-12)
    # graphite at x = 0: 1.9793 + 0.2482 + tanh terms with their full arguments
    expected = 1.9793 + 0.2482 + 0.0909 * math.tanh(29.8538 * 0.1234)
    expected += 0.04478 * math.tanh(14.9159 * 0.2769) + 0.0205 * math.tanh(30.4444 * 0.6103)
    assert float(graphite_chen2020()(0.0)) == pytest.approx(expected, abs=1e-12)
    assert float(graphite_chen2020()(0.0)) == pytest.approx(2.3835, abs=1e-3)


def test_vectorised():
    x = np.array(POINTS)
    assert graphite_chen2020()(x) == pytest.approx([u_graphite(v) for v in POINTS], abs=1e-13)
    assert lfp_afshar2017()(x).shape == x.shape


@pytest.mark.parametrize("ocp", [graphite_chen2020(), lfp_afshar2017()], ids=lambda o: o.name)
def test_strictly_decreasing_on_unit_interval(ocp):
    x = np.linspace(0.0, 1.0, 200_001)
    assert np.all(np.diff(ocp(x)) < 0)
    assert np.all(ocp.derivative(x) < 0)
    assert ocp.domain == (0.0, 1.0)


@given(x=st.floats(min_value=1e-3, max_value=1 - 1e-3))
def test_graphite_derivative_central_difference(x):
    ocp, h = graphite_chen2020(), 1e-6
    fd = (u_graphite(x + h) - u_graphite(x - h)) / (2 * h)
    assert float(ocp.derivative(np.array(x))) == pytest.approx(fd, rel=1e-6, abs=1e-6)


@given(y=st.floats(min_value=1e-3, max_value=1 - 1e-3))
def test_lfp_derivative_central_difference(y):
    ocp, h = lfp_afshar2017(), 1e-6
    fd = (u_lfp(y + h) - u_lfp(y - h)) / (2 * h)
    assert float(ocp.derivative(np.array(y))) == pytest.approx(fd, rel=1e-6, abs=1e-6)


# -- tables ----------------------------------------------------------------------------


def write(path, text: str):
    path.write_text(text)
    return path


@pytest.fixture
def table_csv(tmp_path):
    return write(
        tmp_path / "electrode.csv",
        "stoichiometry,voltage_V\n0.0,1.0\n0.2,0.8\n0.5,0.5\n0.6,0.5\n1.0,0.1\n",
    )


def test_table_values_and_slopes(table_csv):
    ocp = TabulatedOCP.from_csv(table_csv)
    assert ocp.name == "electrode"
    assert ocp.domain == (0.0, 1.0)
    x = np.array([0.0, 0.1, 0.2, 0.35, 0.55, 0.8, 1.0])
    assert ocp(x) == pytest.approx([1.0, 0.9, 0.8, 0.65, 0.5, 0.3, 0.1], abs=1e-14)
    # derivative = slope of the segment holding x (flat plateau: 0)
    slopes = ocp.derivative(np.array([0.05, 0.3, 0.55, 0.9, 1.0]))
    assert slopes == pytest.approx([-1.0, -1.0, 0.0, -1.0, -1.0], abs=1e-12)


def test_table_columns_by_name_and_position(tmp_path):
    path = write(tmp_path / "t.csv", "U,junk,x\n1.0,a,0.0\n0.5,b,0.5\n0.0,c,1.0\n")
    by_name = TabulatedOCP.from_csv(path, "x", "U", name="mine")
    by_pos = TabulatedOCP.from_csv(path, 2, 0)
    assert by_name.name == "mine"
    assert by_name(np.array([0.25])) == pytest.approx([0.75])
    assert by_pos(np.array([0.25])) == pytest.approx([0.75])


def test_table_covers(table_csv, tmp_path):
    ocp = TabulatedOCP.from_csv(table_csv)
    assert ocp.covers(0.0, 1.0)
    assert ocp.covers(0.2, 0.7)
    assert not ocp.covers(-0.01, 0.5)
    assert not ocp.covers(0.5, 1.01)
    part = TabulatedOCP.from_csv(write(tmp_path / "p.csv", "x,U\n0.1,1\n0.9,0\n"))
    assert part.domain == (0.1, 0.9)
    assert part.covers(0.1, 0.9) and not part.covers(0.05, 0.9)
    assert graphite_chen2020().covers(0.0, 1.0)


def test_table_not_monotone(tmp_path):
    path = write(tmp_path / "t.csv", "x,U\n0,1.0\n0.5,0.6\n0.7,0.65\n1,0.2\n")
    with pytest.raises(InputError, match=r"monotone.*row 2") as info:
        TabulatedOCP.from_csv(path)
    assert "(0.65 V)" in str(info.value)  # plain numbers, not np.float64(...)


@pytest.mark.parametrize("second", ["0.0", "-0.1"])
def test_table_stoichiometry_not_increasing(tmp_path, second):
    path = write(tmp_path / "t.csv", f"x,U\n0,1.0\n{second},0.6\n1,0.2\n")
    with pytest.raises(InputError, match=r"increase strictly.*row 1"):
        TabulatedOCP.from_csv(path)


def test_table_missing_column(table_csv):
    with pytest.raises(InputError, match=r"no column 'theta'"):
        TabulatedOCP.from_csv(table_csv, stoichiometry_column="theta")
    with pytest.raises(InputError, match=r"no column number 5"):
        TabulatedOCP.from_csv(table_csv, potential_column=5)


def test_table_non_numeric_cell(tmp_path):
    path = write(tmp_path / "t.csv", "x,U\n0,1.0\n0.5,about half\n1,0.2\n")
    with pytest.raises(InputError, match=r"row 1 .*not a finite number"):
        TabulatedOCP.from_csv(path)


def test_table_too_short(tmp_path):
    with pytest.raises(InputError, match="at least 2 rows"):
        TabulatedOCP.from_csv(write(tmp_path / "t.csv", "x,U\n0,1.0\n"))


@pytest.mark.parametrize(
    "make",
    [
        lambda d: d / "missing.csv",
        lambda d: d,  # a directory
        lambda d: write(d / "empty.csv", ""),
        lambda d: (d / "binary.csv").write_bytes(b"\xff\xfe\x00\x81\x00") and d / "binary.csv",
    ],
    ids=["missing", "directory", "empty", "binary"],
)
def test_table_unreadable_file(tmp_path, make):
    path = make(tmp_path)
    with pytest.raises(InputError, match="cannot read OCP table"):
        TabulatedOCP.from_csv(path)


def test_table_usable_in_a_cell(tmp_path):
    # a table sampled from the analytic LFP curve behaves like it inside the cell
    y = np.linspace(0.0, 1.0, 2001)
    rows = "\n".join(f"{a:.17g},{b:.17g}" for a, b in zip(y, lfp_afshar2017()(y), strict=True))
    table = TabulatedOCP.from_csv(write(tmp_path / "lfp.csv", "y,U\n" + rows + "\n"))
    cell = CellParameters.perez2015()
    exact, tabulated = ReducedModel(cell), ReducedModel(cell.replace(ocp_p=table))
    x = np.linspace(0.05, 0.95, 37)
    assert tabulated.ocv(x) == pytest.approx(exact.ocv(x), abs=2e-5)
    assert tabulated.soc_window == pytest.approx(exact.soc_window, abs=1e-3)


# -- the authors' tables (reference data, outside the repository) -----------------------


def test_authors_tables_load():
    folder = shared_data_path("ocp-verbrugge2010")
    graphite = TabulatedOCP.from_csv(folder / "graphite.csv")
    lfp = TabulatedOCP.from_csv(folder / "lfp.csv")
    assert graphite.stoichiometry.size == 524
    assert lfp.stoichiometry.size == 833
    for ocp in (graphite, lfp):
        assert ocp.domain == (0.0, 1.0)
        assert ocp.covers(0.0, 1.0)
        assert np.all(np.diff(ocp.potential) <= 0)
        assert np.all(ocp.derivative(np.linspace(0, 1, 5001)) <= 0)
    # LFP has flat plateau segments (allowed)
    assert np.count_nonzero(np.diff(lfp.potential) == 0) > 0
    # plausible magnitudes: graphite ~0.1 V mid-range, LFP plateau ~3.4 V, close to
    # the analytic fit on its plateau
    assert 0.05 < float(graphite(0.5)) < 0.2
    y = np.linspace(0.1, 0.8, 15)
    assert np.max(np.abs(lfp(y) - lfp_afshar2017()(y))) < 0.01
    # usable as the cell's OCPs
    cell = CellParameters.perez2015().replace(ocp_n=graphite, ocp_p=lfp)
    model = ReducedModel(cell)
    x0, x100 = model.soc_window
    assert 0.0 < x0 < x100 < 1.0
    assert model.ocv(np.array([x0, x100])) == pytest.approx([2.0, 3.6], abs=1e-6)
