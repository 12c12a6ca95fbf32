"""A ``pybamm.Experiment`` of constant-current and rest steps as a current profile.

Each step becomes samples every ``period`` (the step's, else the experiment's, else
``dt``) over its duration, at its current (PyBaMM's sign: positive on discharge);
a C-rate step needs the cell's capacity. What a profile cannot represent is an
error naming the step: a voltage (CV), power or resistance control, a termination
(``until 3 V``, or the experiment's ``termination``: when it ends depends on the
cell; a termination on time alone ends the profile there), a step without a positive
duration, a drive-cycle step, a step that sets a temperature. This module does not import
PyBaMM: the experiment is read by its attributes.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from socbounds.checks import real_number
from socbounds.errors import InputError


def _name(step: Any) -> str:
    """The step as its user wrote it: its text, else its kind and value (short)."""
    if getattr(step, "description", None):
        return repr(step.description)
    if getattr(step, "is_drive_cycle", False):
        return f"{type(step).__name__}(<drive cycle>)"
    text = str(step)
    return text if len(text) <= 80 else text[:77] + "..."


def _step_value(step: Any) -> float:
    """A step's value as a number: a number, or a constant PyBaMM expression
    (``pybamm.Scalar(1)``); an expression of time or of an input parameter is an error."""
    value = step.value
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return float(value)
    if callable(getattr(value, "is_constant", None)) and value.is_constant():
        number = np.asarray(value.evaluate(), dtype=float)
        if number.size == 1 and np.isfinite(number).all():
            return float(number.item())
    raise InputError(
        f"experiment step {_name(step)}: its value ({str(value)[:60]}) is not a fixed number "
        "(an expression of time or of an input parameter): only constant-current, C-rate "
        "and rest steps of a given value can be a current profile"
    )


def _step_current(step: Any, capacity: float | None) -> float:
    kind = type(step).__name__
    if kind in ("Current", "Rest"):
        return _step_value(step)
    if kind == "CRate":
        if capacity is None:
            raise InputError(
                f"experiment step {_name(step)} is a C-rate: pass the cell's "
                "capacity (capacity=cell.Q_nom) to turn it into amperes"
            )
        return _step_value(step) * float(capacity)
    raise InputError(
        f"experiment step {_name(step)} ({kind.lower()} control) cannot be a "
        "current profile: only constant-current, C-rate and rest steps can"
    )


def experiment_arrays(experiment: Any, *, dt: float = 1.0,
                      capacity: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Sample times [s] and currents [A] of an experiment (see the module notes)."""
    steps = getattr(experiment, "steps", None)
    if steps is None:
        raise InputError(f"expected a pybamm.Experiment, got {type(experiment).__name__}")
    if not steps:
        raise InputError("the experiment has no steps")
    if not (isinstance(dt, int | float) and not isinstance(dt, bool) and dt > 0):
        raise InputError(f"dt must be a positive number of seconds, got {dt!r}")
    if capacity is not None:
        capacity = real_number(capacity, "capacity [Ah]")
        if not capacity > 0:
            raise InputError(f"capacity must be a positive number of ampere-hours, got "
                             f"{capacity:g}")
    termination = dict(getattr(experiment, "termination", None) or {})
    # a time limit ("10 minutes") does not depend on the cell: the profile ends there
    limit = termination.pop("time", None)
    if termination:
        said = ", ".join(
            f"{key} {value[0]:g} {value[1]}" if isinstance(value, tuple) and len(value) == 2
            else str(key) for key, value in termination.items())
        raise InputError(f"the experiment ends on a condition ({said}), which depends on "
                         "the cell: drop its termination")
    if limit is not None and not (isinstance(limit, int | float) and 0 < limit < np.inf):
        raise InputError(f"the experiment's time limit must be a positive number of "
                         f"seconds, got {limit!r}")
    times, currents = [np.zeros(1)], [np.zeros(1)]
    start = 0.0
    for step in steps:
        if getattr(step, "is_drive_cycle", False):
            raise InputError(f"experiment step {_name(step)} is a drive cycle: read "
                             "its current with Profile(...) instead")
        current = _step_current(step, capacity)
        if getattr(step, "temperature", None) is not None:
            raise InputError(
                f"experiment step {_name(step)} sets a temperature "
                f"({float(step.temperature):g} K), which a current profile cannot carry: "
                "drop it and estimate with cell.at_temperature(...)"
            )
        if step.termination:
            raise InputError(
                f"experiment step {_name(step)} ends on a condition "
                f"({step.termination[0]}), which depends on the cell: give it a duration "
                "without 'until'"
            )
        if getattr(step, "uses_default_duration", False) or step.duration is None:
            raise InputError(f"experiment step {_name(step)} has no duration")
        duration = float(step.duration)
        if not (np.isfinite(duration) and duration > 0):
            raise InputError(f"experiment step {_name(step)} lasts {duration:g} s: a step "
                             "needs a positive duration")
        period = float(step.period or getattr(experiment, "period", None) or dt)
        n = max(1, int(np.ceil(duration / period - 1e-9)))
        local = np.minimum(np.arange(1, n + 1) * period, duration)
        times.append(start + local)
        currents.append(np.full(n, current))
        start += duration
    currents[0][:] = currents[1][0]
    at, amps = np.concatenate(times), np.concatenate(currents)
    if limit is not None and limit < at[-1]:  # a sample's current holds up to it
        end = int(np.searchsorted(at, limit))
        at, amps = np.r_[at[:end], float(limit)], amps[: end + 1]
    return at, amps
