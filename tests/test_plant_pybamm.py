"""Independent cross-check of the plant against PyBaMM's SPM (same parameters, OCPs).

socbounds' plant (finite volumes on spherical shells, exact zero-order hold) and
PyBaMM's SPM (its own finite volumes, IDAKLU) share no code: agreement to a
fraction of a millivolt on a constant discharge and on a drive cycle checks the
signs, the kinetics, the film resistance, the initial state and the step-current
convention (sample ``k``'s current over ``(t_{k-1}, t_k]``) at once.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pybamm")

from socbounds import CellParameters, Profile, SocboundsError, simulate
from socbounds.interop.pybamm import (
    build_pybamm,
    parameter_values,
    step_current_nodes,
)

pytestmark = [pytest.mark.pybamm, pytest.mark.slow]

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
UDDS = DATA / "paper-currents" / "UDDSx2.csv"

RMS_LIMIT = 1e-3  # V
MAX_LIMIT = 3e-3  # V
#: PyBaMM finite volumes per particle (grid-converged to ~0.05 mV on UDDSx2)
PYBAMM_RADIAL = 40


@pytest.fixture(scope="module")
def cell() -> CellParameters:
    return CellParameters.perez2015()


def _compare(cell: CellParameters, profile: Profile, soc0: float) -> tuple[float, float]:
    """RMS and max |V_socbounds - V_pybamm| [V], printed."""
    ours = simulate(cell, profile, soc0=soc0)
    theirs = build_pybamm(cell, profile, soc0=soc0, n_radial=PYBAMM_RADIAL).solve()
    np.testing.assert_array_equal(theirs["Time [s]"].to_numpy(), profile.time)
    # the interpolant holds each sample's current up to and including its sample time
    np.testing.assert_allclose(theirs["Current [A]"].to_numpy(), profile.current, atol=1e-12)
    diff = ours.voltage - theirs["Voltage [V]"].to_numpy()
    rms, peak = float(np.sqrt(np.mean(diff**2))), float(np.max(np.abs(diff)))
    fine = simulate(cell, profile, soc0=soc0, n_radial=160).voltage - ours.voltage
    print(
        f"\n{profile.name}: socbounds (n_radial=20) vs PyBaMM SPM (r={PYBAMM_RADIAL}): "
        f"RMS {rms * 1e3:.4f} mV, max {peak * 1e3:.4f} mV at t = "
        f"{profile.time[np.argmax(np.abs(diff))]:g} s; first sample {diff[0] * 1e3:+.4f} mV; "
        f"socbounds' own grid error (20 vs 160 shells): max {np.max(np.abs(fine)) * 1e3:.4f} mV"
    )
    return rms, peak


def test_one_c_discharge_matches_pybamm(cell: CellParameters) -> None:
    profile = Profile.constant(cell.Q_nom, 2700.0, 1.0, name="1C discharge 45 min")
    ours = simulate(cell, profile, soc0=0.8)
    # stays well inside the voltage window: no cut-off effects in either code
    assert cell.V_min + 0.5 < ours.voltage.min() and ours.voltage.max() < cell.V_max - 0.2
    rms, peak = _compare(cell, profile, soc0=0.8)
    assert rms <= RMS_LIMIT
    assert peak <= MAX_LIMIT


def test_udds_x2_matches_pybamm(cell: CellParameters) -> None:
    if not UDDS.is_file():
        pytest.skip(f"paper current profile not found at {UDDS} (../shared/data is absent)")
    profile = Profile.from_csv(UDDS, "t_s", "I_A_positive_discharge", sign="discharge")
    rms, peak = _compare(cell, profile, soc0=0.6)
    assert rms <= RMS_LIMIT
    assert peak <= MAX_LIMIT


def test_parameter_values_carry_the_cell(cell: CellParameters) -> None:
    import pybamm

    values = parameter_values(cell, soc0=0.6)
    area = values["Electrode height [m]"] * values["Electrode width [m]"]
    assert area == pytest.approx(cell.A)
    assert values["Contact resistance [Ohm]"] == pytest.approx(cell.R_f)
    x = np.array([0.01, 0.2, 0.5, 0.8, 0.99])
    for key, curve in (("Negative", cell.ocp_n), ("Positive", cell.ocp_p)):
        expr = values[f"{key} electrode OCP [V]"](pybamm.Vector(x))
        np.testing.assert_allclose(expr.evaluate().ravel(), curve(x), rtol=0, atol=1e-14)
    i0 = values["Negative electrode exchange-current density [A.m-2]"](
        cell.c_e, 0.5 * cell.c_max_n, cell.c_max_n, cell.T
    )
    assert i0 == pytest.approx(0.405, rel=1e-2)  # docs/model.md §2
    c_p0 = values["Initial concentration in positive electrode [mol.m-3]"]
    lithium = 0.6 * cell.anode_capacity + c_p0 / cell.c_max_p * cell.cathode_capacity
    assert lithium == pytest.approx(cell.n_Li, rel=1e-12)


def test_step_nodes_follow_the_sample_convention() -> None:
    profile = Profile(np.array([0.0, 1.0, 3.0]), np.array([5.0, 1.0, -2.0]))
    t, i = step_current_nodes(profile, ramp=1e-6)
    np.testing.assert_allclose(np.interp([0.0, 0.5, 1.0, 1.5, 3.0], t, i), [5, 1, 1, -2, -2])


def test_missing_pybamm_is_a_clear_error(
    cell: CellParameters, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pybamm", None)
    with pytest.raises(SocboundsError, match=r"socbounds\[pybamm\]"):
        parameter_values(cell)
