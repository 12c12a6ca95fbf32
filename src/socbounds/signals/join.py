"""One test logged in several files: join the records on their wall-clock timestamps.

A cycler may log one test into several files (Kollmeyer's HPPC test: the pulses in
one file at 0.1-1 s, the discharges between the pulse sets in another at 60 s).
:func:`join_records` puts the samples of all records on one clock (each record's
``start_time`` plus its own time axis), keeps of the other records only what falls
inside the first record's span (a secondary file may run on into another test),
and sorts. Where two records share an instant the first record's sample is kept.

Each sample's current is held over the interval that ends at it, so a secondary
file's first sample of a discharge carries that discharge back to the sample
before it, as it should. When the records carry the tester's charge counter, the
joined record is checked: the charge its held current integrates to must match the
counter's change to :data:`COUNTER_TOLERANCE` of the throughput, else the files do
not belong together (or a sample interval hides a load) and the join is refused.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from socbounds.errors import InputError
from socbounds.signals.measurement import Measurement

#: relative mismatch allowed between the integrated current and the charge counter
COUNTER_TOLERANCE = 0.02


def _absolute(meas: Measurement) -> np.ndarray:
    if meas.start_time is None:
        raise InputError(
            f"record {meas.name!r} has no wall-clock start time (no timestamps): records "
            "can only be joined on their timestamps"
        )
    return meas.start_time + (meas.time - meas.time[0])


def join_records(records: Sequence[Measurement], *, name: str | None = None) -> Measurement:
    """The records of one test as one measurement (see the module notes).

    Parameters
    ----------
    records : sequence of Measurement
        The first is the primary record: the others are cut to its time span.
    name : str, optional
        Label; default the primary's name.
    """
    records = list(records)
    if not records:
        raise InputError("no records to join")
    if len(records) == 1:
        return records[0]
    times = [_absolute(m) for m in records]
    lo, hi = times[0][0], times[0][-1]
    parts = []
    for rank, (meas, t) in enumerate(zip(records, times, strict=True)):
        inside = (t >= lo) & (t <= hi)
        if not inside.any():
            raise InputError(
                f"record {meas.name!r} does not overlap the time span of {records[0].name!r}"
            )
        parts.append((rank, meas, t, inside))
    t_all = np.concatenate([t[inside] for _, _, t, inside in parts])
    ranks = np.concatenate([np.full(int(inside.sum()), r) for r, _, _, inside in parts])
    order = np.lexsort((ranks, t_all))
    t_sorted = t_all[order]
    keep = np.r_[True, np.diff(t_sorted) > 0]
    pick = order[keep]

    def stack(attr: str) -> np.ndarray | None:
        arrays = [getattr(m, attr) for _, m, _, _ in parts]
        if any(a is None for a in arrays):
            return None
        return np.concatenate([a[inside] for a, (_, _, _, inside) in zip(arrays, parts,
                                                                           strict=True)])[pick]

    def signal(attr: str) -> np.ndarray:
        return np.concatenate([getattr(m, attr)[inside] for _, m, _, inside in parts])[pick]

    time = t_all[pick]
    joined = Measurement(
        time - time[0],
        signal("current"),
        signal("voltage"),
        name or records[0].name,
        temperature=stack("temperature"),
        discharge_capacity=stack("discharge_capacity"),
        start_time=float(time[0]),
    )
    counter = joined.discharge_capacity
    if counter is not None:
        integral = np.sum(joined.current[1:] * np.diff(joined.time)) / 3600.0
        throughput = np.sum(np.abs(joined.current[1:]) * np.diff(joined.time)) / 3600.0
        change = float(counter[-1] - counter[0])
        if abs(integral - change) > COUNTER_TOLERANCE * max(throughput, 1e-9):
            raise InputError(
                f"the joined records disagree with their charge counter: the current "
                f"integrates to {integral:.4f} Ah, the counter changes by {change:.4f} Ah; "
                "the files do not belong to one test (or a gap hides a load)"
            )
    return joined
