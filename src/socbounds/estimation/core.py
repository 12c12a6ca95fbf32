"""The estimator's run over consecutive samples, shared by batch, chunks and streaming.

:class:`ObserverCore` holds what a run needs (validated settings, the discretised
observer, the evaluator, the screening and, in certified mode, the certified engine);
:class:`RunState` what it carries from one sample to the next. :meth:`ObserverCore.run`
takes a block of samples of one cell (the whole record for the batch
:func:`~socbounds.estimation.estimate.estimate`, a chunk for the command line's chunked
mode), :meth:`ObserverCore.step` one sample of many cells (the streaming
:meth:`~socbounds.estimation.streaming.IntervalObserver.update`). Both screen the
samples (:mod:`socbounds.estimation.screening`) the same way and drive the observer
with what the screening lets through: over a sample whose voltage is rejected the
observer runs open loop (the same grid without output injection, driven by the
current alone).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.estimation.anchoring import Anchoring, AnchorState
from socbounds.estimation.blas import one_thread, one_thread_for
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.certified import CertifiedEngine, CertifiedState, inversion_noise
from socbounds.estimation.evaluator import Evaluator
from socbounds.estimation.flags import Flag
from socbounds.estimation.observer import held_inputs
from socbounds.estimation.screening import Screened, Screener, Screening, ScreenState
from socbounds.estimation.settings import (
    check_model_applies,
    check_noise,
    observer_settings,
    screening_settings,
    uncertainty_settings,
)
from socbounds.estimation.uncertainty import UncertaintyModel


@dataclass
class RunState:
    """What a run carries from one sample to the next (all of it small and plain).

    Attributes
    ----------
    x : ndarray of shape (4 N, cells), or None before the first sample
        Stacked sensitivity states after the last sample.
    time : float
        Time since the first sample [s].
    samples : int
        Samples taken.
    screen : ScreenState
    certified : CertifiedState or None
    anchor : AnchorState
        The re-anchoring after gaps (:mod:`socbounds.estimation.anchoring`).
    """

    x: np.ndarray | None
    time: float
    samples: int
    screen: ScreenState
    certified: CertifiedState | None
    anchor: AnchorState = field(default_factory=lambda: AnchorState.initial(0))


class ObserverCore:
    """Validated settings and the machinery of one observer (see the module docstring)."""

    def __init__(
        self,
        cell: CellParameters,
        *,
        soc0: float | None,
        bounds: Bounds | None,
        lam: float,
        mode: str,
        theta: Mapping[str, float] | None,
        n_radial: int,
        uncertainty: UncertaintyModel | None,
        certified: Mapping[str, object],
        screening: Screening | None,
    ) -> None:
        #: None: the observer starts from the readings (a re-anchoring with no prior)
        self.from_readings = soc0 is None
        if soc0 is None:
            soc0 = defaults.OBSERVER_SOC0
        self.unc = uncertainty_settings(mode, bounds, uncertainty, certified)
        if self.unc is not None:
            check_noise(cell, self.unc)
        # theta is checked against the box the run bounds over (certified: the model's)
        self.model, self.theta, self.bounds = observer_settings(
            cell, soc0, bounds if self.unc is None else self.unc.bounds, lam, mode, theta,
            n_radial,
        )
        self.engine = None
        if self.unc is not None:
            self.engine = CertifiedEngine(self.model, self.theta, self.unc, soc0)
        self.settings = screening_settings(screening)
        self.screener = Screener(self.model, float(self.theta[0]), self.settings)
        self.cell, self.mode, self.soc0, self.lam = cell, mode, float(soc0), float(lam)
        self.evaluator = Evaluator(self.model, self.theta, self.bounds, mode)
        check_model_applies(self.evaluator.reduced, certified=self.unc is not None)
        self.anchoring = Anchoring(self.evaluator.reduced, self.screener.rate,
                                   self.screener.hold, enabled=self.settings.reanchor)
        self.system = self.model.sensitivity_system(self.theta)
        #: the observer open loop: the same grid without output injection
        self.open_loop = replace(self.model, injection=False).sensitivity_system(self.theta)
        #: gamma = 0: the voltage is not used, nor re-anchored on
        self.reanchors = float(self.theta[2]) != 0.0

    def initial_state(self, cells: int | None = None) -> RunState:
        """The state before the first sample (``cells`` is set by the first sample if None)."""
        return RunState(
            x=None, time=0.0, samples=0,
            screen=ScreenState.initial(cells or 0),
            certified=None if self.engine is None else self.engine.initial_state(),
        )

    def _screen(self, current, voltage, dts, state: RunState) -> Screened:
        if not state.screen.started:
            state.screen = ScreenState.initial(current.shape[1])
            if self.from_readings:  # the start from the readings: recovering, as after a
                state.screen.since_gap[:] = 0.0  # gap (readings may misplace the cell)
        if state.anchor.count.size != current.shape[1]:
            state.anchor = AnchorState.initial(current.shape[1])
        return self.screener.screen(current, voltage, dts, state.screen)

    def run(
        self,
        current: np.ndarray,
        voltage: np.ndarray,
        dts: np.ndarray,
        state: RunState,
    ) -> dict[str, Any]:
        """Estimates at a block of consecutive samples of one cell; ``state`` advances.

        ``dts`` holds the interval before each sample (the first sample of a record has
        none: ``nan``). BLAS runs on one thread meanwhile
        (:mod:`socbounds.estimation.blas`).
        """
        with one_thread():
            return self._run(current, voltage, dts, state)

    def _run(self, current, voltage, dts, state: RunState) -> dict[str, Any]:
        T = current.size
        scr = self._screen(current[:, None], voltage[:, None], dts, state)
        i_used, use_v, dt_used = scr.current[:, 0], scr.use_voltage[:, 0], scr.dt
        short = use_v & (scr.hold < dt_used)  # corrected over the interval's end only
        i_now = self._instantaneous(current, scr.current, scr.flags)[:, 0]
        y, flags = self.evaluator.invert(voltage, i_now)
        flags = np.where(use_v, flags, 0)
        n4 = 4 * self.model.n_radial
        states = np.empty((T, n4))
        before = np.empty((T, n4))
        an = state.anchor
        gap = (scr.flags[:, 0] & int(Flag.TIME_GAP)) != 0
        # coarse samples keep their own policy (one fine sample's weight) in a re-anchoring
        coarse = (scr.flags[:, 0] & int(Flag.COARSE_SAMPLING)) != 0
        k = 0
        if state.x is None:
            before[0] = x = self.model.initial_sensitivities(self.soc0)
            if self.from_readings:
                x = self._start_from_reading(x[:, None], y[:1], an, use_v[:1])[:, 0]
            states[0] = x
            an.last_current = i_now[:1].copy()
            k = 1
        else:
            x = state.x[:, 0]
        while k < T:
            if gap[k]:
                self.anchoring.start(an, i_now[k:k + 1], float(dt_used[k]),
                                     np.ones(1, dtype=bool))
            if not an.open[0] and use_v[k] and not short[k]:
                bad = np.flatnonzero(~use_v[k:] | short[k:] | gap[k:])
                j = T if bad.size == 0 else k + max(int(bad[0]), 1)
                inputs = held_inputs(np.r_[0.0, i_used[k:j]], np.r_[0.0, y[k:j]])
                block = self.system.propagate(x, inputs, dt_used[k:j])
                states[k:j], before[k:j] = block[1:], block[:-1]
                x = block[-1]
                self.anchoring.observe(an, self._residual(y[k:j], states[k:j])[:, None],
                                       np.ones((j - k, 1), dtype=bool), dt_used[k:j])
                an.last_current = i_now[j - 1:j].copy()
                k = j
                continue
            before[k] = x
            args = (x[:, None], i_used[k:k + 1], y[k:k + 1], float(dt_used[k]))
            was_open = an.open.copy()
            if was_open[0] and not coarse[k]:
                gain = self.anchoring.gains(an, use_v[k:k + 1], float(dt_used[k]))
                x = self._anchor(*args, gain)[:, 0]
            else:
                x = self._advance(*args, float(scr.hold[k]), use_v[k:k + 1])[:, 0]
            states[k] = x
            self.anchoring.observe(an, self._residual(y[k:k + 1], x[None, :])[:, None],
                                   use_v[k:k + 1, None] & ~was_open[None, :],
                                   dt_used[k:k + 1])
            an.last_current = i_now[k:k + 1].copy()
            k += 1
        check = use_v.copy()
        if state.x is None:
            check[0] = False
        if self.engine is None and check.any():
            rows = np.flatnonzero(check)
            flags[rows] |= self.evaluator.ambiguity(
                self.evaluator.predicted_surface(before[rows]), y[rows], voltage[rows],
                i_now[rows], flags[rows])
        out = self.evaluator.evaluate(states, i_now, flags)
        if self.engine is not None and state.certified is not None:
            engine_dts = dt_used.copy()
            if state.samples == 0:
                engine_dts[0] = np.nan
            out = self._certify(states, i_now, voltage, engine_dts, scr, 0, flags, out,
                                state.certified)
        out["flags"] = out["flags"] | scr.flags[:, 0]
        state.x = x[:, None].copy()
        state.time += float(np.nansum(dts))
        state.samples += T
        return out

    def _advance(self, x, current, y, dt, hold, use_v):
        """States of many cells (columns) one interval on, sample by sample.

        Open loop where the voltage is not used; where it is, open loop up to ``hold``
        before the sample and corrected by its voltage over that last ``hold``.
        """
        if not use_v.any():
            return self.open_loop.step(x, current, 0.0, dt)
        if hold >= dt:
            closed = self.system.step(x, current, y, dt)
        else:
            closed = self.system.step(self.open_loop.step(x, current, 0.0, dt - hold),
                                      current, y, hold)
        if use_v.all():
            return closed
        return np.where(use_v[None, :], closed, self.open_loop.step(x, current, 0.0, dt))

    def _start_from_reading(self, x, y, an: AnchorState, use_v):
        """The first sample of cells (columns) started from the readings: a re-anchoring
        opens with no prior weight, and a usable first reading places the particle."""
        an.count = np.zeros(x.shape[1], dtype=np.int64)
        an.prior = np.zeros(x.shape[1])
        gain = self.anchoring.gains(an, use_v, np.nan)
        return self._shifted(x, y, gain)

    def _residual(self, y: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Inverted minus estimated surface concentration, per row of ``states``."""
        return y - self.evaluator.predicted_surface(states)

    def _anchor(self, x, current, y, dt, gain):
        """One interval on while re-anchoring (cells in columns): open loop, then the
        particle shifted uniformly by ``gain`` of the reading's residual
        (:mod:`socbounds.estimation.anchoring`)."""
        return self._shifted(self.open_loop.step(x, current, 0.0, dt), y, gain)

    def _shifted(self, x, y, gain):
        """Stacked states (cells in columns) with the particle shifted uniformly by
        ``gain`` of the reading's residual ``gamma phi - chat(1)``.

        With ``chat = q S2 + gamma S3 + delta S4`` the shift ``gain r (gamma phi -
        chat(1))`` is, sensitivity by sensitivity, ``S_i -= gain r S_i(1)`` and ``S3 +=
        gain r phi`` (``S1 = dchat/deps`` likewise): the shifted states are the exact
        sensitivities of the shifted estimate (the gain does not depend on theta).
        """
        if not self.reanchors:
            return x
        n = self.model.n_radial
        blocks = x.reshape(4, n, -1)
        drive = -blocks[:, -1, :]  # each sensitivity's own surface value
        drive[2] += y
        return (blocks + self.model.r[None, :, None] * (gain * drive)[:, None, :]).reshape(x.shape)

    @staticmethod
    def _instantaneous(current, used, flags):
        """The sample's own current (what its voltage answers), unless it is rejected."""
        bad = (flags & int(Flag.CURRENT_REJECTED)) != 0
        return np.where(bad, used, current.reshape(used.shape))

    def _certify(self, states, i_used, voltage, dts, scr, col, flags, out, cstate):
        unc = self.engine.unc  # type: ignore[union-attr]
        # the certified set takes no voltage across a gap (the current over it is unknown)
        reject = ~scr.use_voltage[:, col] | ((scr.flags[:, col] & int(Flag.TIME_GAP)) != 0)
        phi_bias = (inversion_noise(self.evaluator.reduced, out["voltage"], i_used,
                                    unc.noise_std)[0]
                    if unc.noise_std > 0 else np.zeros(i_used.size))
        phi_bias = np.where(reject, 0.0, phi_bias)
        terms = self.engine.run(  # type: ignore[union-attr]
            i_used, voltage, dts, out["voltage"], out["x_surf"], phi_bias, cstate,
            reject=reject, current_low=scr.current_low[:, col],
            current_high=scr.current_high[:, col])
        out = self.evaluator.evaluate(states, i_used, flags, terms)
        out["terms"] = terms
        return out

    def step(
        self, current: np.ndarray, voltage: np.ndarray, dt: float | None, state: RunState
    ) -> dict[str, Any]:
        """Estimates at one sample of many cells (arrays of shape (cells,)); ``state`` advances."""
        with one_thread_for(current.size, self.model.n_radial):
            return self._step(current, voltage, dt, state)

    def _step(
        self, current: np.ndarray, voltage: np.ndarray, dt: float | None, state: RunState
    ) -> dict[str, Any]:
        first = state.x is None
        dts = np.array([np.nan if first or dt is None else dt])
        scr = self._screen(current[None, :], voltage[None, :], dts, state)
        i_used, use_v = scr.current[0], scr.use_voltage[0]
        i_now = self._instantaneous(current[None, :], scr.current, scr.flags)[0]
        y, flags = self.evaluator.invert(voltage, i_now)
        flags = np.where(use_v, flags, 0)
        before = state.x
        an = state.anchor
        if before is None:
            start = self.model.initial_sensitivities(self.soc0)
            x = np.repeat(start[:, None], current.size, axis=1)
            if self.from_readings:
                x = self._start_from_reading(x, y, an, use_v)
        else:
            step = float(scr.dt[0])
            gap = (scr.flags[0] & int(Flag.TIME_GAP)) != 0
            if gap.any():
                self.anchoring.start(an, i_now, step, gap)
            was_open = an.open.copy()
            anchored = was_open & ((scr.flags[0] & int(Flag.COARSE_SAMPLING)) == 0)
            x = self._advance(before, i_used, y, step, float(scr.hold[0]), use_v)
            if anchored.any():
                gain = self.anchoring.gains(an, use_v & anchored, step)
                x = np.where(anchored[None, :], self._anchor(before, i_used, y, step, gain), x)
            self.anchoring.observe(an, self._residual(y, x.T)[None, :],
                                   (use_v & ~was_open)[None, :], scr.dt[:1])
            state.time += float(dt)  # type: ignore[arg-type]
        an.last_current = i_now.copy()
        state.samples += 1
        if before is not None and self.engine is None:
            flags = flags | np.where(use_v, self.evaluator.ambiguity(
                self.evaluator.predicted_surface(before.T), y, voltage, i_now, flags), 0)
        out = self.evaluator.evaluate(x.T, i_now, flags)
        if self.engine is not None and state.certified is not None:
            # the interval the observer advanced over: 0 where the sample's time is
            # rejected (as in a batch run)
            engine_dts = dts if first else scr.dt
            out = self._certify(x.T, i_now, voltage, engine_dts, scr, 0, flags, out,
                                state.certified)
        out["flags"] = out["flags"] | scr.flags[0]
        state.x = x
        return out

