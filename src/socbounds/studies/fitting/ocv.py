r"""The open-circuit part of a fit: stoichiometry windows, capacities and the cathode OCP.

Input: a low-rate OCV test (C/20 from full to ``V_min``, then back up), current
positive on discharge.

**Which branch.** The discharge branch is the OCV: an SPM has one OCV curve, and a
cell with hysteresis has two. The pulse test's rest voltages, relaxed after
discharges, lie on the discharge branch (the fit reports how closely: the *rest
check*, on the test's own charge counter and with its charge axis aligned to this
test's, :mod:`socbounds.studies.fitting.uncertainty`), so the discharge branch is
the OCV of a cell that is being discharged, as on a drive cycle. The charge branch
is used only to report the hysteresis (its mean gap above the discharge branch).
A drive with long charging would read high.

**Pseudo-OCV.** ``U(Q) = V(Q) + eta(Q)`` with ``Q`` the charge discharged since the
start of the discharge and ``eta`` the model's instantaneous overpotential (film
resistance and charge transfer) at the test's current, once the pulses are fitted
(0 before). The slow (diffusion) polarisation of the low-rate test stays in it.

**Windows (stage 1).** With literature OCPs (the template's: graphite of Chen 2020,
NCA of Kim 2011), ``x(Q) = x100 - Q/Q_n``, ``y(Q) = y100 + Q/Q_p`` and
``U_p(y) - U_n(x)`` fitted by least squares to the pseudo-OCV between
:data:`FIT_RANGE` of the test's capacity (the first part is the hysteresis
transition from the charge branch, the last the steep end). The anode's staging
features anchor ``x100`` and ``Q_n``.

**Cathode OCP (stage 2).** With those windows, the cathode OCP is what makes the
model reproduce the pseudo-OCV: ``U_p(y(Q)) = U(Q) + U_n(x(Q))``, smoothed, on the
whole window; the first part (above ``FIT_RANGE[0]``) is bridged monotonically
(PCHIP) from ``V_max`` at ``Q = 0``, and the end is ``V_min`` at ``Q = Q_C20``:
the test starts from a CC-CV charge to ``V_max`` tapered to a small current (the
open-circuit state of ``V_max``) and ends at ``V_min`` at a low rate, so the fitted
cell's OCV runs from ``V_max`` to ``V_min`` over exactly ``Q_C20`` and its cell SOC
(0 % at ``V_min``, 100 % at ``V_max``, linear in charge) is ``1 - Q/Q_C20``. Outside
the window the literature shape continues the table (continuously). The table
must not increase with stoichiometry; a rise (noise) is levelled and reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from socbounds.cell.ocp import OCP, TabulatedOCP
from socbounds.cell.parameters import FARADAY, CellParameters
from socbounds.errors import InputError
from socbounds.signals.measurement import Measurement
from socbounds.signals.plausibility import counted_charge

#: fraction of the test's capacity where stage 1 fits (hysteresis transition and the
#: steep end excluded)
FIT_RANGE = (0.1, 0.95)
#: a branch is where |I| exceeds this fraction of the largest |I| of the record
BRANCH_THRESHOLD = 0.5
#: points of the cathode table inside the window, and outside it on each side
#: a current below this fraction of a record's largest is a rest (a sensor reads a few
#: mA at rest)
REST_FRACTION = 1e-3
#: the OCV test's discharge must end within this of V_min, and its first rest may not
#: lie more than ``LIMIT_ABOVE`` above V_max [V] (a C/20 test runs to its limits; a rest
#: after a charge to V_max relaxes below it, an LFP cell's by 0.1-0.2 V)
LIMIT_TOLERANCE = 0.1
LIMIT_ABOVE = 0.03
#: a charge branch that puts back at least ``FULL_CHARGE`` of the discharge ran to V_max:
#: its top may not lie more than ``CHARGE_TOP`` below it [V] (a C/20 charge stops there)
FULL_CHARGE = 0.95
CHARGE_TOP = 0.05
#: a charge branch that puts back more than this times the discharge's charge says the
#: discharge did not start full (coulombic losses are a fraction of a percent)
CHARGE_EXCESS = 1.05
TABLE_POINTS = 801
EXTENSION_POINTS = 80
#: highest anode stoichiometry allowed at full charge (a graphite anode is never full)
X100_MAX = 0.98


@dataclass(frozen=True)
class Branch:
    """One branch of the OCV test: charge ``Q`` [Ah] discharged since the discharge began."""

    charge: np.ndarray
    voltage: np.ndarray
    current: np.ndarray


@dataclass(frozen=True)
class OCVTest:
    """The OCV test, split into its branches.

    Attributes
    ----------
    discharge, charge : Branch
        The branches (``charge`` may be None); ``Q`` counts from the start of the
        discharge on both.
    capacity : float
        ``Q_C20``: the charge of the discharge branch [Ah].
    start : int
        The discharge's first sample in the test's record.
    """

    discharge: Branch
    charge: Branch | None
    capacity: float
    start: int = 0


def at_rest(current: np.ndarray) -> np.ndarray:
    """Where a record's current is a rest: below :data:`REST_FRACTION` of its largest."""
    return np.abs(current) <= REST_FRACTION * max(float(np.max(np.abs(current))), 1e-12)


def check_limits(meas: Measurement, test: OCVTest, v_min: float, v_max: float) -> None:
    """The OCV test against the cell's voltage limits: its discharge runs from a full
    charge to ``v_min`` (its capacity and the OCV's ends come from it).

    Raises
    ------
    InputError
        If the discharge ends more than :data:`LIMIT_TOLERANCE` away from ``v_min`` (the
        test stopped early, or ``v_min`` is not the test's), the rest before it lies
        more than :data:`LIMIT_ABOVE` above ``v_max``, or a full charge after it stops
        more than :data:`CHARGE_TOP` below ``v_max``.
    """
    end, low = float(test.discharge.voltage[-1]), float(test.discharge.voltage.min())
    if end > v_min + LIMIT_TOLERANCE:
        raise InputError(
            f"OCV test {meas.name!r}: its discharge ends at {end:.3f} V, {end - v_min:.2f} V "
            f"above the lower limit {v_min:g} V (--v-min): a C/20 test must run to the "
            "lower limit (the capacity and the OCV's low end come from it); give the "
            "limit it ran to as --v-min if that was it")
    if low < v_min - LIMIT_TOLERANCE:
        raise InputError(
            f"OCV test {meas.name!r}: its discharge goes down to {low:.3f} V, "
            f"{v_min - low:.2f} V below the lower limit {v_min:g} V (--v-min): give the "
            "limit the test ran to as --v-min")
    if test.charge is not None:
        charged = float(test.charge.charge[0] - test.charge.charge[-1])
        if charged > CHARGE_EXCESS * test.capacity:
            raise InputError(
                f"OCV test {meas.name!r}: its charge put back {charged:.4g} Ah, more than its "
                f"discharge took ({test.capacity:.4g} Ah): the discharge did not start from "
                f"a full charge to {v_max:g} V (--v-max); the test must start full")
        top = float(test.charge.voltage.max())
        if charged >= FULL_CHARGE * test.capacity and top < v_max - CHARGE_TOP:
            raise InputError(
                f"OCV test {meas.name!r}: its full charge stops at {top:.3f} V, "
                f"{v_max - top:.2f} V below the upper limit {v_max:g} V (--v-max): give the "
                "limit the cell was charged to as --v-max")
    rest = meas.voltage[:test.start][at_rest(meas.current)[:test.start]]
    if rest.size and float(rest[-1]) > v_max + LIMIT_ABOVE:
        raise InputError(
            f"OCV test {meas.name!r}: it rests at {float(rest[-1]):.3f} V before its "
            f"discharge, above the upper limit {v_max:g} V (--v-max): give the limit the "
            "cell was charged to as --v-max")


def _blocks(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[0::2], edges[1::2], strict=True))


def split_ocv_test(meas: Measurement) -> OCVTest:
    """The discharge (and charge) branch of a low-rate OCV test.

    The discharge branch is the longest run of samples with a discharge current
    above :data:`BRANCH_THRESHOLD` of the largest; the charge branch the longest such
    run of charge after it. ``Q`` integrates the held current (sample ``k``'s
    current over ``(t_{k-1}, t_k]``).
    """
    i = meas.current
    scale = float(np.max(np.abs(i)))
    if scale == 0:
        raise InputError(f"OCV test {meas.name!r} has no current")
    dis = _blocks(i > BRANCH_THRESHOLD * scale)
    if not dis:
        raise InputError(f"OCV test {meas.name!r} has no discharge (positive current)")
    a, b = max(dis, key=lambda ab: ab[1] - ab[0])
    if b - a < 20:
        raise InputError(f"OCV test {meas.name!r}: its discharge has only {b - a} samples "
                         "(is it the pulse test? --ocv takes the low-rate, C/20, test)")
    cumulative = counted_charge(meas.time, i)
    q = cumulative - (cumulative[a - 1] if a > 0 else 0.0)
    discharge = Branch(q[a:b], meas.voltage[a:b], i[a:b])
    capacity = float(q[b - 1])
    charge = None
    ch = [ab for ab in _blocks(i < -BRANCH_THRESHOLD * scale) if ab[0] >= b]
    if ch:
        c, d = max(ch, key=lambda ab: ab[1] - ab[0])
        charge = Branch(q[c:d], meas.voltage[c:d], i[c:d])
    return OCVTest(discharge, charge, capacity, int(a))


@dataclass(frozen=True)
class Windows:
    """Stoichiometry windows: anode ``x100`` at full, cathode ``y100``, and the
    charge per unit stoichiometry of each electrode, ``Q_n``, ``Q_p`` [Ah]."""

    x100: float
    Q_n: float
    y100: float
    Q_p: float

    def x(self, q: np.ndarray) -> np.ndarray:
        return self.x100 - np.asarray(q) / self.Q_n

    def y(self, q: np.ndarray) -> np.ndarray:
        return self.y100 + np.asarray(q) / self.Q_p

    def as_array(self) -> np.ndarray:
        return np.array([self.x100, self.Q_n, self.y100, self.Q_p])


@dataclass(frozen=True)
class WindowFit:
    """Stage 1: windows with literature OCPs, and the least-squares problem behind them."""

    windows: Windows
    residual: np.ndarray
    jacobian: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    charge: np.ndarray


def _literature_ocv(p: np.ndarray, q: np.ndarray, ocp_n: OCP, ocp_p: OCP) -> np.ndarray:
    w = Windows(*p)
    x = np.clip(w.x(q), 1e-6, 1.0)
    y = np.clip(w.y(q), 1e-6, 1.0)
    return ocp_p(y) - ocp_n(x)


def fit_windows(
    test: OCVTest, pseudo_ocv: np.ndarray, ocp_n: OCP, ocp_p: OCP
) -> WindowFit:
    """Stage 1 (see the module notes): multi-start least squares on a coarse grid."""
    q_all = test.discharge.charge
    cap = test.capacity
    sel = (q_all > FIT_RANGE[0] * cap) & (q_all < FIT_RANGE[1] * cap)
    q, u = q_all[sel], pseudo_ocv[sel]
    if q.size < 20:
        raise InputError(f"the OCV test has only {q.size} samples in its central range")

    def residual(p: np.ndarray) -> np.ndarray:
        return _literature_ocv(p, q, ocp_n, ocp_p) - u

    lower = np.array([0.3, cap, 1e-3, cap])
    upper = np.array([X100_MAX, 5.0 * cap, 0.95, 5.0 * cap])
    best = None
    for x100 in (0.7, 0.8, 0.9, 0.97):
        for y100 in (0.1, 0.25, 0.4, 0.55):
            for ratio in (1.15, 1.5):
                start = np.array([x100, ratio * cap, y100, ratio * cap])
                if not np.isfinite(residual(start)).all():
                    continue
                r = least_squares(residual, start, bounds=(lower, upper), x_scale="jac")
                if np.isfinite(r.cost) and (best is None or r.cost < best.cost):
                    best = r
    if best is None:
        raise InputError("the OCV fit found no finite starting point (check the OCPs)")
    return WindowFit(Windows(*best.x), best.fun, np.asarray(best.jac), lower, upper, q)


def cathode_table(
    test: OCVTest,
    pseudo_ocv: np.ndarray,
    windows: Windows,
    ocp_n: OCP,
    ocp_p_literature: OCP,
    v_min: float,
    v_max: float,
) -> tuple[TabulatedOCP, float]:
    """Stage 2: the cathode OCP as a table (see the module notes).

    Returns
    -------
    table : TabulatedOCP
    levelled : float
        The largest rise [V] that had to be levelled to keep the table monotone.
    """
    cap = test.capacity
    q = np.linspace(0.0, cap, TABLE_POINTS)
    measured = np.interp(q, test.discharge.charge, pseudo_ocv)
    window = min(31, (TABLE_POINTS // 20) * 2 + 1)
    smooth = savgol_filter(measured, window, 3)
    keep = q >= FIT_RANGE[0] * cap
    knots_q = np.r_[0.0, q[keep]]
    knots_u = np.r_[v_max, smooth[keep]]
    knots_u[-1] = v_min
    ocv = PchipInterpolator(knots_q, knots_u)(q)
    ocv[0], ocv[-1] = v_max, v_min
    y = windows.y(q)
    u_p = ocv + ocp_n(windows.x(q))
    if not (0.0 < y[0] and y[-1] < 1.0):
        raise InputError(
            f"the fitted cathode window [{y[0]:.4f}, {y[-1]:.4f}] leaves (0, 1)"
        )
    lo = np.linspace(0.0, y[0], EXTENSION_POINTS, endpoint=False)
    hi = np.linspace(y[-1], 1.0, EXTENSION_POINTS + 1)[1:]
    u_lo = ocp_p_literature(lo) - ocp_p_literature(np.array([y[0]]))[0] + u_p[0]
    u_hi = ocp_p_literature(hi) - ocp_p_literature(np.array([y[-1]]))[0] + u_p[-1]
    ys = np.r_[lo, y, hi]
    us = np.r_[u_lo, u_p, u_hi]
    monotone = np.minimum.accumulate(us)
    levelled = float(np.max(us - monotone))
    return TabulatedOCP(ys, monotone, name="cathode (fitted)"), levelled


#: the largest active fraction a fitted cathode is given (a thicker cathode above it)
MAX_ACTIVE_FRACTION = 0.9
#: geometry of the default template: PyBaMM's NCA_Kim2011 set (Kim et al. 2011)
TEMPLATE_GEOMETRY = {
    "L_n": 7e-5, "L_sep": 2.5e-5, "L_p": 5e-5, "R_n": 5.083e-7, "R_p": 1.633e-6,
    "eps_s_n": 0.51, "c_max_n": 28700.0, "c_max_p": 49000.0, "c_e": 1200.0, "alpha": 0.5,
}


def cell_from_windows(
    template: CellParameters,
    windows: Windows,
    ocp_p: OCP,
    capacity: float,
    v_min: float,
    v_max: float,
    name: str,
) -> CellParameters:
    """A cell with the template's geometry and OCP of the anode and the fitted windows.

    Only the capacities per unit stoichiometry matter to the SPM, not the geometry
    behind them: the electrode area is chosen so that the anode keeps the template's
    active fraction, and the cathode's fraction follows from its capacity (where it
    would exceed :data:`MAX_ACTIVE_FRACTION`, the cathode is made thicker and takes the
    anode's fraction).
    """
    c_n = windows.Q_n * 3600.0 / FARADAY
    c_p = windows.Q_p * 3600.0 / FARADAY
    area = c_n / (template.eps_s_n * template.L_n * template.c_max_n)
    thickness = template.L_p
    eps_p = c_p / (thickness * area * template.c_max_p)
    if eps_p > MAX_ACTIVE_FRACTION:
        # a thicker cathode holds the capacity instead: the SPM sees only the product
        # eps_p L_p (its capacity, and a_p L_p = 3 eps_p L_p / R_p in the kinetics)
        thickness *= eps_p / template.eps_s_n
        eps_p = c_p / (thickness * area * template.c_max_p)
    return template.replace(
        A=area, eps_s_p=eps_p, L_p=thickness, n_Li=c_n * windows.x100 + c_p * windows.y100,
        Q_nom=capacity, V_min=v_min, V_max=v_max, ocp_p=ocp_p, name=name,
    )
