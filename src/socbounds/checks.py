"""Checks of user-given numbers at the API edge, shared by every layer.

Strings and booleans are not numbers; NaN and infinity are not finite numbers. Each
failure is a :class:`~socbounds.errors.ParameterError` with a one-line message.
"""

from __future__ import annotations

import datetime
import math
from numbers import Complex, Integral, Real

import numpy as np

from socbounds.errors import ParameterError


def dated(value: object) -> bool:
    """NumPy's datetime64 and timedelta64 pass as integers, but are not numbers."""
    return type(value).__name__ in ("datetime64", "timedelta64")


def not_numbers(values: np.ndarray) -> str | None:
    """What in an object array is not a number: ``"text"``, ``"booleans"`` or
    ``"date-times"`` (NumPy's pass as integers), or None."""
    items = values.ravel()
    if any(isinstance(x, str | bytes) for x in items):
        return "text"
    if any(isinstance(x, bool | np.bool_) for x in items):
        return "booleans"
    if any(dated(x) or isinstance(x, datetime.date | datetime.timedelta) for x in items):
        return "date-times"
    return None


def scalar(value: object) -> object:
    """A 0-d array's one value (a NumPy scalar: a datetime64 stays one); any other value
    as it is."""
    if isinstance(value, str | bytes):  # np.str_ and np.bytes_ too: text, not a number
        return value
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
    if isinstance(value, Real):
        try:
            return repr(float(value))
        except OverflowError:  # a Fraction or Decimal beyond any float
            return "a number beyond any float"
    if isinstance(value, Complex):
        return repr(complex(value))
    if isinstance(value, str):
        return repr(str(value))  # np.str_('x') as 'x'
    if isinstance(value, bytes):
        return repr(bytes(value))
    return repr(value)


def real_number(value: object, what: str) -> float:
    """``value`` (or a 0-d array of it) as a finite float."""
    value = scalar(value)
    if isinstance(value, bool) or not isinstance(value, Real) or dated(value):
        raise ParameterError(f"{what} must be a number, got {plain(value)}")
    try:
        number = float(value)
    except OverflowError:  # an int or a Fraction beyond any float
        raise ParameterError(f"{what} must be a finite number, got {plain(value)}") from None
    if not math.isfinite(number):
        raise ParameterError(f"{what} must be finite, got {number}")
    return number


def whole_number(value: object, what: str, minimum: int = 1) -> int:
    """``value`` as an int of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise ParameterError(f"{what} must be a whole number >= {minimum}, got {plain(value)}")
    return int(value)


def missing_file(path: object) -> str:
    """Why ``path`` is not a file to read, in words: a folder, standard input, or absent."""
    from pathlib import Path

    if str(path) == "-":
        return ("'-' (standard input) is not read: save the telemetry to a file and give "
                "its path")
    if Path(str(path)).is_dir():
        return f"{path} is a folder, not a file: give the file's path"
    return f"no such file: {path}"
