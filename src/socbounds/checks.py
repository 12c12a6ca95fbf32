"""Checks of user-given numbers at the API edge, shared by every layer.

Strings and booleans are not numbers; NaN and infinity are not finite numbers. Each
failure is a :class:`~socbounds.errors.ParameterError` with a one-line message.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

from socbounds.errors import ParameterError


def plain(value: object) -> str:
    """A value for a message: numbers as plain numbers (never ``np.float64(...)``)."""
    if isinstance(value, Real) and not isinstance(value, bool):
        number = float(value)
        return str(int(number)) if isinstance(value, Integral) else repr(number)
    return repr(value)


def real_number(value: object, what: str) -> float:
    """``value`` as a finite float."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ParameterError(f"{what} must be a number, got {plain(value)}")
    if not math.isfinite(value):
        raise ParameterError(f"{what} must be finite, got {float(value)}")
    return float(value)


def whole_number(value: object, what: str, minimum: int = 1) -> int:
    """``value`` as an int of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise ParameterError(f"{what} must be a whole number >= {minimum}, got {plain(value)}")
    return int(value)
