"""BLAS on one thread inside the estimator's hot path.

The estimator's matrices are small (120 states): a multithreaded BLAS gains nothing on
them and, on a loaded machine, its threads contend with each other and with the caller
(measured 3-4x slower with OpenBLAS' default threads). :func:`one_thread` limits BLAS
to one thread for the duration of a block, with threadpoolctl; the controller is made
once (it looks up the loaded libraries), after which a limit costs tens of microseconds.

That is more than a streaming step of a few cells costs in all, and BLAS would not thread
their products anyway: OpenBLAS runs a product of fewer than about ``65536 x 4``
multiply-adds on one thread, and a step multiplies ``N x N`` maps by ``N x cells``
states. :func:`one_thread_for` leaves BLAS alone where that is at most
:data:`SMALL_PRODUCT` (64 cells at the default grid of 30).
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from typing import Any

_CONTROLLER: Any = None
#: multiply-adds of a step's product (``N^2`` times the cells) up to which BLAS is left
#: alone: well below OpenBLAS' threading size
SMALL_PRODUCT = 64 * 30 * 30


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


def one_thread_for(cells: int, n: int) -> AbstractContextManager[Any]:
    """:func:`one_thread` for a step of ``cells`` cells on a grid of ``n``, nothing where
    its products are at most :data:`SMALL_PRODUCT` multiply-adds."""
    return nullcontext() if cells * n * n <= SMALL_PRODUCT else one_thread()
