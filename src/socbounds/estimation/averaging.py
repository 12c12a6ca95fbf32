"""The exponential average at the observer's rate, shared by the screening and the
re-anchoring.

``y_k = (1 - b_k) x_k + b_k y_(k-1)`` with ``b_k = exp(-rate dt_k)``: over a record of
one interval length a linear filter (:func:`scipy.signal.lfilter`), otherwise the same
recursion one interval at a time.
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
    if beta.size > 1 and np.all(beta == beta[0]):
        from scipy.signal import lfilter  # scipy: not at import

        b = float(beta[0])
        y, _ = lfilter([1.0 - b], [1.0, -b], x, axis=0, zi=b * last[None, :])
        return np.asarray(y)
    y = np.empty(x.shape)
    for k in range(beta.size):  # the same recursion, one interval at a time
        b = float(beta[k])
        last = y[k] = (1.0 - b) * x[k] + b * last
    return y
