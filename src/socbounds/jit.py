"""numba's ``njit`` as the hot path uses it: machine code cached on disk where possible.

The kernels (:mod:`socbounds.estimation.kernels`, :mod:`socbounds.cell.compiled`) are
compiled on first use and cached (``cache=True``) in the package's ``__pycache__`` or,
where that is read-only, in the user's cache folder. Where numba can write neither (a
read-only install with a read-only home: containers run as ``nobody``, locked-down
workers), it refuses to cache; they are then compiled in every process instead (several
seconds at the first call), and one warning says how to give numba a folder
(``NUMBA_CACHE_DIR``).

numba follows a cached function's own file only, not the functions it calls from other
modules nor the module constants it reads from them: after editing ``cell/ocp.py``,
``cell/electrochemistry.py`` or ``estimation/flags.py`` (whose bits the screening's
kernels take as constants) in a source checkout, delete the caches (``find src -name
'*.nbi' -delete``) or the compiled kernels keep what they were compiled with (the tests
run on caches of their own, named by a hash of the sources: ``tests/conftest.py``).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

from numba import njit

_WARNED = False


def compiled(function: Callable[..., Any] | None = None, **options: Any) -> Any:
    """``numba.njit(cache=True, nogil=True, **options)``, uncached where numba cannot cache.

    Usable as ``@compiled``, ``@compiled(fastmath=...)`` or ``compiled(function)``.
    """
    if function is None:
        return lambda f: compiled(f, **options)
    try:
        return njit(cache=True, nogil=True, **options)(function)
    except RuntimeError as exc:  # no writable cache location ("no locator available")
        if "cannot cache" not in str(exc):
            raise
        _warn_once()
        return njit(cache=False, nogil=True, **options)(function)


def _warn_once() -> None:
    global _WARNED
    if not _WARNED:
        _WARNED = True
        warnings.warn(
            "numba finds no writable folder for its cache (the package's and the home's "
            "are read-only): socbounds' kernels are compiled in every process (seconds at "
            "the first call); set NUMBA_CACHE_DIR to a writable folder to cache them",
            RuntimeWarning, stacklevel=3)
