"""A ``pybamm.Solution`` as socbounds signals (for :meth:`Measurement.from_pybamm`; read by
duck typing: this module does not import PyBaMM)."""

from __future__ import annotations

from typing import Any

import numpy as np

from socbounds.errors import InputError, first_line

#: two solution times closer than this [s] are one sample (a step boundary)
SAME_TIME = 1e-6
_TEMPERATURES = ("X-averaged cell temperature [K]", "Cell temperature [K]")


def _entries(solution: Any, key: str) -> np.ndarray:
    try:
        return np.asarray(solution[key].entries, dtype=float).ravel()
    except KeyError:
        raise InputError(f"the PyBaMM solution has no {key!r}") from None
    except Exception as exc:  # PyBaMM's processing of a variable, in one line
        raise InputError(
            f"cannot read {key!r} from the PyBaMM solution: {first_line(exc)}") from None


def measurement_arrays(solution: Any) -> dict[str, np.ndarray]:
    """``time``, ``current`` (positive on discharge, as in PyBaMM), ``voltage`` and, when the
    model has it, ``temperature`` [K] of a solution; repeated times keep their first sample.
    """
    if not (hasattr(solution, "t") and hasattr(solution, "__getitem__")):
        raise InputError(f"expected a pybamm.Solution, got {type(solution).__name__}")
    time = _entries(solution, "Time [s]")
    out = {"time": time, "current": _entries(solution, "Current [A]"),
           "voltage": _entries(solution, "Voltage [V]")}
    for key in _TEMPERATURES:
        try:
            temperature = np.asarray(solution[key].entries, dtype=float)
        except Exception:  # not every model has a thermal variable
            continue
        if temperature.ndim > 1:
            temperature = temperature.mean(axis=0)
        if temperature.shape == time.shape:
            out["temperature"] = temperature
        break
    keep = _distinct(time)
    return {key: arr[keep] for key, arr in out.items()}


def _distinct(time: np.ndarray) -> np.ndarray:
    """Which times to keep: each more than :data:`SAME_TIME` after the last one kept (a run
    of times each within a microsecond of the one before is not one sample: it moves on)."""
    keep = np.r_[True, np.diff(time) > SAME_TIME]
    if keep.all():
        return keep
    last = -np.inf
    for k, t in enumerate(time.tolist()):
        keep[k] = t - last > SAME_TIME
        last = t if keep[k] else last
    return keep
