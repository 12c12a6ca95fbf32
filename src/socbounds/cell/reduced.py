"""The reduced SPM output and its inversion (paper eqs. 10-11, docs/model.md §6).

The observer model drops cathode diffusion: the cathode is at equilibrium with the
lithium inventory, ``c_ss_p = alpha_r c_ss_n + beta_r`` with
``alpha_r = -eps_s_n L_n/(eps_s_p L_p)`` and ``beta_r = n_Li/(eps_s_p L_p A)``.
The voltage is then a function ``V = h(c_ss_n, I)`` of the anode surface
concentration alone. The paper takes it as strictly increasing for every current; it is
at rest and on charge, but under discharge it turns back on the flat plateaus (anode
stoichiometry above about 0.68 at 1C), so ``c_ss_n = phi(V, I)`` is the root the
bracketed Newton iteration finds and :meth:`ReducedModel.ambiguous` flags where another
root lies near it (``docs/model.md`` §6.2-6.4).

At zero current ``h`` is the open-circuit voltage; its inverse at the cut-off
voltages fixes the stoichiometry window behind the user-facing *cell SOC*.
"""

from __future__ import annotations

import math
from dataclasses import fields
from functools import cached_property, lru_cache

import numpy as np

from socbounds.cell.electrochemistry import (
    kinetic_scales,
    terminal_voltage,
    voltage_and_slope,
)
from socbounds.cell.parameters import FARADAY, CellParameters

#: stoichiometry kept from the ends of each electrode's range, where i0 vanishes
STOICHIOMETRY_EDGE = 1e-4
_MAX_ITERATIONS = 100


def diffusion_tied(cell: CellParameters) -> bool:
    """Whether both particles have one normalised diffusion time (``tau_n = tau_p``, as a
    fit that ties them makes them): then the cathode's surface follows the anode's
    exactly (lithium conservation shell by shell)."""
    return math.isclose(cell.tau_n, cell.tau_p, rel_tol=1e-9)


def reduced_model(cell: CellParameters) -> ReducedModel:
    """The :class:`ReducedModel` of a cell, shared by everyone who asks for the same cell
    (its OCV table and SOC window are computed once, not once per estimator part)."""
    # the values' types in the key too: a float32 temperature equals a float's, but
    # computes otherwise
    try:
        return _shared_reduced(cell, tuple(type(getattr(cell, f.name)) for f in fields(cell)))
    except TypeError:  # a cell whose parameters do not hash
        return ReducedModel(cell)


class ReducedModel:
    """Output map ``h``, its inverse ``phi`` and the equilibrium relations of a cell.

    Parameters
    ----------
    cell : CellParameters
        The cell.

    Notes
    -----
    Concentrations are in mol/m^3 (``c_ss_n``), stoichiometries are ``c/c_max``.
    """

    def __init__(self, cell: CellParameters) -> None:
        self.cell = cell
        self.alpha_r = -cell.eps_s_n * cell.L_n / (cell.eps_s_p * cell.L_p)
        self.beta_r = cell.n_Li / (cell.eps_s_p * cell.L_p * cell.A)
        # anode stoichiometries keeping both electrodes inside [EDGE, 1 - EDGE]
        cap_n, cap_p = cell.anode_capacity, cell.cathode_capacity
        lo = (cell.n_Li - cap_p * (1.0 - STOICHIOMETRY_EDGE)) / cap_n
        hi = (cell.n_Li - cap_p * STOICHIOMETRY_EDGE) / cap_n
        self.x_n_range = (max(lo, STOICHIOMETRY_EDGE), min(hi, 1.0 - STOICHIOMETRY_EDGE))
        # d x_p / d x_n along the equilibrium line of the lithium inventory
        self._dxp_dxn = -cap_n / cap_p

    # -- equilibrium ---------------------------------------------------------------

    def cathode_stoichiometry(self, x_n: float | np.ndarray) -> np.ndarray:
        """Cathode stoichiometry in equilibrium with anode stoichiometry ``x_n``."""
        cell = self.cell
        return (cell.n_Li - cell.anode_capacity * np.asarray(x_n)) / cell.cathode_capacity

    def ocv(self, x_n: float | np.ndarray) -> np.ndarray:
        """Open-circuit voltage [V] at anode stoichiometry ``x_n`` (equilibrium)."""
        return self.h(np.asarray(x_n) * self.cell.c_max_n, 0.0)

    @cached_property
    def soc_window(self) -> tuple[float, float]:
        """Anode stoichiometries at the OCV cut-offs: (0 % cell SOC, 100 % cell SOC)."""
        c, _ = self.phi(np.array([self.cell.V_min, self.cell.V_max]), np.zeros(2))
        x0, x100 = c / self.cell.c_max_n
        return float(x0), float(x100)

    def cell_soc(self, paper_soc: float | np.ndarray) -> np.ndarray:
        """Cell SOC (0..1) from the paper SOC (bulk anode stoichiometry)."""
        x0, x100 = self.soc_window
        return (np.asarray(paper_soc) - x0) / (x100 - x0)

    def paper_soc(self, cell_soc: float | np.ndarray) -> np.ndarray:
        """Paper SOC (bulk anode stoichiometry) from the cell SOC (0..1)."""
        x0, x100 = self.soc_window
        return x0 + np.asarray(cell_soc) * (x100 - x0)

    def capacity_window(self) -> float:
        """Charge [Ah] between the OCV cut-offs, from the stoichiometry window."""
        x0, x100 = self.soc_window
        return (x100 - x0) * self.cell.anode_capacity * FARADAY / 3600.0

    def cathode_mismatch(self, current: float) -> float:
        """The voltage error of ``h`` from the cathode's own diffusion at a steady
        ``current`` [V] (typical over the cell-SOC window).

        Under a steady current a sphere's surface-minus-bulk gap is ``I tau / (15 Q_e)``
        of stoichiometry (``tau = R^2/D``, ``Q_e = F eps L A c_max`` the electrode's
        capacity [C]). ``h`` places the cathode surface by conservation from the anode's
        surface, so it carries the anode's gap mirrored, ``I tau_n / (15 Q_p)``: it
        misplaces the cathode by ``|I| |tau_p - tau_n| / (15 Q_p)`` (nothing with equal
        diffusion times, little where the cathode is fast, as in the paper's cell). The
        error is that times the median ``|dU_p/dx_p|`` over the window. (The certified
        mode's voltage model carries the cathode's own gap: it has no such error.)
        """
        cell = self.cell
        misplaced = abs(current) * abs(cell.tau_p - cell.tau_n) / (
            15.0 * FARADAY * cell.eps_s_p * cell.L_p * cell.A * cell.c_max_p)
        x0, x100 = self.soc_window
        x_p = self.cathode_stoichiometry(np.linspace(x0, x100, 101))
        return float(np.median(np.abs(cell.ocp_p.derivative(x_p)))) * misplaced

    # -- output map and its inverse -------------------------------------------------

    def h(self, c_ss_n: float | np.ndarray, current: float | np.ndarray) -> np.ndarray:
        """Reduced-model voltage ``h(c_ss_n, I)`` [V] (paper eq. 10, ``docs/model.md`` §4),
        compiled for the curves :mod:`socbounds.cell.compiled` takes."""
        compiled = self._compiled
        if compiled is None:
            return self._h_numpy(c_ss_n, current)
        from socbounds.cell.compiled import voltages

        c, i = np.broadcast_arrays(np.asarray(c_ss_n, dtype=float),
                                   np.asarray(current, dtype=float))
        constants, _, n_curve, p_curve = compiled
        arguments = (np.ascontiguousarray(c.ravel()), np.ascontiguousarray(i.ravel()),
                     constants, n_curve, p_curve)
        return voltages(*arguments).reshape(c.shape)

    def h_rows(self, c_ss_n: np.ndarray, current: np.ndarray) -> np.ndarray:
        """:meth:`h` at points ``c_ss_n`` (rows, points), each row at its own ``current``
        (rows,): ``h(c_ss_n, current[:, None])`` without broadcasting (one streaming sample
        is a row)."""
        compiled = self._compiled
        if compiled is None:
            return self._h_numpy(c_ss_n, np.asarray(current)[:, None])
        from socbounds.cell.compiled import voltages_rows
        from socbounds.threads import by_rows

        constants, _, n_curve, p_curve = compiled
        c = np.ascontiguousarray(c_ss_n, dtype=float)
        i = np.ascontiguousarray(current, dtype=float)
        return by_rows(lambda rows: voltages_rows(c[rows], i[rows], constants, n_curve,
                                                  p_curve), c.shape[0])

    def _h_numpy(self, c_ss_n: float | np.ndarray, current: float | np.ndarray) -> np.ndarray:
        """:meth:`h` in numpy (curves of the user's own)."""
        x_n = np.asarray(c_ss_n) / self.cell.c_max_n
        return terminal_voltage(self.cell, x_n, self.cathode_stoichiometry(x_n), current)

    def dh_dc(self, c_ss_n: float | np.ndarray, current: float | np.ndarray) -> np.ndarray:
        """Partial derivative of ``h`` in ``c_ss_n`` [V m^3/mol]; positive."""
        cell = self.cell
        x_n = np.asarray(c_ss_n) / cell.c_max_n
        _, dh_dxn = voltage_and_slope(
            cell, x_n, self.cathode_stoichiometry(x_n), current, self._dxp_dxn
        )
        return dh_dxn / cell.c_max_n

    def ambiguous(
        self,
        c_ss_n: np.ndarray,
        voltage: np.ndarray,
        current: np.ndarray,
        reach: float = 0.35,
        margin: float = 1e-4,
        grid: int = 64,
    ) -> np.ndarray:
        """Where ``h(., I) = V`` has another root near ``c_ss_n`` (phi not unique).

        Within ``reach`` (in stoichiometry) of the root, ``h`` must not come back
        below ``V - margin`` on its right nor above ``V + margin`` on its left;
        otherwise the curve crosses ``V`` again nearby. This happens under load on the
        flat plateaus (x_n above ~0.67 at 1-5C). Far roots (a kinetic dip at the very top of
        the range) are not flagged: the observer's state cannot jump there.
        """
        c_max = self.cell.c_max_n
        x = np.linspace(*self.x_n_range, grid)
        v = np.atleast_1d(np.asarray(voltage, dtype=float))
        i = np.broadcast_to(np.asarray(current, dtype=float), v.shape)
        out = np.zeros(v.shape, dtype=bool)
        # only a discharge current bends h back on the plateaus (on charge it does so
        # only within 5e-4 of empty, where the edge of the range is anyway)
        rows = np.flatnonzero(i > 0)
        if rows.size == 0:
            return out
        root = np.atleast_1d(np.asarray(c_ss_n, dtype=float))[rows, None] / c_max
        curve = self.h(x[None, :] * c_max, i[rows, None])  # (rows, grid)
        step = x[1] - x[0]
        right = (x > root + step) & (x <= root + reach)
        left = (x < root - step) & (x >= root - reach)
        back_below = np.where(right, curve, np.inf).min(1) <= v[rows] - margin
        back_above = np.where(left, curve, -np.inf).max(1) >= v[rows] + margin
        out[rows] = back_below | back_above
        return out

    def voltage_range(self, current: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest voltage ``h`` can produce at each current."""
        lo, hi = (x * self.cell.c_max_n for x in self.x_n_range)
        return self.h(lo, current), self.h(hi, current)

    @cached_property
    def _ocv_table(self) -> tuple[np.ndarray, np.ndarray]:
        x = np.linspace(*self.x_n_range, 4001)
        return self.ocv(x), x

    def phi(
        self,
        voltage: np.ndarray,
        current: np.ndarray,
        tol: float = 1e-9,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Invert the output: the anode surface concentration with ``h(c, I) = V``.

        A safeguarded Newton iteration inside a shrinking bracket, each sample on its
        own (compiled: :mod:`socbounds.cell.compiled`); it reaches
        ``|h(phi(V, I), I) - V| < tol`` wherever ``V`` is attainable at that current.

        Parameters
        ----------
        voltage, current : array_like
            Terminal voltage [V] and current [A] (positive on discharge).
        tol : float
            Voltage tolerance [V].

        Returns
        -------
        c_ss_n : ndarray
            Anode surface concentration [mol/m^3].
        clamped : ndarray of bool
            True where ``V`` lies outside the attainable range at that current; the
            concentration is then clamped to the edge of the range.
        """
        v = np.asarray(voltage, dtype=float)
        i = np.broadcast_to(np.asarray(current, dtype=float), v.shape)
        compiled = self._compiled
        if compiled is None:  # a curve of the user's own (a Python function)
            return self._phi_stepwise(v, i, tol)
        from socbounds.cell.compiled import invert
        from socbounds.threads import by_rows

        ocv, x_grid = self._ocv_table
        flat_v, flat_i = np.ascontiguousarray(v.ravel()), np.ascontiguousarray(i.ravel())
        rest = (*compiled, np.ascontiguousarray(ocv, dtype=float),
                np.ascontiguousarray(x_grid, dtype=float), tol, _MAX_ITERATIONS)
        c, clamped = by_rows(lambda rows: invert(flat_v[rows], flat_i[rows], *rest),
                             flat_v.size)
        return c.reshape(v.shape), clamped.reshape(v.shape)

    @cached_property
    def _kernel_cell(self) -> tuple[tuple[float, ...], np.ndarray]:
        """The compiled kernels' description of the cell (:mod:`socbounds.cell.compiled`):
        its constants and the stoichiometry window."""
        cell = self.cell
        s_n, s_p = kinetic_scales(cell)
        constants = tuple(float(value) for value in (
            cell.c_max_n, cell.n_Li, cell.anode_capacity, cell.cathode_capacity, cell.R_f,
            s_n, s_p, cell.thermal_voltage, self._dxp_dxn))
        return constants, np.array(self.x_n_range, dtype=float)

    @cached_property
    def _compiled(self) -> tuple | None:
        """:attr:`_kernel_cell` and the curves' codes, or None where a curve is not one
        the kernels compile."""
        from socbounds.cell.compiled import curve_code

        curves = curve_code(self.cell.ocp_n), curve_code(self.cell.ocp_p)
        if curves[0] is None or curves[1] is None:
            return None
        return (*self._kernel_cell, *curves)

    def _phi_stepwise(self, v: np.ndarray, i: np.ndarray, tol: float
                      ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`phi` for curves the compiled inversion does not take (a Python function
        of the user's): the curves in numpy, the iteration's start and steps compiled
        (:func:`~socbounds.cell.compiled.starts`, :func:`~socbounds.cell.compiled.newton_steps`,
        those of :func:`~socbounds.cell.compiled.invert`)."""
        from socbounds.cell.compiled import newton_steps, starts

        cell, c_max = self.cell, self.cell.c_max_n
        constants, window = self._kernel_cell
        va, ia = (np.ascontiguousarray(a.ravel(), dtype=float) for a in (v, i))
        v_lo, v_hi = (np.ascontiguousarray(self._h_numpy(x * c_max, ia).ravel(), dtype=float)
                      for x in self.x_n_range)
        ocv, x_grid = self._ocv_table
        c, lo, hi, clamped = starts(va, ia, v_lo, v_hi, constants, window,
                                    np.ascontiguousarray(ocv, dtype=float),
                                    np.ascontiguousarray(x_grid, dtype=float))
        # each sample iterates on its own: only those not yet converged are evaluated
        active = np.flatnonzero(~clamped)
        for _ in range(_MAX_ITERATIONS):
            x = c[active] / c_max
            h, slope = voltage_and_slope(cell, x, self.cathode_stoichiometry(x), ia[active],
                                         self._dxp_dxn)
            f = h - va[active]
            going = np.abs(f) >= tol
            if not going.any():
                break
            active = active[going]
            ca, la, ha = c[active], lo[active], hi[active]
            newton_steps(ca, la, ha, np.ascontiguousarray(f[going]),
                         np.ascontiguousarray(slope[going]), c_max)
            c[active], lo[active], hi[active] = ca, la, ha
        return c.reshape(v.shape), clamped.reshape(v.shape)


@lru_cache(maxsize=32)
def _shared_reduced(cell: CellParameters, types: tuple[type, ...]) -> ReducedModel:
    return ReducedModel(cell)
