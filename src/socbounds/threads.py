"""Compiled kernels over many independent rows, split across the machine's cores.

The compiled kernels release the GIL (``nogil``, :mod:`socbounds.jit`), so threads run
them side by side. Each row is computed by the same code whatever the split, so the
results are the same bit for bit with one thread or many. numba's own parallel loops are
not used: its OpenMP layer is not fork-safe (a Dask worker may be forked) and its
workqueue layer is not thread-safe.

``SOCBOUNDS_THREADS`` sets the number of threads (``1``: none besides the caller's); by
default, the cores this process may run on.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache
from typing import Any

import numpy as np

from socbounds.errors import ParameterError

#: rows below which the caller's thread does it all (a split costs more than it saves)
MIN_ROWS = 2048

#: the pools by size: made once, never shut down while the process lives (a caller on
#: another thread may be using one)
_POOLS: dict[int, ThreadPoolExecutor] = {}
_LOCK = threading.Lock()
#: the thread count inside :func:`one_thread` blocks and on the pools' own threads
_LOCAL = threading.local()


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """Kernels over rows run on the caller's thread only, inside the block: a Dask task's
    worker thread is its core (``socbounds fleet``)."""
    before = getattr(_LOCAL, "limit", None)
    _LOCAL.limit = 1
    try:
        yield
    finally:
        _LOCAL.limit = before


def thread_count() -> int:
    """Threads a kernel over rows may use: 1 inside :func:`one_thread` and on a pool's
    thread (a part never splits again), else ``SOCBOUNDS_THREADS``, else the usable cores."""
    if getattr(_LOCAL, "limit", None) is not None:
        return int(_LOCAL.limit)
    setting = os.environ.get("SOCBOUNDS_THREADS", "").strip()
    if setting:
        if not (setting.isascii() and setting.isdigit()) or int(setting) < 1:
            raise ParameterError(
                f"SOCBOUNDS_THREADS must be a whole number >= 1, got {setting!r}")
        return int(setting)
    return _usable_cores()


@lru_cache(maxsize=1)
def _usable_cores() -> int:
    """The cores this process may run on (asked once: every kernel call asks, a
    streaming update several times)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _on_pool_thread() -> None:
    _LOCAL.limit = 1


def _pool(threads: int) -> ThreadPoolExecutor:
    with _LOCK:
        pool = _POOLS.get(threads)
        if pool is None:
            pool = _POOLS[threads] = ThreadPoolExecutor(
                threads, thread_name_prefix="socbounds", initializer=_on_pool_thread)
        return pool


def _forget_pools() -> None:
    """A forked child has none of its parent's threads (nor its lock's holder): it starts
    pools of its own."""
    global _LOCK
    _POOLS.clear()
    _LOCK = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pools)


def by_rows(function: Callable[[slice], Any], rows: int, min_rows: int = MIN_ROWS) -> Any:
    """``function(slice(0, rows))``, computed in parts of the rows on several threads.

    ``function`` takes a slice of the rows and returns an array, or a tuple of arrays,
    whose first axis is those rows; the parts are joined in order. Below ``min_rows``
    rows (a row's cost: :data:`MIN_ROWS` for a few evaluations of the output map each),
    and in parts of at least half that, the caller's thread does it.
    """
    threads = thread_count()  # checked on every call, whatever the rows
    parts_count = min(threads, rows // max(min_rows // 2, 1)) if rows >= min_rows else 1
    if parts_count < 2:
        return function(slice(0, rows))
    edges = np.linspace(0, rows, parts_count + 1).astype(int)
    parts = list(_pool(threads).map(function, [slice(int(a), int(b))
                                              for a, b in itertools.pairwise(edges)]))
    if isinstance(parts[0], tuple):
        return tuple(np.concatenate(columns) for columns in zip(*parts, strict=True))
    return np.concatenate(parts)
