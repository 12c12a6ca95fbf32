"""The fault study of ``docs/faults.md``: its noise floor, and its tables as the study
writes them."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

import socbounds as sb
from socbounds.cell.reduced import ReducedModel
from socbounds.studies import faults

CELL = sb.CellParameters.perez2015()
PAGE = Path(__file__).resolve().parents[1] / "docs" / "faults.md"


@lru_cache(maxsize=1)
def _run() -> sb.SimulationResult:
    return sb.simulate(CELL, sb.Profile.pulse(), 0.6)


def _case(seed: int, truth: np.ndarray | None = None) -> faults.FaultCase:
    """The pulse cycle with its samples 100-159 hidden (noise drawn with ``seed``)."""
    run = _run()
    meas = run.measure(noise_std=faults.NOISE, seed=seed)
    hidden = meas.time[100:160]
    return faults.FaultCase("hidden", "gap in time", meas, meas, hidden, hidden,
                            run.cell_soc if truth is None else truth)


def test_noise_twin_reads_again_only_the_hidden_samples() -> None:
    case, redrawn = _case(0), _case(1)
    twin = faults.noise_twin(case, redrawn)
    hidden = np.isin(case.clean.time, case.fault_times)
    assert hidden.sum() == 60
    np.testing.assert_array_equal(twin.faulty.time, case.clean.time)
    np.testing.assert_array_equal(twin.faulty.current, case.clean.current)
    np.testing.assert_array_equal(twin.faulty.voltage[~hidden], case.clean.voltage[~hidden])
    np.testing.assert_array_equal(twin.faulty.voltage[hidden], redrawn.clean.voltage[hidden])
    # the same cell read again with other noise of the same size: two draws differ by
    # sqrt(2) times it
    diff = twin.faulty.voltage[hidden] - case.clean.voltage[hidden]
    assert 0.6 < np.std(diff) / (np.sqrt(2) * faults.NOISE) < 1.4
    assert twin.clean is case.clean and twin.flag_times.size == 0
    result = faults.measure(twin, "paper")  # nothing to flag: counted as all flagged
    assert result["flagged"] == 1.0 and result["finite"]
    assert result["recovery [samples]"] >= 0


@pytest.mark.parametrize("soc", [0.1, 0.45, 0.75])
def test_readings_scatter_is_the_noise_over_the_ocv_slope(soc: float) -> None:
    n = len(sb.Profile.pulse().time)
    case = _case(0, truth=np.full(n, soc))
    reduced = ReducedModel(CELL)
    step = 1e-3
    slope = (reduced.ocv(reduced.paper_soc(soc + step))
             - reduced.ocv(reduced.paper_soc(soc - step))) / (2 * step)
    expected = faults.NOISE / (np.sqrt(faults.RECOVERY) * abs(float(slope)))
    assert faults.readings_scatter(case, CELL) == pytest.approx(expected, rel=0.02)


def test_readings_scatter_is_wide_on_the_flat_curve_and_narrow_on_the_steep_one() -> None:
    n = len(sb.Profile.pulse().time)
    steep = faults.readings_scatter(_case(0, np.full(n, 0.1)), CELL)
    flat = faults.readings_scatter(_case(0, np.full(n, 0.75)), CELL)
    assert flat > faults.TOLERANCE > 50 * steep


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(faults.BLOCKS))
def test_fault_page_tables_are_what_the_study_writes(name: str) -> None:
    """docs/faults.md holds what ``python -m socbounds.studies.faults docs/faults.md``
    writes (fixed seeds)."""
    run, table = faults.BLOCKS[name]
    text = PAGE.read_text()
    body = text.split(f"<!-- begin: {name} -->\n", 1)[1].split(f"\n<!-- end: {name} -->", 1)[0]
    assert "`python -m socbounds.studies.faults docs/faults.md`" in text
    assert body == table(run())
