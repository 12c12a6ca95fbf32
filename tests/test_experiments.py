"""The paper's experiments (docs/model.md §12): metric definitions, the pulse run, outputs."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

import socbounds as sb
from conftest import shared_data_path
from socbounds.estimation.observer import THETA_NAMES
from socbounds.studies import paper as ex
from socbounds.studies.scoring import convergence_metrics

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _strict_json(text: str):
    """Parse JSON, refusing NaN / Infinity (not valid JSON)."""

    def refuse(token: str):
        raise ValueError(f"non-standard JSON constant {token}")

    return json.loads(text, parse_constant=refuse)


# -- convergence_metrics on hand-made inputs ---------------------------------------------

#: uneven sample times that do not start at 0 (metrics are measured from time[0])
TIME = np.array([10.0, 11.0, 12.0, 14.0, 17.0, 20.0, 25.0, 30.0])
TRUE = np.full(TIME.size, 0.5)


@pytest.fixture(scope="module")
def template() -> sb.Estimate:
    """A real Estimate with 8 samples, whose arrays the tests replace by hand-made ones."""
    cell = sb.CellParameters.perez2015()
    truth = sb.simulate(cell, sb.Profile.constant(2.3, 7.0), soc0=0.6)
    est = sb.estimate(cell, truth.measure(noise_std=0.0, seed=0), soc0=0.3)
    assert len(est) == TIME.size
    return est


def fake(
    template: sb.Estimate,
    soc_error: np.ndarray,
    voltage_error: np.ndarray | None = None,
    lower: np.ndarray | None = None,
    upper: np.ndarray | None = None,
    sensitivity: dict[str, np.ndarray] | None = None,
) -> sb.Estimate:
    """The template with SOC = TRUE + soc_error, V_hat = 3.3 + voltage_error, ..."""
    n = TIME.size
    soc = TRUE + np.asarray(soc_error, dtype=float)
    voltage_error = np.full(n, 0.01) if voltage_error is None else np.asarray(voltage_error)
    return dataclasses.replace(
        template,
        time=TIME,
        soc=soc,
        soc_lower=soc - 0.05 if lower is None else lower,
        soc_upper=soc + 0.05 if upper is None else upper,
        measured_voltage=np.full(n, 3.3),
        voltage=3.3 + voltage_error,
        sensitivity=sensitivity or {name: np.ones(n) for name in THETA_NAMES},
    )


def test_metrics_known_answers(template: sb.Estimate) -> None:
    # errors:          0     1     2      3      4      5      6      7   (sample)
    err = np.array([0.05, -0.02, 0.005, -0.012, 0.004, -0.003, 0.002, 0.001])
    # first below 1 %: sample 2 (t = 12 s -> 2 s); last above: sample 3 -> settled at
    # sample 4 (t = 17 s -> 7 s)
    verr = np.array([0.01, -0.005, 0.004, -0.0029, 0.001, 0.0, 0.0, 0.0])  # sample 3 -> 4 s
    # bounds: the truth (0.5) is inside at samples 0, 1 (not counted), 2, 4 (on the lower
    # edge: closed interval), 6, 7; outside at 3 and 5 -> coverage 4 / 6 from sample 2 on
    lower = np.array([0.4, 0.4, 0.45, 0.51, 0.5, 0.2, 0.45, 0.45])
    upper = np.array([0.6, 0.6, 0.55, 0.60, 0.6, 0.49, 0.55, 0.55])
    n = TIME.size
    sens = {"eps": np.ones(n), "q": np.full(n, -3.0), "gamma": np.full(n, 2.0),
            "delta": np.full(n, 0.5)}
    est = fake(template, err, verr, lower, upper, sens)
    m = convergence_metrics(TIME, TRUE, est)

    assert m["soc_within_1pct_s"] == pytest.approx(2.0)
    assert m["soc_settled_1pct_s"] == pytest.approx(7.0)
    assert m["voltage_within_3mV_s"] == pytest.approx(4.0)
    assert m["coverage"] == pytest.approx(4 / 6)
    assert m["soc_rmse_after"] == pytest.approx(np.sqrt(np.mean(err[2:] ** 2)))
    assert m["mean_width_after"] == pytest.approx(np.mean((upper - lower)[2:]))
    assert m["final_soc_error"] == pytest.approx(0.001)
    # constant |S_i|: S_rank_i = |S_i|
    assert m["rank"] == ["q", "gamma", "eps", "delta"]
    assert m["S_rank"] == pytest.approx({"eps": 1.0, "q": 3.0, "gamma": 2.0, "delta": 0.5})


def test_metrics_never_settles(template: sb.Estimate) -> None:
    """Below 1 % at some point but not at the last sample: settled is None."""
    err = np.array([0.05, 0.02, 0.005, 0.004, 0.003, 0.002, 0.001, 0.02])
    m = convergence_metrics(TIME, TRUE, fake(template, err))
    assert m["soc_within_1pct_s"] == pytest.approx(2.0)
    assert m["soc_settled_1pct_s"] is None
    assert m["coverage"] == pytest.approx(1.0)  # +-0.05 bounds hold the truth throughout
    assert m["soc_rmse_after"] == pytest.approx(np.sqrt(np.mean(err[2:] ** 2)))


def test_metrics_always_within(template: sb.Estimate) -> None:
    err = np.full(TIME.size, 0.009)
    verr = np.full(TIME.size, 0.001)
    m = convergence_metrics(TIME, TRUE, fake(template, err, verr))
    assert m["soc_within_1pct_s"] == 0.0
    assert m["soc_settled_1pct_s"] == 0.0
    assert m["voltage_within_3mV_s"] == 0.0
    assert m["coverage"] == pytest.approx(1.0)
    assert m["soc_rmse_after"] == pytest.approx(0.009)


def test_metrics_never_within(template: sb.Estimate) -> None:
    err = np.full(TIME.size, -0.02)
    m = convergence_metrics(TIME, TRUE, fake(template, err))
    assert m["soc_within_1pct_s"] is None
    assert m["soc_settled_1pct_s"] is None
    assert m["voltage_within_3mV_s"] is None  # voltage error 10 mV throughout
    assert m["coverage"] is None
    assert m["soc_rmse_after"] is None


def test_metrics_thresholds_are_strict(template: sb.Estimate) -> None:
    """|error| < 0.01 and < 3 mV: an error of exactly the threshold does not count."""
    true = np.zeros(TIME.size)
    est = dataclasses.replace(
        fake(template, np.zeros(TIME.size)),
        soc=np.array([0.01, 0.01, 0.0099, 0, 0, 0, 0, 0]),
        measured_voltage=np.zeros(TIME.size),
        voltage=np.array([0.003, 0.003, 0.003, 0.0029, 0, 0, 0, 0]),
    )
    m = convergence_metrics(TIME, true, est)
    assert m["soc_within_1pct_s"] == pytest.approx(2.0)
    assert m["soc_settled_1pct_s"] == pytest.approx(2.0)
    assert m["voltage_within_3mV_s"] == pytest.approx(4.0)


# -- the pulse experiment -----------------------------------------------------------------


@pytest.fixture(scope="module")
def pulse() -> ex.Experiment:
    return ex.run_experiment("pulse")


def test_pulse_metric_keys_and_values(pulse: ex.Experiment) -> None:
    m = pulse.metrics
    print("\npulse metrics:", {k: m[k] for k in (
        "soc_within_1pct_s", "soc_settled_1pct_s", "voltage_within_3mV_s", "coverage",
        "soc_rmse_after", "rank", "S_rank")})
    for key in ("soc_within_1pct_s", "soc_settled_1pct_s", "voltage_within_3mV_s",
                "coverage", "soc_rmse_after", "rank", "S_rank", "paper", "settings"):
        assert key in m, key
    assert sorted(m["rank"]) == sorted(THETA_NAMES)
    assert set(m["S_rank"]) == set(THETA_NAMES)
    assert m["rank"] == sorted(m["S_rank"], key=m["S_rank"].get, reverse=True)
    # the acceptance of the brief: within 1 % before 10 min, interval holds the truth
    assert m["soc_within_1pct_s"] is not None and m["soc_within_1pct_s"] < 600.0
    assert m["voltage_within_3mV_s"] is not None
    assert m["coverage"] >= 0.95
    assert 0 <= m["soc_rmse_after"] < 0.05
    # metrics agree with the arrays they were computed from
    est, truth = pulse.estimate, pulse.truth
    err = np.abs(est.soc - truth.soc)
    k = int(np.flatnonzero(err < 0.01)[0])
    assert m["soc_within_1pct_s"] == pytest.approx(truth.time[k] - truth.time[0])
    assert err[:k].min() >= 0.01


def test_pulse_paper_numbers_and_settings(pulse: ex.Experiment) -> None:
    paper = pulse.metrics["paper"]
    assert paper["soc_within_1pct_s"] == pytest.approx(4.13 * 60)
    assert paper["voltage_within_3mV_s"] == pytest.approx(1.19 * 60)
    assert paper["rank"] == ["gamma", "q", "eps", "delta"]
    s = pulse.metrics["settings"]
    assert s["plant_soc0"] == 0.6
    assert s["observer_soc0"] == 0.3
    assert s["lambda"] == -5.0
    assert s["noise_std_V"] == 2e-3
    assert s["profile"] == "pulse"
    assert s["duration_s"] == pytest.approx(1800.0)
    # the pulse of docs/model.md §11.4: 1C discharge, 0.5C charge, rest
    assert set(np.unique(pulse.profile.current)) == {-1.15, 0.0, 2.3}


def test_unknown_experiment() -> None:
    with pytest.raises(sb.InputError, match="unknown experiment"):
        ex.run_experiment("nope")


def test_write_experiment(pulse: ex.Experiment, tmp_path: Path) -> None:
    paths = ex.write_experiment(pulse, tmp_path / "out")
    assert paths["metrics"] == tmp_path / "out" / "metrics.json"
    assert paths["figure"] == tmp_path / "out" / "pulse.png"
    assert paths["table"] == tmp_path / "out" / "table.md"

    data = _strict_json(paths["metrics"].read_text())
    assert data == pulse.metrics  # same numbers, nothing lost on the way
    for key in ("soc_within_1pct_s", "voltage_within_3mV_s", "coverage", "soc_rmse_after"):
        assert math.isclose(data[key], pulse.metrics[key])

    png = paths["figure"].read_bytes()
    assert png.startswith(PNG_MAGIC)
    assert len(png) > 20_000

    table = paths["table"].read_text()
    m = pulse.metrics
    for text in ("4.13 min", "1.19 min", "gamma > q > eps > delta",  # the paper's
                 f"{m['soc_within_1pct_s'] / 60:.2f} min",            # measured
                 f"{m['voltage_within_3mV_s'] / 60:.2f} min",
                 " > ".join(m["rank"]),
                 f"{100 * m['coverage']:.1f} % of samples"):
        assert text in table, text
    assert "| paper, pulse | measured, pulse |" in table


# -- the UDDS x2 current ------------------------------------------------------------------


def test_udds_profile_uses_the_papers_current(monkeypatch: pytest.MonkeyPatch) -> None:
    path = shared_data_path("paper-currents", "UDDSx2.csv")
    monkeypatch.setenv("SOCBOUNDS_SHARED_DATA", str(path.parents[1]))
    profile, source = ex.udds_profile(sb.CellParameters.perez2015())
    assert profile.name == "UDDSx2"
    assert len(profile) == 3482
    assert "paper" in source and "UDDSx2.csv" in source
    assert not source.startswith("substitute")


def test_udds_profile_substitute_without_shared_data(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ex, "find_shared_data", lambda: None)
    cell = sb.CellParameters.perez2015()
    profile, source = ex.udds_profile(cell)
    assert source.startswith("substitute")
    assert profile.name == "UDDSx2"
    assert profile.duration == pytest.approx(2 * 1369.0)
    assert profile.charge_throughput() == pytest.approx(0.4 * 2.3, rel=1e-9)
    assert profile.charge_throughput() == pytest.approx(0.4 * cell.Q_nom, rel=1e-9)
    # a drive cycle, not a constant: it charges (regen) as well as discharges
    assert profile.current.min() < 0 < profile.current.max()
