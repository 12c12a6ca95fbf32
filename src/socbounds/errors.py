"""Exceptions raised for bad user input.

Every error a user can cause (a bad file, an impossible parameter, a profile that
drives the cell out of range) is a :class:`SocboundsError`, so that callers and the
command line can report it in one line instead of a traceback.
"""


class SocboundsError(ValueError):
    """Base class of every error caused by user input."""


class ParameterError(SocboundsError):
    """A parameter (cell, observer or bounds) is invalid."""


class InputError(SocboundsError):
    """A profile, measurement or data file is invalid."""


class OutOfRangeError(SocboundsError):
    """A simulation left the range where the model is defined."""


def first_line(exc: BaseException) -> str:
    """An exception's message in one line (its first), or its type's name when it has none:
    how a third-party library's failure is reported inside a one-line error."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


class ModelWarning(UserWarning):
    """The cell lies outside what the estimator's model represents well; the message says
    by how much and what to do (calibrate the model-error band, or fit the cell)."""
