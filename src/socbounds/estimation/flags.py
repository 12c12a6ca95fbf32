"""Per-sample quality flags of an estimate (a bit mask; 0 means nothing to report)."""

from __future__ import annotations

import enum


class Flag(enum.IntFlag):
    """Per-sample quality flags (a bit mask; 0 means nothing to report)."""

    #: the measured voltage is outside what the reduced model can produce at that
    #: current: the inverted surface concentration was clamped to the range edge
    VOLTAGE_CLAMPED = 1
    #: h(c, I) = V has other roots than the one returned (flat OCP plateaus under
    #: load): phi(V, I) is not unique there and the SOC is not observable
    INVERSION_AMBIGUOUS = 2
    #: a bound (or the estimate) left the physical range (stoichiometry in [0, 1],
    #: cell SOC in [0, 1]) and was clipped to it
    BOUNDS_CLIPPED = 4

