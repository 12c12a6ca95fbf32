"""The exponential average at the observer's rate, shared by the screening and the
re-anchoring.

``y_k = (1 - b_k) x_k + b_k y_(k-1)`` with ``b_k = exp(-rate dt_k)``. Over each run of
one interval length (a regular log is one run, after its first sample) it is a linear
filter (:func:`scipy.signal.lfilter`, the same arithmetic as the recursion for finite
inputs: an infinite value, which no caller passes, gives nan after it where the recursion
gives inf); short runs (a jittered log) go one interval at a time.
"""

from __future__ import annotations

import numpy as np

#: runs of one interval length shorter than this go one interval at a time
FILTERED_RUN = 16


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
    y = np.empty(x.shape)
    if beta.size == 0:
        return y
    edges = np.flatnonzero(beta[1:] != beta[:-1]) + 1
    for start, stop in zip(np.r_[0, edges], np.r_[edges, beta.size], strict=True):
        b = float(beta[start])
        if stop - start >= FILTERED_RUN:
            from scipy.signal import lfilter  # scipy: not at import

            y[start:stop] = lfilter([1.0 - b], [1.0, -b], x[start:stop], axis=0,
                                    zi=b * last[None, :])[0]
            last = y[stop - 1]
            continue
        for k in range(start, stop):  # the same recursion, one interval at a time
            b = float(beta[k])
            last = y[k] = (1.0 - b) * x[k] + b * last
    return y
