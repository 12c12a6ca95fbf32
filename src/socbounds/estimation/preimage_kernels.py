r"""Compiled scans of the certified engine's preimage (numba).

:class:`~socbounds.estimation.certified.SurfacePreimage` evaluates the voltage model's
extremes ``vmin, vmax`` on a grid of the anode's surface stoichiometry for every sample:
the cathode's points (:func:`cathode_points`) and the voltages at the corners of the
bands (:func:`corner_voltages`) here, the cathode's curve in between by numpy (its own
vectorised function: a table, a built-in curve or a Python function of the user's). Then,
per sample: which runs of cells the voltage band admits and which of them the surface can reach
(:func:`select_branches`, sample after sample), where the band's preimage begins and
ends inside the kept window (:func:`preimage_edges`, a scan from each end that stops at
the first crossing), the gaps between its branches (:func:`preimage_holes`) and the
edges' refinement on the exact curves (:func:`refine_edges`). These run here, so that a
streaming sample costs its arithmetic and not a numpy call per step.

``tests/test_hot_path_oracles.py`` checks each against the numpy form it replaced.
"""

from __future__ import annotations

import numpy as np

from socbounds.jit import compiled


@compiled
def cathode_points(x, gaps, cathode_gaps, n_li, cap_n, cap_p, x_lo, x_hi, edge):  # pragma: no cover
    """The cathode's surface stoichiometry at every point and corner (rows, corners,
    points): ``x_p(x - gap) + gap_p`` with the anode's bulk ``x - gap`` inside
    ``[x_lo, x_hi]`` and the result ``edge`` inside ``[0, 1]``. ``x`` is (1 or rows,
    points), ``gaps`` and ``cathode_gaps`` (rows, corners)."""
    rows, corners = gaps.shape
    points = x.shape[1]
    out = np.empty((rows, corners, points))
    for r in range(rows):
        xr = x[0] if x.shape[0] == 1 else x[r]
        for k in range(corners):
            for j in range(points):
                bulk = min(max(xr[j] - gaps[r, k], x_lo), x_hi)
                xp = (n_li - cap_n * bulk) / cap_p + cathode_gaps[r, k]
                out[r, k, j] = min(max(xp, edge), 1.0 - edge)
    return out


@compiled
def corner_voltages(  # pragma: no cover - compiled (checked against an oracle)
    x, u_n, g_n, xp, u_p, i_lo, i_hi, low, high, vt, r_f, s_p, x_lo, x_hi
):
    """``vmin, vmax`` (rows, points): the SPM voltage's extremes over the corners of the
    current band and the cathode's stoichiometry,
    ``U_p(x_p) - U_n(x) - vt asinh(I / g_p) - (vt asinh(I / g_n) + R_f I)``, at the
    cathode's points ``xp`` and values ``u_p`` (rows, corners, points) of
    :func:`cathode_points`; ``x, u_n, g_n`` (1 or rows, points). Impossible where the
    anode gaps' band ``[low, high]`` puts no bulk inside ``[x_lo, x_hi]``: ``+inf`` and
    ``-inf``."""
    rows, corners, points = xp.shape
    vmin, vmax = np.empty((rows, points)), np.empty((rows, points))
    for r in range(rows):
        q = 0 if x.shape[0] == 1 else r
        for j in range(points):
            if not (x[q, j] - high[r] <= x_hi and x[q, j] - low[r] >= x_lo):
                vmin[r, j], vmax[r, j] = np.inf, -np.inf
                continue
            anode_lo = vt * np.arcsinh(i_lo[r] / g_n[q, j]) + r_f * i_lo[r]
            anode_hi = vt * np.arcsinh(i_hi[r] / g_n[q, j]) + r_f * i_hi[r]
            lo, hi = np.inf, -np.inf
            for k in range(corners):
                c = xp[r, k, j]
                base = u_p[r, k, j] - u_n[q, j]
                g_p = s_p * np.sqrt(c * (1.0 - c))
                for v in (base - vt * np.arcsinh(i_lo[r] / g_p) - anode_lo,
                          base - vt * np.arcsinh(i_hi[r] / g_p) - anode_hi):
                    lo, hi = min(lo, v), max(hi, v)
            vmin[r, j], vmax[r, j] = lo, hi
    return vmin, vmax


@compiled
def preimage_edges(vmin, vmax, v_lo, v_hi, window, x):  # pragma: no cover - compiled
    """Lowest and highest stoichiometry of each band's preimage inside the window.

    ``vmin, vmax`` (rows, grid) on the grid ``x``; ``v_lo, v_hi`` (rows, m) the bands;
    ``window`` (rows, 2) the first and last grid cell searched. A cell admits a voltage
    between its two points' lowest ``vmin`` and highest ``vmax``. The lower edge is the
    first cell whose running highest ``vmax`` (from the window's start) reaches ``v_lo``,
    placed inside it by linear interpolation of ``vmax``; the upper edge likewise from
    the window's end with ``vmin`` and ``v_hi``. Where no point of the window reaches
    ``v_lo`` (the band is above), ``lo`` is the window's top; where none gets below
    ``v_hi``, ``hi`` is its bottom.
    """
    rows, m = v_lo.shape
    cells = x.size - 1
    lo, hi = np.empty((rows, m)), np.empty((rows, m))
    for r in range(rows):
        w0, w1 = window[r, 0], window[r, 1]
        for k in range(m):
            target = v_lo[r, k]
            j, found = cells - 1, False
            for c in range(max(w0, 0), min(w1, cells - 1) + 1):
                if max(vmax[r, c], vmax[r, c + 1]) >= target:
                    j, found = c, True
                    break
            if found:
                a, b = vmax[r, j], vmax[r, j + 1]
                t = 0.0 if a >= target else (target - a) / (b - a if b > a else 1.0)
                t = 0.0 if np.isnan(t) else min(max(t, 0.0), 1.0)
                lo[r, k] = x[j] + t * (x[j + 1] - x[j])
            else:
                lo[r, k] = x[w1 + 1]
            target = v_hi[r, k]
            j, found = 0, False
            for c in range(min(w1, cells - 1), max(w0, 0) - 1, -1):
                if min(vmin[r, c], vmin[r, c + 1]) <= target:
                    j, found = c, True
                    break
            if found:
                a, b = vmin[r, j], vmin[r, j + 1]
                t = 1.0 if b <= target else (target - a) / (b - a if b > a else 1.0)
                t = 1.0 if np.isnan(t) else min(max(t, 0.0), 1.0)
                hi[r, k] = x[j] + t * (x[j + 1] - x[j])
            else:
                hi[r, k] = x[w0]
    return lo, hi


@compiled
def preimage_holes(ok, window, step):  # pragma: no cover - compiled
    """Stoichiometry between separate branches inside each row's window: the cells
    between its first and last admissible one (``ok``, rows x cells) that are not
    admissible, times ``step``."""
    rows = ok.shape[0]
    out = np.zeros(rows)
    for r in range(rows):
        count, first, last = 0, -1, -1
        for c in range(window[r, 0], window[r, 1] + 1):
            if ok[r, c]:
                count += 1
                if first < 0:
                    first = c
                last = c
        if count > 0:
            out[r] = (last - first + 1 - count) * step
    return out


@compiled
def refine_cells(x, lo, hi):  # pragma: no cover - compiled
    """The grid cell holding each lower and upper edge: ``(rows, 2)``."""
    cells = np.empty((lo.size, 2), dtype=np.int64)
    top = x.size - 2
    for r in range(lo.size):
        cells[r, 0] = min(max(np.searchsorted(x, lo[r], side="right") - 1, 0), top)
        cells[r, 1] = min(max(np.searchsorted(x, hi[r], side="left") - 1, 0), top)
    return cells


@compiled
def refine_edges(x, cells, sub, vmax_lo, vmin_hi, v_lo, v_hi, lo, hi):  # pragma: no cover
    """The edges moved out to the last sub-point before the crossing (lower) or the first
    after it (upper), where they lie strictly inside their cell: ``sub`` (rows, 2, points)
    the cells' sub-points, ``vmax_lo`` and ``vmin_hi`` (rows, points) the curves there."""
    rows, points = vmax_lo.shape
    last = points - 1
    out_lo, out_hi = lo.copy(), hi.copy()
    for r in range(rows):
        j = cells[r, 0]
        if x[j] < lo[r] < x[j + 1]:
            first = last
            for p in range(points):
                if vmax_lo[r, p] >= v_lo[r]:
                    first = p
                    break
            out_lo[r] = min(sub[r, 0, max(first - 1, 0)], lo[r])
        j = cells[r, 1]
        if x[j] < hi[r] < x[j + 1]:
            end = 0
            for p in range(last, -1, -1):
                if vmin_hi[r, p] <= v_hi[r]:
                    end = p
                    break
            out_hi[r] = max(sub[r, 1, min(end + 1, last)], hi[r])
    return out_lo, out_hi


@compiled
def _far(r, lo_x, hi_x, x, vmin, vmax, v_lo, v_hi):  # pragma: no cover - compiled
    """Whether row ``r``'s band lies farther from every voltage the surface can show
    inside ``[lo_x, hi_x]`` than the band is wide."""
    c0 = min(max(np.searchsorted(x, lo_x, side="right") - 1, 0), x.size - 1)
    c1 = min(max(np.searchsorted(x, hi_x, side="right") + 1, c0 + 1), x.size)
    distance = max(v_lo[r] - vmax[r, c0:c1].max(), vmin[r, c0:c1].min() - v_hi[r])
    return distance > v_hi[r] - v_lo[r]


@compiled
def _meets(starts, ends, count, x, lo_x, hi_x, keep):  # pragma: no cover - compiled
    """Which of the ``count`` runs of cells meet ``[lo_x, hi_x]`` (into ``keep``); any."""
    anything = False
    for k in range(count):
        keep[k] = x[ends[k] + 1] >= lo_x and x[starts[k]] <= hi_x
        anything |= keep[k]
    return anything


@compiled
def select_branches(  # pragma: no cover - compiled (checked against an oracle)
    ok, vmin, vmax, v_lo, v_hi, x, reach, first, rejected, band, doubt, clamped_flag,
    inconsistent_flag,
):
    """The certified preimage's branches kept per row, sample after sample (the rules of
    ``CertifiedEngine._select``, whose docstring has them); ``band`` and ``doubt`` (nan:
    none) are the state before the first row. Returns the cell window per row, the flags,
    the doubted band per row (nan outside a doubt) and the state after the last row."""
    rows, cells = ok.shape
    window = np.empty((rows, 2), dtype=np.int64)
    flags = np.zeros(rows, dtype=np.int64)
    held = np.full((rows, 2), np.nan)
    starts, ends = np.empty(cells, dtype=np.int64), np.empty(cells, dtype=np.int64)
    keep, again = np.empty(cells, dtype=np.bool_), np.empty(cells, dtype=np.bool_)
    has_band, band_lo, band_hi = not np.isnan(band[0]), band[0], band[1]
    in_doubt, doubt_lo, doubt_hi = not np.isnan(doubt[0]), doubt[0], doubt[1]
    last = x.size - 2
    for r in range(rows):
        if first[r]:
            in_doubt = False
        if in_doubt:
            doubt_lo, doubt_hi = doubt_lo - reach[r], doubt_hi + reach[r]
        # the runs of admissible cells (the branches)
        count, inside = 0, False
        for j in range(cells):
            if ok[r, j] and not inside:
                starts[count], inside = j, True
            elif not ok[r, j] and inside:
                ends[count], inside = j - 1, False
                count += 1
        if inside:
            ends[count] = cells - 1
            count += 1
        if count == 0:  # nothing admissible: the band is above or below the whole range
            cell = last if v_lo[r] > vmax[r].max() else 0
            window[r, 0] = window[r, 1] = cell
            flags[r] = clamped_flag
            has_band, band_lo, band_hi = True, x[cell], x[cell + 1]
            if in_doubt:
                flags[r] |= inconsistent_flag
                held[r, 0], held[r, 1] = doubt_lo, doubt_hi
            continue
        if not has_band or first[r]:
            s0, e0 = starts[0], ends[count - 1]
            has_band, band_lo, band_hi = True, x[s0], x[e0 + 1]
            window[r, 0], window[r, 1] = s0, e0
            continue
        lo_x, hi_x = band_lo - reach[r], band_hi + reach[r]
        kept = _meets(starts, ends, count, x, lo_x, hi_x, keep)
        if in_doubt and not rejected[r]:
            if _meets(starts, ends, count, x, doubt_lo, doubt_hi, again) and not kept:
                # the sample speaks for the doubt
                keep[:count] = again[:count]
                kept, lo_x, hi_x, in_doubt = True, doubt_lo, doubt_hi, False
            elif doubt_lo <= x[0] and doubt_hi >= x[-1]:
                # the doubted band holds every stoichiometry: it says nothing any more,
                # and the band restarts from the sample
                keep[:count] = True
                kept, lo_x, hi_x, in_doubt = True, x[0], x[-1], False
        if kept:
            s0, e0 = -1, -1
            for k in range(count):
                if keep[k]:
                    if s0 < 0:
                        s0 = starts[k]
                    e0 = ends[k]
            s0 = max(s0, min(np.searchsorted(x, lo_x, side="right") - 1, e0))
            e0 = min(e0, max(np.searchsorted(x, hi_x, side="left") - 1, s0))
            has_band, band_lo, band_hi = True, max(x[s0], lo_x), min(x[e0 + 1], hi_x)
        else:
            flags[r] = inconsistent_flag
            if not in_doubt and _far(r, lo_x, hi_x, x, vmin, vmax, v_lo, v_hi):
                in_doubt, doubt_lo, doubt_hi = True, lo_x, hi_x
            s0, e0 = starts[0], ends[count - 1]
            has_band, band_lo, band_hi = True, x[s0], x[e0 + 1]
        if in_doubt:
            flags[r] = inconsistent_flag
            held[r, 0], held[r, 1] = doubt_lo, doubt_hi
        window[r, 0], window[r, 1] = s0, e0
    band_out = np.array([band_lo, band_hi]) if has_band else np.full(2, np.nan)
    doubt_out = np.array([doubt_lo, doubt_hi]) if in_doubt else np.full(2, np.nan)
    return window, flags, held, band_out, doubt_out
