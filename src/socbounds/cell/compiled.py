r"""The reduced model's output map and its inversion, compiled (numba).

:meth:`~socbounds.cell.reduced.ReducedModel.phi` inverts ``V = h(c_ss_n, I)`` per
sample by a safeguarded Newton iteration inside a shrinking bracket
(``docs/model.md`` §6). Vectorised, each iteration is a dozen numpy calls over the
samples not yet converged: on one sample (a streaming update) that is call overhead,
not arithmetic. Here each sample iterates on its own in compiled code, with the same
steps: the bracket of the stoichiometry range, the start from the open-circuit curve
corrected once for the overpotentials, Newton steps that stay inside the bracket (a
bisection otherwise), ``|h - V| < tol`` to stop, and the range's edge where ``V`` is
not attainable.

The curves are the cell's own: a table (linear interpolation, the slope of its
segment) or a built-in analytic curve, whose numpy function numba compiles as it
stands (:data:`ANALYTIC`: one source for numpy, PyBaMM and this kernel). A curve of
another kind (a Python function of the user's) cannot be compiled (:func:`curve_code`
says so): the reduced model then evaluates the curves with numpy and takes the
iteration's start and steps from here (:func:`starts`, :func:`newton_steps`), the same
functions :func:`invert` runs, so that the iteration is written once.

numba is imported with this module, which the reduced model imports on first use;
the machine code is cached on disk (:mod:`socbounds.jit`, which also says when a cache
goes stale).
"""

from __future__ import annotations

import numpy as np

from socbounds.cell import electrochemistry, ocp
from socbounds.jit import compiled

#: kinds of curve: a table, then the built-in analytic curves
TABLE, GRAPHITE, LFP, NCA = 0, 1, 2, 3

_graphite = compiled(ocp._graphite)
_graphite_slope = compiled(ocp._graphite_slope)
_lfp = compiled(ocp._lfp)
_lfp_slope = compiled(ocp._lfp_slope)
_nca = compiled(ocp._nca)
_nca_slope = compiled(ocp._nca_slope)
#: a Butler-Volmer overpotential and its slope in ``x``, numpy's function compiled
_eta = compiled(electrochemistry._overpotential_and_slope)
#: the terminal voltage and its slope from those values, numpy's function compiled
_combine = compiled(electrochemistry._voltage_and_slope_from)

#: the built-in curves the kernel compiles, by their functions (a curve unpickled in
#: another process, a Dask worker's, is another object with the same functions)
ANALYTIC = {(ocp._graphite, ocp._graphite_slope): GRAPHITE, (ocp._lfp, ocp._lfp_slope): LFP,
            (ocp._nca, ocp._nca_slope): NCA}


def curve_code(curve: ocp.OCP) -> tuple[int, np.ndarray, np.ndarray, np.ndarray] | None:
    """``(kind, table x, table U, segment slopes)`` of a curve, or None if not compiled."""
    empty = np.zeros(1)
    # the exact types: a subclass may compute otherwise than the fields say
    if type(curve) is ocp.TabulatedOCP:
        return (TABLE, np.ascontiguousarray(curve.stoichiometry),
                np.ascontiguousarray(curve.potential), np.ascontiguousarray(curve._slopes))
    if type(curve) is ocp.AnalyticOCP:
        kind = ANALYTIC.get((curve.function, curve.derivative_function))
        if kind is not None:
            return kind, empty, empty, empty
    return None


@compiled
def _curve_value(kind, x, tx, tu):  # pragma: no cover - compiled
    """``U(x)`` of a curve."""
    if kind == TABLE:
        return np.interp(x, tx, tu)
    if kind == GRAPHITE:
        return _graphite(x)
    if kind == LFP:
        return _lfp(x)
    return _nca(x)


@compiled
def _curve(kind, x, tx, tu, ts):  # pragma: no cover - compiled
    """``U(x)`` and ``dU/dx`` of a curve."""
    if kind == TABLE:
        j = np.searchsorted(tx, x, side="right") - 1
        slope = ts[min(max(j, 0), ts.size - 1)]
    elif kind == GRAPHITE:
        slope = _graphite_slope(x)
    elif kind == LFP:
        slope = _lfp_slope(x)
    else:
        slope = _nca_slope(x)
    return _curve_value(kind, x, tx, tu), slope


@compiled(inline="always")
def _terminal(c, current, cell, n_curve, p_curve):  # pragma: no cover - compiled
    """``h(c, I)`` of one point."""
    c_max, n_li, cap_n, cap_p, r_f, s_n, s_p, vt = cell[:8]
    x = c / c_max
    xp = (n_li - cap_n * x) / cap_p
    eta_n = _eta(vt, s_n, 1.0, x, current)[0]
    eta_p = _eta(vt, s_p, -1.0, xp, current)[0]
    u_n = _curve_value(n_curve[0], x, n_curve[1], n_curve[2])
    u_p = _curve_value(p_curve[0], xp, p_curve[1], p_curve[2])
    return _combine(u_p, 0.0, u_n, 0.0, eta_n, 0.0, eta_p, 0.0, r_f, current, 0.0)[0]


@compiled
def voltages(c, current, cell, n_curve, p_curve):  # pragma: no cover - compiled
    """``h(c, I)`` per sample of the reduced model (``ReducedModel.h``), ``c`` and
    ``current`` of one size."""
    out = np.empty(c.size)
    for k in range(c.size):
        out[k] = _terminal(c[k], current[k], cell, n_curve, p_curve)
    return out


@compiled
def voltages_rows(c, current, cell, n_curve, p_curve):  # pragma: no cover - compiled
    """``h(c, I)`` at points ``c`` (rows, points), each row at its own current (rows,)."""
    out = np.empty(c.shape)
    for r in range(c.shape[0]):
        for k in range(c.shape[1]):
            out[r, k] = _terminal(c[r, k], current[r], cell, n_curve, p_curve)
    return out


@compiled
def _voltage(c, current, cell, n_curve, p_curve):  # pragma: no cover - compiled
    """``h(c, I)`` and ``dh/dx_n`` of the reduced model (``voltage_and_slope``)."""
    c_max, n_li, cap_n, cap_p, r_f, s_n, s_p, vt, dxp_dxn = cell
    x = c / c_max
    xp = (n_li - cap_n * x) / cap_p
    eta_n, deta_n = _eta(vt, s_n, 1.0, x, current)
    eta_p, deta_p = _eta(vt, s_p, -1.0, xp, current)
    u_n, du_n = _curve(n_curve[0], x, n_curve[1], n_curve[2], n_curve[3])
    u_p, du_p = _curve(p_curve[0], xp, p_curve[1], p_curve[2], p_curve[3])
    return _combine(u_p, du_p, u_n, du_n, eta_n, deta_n, eta_p, deta_p, r_f, current, dxp_dxn)


@compiled(inline="always")
def _begin(v, i, v_lo, v_hi, cell, ocv, ocv_x, lo, hi):  # pragma: no cover - compiled
    """The clamp test and the iteration's start: ``(clamped, c)``, the range's nearer end
    ``lo`` or ``hi`` where ``V`` lies outside ``[v_lo, v_hi]``, else the open-circuit
    curve's point, corrected once for the overpotentials, inside ``[lo, hi]``."""
    if v < v_lo:
        return True, lo
    if v > v_hi:
        return True, hi
    c_max, n_li, cap_n, cap_p, r_f, s_n, s_p, vt = cell[:8]
    x = np.interp(v + r_f * i, ocv, ocv_x)
    xp = (n_li - cap_n * x) / cap_p
    eta_n = _eta(vt, s_n, 1.0, x, i)[0]
    eta_p = _eta(vt, s_p, -1.0, xp, i)[0]
    return False, min(max(np.interp(v + r_f * i - eta_p + eta_n, ocv, ocv_x) * c_max, lo), hi)


@compiled(inline="always")
def _newton(c, lo, hi, f, slope, c_max):  # pragma: no cover - compiled
    """One safeguarded Newton step from ``c`` where ``h(c) - V = f``: the bracket
    shrinks to the side of the root, and a step that leaves it is a bisection."""
    if f < 0:
        lo = c
    else:
        hi = c
    step = c - f * c_max / slope
    return (step if lo < step < hi else 0.5 * (lo + hi)), lo, hi


@compiled
def invert(  # pragma: no cover - compiled (checked against the numpy oracle)
    voltage, current, cell, window, n_curve, p_curve, ocv, ocv_x, tol, iterations
):
    """``phi(V, I)`` and the clamping per sample (see the module docstring).

    ``cell`` holds ``(c_max_n, n_Li, anode capacity, cathode capacity, R_f, s_n, s_p,
    RT/F, dx_p/dx_n)``, ``window`` the anode stoichiometry range, ``ocv, ocv_x`` the
    open-circuit curve on a grid of the range (increasing), ``*_curve`` the curves'
    codes (:func:`curve_code`).
    """
    c_max = cell[0]
    size = voltage.size
    out = np.empty(size)
    clamped = np.zeros(size, dtype=np.bool_)
    for k in range(size):
        v, i = voltage[k], current[k]
        lo, hi = window[0] * c_max, window[1] * c_max
        # the clamp test needs the range's end values only (not their slopes)
        v_lo = _terminal(lo, i, cell, n_curve, p_curve)
        v_hi = _terminal(hi, i, cell, n_curve, p_curve)
        clamped[k], c = _begin(v, i, v_lo, v_hi, cell, ocv, ocv_x, lo, hi)
        if clamped[k]:
            out[k] = c
            continue
        for _ in range(iterations):
            h, slope = _voltage(c, i, cell, n_curve, p_curve)
            f = h - v
            if not abs(f) >= tol:
                break
            c, lo, hi = _newton(c, lo, hi, f, slope, c_max)
        out[k] = c
    return out, clamped


@compiled
def starts(voltage, current, v_lo, v_hi, cell, window, ocv, ocv_x):  # pragma: no cover
    """:func:`invert`'s bracket, clamping and start per sample, for curves it does not
    compile (their values ``v_lo, v_hi`` at the window's ends come from numpy):
    ``c, lo, hi, clamped``."""
    c_max = cell[0]
    size = voltage.size
    c, lo, hi = np.empty(size), np.full(size, window[0] * c_max), np.full(size, window[1] * c_max)
    clamped = np.zeros(size, dtype=np.bool_)
    for k in range(size):
        clamped[k], c[k] = _begin(voltage[k], current[k], v_lo[k], v_hi[k], cell, ocv, ocv_x,
                                  lo[k], hi[k])
    return c, lo, hi, clamped


@compiled
def newton_steps(c, lo, hi, f, slope, c_max):  # pragma: no cover - compiled
    """:func:`invert`'s Newton step on many samples at once (in place), for curves it does
    not compile (``f = h - V`` and the slope from numpy)."""
    for k in range(c.size):
        c[k], lo[k], hi[k] = _newton(c[k], lo[k], hi[k], f[k], slope[k], c_max)
