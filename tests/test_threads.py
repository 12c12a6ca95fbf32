"""Compiled kernels over rows split across threads: the same numbers as one thread."""

from __future__ import annotations

import os

import numpy as np
import pytest

import socbounds as sb
from socbounds.cell.reduced import ReducedModel
from socbounds.threads import MIN_ROWS, by_rows, one_thread, thread_count


def _inversion_and_span(monkeypatch, threads: str):
    monkeypatch.setenv("SOCBOUNDS_THREADS", threads)
    cell = sb.CellParameters.perez2015()
    reduced = ReducedModel(cell)
    rng = np.random.default_rng(0)
    rows = 3 * MIN_ROWS + 17
    v = rng.uniform(cell.V_min - 0.1, cell.V_max + 0.1, rows)
    i = rng.normal(0.0, 3.0, rows)
    c, clamped = reduced.phi(v, i)
    points = rng.uniform(0.1, 0.9, (rows, 9)) * cell.c_max_n
    return c, clamped, reduced.h_rows(points, i)


def test_many_rows_on_threads_equal_one_thread_bit_for_bit(monkeypatch):
    one = _inversion_and_span(monkeypatch, "1")
    many = _inversion_and_span(monkeypatch, "3")
    for a, b in zip(one, many, strict=True):
        assert np.array_equal(a, b)


def test_a_fleet_observer_is_the_same_on_threads(monkeypatch):
    cell = sb.CellParameters.perez2015()
    m = sb.simulate(cell, sb.Profile.pulse(), soc0=0.6).measure(noise_std=2e-3, seed=0)
    rng = np.random.default_rng(1)
    cells = MIN_ROWS + 5
    jitter = rng.normal(0.0, 2e-3, cells)
    results = []
    for threads in ("1", "2"):
        monkeypatch.setenv("SOCBOUNDS_THREADS", threads)
        observer = sb.IntervalObserver(cell)
        for k in range(6):
            out = observer.update(np.full(cells, m.current[k]), m.voltage[k] + jitter,
                                  None if k == 0 else 1.0)
        results.append(out)
    for name in ("soc", "soc_lower", "soc_upper", "flags"):
        assert np.array_equal(np.asarray(getattr(results[0], name)),
                              np.asarray(getattr(results[1], name))), name


def test_parts_are_joined_in_order(monkeypatch):
    monkeypatch.setenv("SOCBOUNDS_THREADS", "4")
    rows = 4 * MIN_ROWS + 3
    x = np.arange(rows, dtype=float)
    got = by_rows(lambda s: (x[s] * 2.0, x[s][:, None] + np.zeros((1, 2))), rows)
    assert np.array_equal(got[0], 2.0 * x) and np.array_equal(got[1][:, 0], x)
    assert np.array_equal(by_rows(lambda s: x[s], 10), x[:10])  # few rows: the caller's thread


@pytest.mark.parametrize("setting", ["two", "0", "\u00b2", "-1"])
def test_a_bad_thread_setting_is_a_clear_error(monkeypatch, setting):
    monkeypatch.setenv("SOCBOUNDS_THREADS", setting)
    with pytest.raises(sb.ParameterError, match="SOCBOUNDS_THREADS must be a whole number"):
        thread_count()
    with pytest.raises(sb.ParameterError, match="SOCBOUNDS_THREADS"):  # whatever the rows
        by_rows(lambda s: np.zeros(s.stop - s.start), 10)
    monkeypatch.delenv("SOCBOUNDS_THREADS")
    assert 1 <= thread_count() <= (os.cpu_count() or 1)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork is POSIX only")
def test_a_forked_child_runs_its_own_threads(monkeypatch):
    monkeypatch.setenv("SOCBOUNDS_THREADS", "2")
    rows = 2 * MIN_ROWS
    x = np.arange(rows, dtype=float)
    by_rows(lambda s: x[s], rows)  # the parent's pool exists
    pid = os.fork()
    if pid == 0:  # the child: a pool of its own, or this would hang
        ok = np.array_equal(by_rows(lambda s: x[s] + 1.0, rows), x + 1.0)
        os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0


def test_a_task_block_runs_on_its_own_thread(monkeypatch):
    monkeypatch.setenv("SOCBOUNDS_THREADS", "4")
    with one_thread():
        assert thread_count() == 1
        with one_thread():
            assert thread_count() == 1
        assert thread_count() == 1
    assert thread_count() == 4


def test_callers_on_several_threads_share_the_pools(monkeypatch):
    """Callers of different sizes at once (an independent review: a pool rebuilt per
    size was shut down under another caller, 902 of 1200 calls failed)."""
    import threading

    monkeypatch.setenv("SOCBOUNDS_THREADS", "3")
    failures = []

    def caller(rows):
        x = np.arange(rows, dtype=float)
        for _ in range(30):
            try:
                if not np.array_equal(by_rows(lambda s: x[s] * 3.0, rows), 3.0 * x):
                    failures.append("wrong")
            except Exception as exc:  # collected for the assertion
                failures.append(repr(exc))

    workers = [threading.Thread(target=caller, args=(rows,))
               for rows in (MIN_ROWS, 3 * MIN_ROWS // 2, 2 * MIN_ROWS, 4 * MIN_ROWS)]
    for w in workers:
        w.start()
    for w in workers:
        w.join(timeout=60)
    assert not failures, failures[:3]


def test_a_part_does_not_split_again(monkeypatch):
    """A function given to by_rows that calls it again runs on its own thread (a nested
    split would wait for the pool it occupies)."""
    monkeypatch.setenv("SOCBOUNDS_THREADS", "2")
    rows = 4 * MIN_ROWS
    x = np.arange(rows, dtype=float)

    def outer(s):
        return by_rows(lambda t: x[s][t] + 1.0, s.stop - s.start)

    assert np.array_equal(by_rows(outer, rows), x + 1.0)


def test_a_certified_estimate_is_the_same_on_threads(monkeypatch):
    """The certified preimage's curves split by rows (from 64: a whole grid each)."""
    cell = sb.CellParameters.perez2015()
    m = sb.simulate(cell, sb.Profile.pulse(cell.Q_nom, duration=600.0), soc0=0.6).measure(
        noise_std=2e-3, seed=3)
    frames = []
    for threads in ("1", "2"):
        monkeypatch.setenv("SOCBOUNDS_THREADS", threads)
        frames.append(sb.estimate(cell, m, mode="certified").to_frame())
    assert frames[0].equals(frames[1])
