"""Checks of user-given numbers at the API edge, shared by every layer.

Strings and booleans are not numbers; NaN and infinity are not finite numbers. Each
failure is a :class:`~socbounds.errors.ParameterError` with a one-line message.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

from socbounds.errors import ParameterError


def real_number(value: object, what: str) -> float:
    """``value`` as a finite float."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ParameterError(f"{what} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ParameterError(f"{what} must be finite, got {float(value)}")
    return float(value)


def whole_number(value: object, what: str, minimum: int = 1) -> int:
    """``value`` as an int of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise ParameterError(f"{what} must be a whole number >= {minimum}, got {value!r}")
    return int(value)
