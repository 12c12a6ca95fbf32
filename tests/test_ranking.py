"""The sensitivity ranking over the paper's six cycles (Fig. 5, eq. 57)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import socbounds as sb
from conftest import shared_data_path
from socbounds.drivecycles.catalogue import drive_cycle
from socbounds.estimation.observer import THETA_NAMES
from socbounds.studies import ranking as rk

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SIX = ["UDDSx2", "US06x3", "SC04x4", "LA92x2", "DC1", "DC2"]


@pytest.fixture(scope="module")
def shared_folder() -> Path:
    for name in SIX:
        shared_data_path("paper-currents", f"{name}.csv")  # skips when absent
    return shared_data_path()


@pytest.fixture(scope="module")
def paper_result(shared_folder: Path) -> Iterator[rk.RankingResult]:
    """run_ranking on the paper's currents (found through $SOCBOUNDS_SHARED_DATA)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOCBOUNDS_SHARED_DATA", str(shared_folder))
        result = rk.run_ranking()
    print("\nmeasured order per cycle (paper's currents):")
    for name, cycle in result.cycles.items():
        print(f"  {name}: {' > '.join(cycle['order'])}  "
              f"({cycle['duration_s']:.0f} s, stop: {cycle['stop_reason']!r})")
    yield result


@pytest.fixture(scope="module")
def substitute_result() -> Iterator[rk.RankingResult]:
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(rk, "find_shared_data", lambda: None)
        result = rk.run_ranking()
    print("\nmeasured order per cycle (substitutes):")
    for name, cycle in result.cycles.items():
        print(f"  {name}: {' > '.join(cycle['order'])}")
    yield result


def _check_cycle(cycle: dict) -> None:
    assert sorted(cycle["order"]) == sorted(THETA_NAMES)
    assert set(cycle["S_rank"]) == set(THETA_NAMES)
    assert set(cycle["normalised"]) == set(THETA_NAMES)
    s = cycle["S_rank"]
    assert all(np.isfinite(v) and v >= 0 for v in s.values())
    assert cycle["order"] == sorted(s, key=s.get, reverse=True)
    norm = cycle["normalised"]
    assert max(norm.values()) == 1.0
    assert norm[cycle["order"][0]] == 1.0
    top = s[cycle["order"][0]]
    for name in THETA_NAMES:
        assert norm[name] == pytest.approx(s[name] / top, rel=1e-12)


def test_paper_cycles_gamma_first(paper_result: rk.RankingResult) -> None:
    assert list(paper_result.cycles) == SIX
    assert "paper" in paper_result.source
    assert not paper_result.source.startswith("SUBSTITUTES")
    for name, cycle in paper_result.cycles.items():
        _check_cycle(cycle)
        assert cycle["order"][0] == "gamma", (name, cycle["order"])
    summary = paper_result.summary()
    assert summary["gamma_first_on_every_cycle"] is True
    assert summary["order"][0] == "gamma"
    assert sorted(summary["order"]) == sorted(THETA_NAMES)
    assert summary["mean_normalised"]["gamma"] == pytest.approx(1.0)
    assert summary["std_normalised"]["gamma"] == pytest.approx(0.0, abs=1e-12)


def test_paper_cycles_use_the_full_currents(
    paper_result: rk.RankingResult, shared_folder: Path
) -> None:
    for name, cycle in paper_result.cycles.items():
        profile = sb.Profile.from_csv(shared_folder / "paper-currents" / f"{name}.csv",
                                      "t_s", "I_A_positive_discharge")
        if not cycle["stop_reason"]:
            assert cycle["duration_s"] == pytest.approx(profile.duration), name


def test_write_ranking(paper_result: rk.RankingResult, tmp_path: Path) -> None:
    paths = rk.write_ranking(paper_result, tmp_path / "ranking")
    data = json.loads(paths["json"].read_text())
    assert list(data["cycles"]) == SIX
    for name in SIX:
        entry = data["cycles"][name]
        assert set(entry["S_rank"]) == set(THETA_NAMES)
        assert entry["S_rank"] == pytest.approx(paper_result.cycles[name]["S_rank"])
        assert entry["order"] == paper_result.cycles[name]["order"]
        assert entry["order"][0] == "gamma"
    assert data["paper_order"] == ["gamma", "q", "eps", "delta"]
    assert data["gamma_first_on_every_cycle"] is True

    png = paths["figure"].read_bytes()
    assert paths["figure"].name == "ranking.png"
    assert png.startswith(PNG_MAGIC) and len(png) > 10_000

    table = paths["table"].read_text()
    for name in SIX:
        assert f"| {name} |" in table, name
        assert f"| {name} | " + " | ".join(
            f"{paper_result.cycles[name]['S_rank'][n]:.4g}" for n in THETA_NAMES) in table
    assert "gamma > q > eps > delta" in table  # the paper's order


def _direct_s_rank(cell: sb.CellParameters, profile: sb.Profile) -> dict[str, float]:
    """eq. 57 by hand: (1/T) * trapezoid(|dSOC/dtheta_i|) with the §8 settings."""
    truth = sb.simulate(cell, profile, soc0=0.6, stop_at_cutoff=True)
    est = sb.estimate(cell, truth.measure(noise_std=2e-3, seed=0), soc0=0.3, lam=-5.0)
    span = est.time[-1] - est.time[0]
    return {n: float(np.trapezoid(np.abs(est.sensitivity[n]), est.time) / span)
            for n in THETA_NAMES}


def test_s_rank_matches_direct_estimate(
    paper_result: rk.RankingResult, shared_folder: Path
) -> None:
    cell = sb.CellParameters.perez2015()
    profile = sb.Profile.from_csv(shared_folder / "paper-currents" / "US06x3.csv",
                                  "t_s", "I_A_positive_discharge", name="US06x3")
    direct = _direct_s_rank(cell, profile)
    assert paper_result.cycles["US06x3"]["S_rank"] == pytest.approx(direct, rel=1e-10)


def test_substitutes_without_shared_data(substitute_result: rk.RankingResult) -> None:
    assert substitute_result.source.startswith("SUBSTITUTES")
    assert list(substitute_result.cycles) == ["UDDSx2", "US06x3", "HWFETx3"]
    for name, cycle in substitute_result.cycles.items():
        _check_cycle(cycle)
        assert cycle["order"][0] == "gamma", (name, cycle["order"])
    assert substitute_result.to_json()["source"].startswith("SUBSTITUTES")
    assert "SUBSTITUTES" in rk.ranking_table(substitute_result)


def test_substitute_s_rank_matches_direct_estimate(
    substitute_result: rk.RankingResult,
) -> None:
    cell = sb.CellParameters.perez2015()
    profile = drive_cycle("HWFET", repeats=3, net_fraction=0.4,
                                         capacity_Ah=2.3)
    assert profile.charge_throughput() == pytest.approx(0.92)
    direct = _direct_s_rank(cell, profile)
    assert substitute_result.cycles["HWFETx3"]["S_rank"] == pytest.approx(direct, rel=1e-10)
