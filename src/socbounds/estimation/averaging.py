"""The exponential average at the observer's rate, shared by the screening and the
re-anchoring.

``y_k = (1 - b_k) x_k + b_k y_(k-1)`` with ``b_k = exp(-rate dt_k)``: a recursion along
time, compiled (:func:`socbounds.estimation.kernels.exponential_recursion`), for any
intervals and one sample (a streaming update) as for a whole record.
"""

from __future__ import annotations

import numpy as np


def exponential_average(x: np.ndarray, beta: np.ndarray, last: np.ndarray) -> np.ndarray:
    """The running average after each row of ``x`` (shape (T, cells)).

    Parameters
    ----------
    x : ndarray of shape (T, cells)
        The values averaged.
    beta : ndarray of shape (T,)
        Each row's decay ``exp(-rate dt)`` of what came before it.
    last : ndarray of shape (cells,)
        The average before the first row.
    """
    from socbounds.estimation.kernels import exponential_recursion

    x = np.ascontiguousarray(x, dtype=float)
    return exponential_recursion(x, np.ascontiguousarray(beta, dtype=float),
                                 np.array(last, dtype=float).reshape(x.shape[1]))
