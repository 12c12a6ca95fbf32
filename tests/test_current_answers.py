"""The voltage must answer the current: a dead current channel, a current 1000x too
small (by its swings at rest, or by the resistance its steps show), and a sign checked
beyond a long rest in chunked mode."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import socbounds as sb
from socbounds.drivecycles.catalogue import drive_cycle
from socbounds.estimation.chunked import run_chunked
from socbounds.signals.plausibility import (
    MIN_TURNS,
    RESISTANCE_FACTOR,
    check_against_cell,
    step_resistance,
    unanswered_swings,
)
from socbounds.studies.shared_data import find_shared_data

CELL = sb.CellParameters.perez2015()


def _record(profile: sb.Profile, noise: float = 2e-3) -> sb.Measurement:
    run = sb.simulate(CELL, profile, 0.8, stop_at_cutoff=True)
    return run.measure(noise_std=noise, seed=3)


PROFILES = {
    "US06": lambda: drive_cycle("US06", repeats=2, capacity_Ah=CELL.Q_nom, net_fraction=0.5),
    "pulse": lambda: sb.Profile.pulse(duration=5400.0),
}


@pytest.mark.parametrize("name", sorted(PROFILES))
@pytest.mark.parametrize("noise", [1e-3, 1e-2])
@pytest.mark.parametrize("scale", [0.0, 1e-3])
def test_a_voltage_that_swings_while_the_current_rests_is_refused(name, noise, scale) -> None:
    """Dead (0x) or 1000x too small (A under [mA]): the voltage still shows the drive
    cycle; the record is refused with the fix. The clean record passes."""
    meas = _record(PROFILES[name](), noise)
    check_against_cell(meas.time, meas.current, meas.voltage, CELL, "clean")
    assert unanswered_swings(meas.time, meas.current, meas.voltage, CELL) == 0
    with pytest.raises(sb.InputError, match=r"current channel dead.*1000x too small") as info:
        check_against_cell(meas.time, scale * meas.current, meas.voltage, CELL, "bad")
    assert "\n" not in str(info.value)


def test_rests_faults_and_coarse_logs_are_not_swings() -> None:
    """A rest relaxes one way; drop-outs, spikes and a stuck-then-released sensor at rest
    are the estimator's faults; a gap's change is not at rest; none counts as a swing."""
    t = np.arange(20000.0)
    v = 3.40 + 0.08 * (1 - np.exp(-t / 3000.0))
    v = v + np.random.default_rng(1).normal(0, 2e-3, t.size)
    i = np.zeros(t.size)
    assert unanswered_swings(t, i, v, CELL) == 0
    bad = v.copy()
    for k in range(500, 20000, 900):  # one-sample spikes, 60 s drop-outs to 0 V, 9 V
        bad[k] += 0.2
        bad[k + 300:k + 360] = 0.0
        bad[k + 600:k + 605] = 9.0
    assert unanswered_swings(t, i, bad, CELL) < MIN_TURNS
    # a record with gaps: the voltage after each gap is elsewhere (the current moved then)
    gaps = np.cumsum(np.where(np.arange(t.size) % 200 == 0, 2500.0, 1.0))
    stepped = v + 0.05 * ((np.arange(t.size) // 200) % 2)
    assert unanswered_swings(gaps, i, stepped, CELL) == 0
    # without the gaps the same voltage is a swing every 200 samples: refused
    assert unanswered_swings(t, i, stepped, CELL) >= MIN_TURNS


def _steady(c_rate: float, rest: float = 300.0, duration: float = 3000.0) -> sb.Profile:
    """A steady discharge between two rests."""
    t = np.arange(0.0, duration + 2 * rest)
    current = np.where((t >= rest) & (t < rest + duration), c_rate * CELL.Q_nom, 0.0)
    return sb.Profile(t, current, name=f"{c_rate:g}C")


@pytest.mark.parametrize(("c_rate", "soc0", "noise", "every", "lag"), [
    (0.5, 0.8, 2e-3, 1, 0), (1.0, 0.9, 1e-3, 10, 0), (0.5, 0.9, 0.0, 1, 0),
    (0.2, 0.7, 2e-3, 60, 0), (0.5, 0.8, 2e-3, 1, 1),
])
def test_a_current_1000x_too_small_without_swings_is_refused(c_rate, soc0, noise, every,
                                                              lag, tmp_path) -> None:
    """A steady discharge between rests on the flat open-circuit voltage, amperes under
    ``[mA]``: no swing at rest and no rest change the cell cannot explain; it was
    estimated 0.2-0.45 of cell SOC off without a word. Its steps show a resistance
    1000x the cell's; read in the right unit it passes (by 1-2x). ``lag``: the voltage
    read a sample late (its answers a sample after the steps)."""
    run = sb.simulate(CELL, _steady(c_rate), soc0)
    meas = run.measure(noise_std=noise, seed=4)
    k = slice(None, None, every)
    t, i, v = meas.time[k], meas.current[k], meas.voltage[k]
    v = np.r_[v[:lag], v[:v.size - lag]]
    check_against_cell(t, i, v, CELL, "clean")
    shown = step_resistance(i, v)
    assert shown is not None and 0.9 < shown[0] / CELL.instantaneous_resistance() < 2.0
    path = tmp_path / "amperes.csv"
    pd.DataFrame({"Time [s]": t, "Current [mA]": i, "Voltage [V]": v}).to_csv(path, index=False)
    with pytest.raises(sb.InputError, match=r"resistance .*1000x too small.*--current-unit A"):
        sb.Measurement.from_file(path, cell=CELL)
    assert sb.Measurement.from_file(path, cell=CELL, units={"current": "A"}).current.max() == \
        pytest.approx(c_rate * CELL.Q_nom)


def test_a_resistance_short_of_a_unit_slip_names_another_cell_first() -> None:
    """Tens to hundreds of times the cell's resistance is a smaller or colder cell than
    the one given more likely than a unit (an independent review: a 0.1 Ah cell at -10 C
    against the default cell, 107-148x); about 1000x, the unit."""
    meas = sb.simulate(CELL, _steady(0.5), 0.8).measure(noise_std=1e-3, seed=4)
    with pytest.raises(sb.InputError, match=r"x the cell's .*: is the record another cell's "
                                            r"\(--cell.*\? or is the current 1000x"):
        check_against_cell(meas.time, meas.current / 150.0, meas.voltage, CELL, "small")
    with pytest.raises(sb.InputError, match=r": is the current 1000x too small"):
        check_against_cell(meas.time, meas.current / 1000.0, meas.voltage, CELL, "mA")


def test_noise_and_quantised_steps_show_no_resistance() -> None:
    """A rest whose current sensor flickers by a bit now and then beside a quantised,
    relaxing voltage, and a noisy voltage beside a noisy rest current: their 'steps'
    are not answered, so they show no resistance (they would be thousands of times the
    cell's)."""
    rng = np.random.default_rng(5)
    t = np.arange(20000.0)
    relaxing = 3.30 + 0.03 * (1 - np.exp(-t / 4000.0))
    flicker = np.where(rng.random(t.size) < 0.002, 1e-4, 0.0)
    assert step_resistance(flicker, np.round(relaxing, 3)) is None
    noisy = relaxing + rng.normal(0, 2e-3, t.size)
    assert step_resistance(rng.normal(0, 1e-4, t.size), noisy) is None
    check_against_cell(t, flicker, np.round(relaxing, 3), CELL, "flicker")
    check_against_cell(t, rng.normal(0, 1e-4, t.size), noisy, CELL, "noisy rest")


def test_a_measured_cell_passes_and_its_dead_current_does_not() -> None:
    shared = find_shared_data()
    folder = None if shared is None else shared / "panasonic-18650pf" / "25degC"
    if folder is None or not (folder / "US06.mat").is_file():
        pytest.skip("the Panasonic 18650PF data (../shared/data/panasonic-18650pf/25degC) "
                    "are not here")
    cell = CELL.replace(Q_nom=2.9, V_min=2.5, V_max=4.2)
    for name in ("US06", "HWFTa", "HPPC_5pulse"):
        meas = sb.Measurement.from_file(folder / f"{name}.mat", sign="charge")
        assert unanswered_swings(meas.time, meas.current, meas.voltage, cell) == 0, name
    meas = sb.Measurement.from_file(folder / "US06.mat", sign="charge")
    with pytest.raises(sb.InputError, match="current channel dead"):
        check_against_cell(meas.time, 0 * meas.current, meas.voltage, cell, "US06")
    # its steps show its resistance against the paper's cell's, 10x at most (measured:
    # coarse logs, the C/20 and 1C discharges' few steps carry minutes of polarisation)
    for path in sorted(folder.glob("*.mat")):
        meas = sb.Measurement.from_file(path, sign="charge")
        shown = step_resistance(meas.current, meas.voltage)
        assert shown is None or shown[0] < 0.2 * RESISTANCE_FACTOR * \
            cell.instantaneous_resistance(), (path.name, shown)


def test_chunks_check_the_sign_after_a_long_rest(tmp_path, monkeypatch) -> None:
    """The first rows are a rest (they cannot tell the sign); the inverted drive cycle
    after them is refused at the chunk that tells, naming its rows and the fix."""
    from socbounds.signals import chunks

    monkeypatch.setattr(chunks, "CHECK_ROWS", 400)
    meas = _record(sb.Profile.pulse(duration=3000.0))
    rest = 600
    time = np.r_[np.arange(rest, dtype=float), rest + meas.time]
    current = np.r_[np.zeros(rest), meas.current]
    voltage = np.r_[np.full(rest, meas.voltage[0]), meas.voltage]
    frame = pd.DataFrame({"Time [s]": time, "Current [A]": current, "Voltage [V]": voltage})
    ok, flipped = tmp_path / "ok.csv", tmp_path / "flipped.csv"
    frame.to_csv(ok, index=False)
    frame.assign(**{"Current [A]": -current}).to_csv(flipped, index=False)
    options = {"mode": "paper"}
    run_chunked(CELL, ok, tmp_path / "ok_out.csv", tmp_path / "ok.ckpt", chunk=500,
                options=options)
    with pytest.raises(sb.InputError, match=r"samples 500 to 999.*--sign charge"):
        run_chunked(CELL, flipped, tmp_path / "out.csv", tmp_path / "f.ckpt", chunk=500,
                    options=options)
    # and a dead current channel after the first rows likewise
    frame.assign(**{"Current [A]": np.where(time > 900, 0.0, current)}).to_csv(
        tmp_path / "dead.csv", index=False)
    with pytest.raises(sb.InputError, match="current channel dead"):
        run_chunked(CELL, tmp_path / "dead.csv", tmp_path / "d.csv", tmp_path / "d.ckpt",
                    chunk=500, options=options)


def test_a_resumed_chunked_run_keeps_the_checks_state(tmp_path, monkeypatch) -> None:
    """The turns counted before a kill count after it: re-running a refused (or killed)
    run does not let a dead current channel through."""
    from socbounds.signals import chunks

    monkeypatch.setattr(chunks, "CHECK_ROWS", 400)
    meas = _record(sb.Profile.pulse(duration=4000.0))
    current = np.where(meas.time > 300, 0.0, meas.current)  # dead after 5 minutes
    path = tmp_path / "dead.csv"
    pd.DataFrame({"Time [s]": meas.time, "Current [A]": current,
                  "Voltage [V]": meas.voltage}).to_csv(path, index=False)
    out, ckpt = tmp_path / "o.csv", tmp_path / "o.ckpt"

    class Killed(Exception):
        pass

    def kill(rows: int) -> None:
        if rows >= 1000:
            raise Killed

    with pytest.raises(Killed):
        run_chunked(CELL, path, out, ckpt, chunk=500, options={"mode": "paper"},
                    after_chunk=kill)
    import json

    assert 0 < json.loads(ckpt.read_text())["checks"]["turns"] < MIN_TURNS
    for _ in range(2):  # resumed, and once more: refused both times
        with pytest.raises(sb.InputError, match="current channel dead"):
            run_chunked(CELL, path, out, ckpt, chunk=500, options={"mode": "paper"})
