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
from typing import Any

import numpy as np

from socbounds.errors import ParameterError

#: rows below which the caller's thread does it all (a split costs more than it saves)
MIN_ROWS = 2048

_POOL: ThreadPoolExecutor | None = None
_LOCK = threading.Lock()


#: the thread count inside :func:`one_thread` blocks (per thread: a task's own)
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
    """Threads a kernel over rows may use: 1 inside :func:`one_thread`, else
    ``SOCBOUNDS_THREADS``, else the usable cores."""
    if getattr(_LOCAL, "limit", None) is not None:
        return int(_LOCAL.limit)
    setting = os.environ.get("SOCBOUNDS_THREADS", "").strip()
    if setting:
        if not setting.isdigit() or int(setting) < 1:
            raise ParameterError(
                f"SOCBOUNDS_THREADS must be a whole number >= 1, got {setting!r}")
        return int(setting)
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _pool(threads: int) -> ThreadPoolExecutor:
    global _POOL
    with _LOCK:
        if _POOL is None or _POOL._max_workers != threads:
            if _POOL is not None:
                _POOL.shutdown(wait=False)
            _POOL = ThreadPoolExecutor(threads, thread_name_prefix="socbounds")
        return _POOL


def _forget_pool() -> None:
    """A forked child has none of its parent's threads: it starts a pool of its own."""
    global _POOL
    _POOL = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def by_rows(function: Callable[[slice], Any], rows: int) -> Any:
    """``function(slice(0, rows))``, computed in parts of the rows on several threads.

    ``function`` takes a slice of the rows and returns an array, or a tuple of arrays,
    whose first axis is those rows; the parts are joined in order.
    """
    threads = min(thread_count(), rows // (MIN_ROWS // 2)) if rows >= MIN_ROWS else 1
    if threads < 2:
        return function(slice(0, rows))
    edges = np.linspace(0, rows, threads + 1).astype(int)
    parts = list(_pool(threads).map(function, [slice(int(a), int(b))
                                              for a, b in itertools.pairwise(edges)]))
    if isinstance(parts[0], tuple):
        return tuple(np.concatenate(columns) for columns in zip(*parts, strict=True))
    return np.concatenate(parts)
