"""A time axis too short for the charge moved (minutes or hours read as seconds): two
rests whose voltages differ by more than the counted charge can explain are refused,
naming the fix; true records, and rests with a gap between them, are not."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import socbounds as sb
from socbounds.signals.plausibility import RELAX_MARGIN, unexplained_rest_change

PEREZ = sb.CellParameters.perez2015()


def _hppc_like(cell: sb.CellParameters, soc: float) -> sb.Measurement:
    """Six hours: every 1000 s a 6-minute 1C discharge and a 10 s 3C pulse, rests between."""
    t = np.arange(0.0, 6000.0)
    current = np.zeros_like(t)
    for start in range(0, 6000, 1000):
        current[(t > start + 100) & (t <= start + 460)] = cell.Q_nom
        current[(t > start + 600) & (t <= start + 610)] = 3.0 * cell.Q_nom
    run = sb.simulate(cell, sb.Profile(t, current), float(sb.ReducedModel(cell).paper_soc(soc)),
                      stop_at_cutoff=True)
    return run.measure(noise_std=2e-3, seed=0)


def _csv(meas: sb.Measurement, path, factor: float = 1.0):
    pd.DataFrame({"Time [s]": meas.time / factor, "Current [A]": meas.current,
                  "Voltage [V]": meas.voltage}).to_csv(path, index=False)
    return path


@pytest.mark.parametrize(("factor", "unit"), [(60.0, "min"), (3600.0, "h")])
def test_minutes_or_hours_read_as_seconds_are_refused(tmp_path, factor: float,
                                                      unit: str) -> None:
    meas = _hppc_like(PEREZ, 0.6)
    path = _csv(meas, tmp_path / "log.csv", factor)
    # (hours under [s] sample faster than 1 kHz: the sampling check names them first)
    said = r"time span is too short.*--time-unit min" if unit == "min" else \
        r"says s and its median sample interval is 0.000278 s.*--time-unit h"
    with pytest.raises(sb.InputError, match=said) as info:
        sb.Measurement.from_file(path, cell=PEREZ)
    assert "\n" not in str(info.value)
    # the fix it names reads the record as it was
    fixed = sb.Measurement.from_file(path, cell=PEREZ, units={"time": unit})
    np.testing.assert_allclose(fixed.time, meas.time, rtol=1e-12)


@pytest.mark.parametrize("soc", [0.3, 0.6, 0.95])
def test_true_records_pass(soc: float) -> None:
    meas = _hppc_like(PEREZ, soc)
    assert unexplained_rest_change(meas.time, meas.current, meas.voltage, PEREZ) is None
    pulse = sb.simulate(PEREZ, sb.Profile.pulse(duration=3600.0), soc).measure(
        noise_std=2e-3, seed=1)
    assert unexplained_rest_change(pulse.time, pulse.current, pulse.voltage, PEREZ) is None


def test_rests_apart_by_a_gap_are_not_compared() -> None:
    """The logger off while the cell was discharged: the charge over the gap is not in
    the record, so the rests on either side say nothing about the time axis."""
    meas = _hppc_like(PEREZ, 0.6)
    keep = (meas.time < 1090) | (meas.time > 3000)  # a discharge and more left out
    t, i, v = meas.time[keep], meas.current[keep], meas.voltage[keep]
    assert unexplained_rest_change(t, i, v, PEREZ) is None
    squeezed = unexplained_rest_change(meas.time / 60.0, meas.current, meas.voltage, PEREZ)
    assert squeezed is not None
    (_, v1), (_, v2), moved, margin, needed = squeezed
    assert abs(v2 - v1) > margin >= RELAX_MARGIN and needed is not None and moved < needed


@pytest.mark.pybamm
def test_a_slow_cathode_cell_passes_and_is_caught_when_squeezed() -> None:
    pytest.importorskip("pybamm")
    cell = sb.CellParameters.from_pybamm("NCA_Kim2011")
    meas = _hppc_like(cell, 0.6)
    assert unexplained_rest_change(meas.time, meas.current, meas.voltage, cell) is None
    assert unexplained_rest_change(meas.time / 3600.0, meas.current, meas.voltage,
                                   cell) is not None


@pytest.mark.pybamm
@pytest.mark.parametrize(("c_rate", "minutes", "stop", "hz"),
                         [(1.5, 20, 8.0, 10.0), (3.0, 10, 30.0, 10.0), (4.0, 5, 80.0, 1.0)])
def test_a_short_stop_after_a_hard_discharge_passes(c_rate: float, minutes: int, stop: float,
                                                    hz: float) -> None:
    """A discharge, a short stop, a blip of charge that splits the rest, a long rest: the
    two rests differ by the relaxation (120-160 mV on Chen2020), not by charge. A fixed
    0.1 V allowance refused these (an independent review); each rest's own move since
    the load before it is allowed as still to come."""
    pytest.importorskip("pybamm")
    cell = sb.CellParameters.from_pybamm("Chen2020")
    segments = [(120.0, 0.0), (60.0 * minutes, c_rate), (stop, 0.0), (2.0 / hz, -0.05),
                (1800.0, 0.0)]
    t, current, now = [0.0], [0.0], 0.0
    for seconds, rate in segments:
        steps = np.arange(1, round(seconds * hz) + 1) / hz
        t.extend(now + steps)
        current.extend([rate * cell.Q_nom] * steps.size)
        now += steps[-1]
    soc0 = float(sb.ReducedModel(cell).paper_soc(0.9 if c_rate > 3 else 0.6))
    meas = sb.simulate(cell, sb.Profile(np.array(t), np.array(current)), soc0).measure(
        noise_std=1e-3, seed=0)
    assert unexplained_rest_change(meas.time, meas.current, meas.voltage, cell) is None


def test_real_drive_cycles_pass(shared_data) -> None:
    """The Panasonic 18650PF's records (positive on charge), read against cells not
    fitted to them (the paper's LFP cell; PyBaMM's NCA_Kim2011 where PyBaMM is
    installed): none refused."""
    folder = shared_data / "panasonic-18650pf" / "25degC"
    cells = [sb.CellParameters.perez2015()]
    try:
        cells.append(sb.CellParameters.from_pybamm("NCA_Kim2011"))
    except ImportError:
        pass
    for name in ("US06.mat", "HWFTa.mat", "Cycle_4.mat", "C20_OCV.mat", "Dis1C_1.mat"):
        meas = sb.Measurement.from_file(folder / name, sign="charge")
        for cell in cells:
            assert unexplained_rest_change(meas.time, meas.current, meas.voltage,
                                           cell) is None, (name, cell.name)


def test_open_circuit_curve_runs_between_the_cut_offs() -> None:
    soc, ocv = PEREZ.open_circuit_curve(101)
    np.testing.assert_allclose(soc, np.linspace(0.0, 1.0, 101))
    assert ocv[0] == pytest.approx(PEREZ.V_min, abs=1e-6)
    assert ocv[-1] == pytest.approx(PEREZ.V_max, abs=1e-6)
    assert np.all(np.diff(ocv) > 0)


@pytest.mark.parametrize("series", [2, 3])
def test_a_module_is_refused_against_the_cell(tmp_path, series: int) -> None:
    """A module of cells in series read against one cell's file (8.2 V for a 2S module
    of 4.1 V cells passes the unit checks: it is below any unit's scale; above 10 V the
    reader's own check names a module or pack): a clear error naming the module and its
    cells in series; the single cell passes."""
    meas = _hppc_like(PEREZ, 0.6)
    path = tmp_path / "module.csv"
    pd.DataFrame({"Time [s]": meas.time, "Current [A]": meas.current,
                  "Voltage [V]": series * meas.voltage}).to_csv(path, index=False)
    with pytest.raises(sb.InputError, match=rf"module of about {series} cells in series"):
        sb.Measurement.from_file(path, cell=PEREZ)
    sb.Measurement.from_file(_csv(meas, tmp_path / "cell.csv"), cell=PEREZ)


@pytest.mark.parametrize("jump", [3 * 86400.0, 1e8])
@pytest.mark.parametrize("chunk", [None, 400])
def test_an_outage_or_a_corrupted_timestamp_under_load_is_no_unit_mistake(
        tmp_path, jump: float, chunk: int | None) -> None:
    """A 3-day outage, or a timestamp jump of 1e8 s, with 1.15 A on both sides: the
    estimator takes it as a gap (or rejects the sample), so the charge swing does not
    count the current over it (it had been refused as mA read as A)."""
    meas = sb.simulate(PEREZ, sb.Profile.pulse(duration=1500.0), 0.6).measure(
        noise_std=2e-3, seed=3)
    time = meas.time.copy()
    time[1200:] += jump
    path = _csv(sb.Measurement(time, meas.current, meas.voltage), tmp_path / "log.csv")
    args = ["estimate", str(path), "--out", str(tmp_path / "out.csv")]
    if chunk is not None:
        args += ["--checkpoint", str(tmp_path / "ck.json"), "--chunk", str(chunk)]
    from typer.testing import CliRunner

    from socbounds.cli import app

    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    out = pd.read_csv(tmp_path / "out.csv")
    assert len(out) == len(meas) and np.isfinite(out["Cell SOC"]).all()


@pytest.mark.parametrize("chunk", [None, 40])
def test_milliseconds_read_as_seconds_on_a_coarse_log_are_refused(tmp_path,
                                                                  chunk: int | None) -> None:
    """A 10 s log whose times are milliseconds under ``[s]``: every interval is 10000 s,
    none of them a gap, so the charge they move is counted and refused as a unit mistake,
    whole and in chunks (skipping every interval over an hour had let it through)."""
    from typer.testing import CliRunner

    from socbounds.cli import app

    meas = sb.simulate(PEREZ, sb.Profile.pulse(duration=1500.0), 0.6).measure(
        noise_std=2e-3, seed=3)
    coarse = slice(None, None, 10)
    path = _csv(sb.Measurement(meas.time[coarse], meas.current[coarse],
                               meas.voltage[coarse]), tmp_path / "log.csv", factor=1e-3)
    args = ["estimate", str(path), "--out", str(tmp_path / "out.csv")]
    if chunk is not None:
        args += ["--checkpoint", str(tmp_path / "ck.json"), "--chunk", str(chunk)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code != 0
    assert "Ah between the record's fullest and emptiest point" in str(result.exception)
