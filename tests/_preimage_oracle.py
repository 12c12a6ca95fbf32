"""The certified preimage's scans as they were written before they were compiled: the
oracles of ``tests/test_hot_path_oracles.py`` (the choice of branches a Python loop over
the rows with numpy on each row's runs of admissible cells; the curves, edges, holes
and refinement vectorised over the rows)."""

from __future__ import annotations

import numpy as np

from socbounds.cell.reduced import STOICHIOMETRY_EDGE
from socbounds.estimation.certified import F_CLAMPED, F_INCONSISTENT, REFINE


def select_oracle(self, ok, curves, volts, state, reach, first, rejected):
    """``CertifiedEngine._select`` as it was: a Python loop over the rows."""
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


def edges_oracle(self, vmin, vmax, v_lo, v_hi, window):
    """``SurfacePreimage.edges`` as it was: vectorised over the rows."""
    with np.errstate(invalid="ignore"):  # +-inf where a point is impossible
        return _edges(self, vmin, vmax, v_lo, v_hi, window)


def _edges(self, vmin, vmax, v_lo, v_hi, window):
    x = self.x
    cells = np.arange(x.size - 1)
    inside = (cells[None, :] >= window[:, :1]) & (cells[None, :] <= window[:, 1:])
    cmax = np.where(inside, np.maximum(vmax[:, :-1], vmax[:, 1:]), -np.inf)
    cmin = np.where(inside, np.minimum(vmin[:, :-1], vmin[:, 1:]), np.inf)
    run_max = np.maximum.accumulate(cmax, axis=1)  # nondecreasing
    run_min = np.minimum.accumulate(cmin[:, ::-1], axis=1)  # nondecreasing, reversed
    rows = np.arange(v_lo.shape[0])[:, None]
    ncell = cells.size
    first = (run_max[:, None, :] < v_lo[:, :, None]).sum(-1)  # (rows, m)
    found = first < ncell
    j = np.minimum(first, ncell - 1)
    a, b = vmax[rows, j], vmax[rows, j + 1]
    t = np.where(a >= v_lo, 0.0, (v_lo - a) / np.where(b > a, b - a, 1.0))
    t = np.where(np.isnan(t), 0.0, t)  # an impossible point (-inf): the cell's start
    lo = np.where(found, x[j] + np.clip(t, 0.0, 1.0) * (x[j + 1] - x[j]),
                  x[window[:, 1:] + 1])
    back = (run_min[:, None, :] > v_hi[:, :, None]).sum(-1)
    found = back < ncell
    j = np.maximum(ncell - 1 - back, 0)
    a, b = vmin[rows, j], vmin[rows, j + 1]
    t = np.where(b <= v_hi, 1.0, (v_hi - a) / np.where(b > a, b - a, 1.0))
    t = np.where(np.isnan(t), 1.0, t)  # an impossible point (+inf): the cell's end
    hi = np.where(found, x[j] + np.clip(t, 0.0, 1.0) * (x[j + 1] - x[j]), x[window[:, :1]])
    return lo, hi


def refine_oracle(self, bands, v_lo, v_hi, lo, hi):
    """``SurfacePreimage.refine`` as it was: each edge's cell resampled in numpy."""
    i_lo, i_hi, gap_lo, gap_hi, *cathode = bands
    cathode_lo, cathode_hi = cathode if cathode else (None, None)
    x = self.x
    step = x[1] - x[0]
    t = np.linspace(0.0, 1.0, REFINE + 1)[None, :]
    out = []
    for edge, v, lower in ((lo, v_lo, True), (hi, v_hi, False)):
        j = np.clip(np.searchsorted(x, edge, "right") - 1, 0, x.size - 2)
        if not lower:
            j = np.clip(np.searchsorted(x, edge, "left") - 1, 0, x.size - 2)
        sub = x[j][:, None] + t * step
        vmin, vmax = self.curves(i_lo, i_hi, gap_lo, gap_hi, cathode_lo, cathode_hi, x=sub)
        if lower:
            ok = vmax >= v[:, None]
            first = np.where(ok.any(1), ok.argmax(1), REFINE)
            new = sub[np.arange(sub.shape[0]), np.maximum(first - 1, 0)]
            # the edge came from this cell only if it lies inside it
            out.append(np.where((edge > x[j]) & (edge < x[j + 1]), np.minimum(new, edge),
                                edge))
        else:
            ok = vmin <= v[:, None]
            last = np.where(ok.any(1), REFINE - ok[:, ::-1].argmax(1), 0)
            new = sub[np.arange(sub.shape[0]), np.minimum(last + 1, REFINE)]
            out.append(np.where((edge > x[j]) & (edge < x[j + 1]), np.maximum(new, edge),
                                edge))
    return out[0], out[1]


def holes_oracle(self, vmin, vmax, v_lo, v_hi, window) -> np.ndarray:
    """Stoichiometry between separate branches of the kept window, per row [mol/m^3].

    Judged on the deterministic band at the measured voltage: the gaps its
    admissible cells leave inside the kept window, where the band of admissible
    surface concentrations covers branches the voltage cannot tell apart.
    """
    ok = self.preimage.admissible(vmin, vmax, v_lo, v_hi)
    cells = np.arange(ok.shape[1])
    ok &= (cells[None, :] >= window[:, :1]) & (cells[None, :] <= window[:, 1:])
    count = ok.sum(1)
    first = ok.argmax(1)
    last = ok.shape[1] - 1 - ok[:, ::-1].argmax(1)
    step = self.preimage.x[1] - self.preimage.x[0]
    gaps = np.where(count > 0, (last - first + 1 - count) * step, 0.0)
    return gaps * self.cell.c_max_n


def curves_oracle(self, i_lo, i_hi, gap_lo, gap_hi, cathode_lo=None, cathode_hi=None, x=None):
    """``SurfacePreimage.curves`` as it was: vectorised over the rows and points."""
    cell = self.cell
    if x is None:
        x, u_n, g_n = self.x[None, :], self.u_n[None, :], self.g_n[None, :]
    else:
        u_n, g_n = cell.ocp_n(x), self.s_n * np.sqrt(x * (1.0 - x))
    vmin = np.full((i_lo.size, x.shape[1]), np.inf)
    vmax = np.full_like(vmin, -np.inf)
    anode = [self.vt * np.arcsinh(cur[:, None] / g_n) + cell.R_f * cur[:, None]
             for cur in (i_lo, i_hi)]
    x_lo, x_hi = self.reduced.x_n_range
    zero = np.zeros_like(gap_lo)
    if cathode_lo is None or cathode_hi is None:
        cathode_lo = cathode_hi = zero
    # the cathode's stoichiometry grows with either gap: its range over both bands
    # is spanned by the two where they are low together and high together
    corners = ((zero, zero),) if self.tied else ((gap_lo, cathode_lo), (gap_hi, cathode_hi))
    # a surface no anode gap of the band puts inside the range (its bulk would put
    # the cathode outside its own) is impossible; where one does, a corner beyond the
    # range stands at the range's end, inside the band (its cathode gap is free)
    low, high = corners[0][0][:, None], corners[-1][0][:, None]
    valid = (x - high <= x_hi) & (x - low >= x_lo)
    for gap, gap_p in corners:
        xb = x - gap[:, None]
        xp = (cell.n_Li - cell.anode_capacity * np.clip(xb, x_lo, x_hi)) \
            / cell.cathode_capacity + gap_p[:, None]
        xp = np.clip(xp, STOICHIOMETRY_EDGE, 1.0 - STOICHIOMETRY_EDGE)
        base = cell.ocp_p(xp) - u_n
        g_p = self.s_p * np.sqrt(xp * (1.0 - xp))
        for cur, neg in zip((i_lo, i_hi), anode, strict=True):
            v = base - self.vt * np.arcsinh(cur[:, None] / g_p) - neg
            np.minimum(vmin, v, out=vmin)
            np.maximum(vmax, v, out=vmax)
    return np.where(valid, vmin, np.inf), np.where(valid, vmax, -np.inf)
