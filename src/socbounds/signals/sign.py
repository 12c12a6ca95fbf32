"""Is the current signed the way the reader was told? A cheap check on the voltage's response.

With the current positive on discharge, a cell's terminal voltage *drops* when the
current steps up: the instantaneous (ohmic and charge-transfer) response to a step
``dI`` is ``dV ~ -R dI`` with ``R > 0``. A record read with the wrong sign
convention shows the opposite: the voltage rises at the current's upward steps.

:func:`check_current_sign` looks at the samples where the current changes by a
large step (at least :data:`STEP_FRACTION` of the record's largest step; where those
do not decide, again without the current's one-sample excursions, a glitch's) and counts
how often the voltage moves against the current (``dV dI < 0``, as it should) and
with it. When at least :data:`MIN_STEPS` such
steps moved the voltage and most (more than :data:`WRONG_FRACTION`) moved it the
wrong way, the record is refused with a message saying which ``sign`` to use. With
fewer steps (a rest, a constant current) the check cannot tell and passes. It costs
two differences of the signals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from socbounds.errors import InputError

#: a step counts when |dI| is at least this fraction of the record's largest |dI|
STEP_FRACTION = 0.2
#: where the largest steps are too few to decide (a logging glitch's two steps may dwarf
#: the record's own), they are counted again without one-sample excursions: a step and the
#: next one back, the samples either side within this fraction of the smaller step
EXCURSION = 0.5
#: steps needed before the check decides
MIN_STEPS = 3
#: refuse when more than this fraction of the steps moved the voltage with the current
WRONG_FRACTION = 0.8
#: a current that never changes sign (the smaller side within this fraction of the
#: larger) while more than UNSIGNED_FRACTION of its steps moved the voltage with it is
#: a magnitude without its direction (a cycler's unsigned current)
ONE_SIGNED = 0.01
UNSIGNED_FRACTION = 0.25


@dataclass(frozen=True)
class SignCheck:
    """What :func:`current_sign_evidence` found.

    Attributes
    ----------
    steps : int
        Current steps that moved the voltage.
    wrong : int
        Of those, the steps where the voltage moved *with* the current (``dV dI > 0``),
        which a correctly signed record (positive on discharge) does not show.
    """

    steps: int
    wrong: int
    one_signed: bool = False
    #: of the wrong steps, those where the voltage a sample later moved with the
    #: current too (a late voltage reading shows its answer there)
    wrong_late: int = 0

    @property
    def inverted(self) -> bool:
        """Whether the evidence says the current is signed the wrong way."""
        return self.steps >= MIN_STEPS and self.wrong > WRONG_FRACTION * self.steps

    @property
    def unsigned(self) -> bool:
        """Whether the current looks like a magnitude: one sign only, while the voltage
        answers its steps both ways (a charge step read as a discharge one)."""
        return (self.one_signed and self.steps >= MIN_STEPS and not self.inverted
                and self.wrong_late > UNSIGNED_FRACTION * self.steps)


def current_sign_evidence(current: np.ndarray, voltage: np.ndarray) -> SignCheck:
    """Count the current steps and those where the voltage moved with the current.

    ``current`` must be positive on discharge (as the reader converted it).
    """
    i = np.asarray(current, dtype=float)
    v = np.asarray(voltage, dtype=float)
    if i.size < 2:
        return SignCheck(0, 0)
    di = np.diff(i)
    found = _evidence(i, v, np.ones(di.size, dtype=bool))
    if found.steps >= MIN_STEPS:
        return found
    back = (di[:-1] * di[1:] < 0) \
        & (np.abs(di[:-1] + di[1:]) <= EXCURSION * np.minimum(np.abs(di[:-1]), np.abs(di[1:])))
    excursion = np.r_[back, False] | np.r_[False, back]
    if not excursion.any() or excursion.all():
        return found
    again = _evidence(i, v, ~excursion)
    # only the inverted rule: the unsigned one's quarter is met by noise-sized steps
    return again if again.inverted else found


def _evidence(i: np.ndarray, v: np.ndarray, counted: np.ndarray) -> SignCheck:
    """The evidence of the ``counted`` steps of at least ``STEP_FRACTION`` of the
    largest of them."""
    di, dv = np.diff(i), np.diff(v)
    largest = float(np.max(np.abs(di[counted]))) if counted.any() else 0.0
    if largest == 0.0:
        return SignCheck(0, 0)
    steps = counted & (np.abs(di) >= STEP_FRACTION * largest) & (dv != 0)
    product = di[steps] * dv[steps]
    # a logger that reads the voltage a sample late shows the answer one sample on:
    # with the current only where neither the same sample nor the next shows it against
    later = np.r_[v[2:] - v[:-2], v[-1] - v[-2]]
    with_both = (product > 0) & (di[steps] * later[steps] > 0)
    # one sign only, but for a few noise samples (a tenth of a percent of the record)
    low, high = np.quantile(i, [0.001, 0.999])
    one_signed = min(abs(low), abs(high)) <= ONE_SIGNED * max(abs(low), abs(high))
    return SignCheck(int(steps.sum()), int((product > 0).sum()), bool(one_signed),
                     int(with_both.sum()))


def check_current_sign(current: np.ndarray, voltage: np.ndarray, sign: str, where: str) -> None:
    """Raise :class:`InputError` if the voltage answers the current with the wrong sign.

    Parameters
    ----------
    current, voltage : ndarray
        The record as read, current already converted to positive on discharge.
    sign : {"discharge", "charge"}
        The convention the reader was given (named in the message).
    where : str
        The record's name or path, for the message.
    """
    found = current_sign_evidence(current, voltage)
    if found.unsigned:
        raise InputError(
            f"{where}: the current looks unsigned: it never changes sign, yet the voltage "
            f"moves with it (as under charge) at {found.wrong_late} of {found.steps} current "
            f"steps and against it at the others; the record probably holds the current's "
            f"magnitude only: export the signed current, or the step state column that "
            f"gives its direction (e.g. Maccor's 'MD' / 'State')"
        )
    if found.inverted:
        other = "charge" if sign == "discharge" else "discharge"
        raise InputError(
            f"{where}: the current looks inverted: read as positive on {sign}, the voltage "
            f"rises when the discharge current steps up at {found.wrong} of {found.steps} "
            f"current steps; this record's current is probably positive on {other}: "
            f"use sign='{other}' (--sign {other})"
        )
