"""Checks of user-given numbers at the API edge, shared by every layer.

Strings and booleans are not numbers; NaN and infinity are not finite numbers. Each
failure is a :class:`~socbounds.errors.ParameterError` with a one-line message.
"""

from __future__ import annotations

import math
from decimal import Decimal
from numbers import Complex, Integral, Real

import numpy as np

from socbounds.errors import ParameterError


def dated(value: object) -> bool:
    """NumPy's datetime64 and timedelta64 pass as integers, but are not numbers."""
    return type(value).__name__ in ("datetime64", "timedelta64")


def scalar(value: object) -> object:
    """A 0-d array's one value (a NumPy scalar: a datetime64 stays one); any other value
    as it is."""
    if getattr(value, "shape", None) == () and hasattr(value, "item") \
            and not isinstance(value, Real):
        return value[()]  # type: ignore[index]
    return value


def plain(value: object) -> str:
    """A value for a message: numbers as plain numbers (never ``np.float64(...)``), one
    line whatever the value (arrays and series by their type and shape)."""
    if dated(value):
        return str(value)
    shape = getattr(value, "shape", None)
    if shape is not None and shape != ():
        return f"a {type(value).__name__} of shape {tuple(shape)}"
    value = scalar(value)
    if isinstance(value, bool | np.bool_):
        return repr(bool(value))
    if isinstance(value, Integral):
        number = int(value)
        if abs(number) < 10**20:
            return str(number)
        # (from its bits: str() of an int of 4300 digits or more is refused)
        return f"an integer of about {int(abs(number).bit_length() * math.log10(2)) + 1} digits"
    if isinstance(value, Real | Decimal):
        try:
            return repr(float(value))
        except OverflowError:  # a Fraction or Decimal beyond any float
            return "a number beyond any float"
        except ValueError:  # a signalling NaN Decimal
            return str(value)
    if isinstance(value, Complex):
        return repr(complex(value))
    return repr(value)


def real_number(value: object, what: str) -> float:
    """``value`` (or a 0-d array of it) as a finite float."""
    value = scalar(value)
    if isinstance(value, bool) or not isinstance(value, Real | Decimal) or dated(value):
        raise ParameterError(f"{what} must be a number, got {plain(value)}")
    try:
        number = float(value)
    except (OverflowError, ValueError):  # an int or a Fraction beyond any float, sNaN
        raise ParameterError(f"{what} must be a finite number, got {plain(value)}") from None
    if not math.isfinite(number):
        raise ParameterError(f"{what} must be finite, got {number}")
    return number


def whole_number(value: object, what: str, minimum: int = 1) -> int:
    """``value`` as an int of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise ParameterError(f"{what} must be a whole number >= {minimum}, got {plain(value)}")
    return int(value)
