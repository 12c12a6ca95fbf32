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
wrong way, the record is refused with a message saying which ``sign`` to use. A part
of the record signed the other way (at least :data:`MIN_PART` steps in a row, more
than :data:`WRONG_FRACTION` of them wrong, the rest at most :data:`RIGHT_FRACTION`:
logs of two conventions joined) is refused too, naming its samples. With fewer steps
(a rest, a constant current) the check cannot tell and passes. It costs two
differences of the signals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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
#: a part of a record signed the other way (logs of two conventions joined): at least
#: this many steps in a row, more than WRONG_FRACTION of them wrong, while the rest of the
#: record, as many steps or more, has at most RIGHT_FRACTION wrong
MIN_PART = 10
RIGHT_FRACTION = 0.2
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
    #: the counted steps' samples (each step's first sample) and which were wrong
    at: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    wrong_at: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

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


def current_sign_evidence(current: np.ndarray, voltage: np.ndarray, *,
                          largest_step: float = 0.0) -> SignCheck:
    """Count the current steps and those where the voltage moved with the current.

    ``current`` must be positive on discharge (as the reader converted it).
    ``largest_step`` [A]: the largest step of the samples before these (a chunk's
    steps count against the record's so far, not only its own: a rest's noise).
    """
    i = np.asarray(current, dtype=float)
    v = np.asarray(voltage, dtype=float)
    if i.size < 2:
        return SignCheck(0, 0)
    di = np.diff(i)
    found = _evidence(i, v, np.ones(di.size, dtype=bool), largest_step)
    if found.steps >= MIN_STEPS:
        return found
    back = (di[:-1] * di[1:] < 0) \
        & (np.abs(di[:-1] + di[1:]) <= EXCURSION * np.minimum(np.abs(di[:-1]), np.abs(di[1:])))
    excursion = np.r_[back, False] | np.r_[False, back]
    if not excursion.any() or excursion.all():
        return found
    again = _evidence(i, v, ~excursion, largest_step)
    # only the inverted rule: the unsigned one's quarter is met by noise-sized steps
    return again if again.inverted else found


def _evidence(i: np.ndarray, v: np.ndarray, counted: np.ndarray,
              largest_step: float = 0.0) -> SignCheck:
    """The evidence of the ``counted`` steps of at least ``STEP_FRACTION`` of the
    largest of them (or of ``largest_step``)."""
    di, dv = np.diff(i), np.diff(v)
    largest = max(float(np.max(np.abs(di[counted]))) if counted.any() else 0.0,
                  largest_step)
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
                     int(with_both.sum()), np.flatnonzero(steps), product > 0)


@dataclass
class SignTrail:
    """The sign evidence a record read in chunks carries to the next chunk: the last
    :data:`TRAIL` counted steps (their samples in the record, and which were wrong)
    and the counts of the steps before them."""

    samples: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    wrong: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    before: tuple[int, int] = (0, 0)
    largest_step: float = 0.0

    def to_dict(self) -> dict[str, object]:
        return {"samples": [int(k) for k in self.samples],
                "wrong": [bool(w) for w in self.wrong], "before": list(self.before),
                "largest_step": float(self.largest_step)}

    @classmethod
    def from_dict(cls, data: object) -> SignTrail:
        """The trail a checkpoint stored (ValueError where it is not one)."""
        if not isinstance(data, dict):
            raise ValueError("not a mapping")
        if not all(isinstance(w, bool) for w in data["wrong"]) or \
                not all(isinstance(k, int) and not isinstance(k, bool) for k in data["samples"]):
            raise ValueError("not steps")
        samples = np.array(data["samples"], dtype=np.int64).reshape(-1)
        wrong = np.array(data["wrong"], dtype=bool).reshape(-1)
        before = tuple(int(n) for n in data["before"])
        largest = float(data["largest_step"])
        if (samples.shape != wrong.shape
                or len(before) != 2 or not 0 <= before[1] <= before[0]
                or not np.isfinite(largest) or largest < 0):
            raise ValueError("inconsistent")
        return cls(samples, wrong, (before[0], before[1]), largest)


#: steps a trail carries from one chunk to the next
TRAIL = 100


def inverted_part(samples: np.ndarray, wrong: np.ndarray, before: tuple[int, int] = (0, 0),
                  ) -> tuple[tuple[int, int], tuple[int, int, int, int]] | None:
    """The run of steps most dominated by wrong ones, where more than
    :data:`WRONG_FRACTION` of at least :data:`MIN_PART` are wrong and at most
    :data:`RIGHT_FRACTION` of the others (``before``: the counts of steps not in
    ``wrong``, earlier in the record), as many or more, are: its first and last
    samples, and the counts (its steps and wrong ones, the rest's); None if there is
    no such run.

    The run maximises ``wrong - k right`` with ``k = f / (1 - f)``, ``f =
    WRONG_FRACTION``: a positive sum is a run with more than ``f`` of its steps wrong.
    """
    if wrong.size < MIN_PART:
        return None
    k = WRONG_FRACTION / (1.0 - WRONG_FRACTION)
    climb = np.r_[0.0, np.cumsum(np.where(wrong, 1.0, -k))]
    lowest = np.minimum.accumulate(climb[:-1])
    last = int(np.argmax(climb[1:] - lowest))
    if climb[last + 1] - lowest[last] <= 0:
        return None
    first = int(np.argmin(climb[:last + 1]))
    inside = wrong[first:last + 1]
    n_out = wrong.size - inside.size + before[0]
    wrong_out = int(wrong.sum() - inside.sum()) + before[1]
    if inside.size < MIN_PART or n_out < MIN_PART or wrong_out > RIGHT_FRACTION * n_out:
        return None
    return ((int(samples[first]), int(samples[last]) + 1),
            (int(inside.size), int(inside.sum()), n_out, wrong_out))


def check_current_sign(current: np.ndarray, voltage: np.ndarray, sign: str, where: str,
                       *, first_sample: int = 0, trail: SignTrail | None = None) -> None:
    """Raise :class:`InputError` if the voltage answers the current with the wrong sign.

    Parameters
    ----------
    current, voltage : ndarray
        The record as read, current already converted to positive on discharge.
    sign : {"discharge", "charge"}
        The convention the reader was given (named in the message).
    where : str
        The record's name or path, for the message.
    first_sample : int
        The number of the first sample in the record (a chunk's), for the message.
    trail : SignTrail, optional
        A record read in chunks: the evidence of the chunks before (advanced in place).
        Their steps and these are looked at together for a part signed the other way,
        and these steps count against the largest so far.
    """
    largest = 0.0 if trail is None else trail.largest_step
    found = current_sign_evidence(current, voltage, largest_step=largest)
    samples, wrong, before = found.at + first_sample, found.wrong_at, (0, 0)
    if trail is not None:
        samples, wrong = np.r_[trail.samples, samples], np.r_[trail.wrong, wrong]
        before = trail.before
    part = inverted_part(samples, wrong, before)
    if trail is not None:
        cut = max(samples.size - TRAIL, 0)
        trail.before = (before[0] + cut, before[1] + int(wrong[:cut].sum()))
        trail.samples, trail.wrong = samples[cut:], wrong[cut:]
        if current.size > 1:
            trail.largest_step = max(largest, float(np.max(np.abs(np.diff(current)))))
    other = "charge" if sign == "discharge" else "discharge"
    # in chunks: the chunks before told the sign as read (an inverted chunk after them is
    # a part signed the other way, refused as such once it has MIN_PART steps)
    told = trail is not None and \
        trail.before[0] + trail.samples.size >= found.steps + MIN_STEPS
    if part is not None and (told or not found.inverted):
        (first, last), (n_in, wrong_in, n_out, wrong_out) = part
        raise InputError(
            f"{where}: the current's sign changes within the record: from sample {first} "
            f"to {last} the voltage rises when the discharge current steps up ({wrong_in} "
            f"of {n_in} current steps), elsewhere it falls ({n_out - wrong_out} of {n_out}); "
            f"logs of two sign conventions joined? give that part the other sign "
            f"(positive on {other}) or split the file and read each with its --sign"
        )
    if found.unsigned:
        raise InputError(
            f"{where}: the current looks unsigned: it never changes sign, yet the voltage "
            f"moves with it (as under charge) at {found.wrong_late} of {found.steps} current "
            f"steps and against it at the others; the record probably holds the current's "
            f"magnitude only: export the signed current, or the step state column that "
            f"gives its direction (e.g. Maccor's 'MD' / 'State')"
        )
    if found.inverted and not told:
        raise InputError(
            f"{where}: the current looks inverted: read as positive on {sign}, the voltage "
            f"rises when the discharge current steps up at {found.wrong} of {found.steps} "
            f"current steps; this record's current is probably positive on {other}: "
            f"use sign='{other}' (--sign {other})"
        )
