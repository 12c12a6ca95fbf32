"""What a reader did that the caller should know: a stated conversion, not a silent one."""

from __future__ import annotations

import warnings


class TelemetryWarning(UserWarning):
    """A reader converted something (a format's sign convention, absolute times) or found
    something doubtful but usable; the message says what and how to state it."""


def notice(message: str) -> None:
    """Warn with a :class:`TelemetryWarning` (shown by the CLI as ``note: ...``)."""
    warnings.warn(message, TelemetryWarning, stacklevel=3)
