"""What a reader did that the caller should know: a stated conversion, not a silent one."""

from __future__ import annotations

import sys
import warnings
from types import FrameType


class TelemetryWarning(UserWarning):
    """A reader converted something (a format's sign convention, absolute times) or found
    something doubtful but usable; the message says what and how to state it."""


def notice(message: str) -> None:
    """Warn with a :class:`TelemetryWarning` (shown by the CLI as ``note: ...``), pointed
    at the caller's first line outside socbounds (the user's ``from_file``, not a reader's
    inside)."""
    frame: FrameType | None = sys._getframe(1)
    level = 2
    while frame is not None and str(frame.f_globals.get("__name__", "")).startswith(
            "socbounds"):
        frame, level = frame.f_back, level + 1
    warnings.warn(message, TelemetryWarning, stacklevel=level)
