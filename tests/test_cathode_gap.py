"""The certified mode's voltage model bounds both particles' surface-minus-bulk gaps by
the sphere's exact modes (the cathode's places its surface, the anode's its bulk):
checked against a finely resolved plant, their steady state against ``I tau / (15 Q)``,
and the certified interval on a cell with a slow cathode (PyBaMM's NCA_Kim2011) against
the truth."""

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
    return engine._gap_band(engine.initial_state(), dts, current, current)


def _bands_and_gaps(cell: sb.CellParameters, plant: sb.CellParameters, profile: sb.Profile
                    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, float]]:
    """``cell``'s bands against ``plant``'s gaps (400 radial volumes) under ``profile``,
    asserted to hold each within 0.2 % of its scale: (low, high, gap, scale) of the
    cathode, then the anode."""
    run = sb.simulate(plant, profile, soc0=0.5, n_radial=400, stop_at_cutoff=True)
    anode_lo, anode_hi, lo, hi, _ = _bands(cell, run)
    out = []
    for low, high, gap in ((lo, hi, run.x_surf_p - run.x_bulk_p),
                           (anode_lo, anode_hi, run.x_surf_n - run.x_bulk_n)):
        scale = float(np.abs(gap).max())
        assert np.all(low <= gap + 2e-3 * scale) and np.all(gap <= high + 2e-3 * scale)
        out.append((low, high, gap, scale))
    return out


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
def test_the_gap_bands_hold_a_finely_resolved_plant(factor: float, dt: float) -> None:
    """Random currents held 30 s, -2C to 3C: the bands hold both gaps of a plant with
    400 radial volumes at every sample (the default 20 volumes overshoot a slow
    particle's first seconds after a step: docs/certified-bounds.md)."""
    cell = _cathode(factor)
    rng = np.random.default_rng(int(factor * 10 + dt))
    t = np.arange(0.0, 1800.0 + dt, dt)
    per = round(30.0 / dt)
    current = np.repeat(rng.uniform(-2.0, 3.0, t.size // per + 1), per)[: t.size] * cell.Q_nom
    current[0] = 0.0
    for low, high, _, scale in _bands_and_gaps(cell, cell, sb.Profile(t, current)):
        # and it is not vacuous: no wider than a third of the gap's range
        assert np.median(high - low) < scale / 3


@pytest.mark.parametrize("factor", [5.0, 40.0])
@pytest.mark.parametrize("end", [0, 1])
def test_the_gap_bands_hold_a_plant_at_either_end_of_the_eps_range(factor: float,
                                                                    end: int) -> None:
    """A plant whose particles diffuse eps times as fast as the cell says (eps at the
    ends of the declared range, both particles), currents held 5-60 s with reversals:
    the bands hold both of its gaps."""
    cell = _cathode(factor)
    eps = (UncertaintyModel().bounds.lower[0], UncertaintyModel().bounds.upper[0])[end]
    plant = cell.replace(D_n=cell.D_n * eps, D_p=cell.D_p * eps)
    rng = np.random.default_rng(7 + end)
    holds = np.round(rng.uniform(5.0, 60.0, 200)).astype(int)
    current = np.repeat(rng.uniform(-2.0, 3.0, holds.size), holds)[:1801] * cell.Q_nom
    current[0] = 0.0
    _bands_and_gaps(cell, plant, sb.Profile(np.arange(current.size, dtype=float), current))


def test_the_steady_gaps_are_the_spheres() -> None:
    """At a steady 1C the bands hold ``I tau / (15 Q)`` of each particle, no wider than
    the diffusion time's uncertainty (+-10 % by default) makes them."""
    cell = _cathode(5.0)
    steady = cell.Q_nom * cell.tau_p / (15.0 * FARADAY * cell.cathode_capacity)
    anode = -cell.Q_nom * cell.tau_n / (15.0 * FARADAY * cell.anode_capacity)
    t = np.arange(0.0, 0.6 * cell.tau_p, 2.0)
    run = sb.simulate(cell, sb.Profile(t, np.where(t > 0, cell.Q_nom, 0.0)), soc0=0.95,
                      stop_at_cutoff=True)
    anode_lo, anode_hi, lo, hi, _ = _bands(cell, run)
    for low, high, value in ((lo, hi, steady), (anode_lo, anode_hi, anode)):
        assert low[-1] <= value <= high[-1]
        # +-10 % on the diffusivity: the steady gap within 1/1.1 to 1/0.9 of its own
        assert (high[-1] - low[-1]) / abs(value) < 0.25
    assert abs(run.x_surf_p[-1] - run.x_bulk_p[-1] - steady) / steady < 0.01
    assert abs(run.x_surf_n[-1] - run.x_bulk_n[-1] - anode) / abs(anode) < 0.01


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


@pytest.mark.pybamm
@pytest.mark.parametrize("c_rate", [3.0, -2.0])
def test_the_corners_span_the_voltage_over_the_bands(c_rate: float) -> None:
    """The voltage map's range over the current band and both gap bands, from its
    corners, holds every point of a 5x5x5 sampling of the bands, also where part of the
    anode's band puts the bulk outside its range (near the ends: a corner there once
    dropped its cathode gap's end with it, 120 mV on Chen2020)."""
    pytest.importorskip("pybamm")
    cell = sb.CellParameters.from_pybamm("Chen2020")
    t = np.arange(0.0, 600.0)
    current = np.where(t > 0, c_rate * cell.Q_nom, 0.0)
    engine = CertifiedEngine(ObserverModel(cell, -5.0, 30), np.ones(4), UncertaintyModel(),
                             0.3)
    i_lo, i_hi = np.minimum(0.9 * current, 1.1 * current), np.maximum(0.9 * current,
                                                                     1.1 * current)
    bands = engine._gap_band(engine.initial_state(), np.r_[np.nan, np.diff(t)], i_lo,
                             i_hi)[:4]
    rows = np.array([5, 30, 100, 300, 599])
    i_lo, i_hi = i_lo[rows], i_hi[rows]
    g_lo, g_hi, p_lo, p_hi = (b[rows] for b in bands)
    pre = engine.preimage
    vmin, vmax = pre.curves(i_lo, i_hi, g_lo, g_hi, p_lo, p_hi)
    for a in np.linspace(0.0, 1.0, 5):
        for b in np.linspace(0.0, 1.0, 5):
            for c in np.linspace(0.0, 1.0, 5):
                i = i_lo + a * (i_hi - i_lo)
                g = g_lo + b * (g_hi - g_lo)
                p = p_lo + c * (p_hi - p_lo)
                low, high = pre.curves(i, i, g, g, p, p)
                possible = np.isfinite(low)
                assert np.all(vmin[possible] <= low[possible] + 1e-9)
                assert np.all(high[possible] <= vmax[possible] + 1e-9)
