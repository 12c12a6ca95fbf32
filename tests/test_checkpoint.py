"""Checkpoint and resume: bit-for-bit, validated on load; the chunked CLI killed and resumed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import socbounds as sb
from socbounds.estimation.estimate import ARRAY_FIELDS

ROOT = Path(__file__).resolve().parents[1]
CELL = sb.CellParameters.perez2015()


@lru_cache(maxsize=1)
def _pulse() -> sb.Measurement:
    return sb.simulate(CELL, sb.Profile.pulse(), 0.6).measure(noise_std=2e-3, seed=0)


def _record(samples: int) -> sb.Measurement:
    meas = _pulse()
    i, v = meas.current[:samples].copy(), meas.voltage[:samples].copy()
    v[samples // 3: samples // 3 + 4] = 0.0  # a drop-out: the screening's state matters too
    return sb.Measurement(meas.time[:samples], i, v)


def _same(a: sb.EstimateSample, b: sb.EstimateSample) -> bool:
    return all(getattr(a, f) == getattr(b, f) for f in (*ARRAY_FIELDS, "time", "flags")) \
        and a.sensitivity == b.sensitivity


def _resume_equals_uninterrupted(mode: str, samples: int) -> None:
    m = _record(samples)
    half = samples // 2
    whole = sb.IntervalObserver(CELL, mode=mode)
    ref = [whole.update(m.current[k], m.voltage[k], 1.0) for k in range(samples)]
    first = sb.IntervalObserver(CELL, mode=mode)
    got = [first.update(m.current[k], m.voltage[k], 1.0) for k in range(half)]
    state = json.loads(json.dumps(first.state_dict()))
    second = sb.IntervalObserver.from_state_dict(state, CELL)
    got += [second.update(m.current[k], m.voltage[k], 1.0) for k in range(half, samples)]
    assert all(_same(a, b) for a, b in zip(ref, got, strict=True))


@pytest.mark.parametrize("mode", ["paper", "hull"])
def test_resume_reproduces_the_uninterrupted_run_bit_for_bit(mode: str) -> None:
    _resume_equals_uninterrupted(mode, 30)


@pytest.mark.slow
def test_certified_resume_reproduces_the_uninterrupted_run_bit_for_bit() -> None:
    _resume_equals_uninterrupted("certified", 60)


def test_state_is_small_and_plain() -> None:
    obs = sb.IntervalObserver(CELL)
    obs.update(0.0, 3.3)
    obs.update(2.3, 3.25, 1.0)
    text = json.dumps(obs.state_dict())
    assert len(text) < 8000  # no discretisation caches
    # 3: the re-anchoring counts, coarse runs; 4: the certified set's doubted band;
    # 5, 6: the screening's repeats under load; 9: the certified cathode gap's modes;
    # 10: the certified bank on shared rates (its filters, the noise grid's covariance, the clock)
    assert json.loads(text)["version"] == 11
    old = {**json.loads(text), "version": 3}
    with pytest.raises(sb.ParameterError, match="version 3 is not supported"):
        sb.IntervalObserver.from_state_dict(old, CELL)


def test_block_runs_continue_like_one_batch() -> None:
    m = _record(120)
    batch = sb.estimate(CELL, m)
    obs = sb.IntervalObserver(CELL)
    parts = [obs.run(sb.Measurement(m.time[:50], m.current[:50], m.voltage[:50])),
             obs.run(sb.Measurement(m.time[50:], m.current[50:], m.voltage[50:]), 1.0)]
    for name in ARRAY_FIELDS:
        np.testing.assert_allclose(np.concatenate([getattr(p, name) for p in parts]),
                                   getattr(batch, name), rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(np.concatenate([p.flags for p in parts]), batch.flags)


@pytest.mark.parametrize("corrupt, message", [
    (lambda s: s.update(version=99), "version 99"),
    (lambda s: s.update(format="pickle"), "not an IntervalObserver state"),
    (lambda s: s["state"].update(x=["float64", [3, 1], "AAAAAAAAAAAAAAAAAAAAAAAAAAAAAAAA"]),
     "shape"),
    (lambda s: s["state"].update(x={"dtype": "float64", "shape": [3, 1]}), "not a stored array"),
    (lambda s: s["state"].pop("screen"), "incomplete"),
    (lambda s: s["state"]["screen"].update(float64=["float64", [2, 1],
                                                    "AAAAAAAAAAAAAAAAAAAAAA=="]),
     "screening float64 arrays have shape"),
    (lambda s: s["state"]["anchor"].pop("int64"), "re-anchoring has no int64 arrays"),
    (lambda s: s["settings"].update(lam=-1e4), "lam"),
])
def test_a_bad_state_is_a_clear_error(corrupt, message: str) -> None:
    obs = sb.IntervalObserver(CELL)
    obs.update(0.0, 3.3)
    state = json.loads(json.dumps(obs.state_dict()))
    corrupt(state)
    with pytest.raises(sb.ParameterError, match=message):
        sb.IntervalObserver.from_state_dict(state, CELL)


def _edit_screening(state: dict, name: str, value: float) -> None:
    """Set the first cell's value of one screening array in a stored state."""
    import base64

    from socbounds.estimation.screening import ScreenState

    kind = "int64" if name in ("run_length", "run_loaded") else "float64"
    rows = [n for n in ScreenState.arrays() if (n in ("run_length", "run_loaded"))
            == (kind == "int64")]
    dtype, shape, data = state["state"]["screen"][kind]
    a = np.frombuffer(base64.b64decode(data), dtype=dtype).reshape(shape).copy()
    a[rows.index(name), 0] = value
    state["state"]["screen"][kind] = [dtype, shape, base64.b64encode(a.tobytes()).decode()]


@pytest.mark.parametrize(("name", "value", "message"), [
    ("last_good_current", np.nan, "last_good_current holds NaN"),
    ("last_voltage", np.inf, "last_voltage holds NaN or inf"),
    ("last_dt", np.inf, "last_dt holds NaN or inf"),
    ("since_gap", np.nan, "since_gap holds NaN or inf"),
    ("repeats", -3.0, "repeats holds a negative count"),
    ("run_length", -1, "run_length holds a negative count"),
])
def test_a_screening_memory_with_nan_is_refused(name: str, value: float, message: str) -> None:
    """NaN and inf in the screening's memory but for its markers (a held NaN current made
    every estimate after the next current fault NaN); the markers themselves load."""
    obs = sb.IntervalObserver(CELL)
    meas = _pulse()
    for k in range(50):
        obs.update(meas.current[k], meas.voltage[k], dt=None if k == 0 else 1.0)
    state = json.loads(json.dumps(obs.state_dict()))
    _edit_screening(state, "since_gap", np.inf)  # no gap yet: a marker, accepted
    sb.IntervalObserver.from_state_dict(state, CELL)
    _edit_screening(state, name, value)
    with pytest.raises(sb.ParameterError, match=message):
        sb.IntervalObserver.from_state_dict(state, CELL)
    fresh = json.loads(json.dumps(sb.IntervalObserver(CELL).state_dict()))
    sb.IntervalObserver.from_state_dict(fresh, CELL)  # last_dt NaN before a second sample


def _edit_anchor(state: dict, name: str, value: float) -> None:
    """Set the first cell's value of one re-anchoring array in a stored state."""
    import base64

    from socbounds.estimation.anchoring import AnchorState

    kind = "int64" if name == "count" else "float64"
    rows = [n for n in AnchorState.names() if (n == "count") == (kind == "int64")]
    dtype, shape, data = state["state"]["anchor"][kind]
    a = np.frombuffer(base64.b64decode(data), dtype=dtype).reshape(shape).copy()
    a[rows.index(name), 0] = value
    state["state"]["anchor"][kind] = [dtype, shape, base64.b64encode(a.tobytes()).decode()]


@pytest.mark.parametrize(("name", "value", "message"), [
    ("prior", -1.0, "prior is negative"),
    ("scatter", -1e-9, "scatter is negative"),
    ("weight", -0.5, "weight is negative"),
    ("count", -2, "count is below -1"),
])
def test_a_re_anchoring_with_a_negative_weight_is_refused(name: str, value: float,
                                                          message: str) -> None:
    """A hand-made prior weight of -1 with a count of 0 divided by zero on the next
    sample: NaN estimates. A count of -1 is the closed marker and loads."""
    obs = sb.IntervalObserver(CELL)
    meas = _pulse()
    for k in range(50):
        obs.update(meas.current[k], meas.voltage[k], dt=None if k == 0 else 1.0)
    state = json.loads(json.dumps(obs.state_dict()))
    _edit_anchor(state, "count", -1)
    sb.IntervalObserver.from_state_dict(state, CELL)
    if name != "count":
        _edit_anchor(state, "count", 0)
    _edit_anchor(state, name, value)
    with pytest.raises(sb.ParameterError, match=message):
        sb.IntervalObserver.from_state_dict(state, CELL)


def test_a_state_of_another_cell_is_refused() -> None:
    obs = sb.IntervalObserver(CELL)
    obs.update(0.0, 3.3)
    other = CELL.replace(D_n=CELL.D_n * 2)
    with pytest.raises(sb.ParameterError, match="written for cell"):
        sb.IntervalObserver.from_state_dict(obs.state_dict(), other)


def test_save_and_load(tmp_path: Path) -> None:
    obs = sb.IntervalObserver(CELL)
    a = obs.update(0.0, 3.3)
    path = obs.save(tmp_path / "obs.json")
    again = sb.IntervalObserver.load(path, CELL)
    assert again.samples == 1 and again.update(2.3, 3.25, 1.0).soc != a.soc


def test_save_to_a_folder_is_refused_leaving_nothing(tmp_path: Path) -> None:
    """A folder is no file to write: a clear error, and no stray ``.tmp`` beside it."""
    folder = tmp_path / "runs"
    folder.mkdir()
    with pytest.raises(sb.ParameterError, match="runs: it is a folder; name a file"):
        sb.IntervalObserver(CELL).save(folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]
    assert not any(folder.iterdir())


def test_failed_save_removes_its_temporary_file(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(src: object, dst: object) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(sb.ParameterError, match=r"cannot write checkpoint .*obs\.json"):
        sb.IntervalObserver(CELL).save(tmp_path / "obs.json")
    assert not any(tmp_path.iterdir())


# -- the command line in chunks ----------------------------------------------------------


def _cli(*args: str, **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.Popen([sys.executable, "-m", "socbounds", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def _write_record(path: Path, samples: int) -> None:
    # a charge-balanced pulse cycle, tiled: a week of the paper's (unbalanced) one would
    # move 28 capacities, which no cell does (refused as a unit slip, in chunks too)
    meas = sb.simulate(CELL, sb.Profile.pulse(charge_c_rate=1.0), 0.6).measure(
        noise_std=2e-3, seed=0)
    reps = -(-samples // len(meas))
    time = np.arange(reps * len(meas), dtype=float)[:samples]
    pd.DataFrame({"Time [s]": time,
                  "Current [A]": np.tile(meas.current, reps)[:samples],
                  "Voltage [V]": np.tile(meas.voltage, reps)[:samples]}).to_csv(path,
                                                                                 index=False)


@pytest.mark.slow
def test_cli_killed_and_resumed_loses_and_repeats_no_sample(tmp_path: Path) -> None:
    data = tmp_path / "log.csv"
    _write_record(data, 60000)
    ref, out, ckpt = tmp_path / "ref.csv", tmp_path / "out.csv", tmp_path / "ck.json"
    assert _cli("estimate", str(data), "--out", str(ref), "--checkpoint",
                str(tmp_path / "ref.json"), "--chunk", "2000").wait(300) == 0
    proc = _cli("estimate", str(data), "--out", str(out), "--checkpoint", str(ckpt),
                "--chunk", "2000")
    deadline = time.time() + 120
    while time.time() < deadline and not (ckpt.exists()
                                          and json.loads(ckpt.read_text())["rows_in"] >= 8000):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    done = json.loads(ckpt.read_text())["rows_in"]
    assert 0 < done < 60000, "the run must be killed mid-way"
    resumed = _cli("estimate", str(data), "--out", str(out), "--checkpoint", str(ckpt),
                   "--chunk", "2000")
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    assert b"resumed at row" in err
    a, b = pd.read_csv(ref), pd.read_csv(out)
    assert len(b) == 60000
    np.testing.assert_array_equal(b["Time [s]"].to_numpy(), np.arange(60000.0))
    pd.testing.assert_frame_equal(a, b, check_exact=True)


class _Killed(Exception):
    pass


def _messy_log(path: Path) -> Path:
    """A semicolon, decimal-comma log with a preamble, blank lines and an empty row inside."""
    meas = _pulse()
    rows = [f"{t:g};{str(i).replace('.', ',')};{str(v).replace('.', ',')}"
            for t, i, v in zip(meas.time[:700], meas.current[:700], meas.voltage[:700],
                               strict=True)]
    for k in (150, 151, 420):
        rows[k] += "\n"  # blank lines
    rows[300] += "\n;;"  # an empty row
    path.write_text("Rig: 3\nOperator: someone\n\nTime [s];Current [A];Voltage [V]\n"
                    + "\n".join(rows) + "\n", encoding="utf-8")
    return path


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["paper", "certified"])
def test_chunked_run_killed_and_resumed_through_blank_lines(tmp_path: Path, mode: str) -> None:
    """Killed after chunks 1, 3 and 5, resumed: the uninterrupted run, bit for bit."""
    from socbounds.estimation.chunked import run_chunked

    data = _messy_log(tmp_path / "log.csv")
    options = {"mode": mode, "soc0": 0.5}
    ref = tmp_path / "ref.csv"
    run_chunked(CELL, data, ref, tmp_path / "ref.json", chunk=64, options=options)
    for kill_after in (64, 192, 320):
        out, ckpt = tmp_path / f"out{kill_after}.csv", tmp_path / f"ck{kill_after}.json"

        def stop(rows: int, at: int = kill_after) -> None:
            if rows >= at:
                raise _Killed

        with pytest.raises(_Killed):
            run_chunked(CELL, data, out, ckpt, chunk=64, options=options, after_chunk=stop)
        done = run_chunked(CELL, data, out, ckpt, chunk=64, options=options)
        assert done.resumed_at >= kill_after and done.rows == 700
        assert out.read_bytes() == ref.read_bytes()


@pytest.mark.parametrize(("key", "change"), [("rows_in", 1), ("rows_in", 100),
                                           ("last_time", -50.0), ("last_time", 0.5)])
def test_a_hand_edited_resume_point_is_refused(tmp_path: Path, key: str, change) -> None:
    """A checkpoint whose row count or last time was edited would skip or repeat rows
    (or insert a gap): refused, naming the row and the times, the output as it was."""
    from socbounds.estimation.chunked import run_chunked

    data = _messy_log(tmp_path / "log.csv")
    out, ckpt = tmp_path / "out.csv", tmp_path / "ck.json"
    options = {"mode": "paper", "soc0": 0.5}

    def stop(rows: int) -> None:
        if rows >= 256:
            raise _Killed

    with pytest.raises(_Killed):
        run_chunked(CELL, data, out, ckpt, chunk=64, options=options, after_chunk=stop)
    saved = json.loads(ckpt.read_text())
    saved[key] += change
    ckpt.write_text(json.dumps(saved))
    with pytest.raises(sb.InputError, match="changed since; remove") as info:
        run_chunked(CELL, data, out, ckpt, chunk=64, options=options)
    assert "\n" not in str(info.value)
    # untouched, the same checkpoint resumes
    saved[key] -= change
    ckpt.write_text(json.dumps(saved))
    assert run_chunked(CELL, data, out, ckpt, chunk=64, options=options).rows == 700


@pytest.mark.slow
def test_a_row_being_written_is_read_again_when_the_log_grows(tmp_path: Path) -> None:
    """A logger's last line cut mid-value ("3." of 3.24 V) is estimated but not
    checkpointed: the resumed run reads it again, complete, and ends as the run on the
    complete log; a finished log without a final line end keeps its last row."""
    from socbounds.estimation.chunked import run_chunked

    meas = _pulse()
    lines = ["Time [s],Current [A],Voltage [V]"] + [
        f"{t:.17g},{i:.17g},{v:.17g}" for t, i, v in zip(meas.time[:300], meas.current[:300],
                                                 meas.voltage[:300], strict=True)]
    text = "\n".join(lines) + "\n"
    data = tmp_path / "log.csv"
    data.write_text(text)
    options = {"mode": "paper", "soc0": 0.5}
    ref = tmp_path / "ref.csv"
    run_chunked(CELL, data, ref, tmp_path / "ref.json", chunk=64, options=options)
    cut = text.index("\n", len("\n".join(lines[:201]))) - 10  # inside row 200's voltage
    grown, out, ckpt = tmp_path / "grown.csv", tmp_path / "out.csv", tmp_path / "ck.json"
    grown.write_text(text[:cut])
    first = run_chunked(CELL, grown, out, ckpt, chunk=64, options=options)
    assert first.rows == 200
    with grown.open("a") as fh:
        fh.write(text[cut:])
    done = run_chunked(CELL, grown, out, ckpt, chunk=64, options=options)
    assert done.resumed_at == 199 and done.rows == 300
    a, b = pd.read_csv(ref), pd.read_csv(out)
    np.testing.assert_array_equal(b["Voltage [V]"].to_numpy(), a["Voltage [V]"].to_numpy())
    np.testing.assert_allclose(b.to_numpy(), a.to_numpy(), rtol=0, atol=1e-12)
    whole, out2 = tmp_path / "whole.csv", tmp_path / "out2.csv"
    whole.write_text(text.rstrip("\n"))
    for _ in range(2):  # a re-run over its own output: the same rows
        assert run_chunked(CELL, whole, out2, tmp_path / "ck2.json", chunk=64,
                           options=options).rows == 300
        np.testing.assert_allclose(pd.read_csv(out2).to_numpy(), a.to_numpy(), rtol=0,
                                   atol=1e-12)


@pytest.mark.parametrize("mode", ["paper", "certified"])
def test_a_chunk_longer_than_a_block_is_estimated_like_one_batch(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, mode: str) -> None:
    """A chunk is estimated in blocks of BLOCK_ROWS (bounded working arrays): the blocks
    continue one another like one batch, every sample written once."""
    from socbounds.estimation import chunked

    monkeypatch.setattr(chunked, "BLOCK_ROWS", 37)
    m = _record(300)
    data = tmp_path / "log.csv"
    pd.DataFrame({"Time [s]": m.time, "Current [A]": m.current,
                  "Voltage [V]": m.voltage}).to_csv(data, index=False)
    out = tmp_path / "out.csv"
    done = chunked.run_chunked(CELL, data, out, tmp_path / "ck.json", chunk=128,
                               options={"mode": mode, "soc0": 0.5})
    batch = sb.IntervalObserver(CELL, mode=mode, soc0=0.5).run(m).to_frame()
    got = pd.read_csv(out)
    assert done.rows == len(got) == 300
    assert list(got.columns) == list(batch.columns)
    tol = 1e-9 if mode == "certified" else 1e-12
    np.testing.assert_allclose(got.to_numpy(float), batch.to_numpy(float), rtol=0, atol=tol)
    assert done.final["soc"] == pytest.approx(float(batch["Paper SOC"].iloc[-1]), abs=tol)


def test_a_failed_first_chunk_keeps_the_old_output(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """A fresh run replaces an old output only once its first chunk is estimated: stopped
    inside its first chunk (Ctrl-C), the old output is still there."""
    from socbounds.estimation import chunked

    m = _record(200)
    data, out = tmp_path / "log.csv", tmp_path / "out.csv"
    pd.DataFrame({"Time [s]": m.time, "Current [A]": m.current,
                  "Voltage [V]": m.voltage}).to_csv(data, index=False)
    out.write_text("an earlier run's output\n")
    monkeypatch.setattr(chunked, "BLOCK_ROWS", 50)
    calls = []

    def run(self: sb.IntervalObserver, *args: object) -> None:
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return original(self, *args)

    original = sb.IntervalObserver.run
    monkeypatch.setattr(sb.IntervalObserver, "run", run)
    with pytest.raises(KeyboardInterrupt):
        chunked.run_chunked(CELL, data, out, tmp_path / "ck.json", chunk=128, options={})
    assert out.read_text() == "an earlier run's output\n"


def _peak_rss_of(args: list[str]) -> tuple[int, float]:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    # the peak RSS of the child's own memory: VmHWM of its address space (ru_maxrss would
    # carry over the parent's peak across fork and exec: pytest's, late in a full run)
    script = ("import resource, runpy, sys; sys.argv = ['socbounds'] + sys.argv[1:];\n"
              "from socbounds.cli import main\n"
              "try:\n    main()\nexcept SystemExit as e:\n    code = e.code\nelse:\n    code = 0\n"
              "try:\n"
              "    status = open('/proc/self/status').read().split('VmHWM:')[1]\n"
              "    peak = int(status.split()[0])\n"
              "except (OSError, IndexError):\n"
              "    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
              "print(peak, file=sys.stderr)\n"
              "sys.exit(code)")
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", script, *args], env=env, capture_output=True,
                          timeout=3600)
    assert proc.returncode == 0, proc.stderr
    return int(proc.stderr.split()[-1]), time.perf_counter() - start


@pytest.mark.slow
@pytest.mark.parametrize("mode, days", [("paper", 7.0), ("certified", 1.0)])
def test_chunked_week_at_1hz_stays_under_500_mb(tmp_path: Path, mode: str, days: float) -> None:
    samples = int(days * 86400)
    data = tmp_path / "week.csv"
    _write_record(data, samples)
    kib, _ = _peak_rss_of(["estimate", str(data), "--out", str(tmp_path / "o.csv"),
                           "--mode", mode, "--checkpoint", str(tmp_path / "ck.json")])
    assert kib * 1024 < 500e6
    assert len(pd.read_csv(tmp_path / "o.csv", usecols=["Time [s]"])) == samples


def test_a_grown_log_whose_clock_restarts_is_named_by_its_sample(tmp_path: Path) -> None:
    """Rows appended to a finished log with the logger's clock restarted: the resumed run
    stops with the sample's number in the file (blank lines are rows, not samples)."""
    from socbounds.estimation.chunked import run_chunked

    meas = _pulse()
    rows = [f"{t:.17g},{i:.17g},{v:.17g}" for t, i, v in
            zip(meas.time[:100], meas.current[:100], meas.voltage[:100], strict=True)]
    data = tmp_path / "log.csv"
    data.write_text("Time [s],Current [A],Voltage [V]\n" + "\n".join(rows[:5]) + "\n\n\n\n"
                    + "\n".join(rows[5:]) + "\n")
    out, ckpt = tmp_path / "out.csv", tmp_path / "ck.json"
    options = {"mode": "paper", "soc0": 0.5}
    assert run_chunked(CELL, data, out, ckpt, chunk=64, options=options).rows == 100
    with data.open("a") as fh:
        fh.write("\n".join(rows[50:60]) + "\n")
    with pytest.raises(sb.InputError, match=r"not strictly increasing at sample 100 "):
        run_chunked(CELL, data, out, ckpt, chunk=64, options=options)
