"""BLAS on one thread inside the estimator's hot path.

The estimator's matrices are small (120 states): a multithreaded BLAS gains nothing on
them and, on a loaded machine, its threads contend with each other and with the caller
(measured 3-4x slower with OpenBLAS' default threads). :func:`one_thread` limits BLAS
to one thread for the duration of a block, with threadpoolctl; the controller is made
once (it looks up the loaded libraries), after which a limit costs tens of microseconds.
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from typing import Any

_CONTROLLER: Any = None


def one_thread() -> AbstractContextManager[Any]:
    """A context in which BLAS runs on one thread (nothing if threadpoolctl is missing)."""
    global _CONTROLLER
    if _CONTROLLER is None:
        try:
            from threadpoolctl import ThreadpoolController  # type: ignore[import-untyped]
        except ImportError:  # pragma: no cover - a declared dependency
            return nullcontext()
        _CONTROLLER = ThreadpoolController()
    return _CONTROLLER.limit(limits=1, user_api="blas")
