"""The certified mode's voltage model carries the cathode's own surface-minus-bulk gap:
the sphere's exact modes, checked against a finely resolved plant, their steady state
against ``I tau_p / (15 Q_p)``, and the certified interval on a cell with a slow cathode
(PyBaMM's NCA_Kim2011) against the truth."""

from __future__ import annotations

import numpy as np
import pytest

import socbounds as sb
from socbounds.cell.parameters import FARADAY
from socbounds.estimation.certified import CertifiedEngine, sphere_roots
from socbounds.estimation.observer import ObserverModel
from socbounds.estimation.uncertainty import UncertaintyModel

PEREZ = sb.CellParameters.perez2015()


def _cathode(factor: float) -> sb.CellParameters:
    """The paper's cell with a cathode ``factor`` times as slow as its anode."""
    return PEREZ.replace(D_p=PEREZ.R_p**2 / (PEREZ.tau_n * factor),
                         name=f"cathode {factor:g}x")


def _bands(cell: sb.CellParameters, run: sb.SimulationResult) -> tuple[np.ndarray, ...]:
    engine = CertifiedEngine(ObserverModel(cell, -5.0, 30), np.ones(4), UncertaintyModel(),
                             0.3)
    current = run.current
    dts = np.r_[np.nan, np.diff(run.time)]
    peak = np.column_stack([np.maximum.accumulate(np.maximum(current, 0.0)),
                            np.maximum.accumulate(np.maximum(-current, 0.0))])
    return engine._gap_band(engine.initial_state(), dts, current, current, False, peak)


def test_sphere_roots() -> None:
    beta = sphere_roots(2000)
    assert beta[:3] == pytest.approx([4.493409457909064, 7.725251836937707,
                                      10.904121659428899], rel=1e-13)
    assert np.max(np.abs(np.tan(beta) - beta) / beta) < 1e-8
    assert np.all(np.diff(beta) > 3.0)
    # sum 1/beta^2 = 1/10: a sphere's gap starts at zero
    assert np.sum(1.0 / beta**2) == pytest.approx(0.1, abs=2e-4)


@pytest.mark.parametrize("factor", [0.2, 5.0, 40.0])
@pytest.mark.parametrize("dt", [0.5, 5.0])
def test_the_cathode_gap_band_holds_a_finely_resolved_plant(factor: float, dt: float) -> None:
    """Random currents held 30 s, -2C to 3C: the band holds the cathode's gap of a plant
    with 400 radial volumes at every sample (the default 20 volumes overshoot a slow
    cathode's first seconds after a step: docs/certified-bounds.md)."""
    cell = _cathode(factor)
    rng = np.random.default_rng(int(factor * 10 + dt))
    t = np.arange(0.0, 1800.0 + dt, dt)
    per = round(30.0 / dt)
    current = np.repeat(rng.uniform(-2.0, 3.0, t.size // per + 1), per)[: t.size] * cell.Q_nom
    current[0] = 0.0
    run = sb.simulate(cell, sb.Profile(t, current), soc0=0.5, n_radial=400,
                      stop_at_cutoff=True)
    _, _, lo, hi, _ = _bands(cell, run)
    gap = run.x_surf_p - run.x_bulk_p
    scale = np.abs(gap).max()
    assert np.all(lo <= gap + 2e-3 * scale) and np.all(gap <= hi + 2e-3 * scale)
    # and it is not vacuous: no wider than a third of the gap's range
    assert np.median(hi - lo) < scale / 3


def test_the_steady_cathode_gap_is_the_spheres() -> None:
    """At a steady 1C the band holds ``I tau_p / (15 Q_p)``, no wider than the diffusion
    time's uncertainty (+-10 % by default) makes it."""
    cell = _cathode(5.0)
    steady = cell.Q_nom * cell.tau_p / (15.0 * FARADAY * cell.cathode_capacity)
    t = np.arange(0.0, 0.6 * cell.tau_p, 2.0)
    run = sb.simulate(cell, sb.Profile(t, np.where(t > 0, cell.Q_nom, 0.0)), soc0=0.95,
                      stop_at_cutoff=True)
    _, _, lo, hi, _ = _bands(cell, run)
    assert lo[-1] <= steady <= hi[-1]
    assert (hi[-1] - lo[-1]) / steady < 0.25
    assert abs(run.x_surf_p[-1] - run.x_bulk_p[-1] - steady) / steady < 0.01


@pytest.mark.pybamm
@pytest.mark.parametrize(("c_rate", "soc"), [(5.0, 0.5), (2.0, 0.15), (5.0, 0.15)])
def test_a_slow_cathode_is_inside_the_certified_interval(c_rate: float, soc: float) -> None:
    """NCA_Kim2011's cathode diffuses 300 times slower than its anode. A constant
    discharge: the certified interval holds the plant's SOC at every sample (with the
    cathode placed from the anode's bulk alone it missed 34-74 % of them, by up to
    0.038)."""
    pytest.importorskip("pybamm")
    cell = sb.CellParameters.from_pybamm("NCA_Kim2011")
    soc0 = float(sb.ReducedModel(cell).paper_soc(soc))
    run = sb.simulate(cell, sb.Profile.constant(c_rate * cell.Q_nom, 1500.0), soc0=soc0,
                      stop_at_cutoff=True)
    est = sb.estimate(cell, run.measure(noise_std=1e-3, seed=1), mode="certified")
    assert np.all(est.soc_lower <= run.soc + 1e-9) and np.all(run.soc <= est.soc_upper + 1e-9)
    assert np.median(est.soc_upper - est.soc_lower) < 0.1
