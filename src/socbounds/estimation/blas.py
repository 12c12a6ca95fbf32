"""BLAS on one thread inside the estimator's hot path.

The estimator's matrices are small (120 states): a multithreaded BLAS gains nothing on
them and, on a loaded machine, its threads contend with each other and with the caller
(measured 3-4x slower with OpenBLAS' default threads). :func:`one_thread` limits BLAS
to one thread for the duration of a block, with threadpoolctl; the controller is made
once (it looks up the loaded libraries), after which a limit costs tens of microseconds.

That is more than a streaming step of a few cells costs in all, and BLAS would not thread
their products anyway (OpenBLAS runs a product of fewer than about ``65536 x 4``
multiply-adds on one thread; a step of :data:`FEW_CELLS` cells multiplies ``N x N`` maps
by ``N x cells`` states, ``30 x 30 x 64 = 57600`` at the default grid):
:func:`one_thread_for` leaves BLAS alone for so few.
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from typing import Any

_CONTROLLER: Any = None
#: up to this many cells a step's products are too small for BLAS to thread
FEW_CELLS = 64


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


def one_thread_for(cells: int) -> AbstractContextManager[Any]:
    """:func:`one_thread` for a step of ``cells`` cells, nothing for :data:`FEW_CELLS` or
    fewer."""
    return nullcontext() if cells <= FEW_CELLS else one_thread()
