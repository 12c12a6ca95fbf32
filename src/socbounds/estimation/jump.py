"""The voltage-jump rule of the screening: how far a cell's voltage can move between samples.

A wrong voltage inside the cell's plausible range (a sensor reading 1.9 V, the voltage
of a nearly empty cell, while the cell sits at mid SOC under 1 C) passes the range
check. It cannot pass this one: a sample whose voltage differs from the last *accepted*
sample's by more than the cell can do in between is rejected
(:attr:`~socbounds.estimation.flags.Flag.VOLTAGE_JUMP`, the policy of a rejected
voltage). The allowance is derived from the cell's parameters and the currents, each
term an upper bound:

``allowed = jump_margin + inst(I_ref, I_k) + omega(V_ref, delta_k)``

* ``inst(I_ref, I_k)``: the instantaneous response to the current step, the largest
  change of the reduced model's overpotentials (reaction and film, ``h(c, I_k) -
  h(c, I_ref)``) over every surface concentration of the SOC window;
* ``delta_k``: how far the anode surface stoichiometry can have moved since the
  reference: the bulk, by the charge moved (the larger current at each interval's ends
  times its length; the current limit over a rejected current) over the anode's
  capacity, plus the diffusion overpotential's build-up and relaxation, ``2 P G(tau)``:
  ``G`` is the sphere's surface-minus-average response to a unit current step after
  ``tau`` (the time since the reference; anode plus cathode, as anode stoichiometry), and
  ``P`` the record's peak current so far (what the particle can still be relaxing from:
  for a linear diffusion whose impulse response is positive and decreasing, the change
  of the surface-minus-average offset over ``tau`` is at most ``G(tau)`` times the peak
  input before plus the peak input during);
* ``omega(V, delta)``: the largest change of the voltage ``h`` (clipped to the
  plausible range, outside which the range rule rejects anyway) over a surface
  stoichiometry change of ``delta``, at any current, among the states whose voltage is
  within ``voltage_margin`` of the reference's ``V``: the OCV is flat at mid SOC and
  steep near empty, and the reference voltage says where the cell is;
* ``jump_margin``: what the reduced model does not describe (the true cell's larger
  instantaneous resistance, the electrolyte, temperature, noise).

A gap in time, an absurd interval and the record's start reset the reference (what
happened meanwhile is not known). A shifted level that persists is accepted once the
charge moved since the reference could have brought the cell there (the allowance grows
with it; at rest only the relaxation term grows, up to ``2 P G(inf)``): a level the
cell can reach is not a fault.

Decisions are exact per sample given the reference, and computed so that a record
screened at once, in chunks or one sample at a time gives identical ones: the charge
and time since the reference are differences of running totals carried in
:class:`~socbounds.estimation.screening.ScreenState` (sequential sums), the reference
is found vectorised on the assumption that every sample the other rules accept is
accepted (exact where no jump is found), and only after a jump the samples are scanned
with the reference held until one is accepted (windows of rows, not a loop per sample).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from socbounds.cell.parameters import FARADAY, CellParameters
from socbounds.cell.reduced import ReducedModel

#: roots of tan(mu) = mu kept in the sphere's surface response (the omitted terms are
#: negative: the truncated response is an upper bound)
_MODES = 1000
#: times [s] at which G is tabulated (looked up at the next longer one: conservative)
_TAUS = np.concatenate([[0.0], np.logspace(-3, 8, 221)])
#: surface-stoichiometry changes at which omega is tabulated (next larger one is used)
_DELTAS = np.concatenate([[0.0], np.logspace(-5, 0, 101)])
#: grid of the voltage tables
_X_POINTS = 2001
_CURRENTS = 21
_BIN = 0.01
#: rows scanned at once after a jump (doubling while nothing is found)
_WINDOW = 256


def _tan_roots(m: int) -> np.ndarray:
    """The first ``m`` positive roots of ``tan(mu) = mu`` (Newton from the asymptote)."""
    k = np.arange(1, m + 1) + 0.5
    mu = k * np.pi - 1.0 / (k * np.pi)
    for _ in range(30):
        mu = mu - (np.tan(mu) - mu) / (np.tan(mu) ** 2)
    return mu


def surface_response(cell: CellParameters, taus: np.ndarray) -> np.ndarray:
    """Surface minus average stoichiometry after a 1 A step, anode plus cathode (as anode
    stoichiometry), at times ``taus`` [s]: an upper bound (truncated series)."""
    mu2 = _tan_roots(_MODES) ** 2
    total = np.zeros(taus.size)
    for side in ("n", "p"):
        radius, diff = getattr(cell, f"R_{side}"), getattr(cell, f"D_{side}")
        eps, length = getattr(cell, f"eps_s_{side}"), getattr(cell, f"L_{side}")
        c_max = getattr(cell, f"c_max_{side}")
        flux = 1.0 / (FARADAY * cell.A * length * 3.0 * eps / radius)  # mol/m^2/s per A
        scale = flux * radius / diff / c_max  # stoichiometry
        series = (2.0 / mu2[None, :]
                  * np.exp(-mu2[None, :] * diff * taus[:, None] / radius**2)).sum(1)
        g = scale * np.maximum(0.2 - series, 0.0)
        if side == "p":  # a cathode shift of d moves h as an anode shift of d cap_p/cap_n
            g = g * cell.cathode_capacity / cell.anode_capacity
        total += g
    return np.maximum.accumulate(total)


class JumpTables:
    """The allowance's tables for one cell (see the module docstring), built when first
    needed: a record whose voltage never moves by more than the margin needs none."""

    def __init__(self, reduced: ReducedModel, i_max: float, v_low: float, v_high: float,
                 tolerance: float, margin: float) -> None:
        self.reduced, self.i_max, self.margin = reduced, i_max, margin
        self.v_low, self.v_high, self.tolerance = v_low, v_high, tolerance
        cell = reduced.cell
        #: anode stoichiometry per coulomb
        self.per_coulomb = 1.0 / (cell.anode_capacity * FARADAY)
        #: the currents of omega's first axis [A]
        self.currents = np.linspace(-i_max, i_max, _CURRENTS)
        x0, x100 = reduced.soc_window
        #: anode surface stoichiometries of the SOC window (for inst)
        self.x_window = np.linspace(x0, x100, 201)

    @cached_property
    def response(self) -> np.ndarray:
        """G(tau) at _TAUS [stoichiometry per A]."""
        return surface_response(self.reduced.cell, _TAUS)

    @cached_property
    def omega(self) -> np.ndarray:
        """omega at (current, voltage bin, delta index) [V]."""
        reduced, v_low, v_high = self.reduced, self.v_low, self.v_high
        x = np.linspace(*reduced.x_n_range, _X_POINTS)
        step = x[1] - x[0]
        need = np.ceil(_DELTAS / step).astype(int)
        shifts = np.minimum(np.unique(need), x.size - 1)
        index = np.minimum(np.searchsorted(shifts, need), shifts.size - 1)
        bins = int(np.ceil((v_high - v_low) / _BIN)) + 1
        wide = int(np.ceil(self.tolerance / _BIN)) + 1
        omega = np.zeros((self.currents.size, bins, _DELTAS.size))
        for n, current in enumerate(self.currents):
            v = np.clip(reduced.h(x * reduced.cell.c_max_n, current), v_low, v_high)
            where = np.minimum(((v - v_low) / _BIN).astype(int), bins - 1)
            order = np.argsort(where, kind="stable")
            starts = np.searchsorted(where[order], np.arange(bins))
            present = starts < np.r_[starts[1:], x.size]
            # the change over each shift, at both of its ends (rows: shifts)
            d = np.zeros((shifts.size, x.size))
            for j, s in enumerate(shifts):
                if s > 0:
                    change = np.abs(v[s:] - v[:-s])
                    d[j, :-s] = change
                    d[j, s:] = np.maximum(d[j, s:], change)
            reach = np.zeros((bins, shifts.size))
            reach[present] = np.maximum.reduceat(d[:, order], starts[present], axis=1).T
            # each delta at the next larger tabulated shift; every bin within the tolerance
            table = np.maximum.accumulate(reach[:, index], axis=1)
            dilated = table.copy()
            for k in range(1, wide + 1):
                dilated[k:] = np.maximum(dilated[k:], table[:-k])
                dilated[:-k] = np.maximum(dilated[:-k], table[k:])
            omega[n] = dilated
        return omega

    def drift(self, charge: np.ndarray, tau: np.ndarray, peak: np.ndarray) -> np.ndarray:
        """Surface stoichiometry reachable: bulk by ``charge`` [C], relaxation over ``tau``
        [s] after currents up to ``peak`` [A]."""
        k = np.minimum(np.searchsorted(_TAUS, tau), _TAUS.size - 1)
        return charge * self.per_coulomb + 2.0 * peak * self.response[k]

    def voltage_drift(self, v_ref: np.ndarray, i_ref: np.ndarray,
                      delta: np.ndarray) -> np.ndarray:
        """``omega(v_ref, delta)`` [V] at the reference's current (the larger of the two
        tabulated currents around it)."""
        b = np.clip(((v_ref - self.v_low) / _BIN).astype(int), 0, self.omega.shape[1] - 1)
        d = np.minimum(np.searchsorted(_DELTAS, delta), _DELTAS.size - 1)
        hi = np.clip(np.searchsorted(self.currents, i_ref), 1, self.currents.size - 1)
        return np.maximum(self.omega[hi - 1, b, d], self.omega[hi, b, d])

    def instantaneous(self, reduced: ReducedModel, c_max: float, i_ref: np.ndarray,
                      i_now: np.ndarray) -> np.ndarray:
        """Largest ``|h(c, I_now) - h(c, I_ref)|`` over the window's surface states [V]."""
        if i_ref.size == 0:
            return np.zeros(0)
        c = self.x_window[None, :] * c_max
        diff = reduced.h(c, i_now[:, None]) - reduced.h(c, i_ref[:, None])
        return np.abs(diff).max(axis=1)


@dataclass
class Reference:
    """The last accepted sample of each cell (``voltage`` nan: none) and its running
    totals of charge [C] and time [s]."""

    voltage: np.ndarray
    current: np.ndarray
    charge: np.ndarray
    time: np.ndarray

    def take(self, index: Any) -> Reference:
        """The references at ``index`` (anything that indexes the arrays)."""
        return Reference(self.voltage[index], self.current[index], self.charge[index],
                         self.time[index])


class JumpScan:
    """One block's jump decisions (arrays of shape (T, cells)); see the module docstring.

    ``ok`` is where the other rules accept the voltage, ``reset`` (shape (T,)) where the
    reference is lost (the record's start, a gap, an absurd interval), ``charge`` and
    ``time`` the running totals at each sample, ``peak`` the record's peak current so
    far.
    """

    def __init__(self, tables: JumpTables, reduced: ReducedModel, voltage: np.ndarray,
                 current: np.ndarray, ok: np.ndarray, reset: np.ndarray,
                 charge: np.ndarray, time: np.ndarray, peak: np.ndarray) -> None:
        self.tables, self.reduced = tables, reduced
        self.c_max = reduced.cell.c_max_n
        self.voltage, self.current, self.ok, self.reset = voltage, current, ok, reset
        self.charge, self.time, self.peak = charge, time, peak

    def _allowed(self, rows: np.ndarray, cols: np.ndarray, ref: Reference) -> np.ndarray:
        """Where samples ``(rows, cols)`` with reference ``ref`` jump (element-wise)."""
        t = self.tables
        dv = np.abs(self.voltage[rows, cols] - ref.voltage)
        jump = dv > t.margin  # the allowance is never below the margin
        check = np.flatnonzero(jump)
        if check.size:
            r, c = rows[check], cols[check]
            delta = t.drift(self.charge[r, c] - ref.charge[check],
                            self.time[r] - ref.time[check], self.peak[r, c])
            allowed = t.margin + t.voltage_drift(ref.voltage[check], ref.current[check],
                                                 delta)
            over = dv[check] > allowed
            inst = t.instantaneous(self.reduced, self.c_max, ref.current[check[over]],
                                   self.current[r[over], c[over]])
            over[over] = dv[check[over]] > allowed[over] + inst
            jump[check] = over
        return jump

    def _references(self, s: int, e: int, cols: np.ndarray, carried: Reference
                    ) -> tuple[Reference, np.ndarray]:
        """Each row's reference in [s, e) if every ``ok`` sample there is accepted (rows
        in axis 0, ``cols`` in axis 1), and where there is one."""
        n = e - s
        rows = np.arange(n)[:, None]
        ok = self.ok[s:e][:, cols]
        last_ok = np.maximum.accumulate(np.where(ok, rows, -1), axis=0)
        before = np.concatenate([np.full((1, cols.size), -1), last_ok[:-1]])
        last_reset = np.maximum.accumulate(np.where(self.reset[s:e], np.arange(n), -1))
        own = (before >= 0) & (before >= last_reset[:, None])
        inherited = (before < 0) & (last_reset[:, None] < 0) & ~np.isnan(carried.voltage)
        k = np.maximum(before, 0) + s
        c2 = np.broadcast_to(cols, k.shape)
        ref = Reference(
            np.where(own, self.voltage[k, c2], np.where(inherited, carried.voltage, np.nan)),
            np.where(own, self.current[k, c2], carried.current),
            np.where(own, self.charge[k, c2], carried.charge),
            np.where(own, np.broadcast_to(self.time[k], k.shape), carried.time))
        return ref, own | inherited

    def _after(self, s: int, e: int, cols: np.ndarray, accepted: np.ndarray,
               carried: Reference) -> Reference:
        """The reference after rows [s, e) of ``cols`` (``accepted`` of shape (e - s,
        cols)): the last accepted sample after the last reset, none after a reset, else
        ``carried``."""
        rows = np.arange(e - s)[:, None]
        last = np.maximum.accumulate(np.where(accepted, rows, -1), axis=0)[-1]
        resets = np.flatnonzero(self.reset[s:e])
        last_reset = int(resets[-1]) if resets.size else -1
        own = (last >= 0) & (last >= last_reset)
        k = np.maximum(last, 0) + s
        none = np.full(cols.size, np.nan)
        return Reference(
            np.where(own, self.voltage[k, cols], none if resets.size else carried.voltage),
            np.where(own, self.current[k, cols], carried.current),
            np.where(own, self.charge[k, cols], carried.charge),
            np.where(own, self.time[k], carried.time))

    def decide(self, carried: Reference) -> tuple[np.ndarray, Reference]:
        """Jumps of the block and the reference after it."""
        T, cells = self.ok.shape
        cols = np.arange(cells)
        if T == 1:  # one sample (streaming): its reference is the carried one
            return self._one(carried)
        ref, has = self._references(0, T, cols, carried)
        jump = np.zeros((T, cells), dtype=bool)
        r, c = np.nonzero(self.ok & has)
        if r.size:
            jump[r, c] = self._allowed(r, c, ref.take((r, c)))
        for col in np.flatnonzero(jump.any(axis=0)):
            first = int(np.flatnonzero(jump[:, col])[0])
            self._rescan(int(col), first, ref.take((first, col)), jump)
        return jump, self._after(0, T, cols, self.ok & ~jump, carried)

    def _one(self, carried: Reference) -> tuple[np.ndarray, Reference]:
        """:meth:`decide` for a block of one sample (the same decisions, fewer steps)."""
        ok, reset = self.ok[0], bool(self.reset[0])
        jump = np.zeros((1, ok.size), dtype=bool)
        if not reset:
            cols = np.flatnonzero(ok & ~np.isnan(carried.voltage))
            if cols.size:
                jump[0, cols] = self._allowed(np.zeros(cols.size, dtype=int), cols,
                                              carried.take(cols))
        own = ok & ~jump[0]
        return jump, Reference(
            np.where(own, self.voltage[0], np.nan if reset else carried.voltage),
            np.where(own, self.current[0], carried.current),
            np.where(own, self.charge[0], carried.charge),
            np.where(own, self.time[0], carried.time))

    def _rescan(self, col: int, first: int, ref: Reference, jump: np.ndarray) -> None:
        """Rows of column ``col`` after its first jump at ``first``: the jump's reference
        held until a sample is accepted (or a reset), then as usual to the next jump;
        ``jump`` is updated. Windows of rows, doubling while nothing happens."""
        T = self.ok.shape[0]
        cols = np.array([col])
        none = Reference(*(np.full(1, np.nan) for _ in range(4)))
        ref = Reference(*(np.atleast_1d(a) for a in (ref.voltage, ref.current, ref.charge,
                                                        ref.time)))
        jump[first + 1:, col] = False
        pos, window, held = first + 1, _WINDOW, True
        while pos < T:
            end = min(T, pos + window)
            if held:
                resets = np.flatnonzero(self.reset[pos:end])
                limit = int(resets[0]) if resets.size else end - pos
                cand = pos + np.flatnonzero(self.ok[pos:pos + limit, col])
                if cand.size:
                    n = cand.size
                    j = self._allowed(cand, np.full(n, col), Reference(
                        *(np.repeat(a, n) for a in (ref.voltage, ref.current, ref.charge,
                                                    ref.time))))
                    accepted = np.flatnonzero(~j)
                    if accepted.size:
                        a = int(accepted[0])
                        jump[cand[:a], col] = True
                        pos, held, window = int(cand[a]), False, _WINDOW
                        continue
                    jump[cand, col] = True
                if resets.size:
                    pos, ref, held, window = pos + limit, none, False, _WINDOW
                else:
                    pos, window = end, 2 * window
                continue
            refs, has = self._references(pos, end, cols, ref)
            tested = np.flatnonzero(self.ok[pos:end, col] & has[:, 0])
            hit = np.zeros(0, dtype=int)
            if tested.size:
                zero = np.zeros(tested.size, dtype=int)
                hit = np.flatnonzero(self._allowed(pos + tested, zero + col,
                                                   refs.take((tested, zero))))
            if hit.size:
                h = int(tested[hit[0]])
                jump[pos + h, col] = True
                ref = refs.take((np.array([h]), np.array([0])))
                pos, held, window = pos + h + 1, True, _WINDOW
            else:
                ref = self._after(pos, end, cols, self.ok[pos:end, col:col + 1], ref)
                pos, window = end, 2 * window
