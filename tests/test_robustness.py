"""Bad or awkward input: clear errors, bounded resources, no tracebacks."""

from __future__ import annotations

import numpy as np
import pytest

import socbounds as sb
from socbounds import lti
from socbounds.studies.validation import run_validation

CELL = sb.CellParameters.perez2015()


def test_a_single_sample_gives_the_initial_estimate() -> None:
    one = sb.Measurement([0.0], [1.0], [3.3])
    for mode in ("paper", "hull", "certified"):
        est = sb.estimate(CELL, one, soc0=0.3, mode=mode)
        assert len(est) == 1 and est.soc_lower[0] <= est.soc[0] <= est.soc_upper[0]


def test_jittered_timestamps_keep_the_caches_bounded() -> None:
    rng = np.random.default_rng(0)
    time = np.cumsum(np.r_[0.0, 1.0 + rng.uniform(-0.01, 0.01, 1500)])
    profile = sb.Profile(time, np.where(np.mod(time, 180.0) < 60.0, 2.3, -0.5))
    meas = sb.simulate(CELL, profile, 0.6).measure()
    unique, _ = lti.interval_keys(np.diff(time))
    assert unique.size <= lti.MAX_DISTINCT
    est = sb.estimate(CELL, meas, soc0=0.3)
    system = sb.ObserverModel(CELL).sensitivity_system(np.ones(4))
    assert len(system.pair._cache) <= system.pair._cache.maxsize
    # the coarsened intervals change nothing that matters: compare with exact steps
    exact = sb.estimate(CELL, sb.Measurement(meas.time[:120], meas.current[:120],
                                             meas.voltage[:120]), soc0=0.3)
    np.testing.assert_allclose(est.soc[:120], exact.soc, atol=1e-5)


def test_bounded_cache_forgets_the_oldest() -> None:
    cache = lti.BoundedCache(2)
    cache[1], cache[2] = "a", "b"
    cache.get(1)
    cache[3] = "c"
    assert list(cache) == [1, 3]


@pytest.mark.parametrize("call", [
    lambda: sb.Measurement(["a"], [1.0], [3.3]),
    lambda: sb.Profile([0.0, "x"], [0.0, 1.0]),
    lambda: sb.Profile.pulse(dt=0.0),
    lambda: sb.IntervalObserver(CELL).update("abc", 3.3, 1.0),
    lambda: sb.IntervalObserver(CELL).update(1.0, 3.3, dt="one"),
    lambda: sb.estimate(CELL, sb.Measurement([0.0, 1.0], [1.0, 1.0], [3.3, 3.3]),
                        mode="certified", noise_std="a"),
    lambda: run_validation(hull_samples=0),
])
def test_bad_values_are_socbounds_errors(call) -> None:
    with pytest.raises(sb.SocboundsError):
        call()


def test_cli_rejects_negative_noise(tmp_path) -> None:
    from typer.testing import CliRunner

    from socbounds.cli import app

    result = CliRunner().invoke(app, ["simulate", "--noise", "-1", "--out",
                                      str(tmp_path / "x.csv")])
    assert isinstance(result.exception, sb.SocboundsError)
    assert "--noise" in str(result.exception)
