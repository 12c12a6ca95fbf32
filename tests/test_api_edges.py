"""Misuses of the Python API a held-out review found: each a one-line SocboundsError
raised before any work, never a traceback, a NaN or a silently wrong start."""

from __future__ import annotations

import json
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

import socbounds as sb

CELL = sb.CellParameters.perez2015()
PULSE = sb.Profile.pulse(duration=120.0)
D_N = "Negative particle diffusivity [m2.s-1]"


def _meas() -> sb.Measurement:
    return sb.simulate(CELL, PULSE, soc0=0.6).measure(noise_std=2e-3, seed=0)


MISUSES: dict[str, tuple[Callable[[], object], str]] = {
    # numbers: a string, a boolean, a complex or an overflowing one is none
    "bounds as text": (lambda: sb.Bounds(["0.9", "0.9", "0.9", "0"], [1.1, 1.1, 1.1, 3.3]),
                       "lower bound of eps must be a number, got '0.9'"),
    # NumPy's text scalars (an element of a string array) are text too, shown plainly
    "soc0 a numpy string": (lambda: sb.estimate(CELL, _meas(), soc0=np.array(["0.3"])[0]),
                            "must be a number, got '0.3'$"),
    "lam numpy bytes": (lambda: sb.estimate(CELL, _meas(), lam=np.bytes_(b"-5")),
                        "lam must be a number, got b'-5'$"),
    "update dt a numpy string": (lambda: sb.IntervalObserver(CELL).update(2.3, 3.2,
                                                                          dt=np.str_("1")),
                                 "dt must be a number of seconds, got '1'$"),
    "max_interval under a gap": (lambda: sb.Screening(max_interval=0.5),
                                 r"max_interval \(0.5 s\) must be above min_gap"),
    "bounds as booleans": (lambda: sb.Bounds([True] * 3 + [False], [1.1] * 3 + [3.3]),
                           "must be a number, got True"),
    "bounds complex": (lambda: sb.Bounds([0.9j] * 3 + [0], [1.1] * 3 + [3.3]),
                       "must be a number, got 0.9j"),
    "bounds overflowing": (lambda: sb.Bounds([10**400] * 4, [10**401] * 4),
                           "must be a finite number, got an integer of about 401 digits"),
    "theta overflowing": (lambda: sb.IntervalObserver(CELL, theta={"eps": 10**400}),
                          r"theta\['eps'\] must be a finite number"),
    "cell value overflowing": (lambda: CELL.replace(D_n=10**400), "D_n .* finite number"),
    "cell value as text": (lambda: sb.CellParameters.from_dict({**CELL.to_dict(), D_N: "3e-14"}),
                           "diffusivity .* must be a finite number, got '3e-14'"),
    "cell value as a boolean": (lambda: sb.CellParameters.from_dict({**CELL.to_dict(), D_N: True}),
                                "must be a finite number, got True"),
    "cell value None": (lambda: sb.CellParameters.from_dict({**CELL.to_dict(), D_N: None}),
                        "must be a finite number, got None"),
    "cell values a list": (lambda: sb.CellParameters.from_dict([1, 2]),  # type: ignore[arg-type]
                           "must be a mapping"),
    "cell value twice": (lambda: sb.CellParameters.from_dict(CELL.to_dict(), D_n=1e-14),
                         "given both in the values and as keywords: D_n"),
    "cell set None": (lambda: sb.CellParameters.from_name(None),  # type: ignore[arg-type]
                      "unknown parameter set None"),
    "cell name a number": (lambda: CELL.replace(name=5), "name must be text, got 5"),
    # cells no solver can hold: a diffusion time of 1e-13 s, an activation energy of 1e7
    "diffusivity in the wrong unit": (lambda: CELL.replace(D_n=100.0),
                                      r"diffusion time R\^2/D = 1.29e-13 s"),
    "radius underflowing": (lambda: CELL.replace(R_n=1e-300), "diffusion time"),
    "activation energy absurd": (lambda: CELL.replace(E_D_n=1e7), r"must lie in \[0, 1e\+06\]"),
    "arrhenius overflowing": (lambda: CELL.replace(E_R_f=9e5).at_temperature(173.15),
                              "changes a rate by e\\^"),
    "temperature in degC below 0": (lambda: CELL.at_temperature(-20),
                                    "-20 degC is 253.15 K"),
    # simulate
    "simulate no profile": (lambda: sb.simulate(CELL, None), "profile must be a Profile"),
    "simulate no cell": (lambda: sb.simulate(None, PULSE), "cell must be CellParameters"),
    "simulate huge grid": (lambda: sb.simulate(CELL, PULSE, n_radial=10**6),
                           "n_radial must be an integer from 4 to 500"),
    "simulate soc0 boolean": (lambda: sb.simulate(CELL, PULSE, soc0=True),
                              "soc0 must be a number, got True"),
    "seed negative": (lambda: sb.simulate(CELL, PULSE, soc0=0.6).measure(seed=-1),
                      "seed must be a whole number >= 0, got -1"),
    "seed fractional": (lambda: sb.simulate(CELL, PULSE, soc0=0.6).measure(seed=1.5),
                        "seed must be a whole number"),
    # profiles that no memory holds, or arguments that are not numbers
    "profile current as text": (lambda: sb.Profile.constant("2.3", 10),
                                "current .A. must be a number"),
    "profile endless": (lambda: sb.Profile.constant(2.3, float("inf")), "duration .s. must be"),
    "profile too fine": (lambda: sb.Profile.constant(2.3, 10, dt=1e-300), "samples, more than"),
    "profile current a boolean": (lambda: sb.Profile.constant(True, 10), "got True"),
    "pulse capacity as text": (lambda: sb.Profile.pulse(capacity="2.3"),
                               "capacity .Ah. must be a number"),
    "rest too long": (lambda: PULSE.append_rest(1e15), "samples, more than"),
    "repeats too many": (lambda: PULSE.repeat(10**9), "1000000000 repeats .* samples"),
    # fleets
    "fleet voltage as text": (lambda: sb.FleetMeasurement.from_arrays(
        np.arange(5.0), np.ones((2, 5)), [["3.3"] * 5] * 2), "voltage must be numbers, got text"),
    "fleet current complex": (lambda: sb.FleetMeasurement.from_arrays(
        np.arange(5.0), np.ones((2, 5)) + 1j, np.full((2, 5), 3.3)), "complex numbers"),
    "fleet of nothing": (lambda: sb.FleetMeasurement(None),  # type: ignore[arg-type]
                         "a fleet is a sequence of Measurements"),
    "fleet soc0 overflowing": (lambda: sb.estimate(CELL, sb.FleetMeasurement.from_arrays(
        np.arange(5.0), np.zeros((2, 5)), np.full((2, 5), 3.3)), soc0=[0.3, 10**400]),
        "soc0 of cell 'cell-1' must be a finite number"),
    "fleet soc0 misspelt cell": (lambda: sb.estimate(CELL, sb.FleetMeasurement.from_arrays(
        np.arange(5.0), np.zeros((2, 5)), np.full((2, 5), 3.3)),
        soc0={"cell-0": 0.3, "cell-1": 0.4, "cel-1": 0.5}), r"not in the fleet: \['cel-1'\]"),
    # counted SOC
    "counted from no capacity": (lambda: sb.Measurement([0, 1], [1, 1], [3.3, 3.3]).counted_soc(
        0.5, 0), "a capacity > 0 Ah"),
    "counted from 200 %": (lambda: sb.Measurement([0, 1], [1, 1], [3.3, 3.3]).counted_soc(
        2.0, 2.3), "start_soc in .0, 1."),
    "update NaN in a fleet": (lambda: sb.IntervalObserver(CELL).update(
        np.r_[np.full(50, 2.3), np.nan, np.full(49, 2.3)], np.full(100, 3.25), 1.0),
        "got nan and 3.25 at cell 50"),
    "sample beyond the record": (lambda: sb.estimate(CELL, _meas()).sample(10**9),
                                 "sample must be a whole number from -121 to 120"),
    "sample as text": (lambda: sb.estimate(CELL, _meas()).sample("1"),  # type: ignore[arg-type]
                       "sample must be a whole number"),
    # fit_cell's options, before any fitting
    "fit template a name": (lambda: sb.fit_cell(_meas(), _meas(), template="Perez2015"),
                            "template must be a CellParameters or None, got str"),
    "fit no budget": (lambda: sb.fit_cell(_meas(), _meas(), max_evaluations=0),
                      "max_evaluations must be a whole number >= 1, got 0"),
    "fit start a float32 beyond 1": (lambda: sb.fit_cell(_meas(), _meas(),
                                                         pulses_start_soc=np.float32(1.5)),
                                     r"in \(0, 1\], got 1.5"),
    "fit sensor text": (lambda: sb.fit_cell(_meas(), _meas(), sensor="x"),
                        "sensor must be a SensorAccuracy"),
    # screening and uncertainty fields; the box theta must lie in
    "screening fraction": (lambda: sb.Screening(gap_ratio=Fraction(1, 2)),
                           "gap_ratio must be > 1, got 0.5"),
    "screening probability above 1": (lambda: sb.Screening(stuck_improbable=2),
                                      "stuck_improbable is a probability"),
    "certified bank absurd": (lambda: sb.UncertaintyModel(eps_levels=10**6),
                              "eps_levels must be an integer from 3 to 101"),
    "theta outside the certified box": (lambda: sb.IntervalObserver(
        CELL, mode="certified", theta={"q": 1.05}, uncertainty=sb.UncertaintyModel(
            bounds=sb.Bounds([0.99, 0.99, 0.99, 0.0], [1.01, 1.01, 1.01, 3.3]))),
        r"theta\['q'\] = 1.05 is outside the bounds \[0.99, 1.01\]"),
    # theta not given: its nominal 1 outside the bounds was taken, and the hull estimate
    # then lay outside its own interval (an independent review)
    "observer saved to no path": (lambda: sb.IntervalObserver(CELL).save(None),  # type: ignore[arg-type]
                                  "a checkpoint's path must be a file name, got None"),
    "nominal theta outside the bounds": (lambda: sb.estimate(
        CELL, _meas(), mode="hull", bounds=sb.Bounds([0.9, 0.9, 0.9, 0.5], [1.1, 1.1, 1.1, 0.8])),
        r"theta\['delta'\] = 1 is outside the bounds \[0.5, 0.8\] \(the nominal value"),
    "nominal theta outside the streaming bounds": (lambda: sb.IntervalObserver(
        CELL, bounds=sb.Bounds([1.1, 0.9, 0.9, 0.0], [1.2, 1.1, 1.1, 3.3])),
        r"theta\['eps'\] = 1 is outside the bounds \[1.1, 1.2\]"),
}


@pytest.mark.parametrize("name", sorted(MISUSES))
def test_a_misuse_is_a_one_line_error(name: str) -> None:
    call, match = MISUSES[name]
    with pytest.raises(sb.SocboundsError, match=match) as info:
        call()
    assert "\n" not in str(info.value) and "np.float" not in str(info.value)


def test_theta_inside_a_wider_certified_box_is_taken() -> None:
    """The box the run certifies over is the uncertainty model's, not the paper's."""
    wide = sb.UncertaintyModel(bounds=sb.Bounds([0.5, 0.5, 0.5, 0.0], [1.5, 1.5, 1.5, 3.3]))
    est = sb.estimate(CELL, _meas(), mode="certified", uncertainty=wide, theta={"q": 1.3})
    assert np.isfinite(est.soc).all()


def test_numbers_of_other_kinds_are_stored_as_floats(tmp_path: Path) -> None:
    """A Fraction or a NumPy scalar in the settings: a float in the state (JSON-ready)."""
    assert type(CELL.replace(D_n=Fraction(CELL.D_n)).D_n) is float
    screening = sb.Screening(max_c_rate=np.float32(5), reanchor=np.True_,
                             gap_ratio=Fraction(20))
    obs = sb.IntervalObserver(CELL, screening=screening, theta={"eps": Fraction(1)})
    obs.update(0.0, 3.3)
    json.dumps(obs.state_dict())
    obs.save(tmp_path / "state.json")
    certified = sb.IntervalObserver(CELL, mode="certified", noise_std=np.float32(0.002))
    certified.update(0.0, 3.3)
    json.dumps(certified.state_dict())
    est = sb.estimate(CELL, _meas(), mode="certified", noise_std=Fraction(1, 500))
    assert np.isfinite(est.soc).all()


def test_a_value_just_outside_its_bounds_is_shown_to_the_digits_that_say_so() -> None:
    """A float32 0.9 is 0.8999999761581421: "0.9 is outside the bounds [0.9, 1.1]" said
    it to the digits that hid why."""
    with pytest.raises(sb.ParameterError, match=r"= 0\.8999999761581421 is outside the bounds "
                                                r"\[0\.9, 1\.1\]"):
        sb.estimate(CELL, _meas(), theta={"q": np.float32(0.9)})
    with pytest.raises(sb.ParameterError, match=r"= 1\.3 is outside the bounds"):
        sb.estimate(CELL, _meas(), theta={"q": 1.3})


def test_a_dataset_written_again_replaces_its_cells_and_spares_any_other(tmp_path: Path
                                                                        ) -> None:
    """A held-out review: a second fleet-demo of fewer cells left the first's behind, and
    ``fleet`` estimated them too. An earlier socbounds dataset's cells are replaced; cell
    folders of any other origin are refused, never removed."""
    from socbounds.studies.fleet import (
        find_partitions,
        read_results,
        run_fleet,
        write_demo_fleet,
    )

    fleet, out = tmp_path / "fleet", tmp_path / "out"
    write_demo_fleet(fleet, 2, duration=60.0)
    run_fleet(fleet, out, CELL, workers=0, progress=False)
    write_demo_fleet(fleet, 1, duration=60.0)
    assert [p.cell_id for p in find_partitions(fleet)] == ["cell-00000"]
    run_fleet(fleet, out, CELL, workers=0, progress=False)
    assert set(read_results(out)["cell_id"]) == {"cell-00000"}
    write_demo_fleet(tmp_path / "other", 1, duration=60.0)
    with pytest.raises(sb.ParameterError, match="not an earlier socbounds results dataset"):
        run_fleet(fleet, tmp_path / "other", CELL, workers=0, progress=False)  # a demo
    other = tmp_path / "theirs"
    (other / "cell_id=a").mkdir(parents=True)
    (other / "cell_id=a" / "data.parquet").write_bytes(b"x")
    with pytest.raises(sb.ParameterError, match="not an earlier socbounds telemetry"):
        write_demo_fleet(other, 1, duration=60.0)
    assert (other / "cell_id=a" / "data.parquet").exists()


def test_an_unknown_pybamm_set_is_named_with_its_likely_one() -> None:
    """PyBaMM's message lists its sets over many lines; its first line was cut to "must
    be one of:"."""
    pytest.importorskip("pybamm")
    with pytest.raises(sb.ParameterError, match=r"no parameter set 'chen2020': did you mean "
                                                r"'Chen2020'"):
        sb.CellParameters.from_pybamm("chen2020")
    with pytest.raises(sb.ParameterError, match=r"'Nope2099': the sets are .*Chen2020"):
        sb.CellParameters.from_pybamm("Nope2099")
