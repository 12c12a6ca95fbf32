"""The certified engine's choice of branches as it was written before it was compiled:
the oracle of ``tests/test_hot_path_oracles.py`` (a Python loop over the rows, numpy on
each row's runs of admissible cells)."""

from __future__ import annotations

import numpy as np

from socbounds.estimation.certified import F_CLAMPED, F_INCONSISTENT


def select_oracle(self, ok, curves, volts, state, reach, first, rejected):
    """Which branches of each row's preimage are kept: those the surface can reach.

    ``ok`` holds the admissible cells of the noise-inclusive band per row. A branch
    (run of cells) is kept if it meets the band carried from the previous row
    (``state.band``) widened by the surface's reach, and the band carried on is their
    hull within that reach (the surface cannot have moved further).

    If no branch meets it, the sample contradicts the set: either the sample is bad
    (a sensor fault the uncertainty model does not describe) or the set has lost the
    cell. Neither is assumed (:data:`F_INCONSISTENT`): the band restarts from all the
    branches (the voltage is right) while the band before the contradiction is kept
    as ``state.doubt``, widened by the reach every row as for a rejected voltage (the
    voltage is wrong); each row's admissible set is the hull of both. Both stay
    possible while samples meet both (a sample the doubt could explain is no evidence
    that the ones before it were right). The doubt ends when a sample meets it and
    not the band (the band is dropped: the samples it followed were wrong), or when
    it has grown over the whole range (it says nothing any more; the band restarts
    from the sample). A ``rejected`` sample, which admits everything, ends nothing.

    Returns the cell window per row, the flags and, per row, the doubted band's edges
    (``nan`` outside a doubt) that the row's admissible set must include.
    """
    x = self.preimage.x
    rows = ok.shape[0]
    v_lo, v_hi = volts
    vmin, vmax = curves
    top = vmax.max(1)
    pad = np.zeros((rows, 1), dtype=np.int8)
    d = np.diff(np.concatenate([pad, ok.view(np.int8), pad], axis=1), axis=1)
    r_s, c_s = np.nonzero(d == 1)
    _, c_e = np.nonzero(d == -1)
    c_e = c_e - 1
    offsets = np.concatenate([[0], np.cumsum(np.bincount(r_s, minlength=rows))])
    window = np.empty((rows, 2), dtype=np.int64)
    flags = np.zeros(rows, dtype=np.int64)
    held = np.full((rows, 2), np.nan)

    def far(r: int, lo_x: float, hi_x: float) -> bool:
        """Whether row ``r``'s band lies farther from every voltage the surface can
        show inside ``[lo_x, hi_x]`` than the band is wide (a reading off by more
        than the errors it states, not a set a little off the cell)."""
        c0 = int(np.clip(np.searchsorted(x, lo_x, "right") - 1, 0, x.size - 1))
        c1 = int(np.clip(np.searchsorted(x, hi_x, "right") + 1, c0 + 1, x.size))
        distance = max(v_lo[r] - vmax[r, c0:c1].max(), vmin[r, c0:c1].min() - v_hi[r])
        return bool(distance > v_hi[r] - v_lo[r])

    last = x.size - 2
    band, doubt = state.band, state.doubt
    for r in range(rows):
        if first[r]:
            doubt = None
        if doubt is not None:
            doubt = (doubt[0] - reach[r], doubt[1] + reach[r])
        a, b = offsets[r], offsets[r + 1]
        if a == b:  # nothing admissible: the band is above or below the whole range
            cell = last if v_lo[r] > top[r] else 0
            window[r] = cell
            flags[r] = F_CLAMPED
            band = (x[cell], x[cell + 1])
            if doubt is not None:
                flags[r] |= F_INCONSISTENT
                held[r] = doubt
            continue
        starts, ends = c_s[a:b], c_e[a:b]
        if band is None or first[r]:
            s0, e0 = starts.min(), ends.max()
            band = (x[s0], x[e0 + 1])
            window[r] = (s0, e0)
            continue
        lo_x, hi_x = band[0] - reach[r], band[1] + reach[r]
        keep = (x[ends + 1] >= lo_x) & (x[starts] <= hi_x)
        if doubt is not None and not rejected[r]:
            again = (x[ends + 1] >= doubt[0]) & (x[starts] <= doubt[1])
            if again.any() and not keep.any():  # the sample speaks for the doubt
                keep, (lo_x, hi_x), doubt = again, doubt, None
            elif doubt[0] <= x[0] and doubt[1] >= x[-1]:
                # the doubted band holds every stoichiometry: it says nothing any
                # more, and the band restarts from the sample
                keep[:], lo_x, hi_x, doubt = True, x[0], x[-1], None
        if keep.any():
            s0, e0 = starts[keep].min(), ends[keep].max()
            s0 = max(s0, min(int(np.searchsorted(x, lo_x, "right")) - 1, e0))
            e0 = min(e0, max(int(np.searchsorted(x, hi_x, "left")) - 1, s0))
            band = (max(x[s0], lo_x), min(x[e0 + 1], hi_x))
        else:
            flags[r] = F_INCONSISTENT
            if doubt is None and far(r, lo_x, hi_x):
                doubt = (lo_x, hi_x)
            s0, e0 = starts.min(), ends.max()
            band = (x[s0], x[e0 + 1])
        if doubt is not None:
            flags[r] = F_INCONSISTENT
            held[r] = doubt
        window[r] = (s0, e0)
    state.band, state.doubt = band, doubt
    return window, flags, held
