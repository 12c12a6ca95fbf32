"""Per-sample quality flags of an estimate (a bit mask; 0 means nothing to report).

Two kinds: **warnings** (:data:`WARNINGS`) say that something about the sample
needs the user's attention; **informational** states (:data:`INFORMATIONAL`) say
what the estimator did and are expected, e.g. while the observer starts up. Each
flag's comment says what it means and what to do about it; ``docs/certified-bounds.md``
has the same list.
"""

from __future__ import annotations

import enum

import numpy as np


class Flag(enum.IntFlag):
    """Per-sample quality flags (a bit mask; 0 means nothing to report)."""

    #: warning. The measured voltage (with its error band in certified mode) is outside
    #: anything the cell model can produce at that current; the inverted surface
    #: concentration was clamped to the edge of the range. Check the cell parameters,
    #: the current's sign convention and the voltage channel.
    VOLTAGE_CLAMPED = 1
    #: warning. ``h(c, I) = V`` has more than one root the observer could be on (flat OCP
    #: plateaus under load, where ``h`` is not monotone). Paper and hull modes: the root
    #: used is farther from the observer's prediction than another one, so the estimate
    #: may jump. Certified mode: several branches were reachable and the interval covers
    #: them all. Prefer samples at rest or at low current to pin the SOC down.
    INVERSION_AMBIGUOUS = 2
    #: informational. A bound (or the estimate) left the physical range (stoichiometry
    #: in [0, 1], cell SOC in [0, 1]) and was clipped to it; normal during start-up,
    #: when the interval spans the whole initial-state range. Nothing to do.
    BOUNDS_CLIPPED = 4
    #: warning (certified mode). At the estimated surface stoichiometry the open-circuit
    #: curve is so flat that the voltage errors present even at rest (sensor offset and
    #: gain, a hard noise bound, the model-error floor) span more than
    #: ``UncertaintyModel.weak_observability`` of stoichiometry: the voltage hardly
    #: determines the SOC and the certified interval is wide for that reason. Tighter
    #: voltage-sensor bounds, or data from a steeper part of the curve, narrow it.
    WEAKLY_OBSERVABLE = 8
    #: warning (certified mode). The voltage is not consistent with the model and the
    #: stated uncertainty: no admissible surface concentration lies within reach of the
    #: previous sample's. The interval then falls back to every branch and may not be
    #: certified. Check that the uncertainty model (offsets, noise, model error) is not
    #: too optimistic for this cell.
    INCONSISTENT = 16


#: flags that call for the user's attention
WARNINGS = Flag.VOLTAGE_CLAMPED | Flag.INVERSION_AMBIGUOUS | Flag.WEAKLY_OBSERVABLE \
    | Flag.INCONSISTENT
#: flags that only say what the estimator did
INFORMATIONAL = Flag.BOUNDS_CLIPPED


def warning_fraction(flags: np.ndarray) -> float:
    """Fraction of samples that carry at least one warning flag."""
    flags = np.asarray(flags, dtype=np.int64)
    return float(np.mean((flags & int(WARNINGS)) != 0)) if flags.size else 0.0
