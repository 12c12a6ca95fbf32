"""Per-sample quality flags of an estimate (a bit mask; 0 means nothing to report).

Two kinds: **warnings** (:data:`WARNINGS`) say that something about the sample
needs the user's attention; **informational** states (:data:`INFORMATIONAL`) say
what the estimator did and are expected, e.g. while the observer starts up. Each
flag's comment says what it means and what to do about it; ``docs/certified-bounds.md``
has the same list, ``docs/faults.md`` the screening's flags (from ``VOLTAGE_REJECTED`` on)
with their rules and policies.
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
    #: warning (certified mode). A voltage contradicted the set: no admissible surface
    #: concentration lay within reach of the previous sample's. Either the voltage is
    #: wrong (a sensor fault the uncertainty model does not describe) or the set lost
    #: the cell (the uncertainty model is too optimistic for it); neither is assumed:
    #: while the flag lasts the interval holds both (the set restarted from the voltage,
    #: and the set before the contradiction grown as if the voltages were rejected).
    #: Check the voltage channel and that the uncertainty model (offsets, noise, model
    #: error) is not too optimistic for this cell.
    INCONSISTENT = 16
    #: warning (screening). The voltage is outside anything the cell can show (the
    #: open-circuit range over the cell-SOC window, widened by the overpotential at the
    #: cell's current limit and a margin): a drop-out (0 V) or a wrong channel. The
    #: sample's voltage is not used: the observer propagates on the current alone (no
    #: voltage correction); certified mode: the voltage side admits every surface
    #: concentration reachable from the previous sample's (the set only grows).
    VOLTAGE_REJECTED = 32
    #: warning (screening). The voltage has kept exactly the same value for
    #: ``Screening.stuck_samples`` samples or more while the current moved by more than
    #: ``Screening.stuck_c_rate`` C, or under a steady load more often in a row than the
    #: log's own repeats make likely while the charge moved should have changed it by
    #: more than the log's resolution: a frozen sensor or a repeated last value. Policy
    #: as for :attr:`VOLTAGE_REJECTED` while it stays stuck.
    VOLTAGE_STUCK = 64
    #: warning (screening). The current is beyond the cell's limit (``Screening.max_c_rate``
    #: times the nominal capacity): a spike or a wrong unit. The last good current is held
    #: over the interval and the sample's voltage is not used (its inversion needs the
    #: current); certified mode: the current is only known within the limit.
    CURRENT_REJECTED = 128
    #: warning (screening). A gap in time: the interval is longer than the observer's
    #: memory (its slowest error mode decays by ``e`` over it). What the current did in
    #: the gap is unknown: the observer takes it as rest (no current is held across the
    #: gap), runs open loop over it and is corrected by the voltage after it as by one
    #: fine sample (one noisy voltage held over a long gap would pull it onto that
    #: sample's inversion); the samples after the gap correct it. Certified mode: the
    #: current over the gap is unknown within what can move the whole SOC window, so the
    #: interval widens.
    TIME_GAP = 256
    #: warning (screening). The sample interval is too long for the observer's held-input
    #: assumption (its slowest error mode decays by more than ``Screening.coarse_limit``
    #: per sample): what the current did inside the interval is not in the record, and a
    #: current held over it may misplace charge. The sample's voltage, a reading at one
    #: instant, corrects the observer as one fine sample would (over the interval's last
    #: ``coarse_limit / rate`` seconds; open loop before). Log faster (1 Hz), or in
    #: certified mode state ``current_averaged=True`` if each current sample is its
    #: interval's average (that model covers the interval).
    COARSE_SAMPLING = 512
    #: warning (screening). An absurd interval (longer than ``Screening.max_interval``,
    #: e.g. a corrupted timestamp): the sample is rejected whole: the estimate is held (the
    #: observer does not move) and its current and voltage are not used.
    TIME_INVALID = 1024
    #: warning (certified mode). Part of the interval lies outside the SOC range where
    #: the model-error band was measured (``UncertaintyModel.calibrated_range``, e.g. a
    #: fitted cell's pulse test). There the certificate does not hold: the band may not
    #: describe the cell, and the interval is widened over the whole stoichiometry range
    #: on that side (and to the edge of the measured range on the other) as a margin,
    #: not a guarantee. The widening only acts once the interval reaches the edge: a
    #: model error beyond the band could also keep an interval wrongly above it. Normal
    #: while the observer starts up; near empty or full it means the SOC cannot be
    #: certified there. Characterise the cell over the range it is used in.
    UNCALIBRATED = 2048
    #: warning (screening). Within ``Screening.recovery_time_constants`` (3) of the
    #: observer's time constants after a gap: the estimate re-anchors on the voltages
    #: after it (under load: the charge moved is not known) or re-converges at the
    #: observer's rate from where a rest left it. What the current did and what the
    #: voltage said meanwhile are not in the record, so a run that saw them may differ
    #: by a few percent SOC here (more than the paper and hull intervals allow for; the
    #: certified interval widened over the gap and holds). Likewise after rejected
    #: readings, while the share of the observer's correction they made it miss is
    #: more than ``exp(-3)`` (``docs/faults.md``).
    RECOVERING = 4096


#: flags that call for the user's attention
WARNINGS = Flag.VOLTAGE_CLAMPED | Flag.INVERSION_AMBIGUOUS | Flag.WEAKLY_OBSERVABLE \
    | Flag.INCONSISTENT | Flag.VOLTAGE_REJECTED | Flag.VOLTAGE_STUCK | Flag.CURRENT_REJECTED \
    | Flag.TIME_GAP | Flag.COARSE_SAMPLING | Flag.TIME_INVALID | Flag.UNCALIBRATED \
    | Flag.RECOVERING
#: the screening's flags (:mod:`socbounds.estimation.screening`): a sample known to be bad
SCREENING = Flag.VOLTAGE_REJECTED | Flag.VOLTAGE_STUCK | Flag.CURRENT_REJECTED \
    | Flag.TIME_GAP | Flag.COARSE_SAMPLING | Flag.TIME_INVALID
#: flags that only say what the estimator did
INFORMATIONAL = Flag.BOUNDS_CLIPPED


def warning_fraction(flags: np.ndarray) -> float:
    """Fraction of samples that carry at least one warning flag."""
    flags = np.asarray(flags, dtype=np.int64)
    return float(np.mean((flags & int(WARNINGS)) != 0)) if flags.size else 0.0
