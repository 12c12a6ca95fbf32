"""Interval bounds and sensitivity ranking (paper eqs. 53-57, docs/model.md §10)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import socbounds as sb
from socbounds.estimation.bounds import interval, sensitivity_ranking
from socbounds.estimation.observer import THETA_NAMES

NOMINAL = np.ones(4)


# -- the Bounds box -----------------------------------------------------------------


def test_paper_box() -> None:
    b = sb.Bounds.paper()
    np.testing.assert_array_equal(b.lower, [0.9, 0.9, 0.9, 0.0])
    np.testing.assert_array_equal(b.upper, [1.1, 1.1, 1.1, 3.3])
    assert b.contains(NOMINAL)
    assert not b.contains([1.0, 1.0, 1.0, 3.4])
    assert b.to_dict()["delta"] == [0.0, 3.3]


def test_bounds_from_mappings() -> None:
    lo = dict(zip(THETA_NAMES, [0.8, 0.9, 0.95, 0.0], strict=True))
    hi = dict(zip(THETA_NAMES, [1.2, 1.1, 1.05, 2.0], strict=True))
    b = sb.Bounds(lo, hi)
    np.testing.assert_array_equal(b.lower, [0.8, 0.9, 0.95, 0.0])
    np.testing.assert_array_equal(b.upper, [1.2, 1.1, 1.05, 2.0])


def test_vertices_are_the_16_corners() -> None:
    b = sb.Bounds.paper()
    v = b.vertices()
    assert v.shape == (16, 4)
    expected = set(itertools.product(*zip(b.lower, b.upper, strict=True)))
    assert {tuple(row) for row in v} == expected
    assert all(b.contains(row) for row in v)


def _one_line(err: pytest.ExceptionInfo) -> str:
    message = str(err.value)
    assert "\n" not in message and message
    return message


@pytest.mark.parametrize(
    ("lower", "upper", "words"),
    [
        ([0.9, 1.2, 0.9, 0.0], [1.1, 1.1, 1.1, 3.3], ("q", "1.2", "1.1")),
        ([0.9, 0.9, 0.9, 4.0], [1.1, 1.1, 1.1, 3.3], ("delta", "4", "3.3")),
        ([0.9, 0.9, np.nan, 0.0], [1.1, 1.1, 1.1, 3.3], ("gamma", "nan")),
        ([0.9, 0.9, 0.9, 0.0], [1.1, np.inf, 1.1, 3.3], ("q", "inf")),
        ([0.0, 0.9, 0.9, 0.0], [1.1, 1.1, 1.1, 3.3], ("eps", "0")),
        ([-0.1, 0.9, 0.9, 0.0], [1.1, 1.1, 1.1, 3.3], ("eps", "-0.1")),
        ({"eps": 0.9, "q": 0.9, "gamma": 0.9, "dlt": 0.0}, [1.1, 1.1, 1.1, 3.3], ("dlt",)),
        ({"eps": 0.9, "q": 0.9, "gamma": 0.9}, [1.1, 1.1, 1.1, 3.3], ("delta",)),
        ([0.9, 0.9, 0.9], [1.1, 1.1, 1.1, 3.3], ("4",)),
    ],
)
def test_bounds_validation(lower, upper, words) -> None:
    with pytest.raises(sb.SocboundsError) as err:
        sb.Bounds(lower, upper)
    assert isinstance(err.value, sb.ParameterError)
    message = _one_line(err)
    for word in words:
        assert word in message, message
    assert "np.float64" not in message, message


# -- interval(): paper and hull forms -----------------------------------------------


def test_interval_symmetric_box_paper_equals_hull() -> None:
    rng = np.random.default_rng(1)
    sens = rng.normal(size=(4, 50, 7))
    nominal = rng.normal(size=(50, 7))
    box = sb.Bounds([0.8, 0.9, 0.95, 0.5], [1.2, 1.1, 1.05, 1.5])
    p = interval(nominal, sens, NOMINAL, box, "paper")
    h = interval(nominal, sens, NOMINAL, box, "hull")
    np.testing.assert_allclose(p[0], h[0], rtol=0, atol=1e-14)
    np.testing.assert_allclose(p[1], h[1], rtol=0, atol=1e-14)


def test_interval_asymmetric_delta_negative_sensitivity() -> None:
    """delta in [0, 3.3], dX/ddelta < 0: the paper's form misses part of eq. 53's range."""
    box = sb.Bounds.paper()
    sens = np.array([[0.02, -0.01], [-0.03, 0.01], [0.05, 0.2], [-1.0, 0.4]])  # (4, 2)
    nominal = np.array([0.5, 0.4])
    expansions = np.array(
        [nominal + ((vertex - NOMINAL)[:, None] * sens).sum(0) for vertex in box.vertices()]
    )
    h_lo, h_hi = interval(nominal, sens, NOMINAL, box, "hull")
    p_lo, p_hi = interval(nominal, sens, NOMINAL, box, "paper")
    # hull = exact range of the linearisation over the box (attained at vertices)
    np.testing.assert_allclose(h_lo, expansions.min(0), rtol=0, atol=1e-15)
    np.testing.assert_allclose(h_hi, expansions.max(0), rtol=0, atol=1e-15)
    # column 0 (negative delta sensitivity): the paper's lower bound is too high
    assert p_lo[0] > expansions[:, 0].min() + 1.0  # misses 2.3 - 1 = 1.3 of the range
    assert p_lo[0] == pytest.approx(0.5 - 0.002 - 0.003 - 0.005 - 1.0)
    assert p_hi[0] == pytest.approx(0.5 + 0.002 + 0.003 + 0.005 + 2.3)
    # column 1 (positive delta sensitivity): both forms agree
    assert p_lo[1] == pytest.approx(h_lo[1], abs=1e-15)
    assert p_hi[1] == pytest.approx(h_hi[1], abs=1e-15)


def test_interval_rejects_unknown_mode() -> None:
    with pytest.raises(sb.ParameterError, match="mode"):
        interval(np.zeros(3), np.zeros((4, 3)), NOMINAL, sb.Bounds.paper(), "box")


# -- bounds of a real estimate ------------------------------------------------------


@pytest.mark.parametrize("mode", ["paper", "hull"])
def test_estimate_lies_inside_its_bounds(estimates: dict[str, sb.Estimate], mode: str) -> None:
    est = estimates[mode]
    tiny = 1e-12
    for name in ("soc", "cell_soc", "voltage", "x_surf"):
        value = getattr(est, name)
        lo, hi = getattr(est, name + "_lower"), getattr(est, name + "_upper")
        assert np.all(np.isfinite(value) & np.isfinite(lo) & np.isfinite(hi)), name
        assert np.all(lo <= value + tiny), name
        assert np.all(value <= hi + tiny), name
    assert np.all(est.soc_upper - est.soc_lower > 0)


def test_paper_and_hull_agree_for_positive_delta_sensitivity(
    estimates: dict[str, sb.Estimate],
) -> None:
    """With the paper box, only delta is asymmetric; its SOC sensitivity is >= 0 here."""
    paper, hull = estimates["paper"], estimates["hull"]
    assert paper.sensitivity["delta"].min() >= 0
    for name in ("soc_lower", "soc_upper"):
        np.testing.assert_allclose(getattr(paper, name), getattr(hull, name), rtol=0, atol=1e-12)
    assert paper.mode == "paper" and hull.mode == "hull"


@pytest.fixture(scope="module")
def asymmetric(cell: sb.CellParameters, measurement: sb.Measurement) -> dict[str, sb.Estimate]:
    """q in [0.9, 1.5]: dSOC/dq < 0 on discharge, so the paper form misses part."""
    box = sb.Bounds([0.9, 0.9, 0.9, 0.0], [1.1, 1.5, 1.1, 3.3])
    return {mode: sb.estimate(cell, measurement, bounds=box, mode=mode)
            for mode in ("paper", "hull")}


def _vertex_socs(est: sb.Estimate) -> np.ndarray:
    """First-order SOC expansion (eq. 53) at each box vertex, clipped like the output."""
    sens = np.stack([est.sensitivity[name] for name in THETA_NAMES])
    return np.array([
        np.clip(est.soc + ((vertex - NOMINAL)[:, None] * sens).sum(0), 0.0, 1.0)
        for vertex in est.bounds.vertices()
    ])


def test_hull_contains_expansion_at_every_vertex_paper_misses(
    asymmetric: dict[str, sb.Estimate],
) -> None:
    hull, paper = asymmetric["hull"], asymmetric["paper"]
    vertex = _vertex_socs(hull)
    assert np.all(hull.soc_lower <= vertex.min(0) + 1e-12)
    assert np.all(vertex.max(0) <= hull.soc_upper + 1e-12)
    # the paper form lets the expansion out of its interval where dSOC/dq < 0
    below = paper.soc_lower > vertex.min(0) + 1e-9
    negative = hull.sensitivity["q"] < 0
    print(f"paper form misses the expansion range at {below.mean():.1%} of samples")
    assert below.any()
    assert np.all(negative[below])
    # and the hull is never narrower than the paper form
    assert np.all(hull.soc_lower <= paper.soc_lower + 1e-12)


def test_bounds_contain_off_nominal_runs_at_vertices_of_affine_parameters(
    cell: sb.CellParameters, measurement: sb.Measurement, estimates: dict[str, sb.Estimate],
) -> None:
    """For (q, gamma, delta) eq. 53 is exact: the hull interval contains the true runs."""
    hull = estimates["hull"]
    box = hull.bounds
    for q, gamma, delta in itertools.product(*zip(box.lower[1:], box.upper[1:], strict=True)):
        run = sb.estimate(cell, measurement, theta={"q": q, "gamma": gamma, "delta": delta})
        assert np.all(hull.soc_lower <= run.soc + 1e-10)
        assert np.all(run.soc <= hull.soc_upper + 1e-10)


# -- ranking (eq. 57) ---------------------------------------------------------------


def test_ranking_matches_hand_trapezoid(estimates: dict[str, sb.Estimate]) -> None:
    est = estimates["paper"]
    t = est.time
    span = t[-1] - t[0]
    hand = {}
    for name in THETA_NAMES:
        s = np.abs(est.sensitivity[name])
        hand[name] = float(np.sum(0.5 * (s[1:] + s[:-1]) * np.diff(t)) / span)
    ranking = est.ranking()
    print("S_rank (dSOC/dtheta):", ranking.to_dict())
    assert set(ranking.index) == set(THETA_NAMES)
    for name in THETA_NAMES:
        assert ranking[name] == pytest.approx(hand[name], rel=1e-12)
    assert list(ranking.index) == sorted(hand, key=hand.get, reverse=True)
    assert ranking.index[0] == "gamma"
    assert np.all(np.diff(ranking.to_numpy()) <= 0)


def test_ranking_non_uniform_time() -> None:
    t = np.array([0.0, 1.0, 3.0, 7.0])
    s = {"a": np.array([1.0, -1.0, 2.0, 0.0]), "b": np.array([0.5, 0.5, 0.5, 0.5])}
    ranks = sensitivity_ranking(t, s)
    assert ranks["a"] == pytest.approx((1.0 + 3.0 + 4.0) / 7.0)
    assert ranks["b"] == pytest.approx(0.5)
    assert list(ranks.index) == ["a", "b"]


@pytest.mark.parametrize("mode", ["paper", "hull"])
def test_integrated_interval_is_the_integral_of_the_pointwise_bounds(mode):
    from socbounds.estimation.bounds import integrated_interval, interval

    rng = np.random.default_rng(7)
    chat = rng.normal(size=(50, 12))
    sens = rng.normal(size=(4, 50, 12))
    w = rng.uniform(0, 1, 12)
    theta0 = np.array([1.0, 1.05, 0.95, 1.0])
    box = sb.Bounds([0.8, 0.9, 0.9, 0.0], [1.2, 1.1, 1.3, 3.3])
    lo, hi = interval(chat, sens, theta0, box, mode)
    ilo, ihi = integrated_interval(chat @ w, sens, w, theta0, box, mode)
    np.testing.assert_allclose(ilo, lo @ w, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ihi, hi @ w, rtol=1e-12, atol=1e-12)
