"""The screening's numpy form before it was compiled: the oracle of
``tests/test_hot_path_oracles.py`` (the same rules, vectorised over the samples of a
block with cumulative sums and grouped running statistics)."""

from __future__ import annotations

import numpy as np

from socbounds import defaults
from socbounds.estimation.flags import Flag
from socbounds.estimation.screening import MIN_STEP, Screened, Screener, ScreenState


def exponential_average(x, beta, last):
    """``y_k = (1 - b_k) x_k + b_k y_(k-1)`` after each row of ``x`` (T, cells)."""
    y, previous = np.empty(x.shape), np.array(last, dtype=float)
    for k in range(x.shape[0]):
        previous = (1.0 - beta[k]) * x[k] + beta[k] * previous
        y[k] = previous
    return y


def running_in_runs(current, repeat, charge, segment):
    """Running min, max, count of ``repeat`` and sum of ``charge`` inside runs of equal
    ``segment`` (pandas' grouped cummin, cummax and cumsum, but summed plainly in order,
    as the product did)."""
    rows, cells = current.shape
    low, high = np.empty((rows, cells)), np.empty((rows, cells))
    count, total = np.empty((rows, cells), dtype=np.int64), np.empty((rows, cells))
    for c in range(cells):
        lo = hi = acc = 0.0
        n = 0
        for t in range(rows):
            if t == 0 or segment[t, c] != segment[t - 1, c]:
                lo, hi, n, acc = current[t, c], current[t, c], 0, 0.0
            lo, hi = min(lo, current[t, c]), max(hi, current[t, c])
            n += int(repeat[t, c])
            acc += charge[t, c]
            low[t, c], high[t, c], count[t, c], total[t, c] = lo, hi, n, acc
    return low, high, count, total


class NumpyScreener(Screener):
    """:class:`Screener` with its rules in numpy (the thresholds and the curve checks of
    the product's)."""

    def screen(
        self, current: np.ndarray, voltage: np.ndarray, dts: np.ndarray, state: ScreenState
    ) -> Screened:
        """Decisions for samples ``current, voltage`` of shape (T, cells); ``state`` advances.

        ``dts`` (shape (T,)) holds the interval before each sample, ``nan`` for the first
        sample of the record.
        """
        s, T = self.settings, current.shape[0]
        dts = np.asarray(dts, dtype=float)
        scaled = self.rate * dts
        previous_dt = np.concatenate([state.last_dt[:1] if state.last_dt.size else [np.nan],
                                      dts[:-1]])
        with np.errstate(invalid="ignore"):
            invalid = dts > s.max_interval
            # an outage: many times the interval before it, and many times the finest
            # coarse interval (a logger's hiccup of a second or two stays coarse sampling)
            outage = (dts > s.gap_ratio * previous_dt) & (dts > s.gap_ratio * self.hold)
            gap = ~invalid & (((scaled > s.gap_limit) & (dts > s.min_gap)) | outage)
            coarse = ~invalid & ~gap & (scaled > s.coarse_limit)
        current_bad = np.abs(current) > self.i_max
        voltage_bad = (voltage < self.v_low) | (voltage > self.v_high)
        stuck = self._stuck(current, voltage, np.nan_to_num(dts, nan=0.0), state)
        # the last good current before each sample (held over a rejected current)
        good = ~current_bad
        rows = np.arange(T)[:, None]
        last = np.maximum.accumulate(np.where(good, rows, -1), axis=0)
        before = np.concatenate([np.full((1, current.shape[1]), -1), last[:-1]])
        held = np.where(before >= 0, np.take_along_axis(current, np.maximum(before, 0), 0),
                        state.last_good_current[None, :])
        used = np.where(current_bad, held, current)
        used = np.where((gap | invalid)[:, None], 0.0, used)
        use_voltage = ~(voltage_bad | stuck | current_bad | invalid[:, None])
        dt_used = np.where(invalid, 0.0, dts)
        hold = np.where(gap | coarse, self.hold, dt_used)
        # certified mode: bounds on the current where the sample does not give it
        lo = np.full(current.shape, np.nan)
        hi = np.full(current.shape, np.nan)
        lo = np.where(current_bad, -self.i_max, lo)
        hi = np.where(current_bad, self.i_max, hi)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            reach = np.minimum(self.i_max, self.window_charge / dts)
        lo = np.where(gap[:, None], -reach[:, None], lo)
        hi = np.where(gap[:, None], reach[:, None], hi)
        lo = np.where(invalid[:, None], 0.0, lo)
        hi = np.where(invalid[:, None], 0.0, hi)
        rejected = ~use_voltage & ~gap[:, None]
        recovering = self._recovering(gap, dt_used, state)[:, None] \
            | (use_voltage & ((self._missed(rejected, hold, state)
                               > np.exp(-s.recovery_time_constants))
                              | (self._start_missed(rejected, dt_used, hold, state)
                                 > defaults.START_TOLERANCE)))
        flags = (np.where(voltage_bad, Flag.VOLTAGE_REJECTED, 0)
                 | np.where(stuck & ~voltage_bad, Flag.VOLTAGE_STUCK, 0)
                 | np.where(current_bad, Flag.CURRENT_REJECTED, 0)
                 | np.where(gap, Flag.TIME_GAP, 0)[:, None]
                 | np.where(coarse, Flag.COARSE_SAMPLING, 0)[:, None]
                 | np.where(invalid, Flag.TIME_INVALID, 0)[:, None]
                 | np.where(recovering, Flag.RECOVERING, 0)).astype(np.int64)
        state.last_current = current[-1].copy()
        state.last_dt = np.full(current.shape[1], dts[-1])
        state.last_good_current = np.where(last[-1] >= 0,
                                           current[np.maximum(last[-1], 0),
                                                   np.arange(current.shape[1])],
                                           state.last_good_current)
        state.started = True
        return Screened(flags, used, use_voltage, dt_used, lo, hi, hold)

    def _recovering(self, gap: np.ndarray, dts: np.ndarray, state: ScreenState) -> np.ndarray:
        """Samples within the recovery window after a gap (not the gap's own); ``state``
        advances. The cells of one call share their sample times, so one clock serves."""
        elapsed = np.cumsum(np.nan_to_num(dts, nan=0.0))
        last = np.maximum.accumulate(np.where(gap, elapsed, -np.inf))
        carried = state.since_gap[0] if state.since_gap.size else np.inf
        since = np.where(np.isfinite(last), elapsed - last, carried + elapsed)
        state.since_gap = np.full(state.since_gap.shape, since[-1])
        return ~gap & (since <= self.settings.recovery_time_constants / self.rate)

    def _start_missed(self, rejected: np.ndarray, dts: np.ndarray, hold: np.ndarray,
                      state: ScreenState) -> np.ndarray:
        """The share of the start's error the rejected readings kept the observer from
        correcting, decayed since (T, cells): an exponential average of ``rejected``
        times ``exp(-rate t)``, ``t`` the record's time before each sample; ``state``
        advances."""
        before = state.elapsed[0] if state.elapsed.size else 0.0
        clock = before + np.cumsum(np.nan_to_num(dts, nan=0.0))
        left = np.exp(-self.rate * np.concatenate([[before], clock[:-1]]))
        beta = np.exp(-self.rate * np.nan_to_num(hold, nan=0.0))
        m = exponential_average(rejected.astype(float) * left[:, None], beta,
                                state.start_missed)
        state.elapsed = np.full(rejected.shape[1], clock[-1])
        state.start_missed = m[-1].copy()
        return m

    def _missed(self, rejected: np.ndarray, dts: np.ndarray, state: ScreenState) -> np.ndarray:
        """The share of the observer's correction missed over its memory after each
        sample, of shape (T, cells): ``m_k = b_k m_(k-1) + (1 - b_k) rejected_k`` with
        ``b_k = exp(-rate dt_k)``, ``dts`` the intervals over which a reading corrects
        (a coarse one only over the hold ``h``); ``state`` advances."""
        beta = np.exp(-self.rate * np.nan_to_num(dts, nan=0.0))
        m = exponential_average(rejected.astype(float), beta, state.missed)
        state.missed = m[-1].copy()
        return m

    def _stuck(self, current: np.ndarray, voltage: np.ndarray, dts: np.ndarray,
               state: ScreenState) -> np.ndarray:
        """Where the voltage has repeated while the current moved, or under load more
        often in a row than the log's own repeats make likely while the charge moved
        should have changed it (:meth:`_should_have_moved`); ``state`` advances."""
        T, cells = current.shape
        first = voltage[:1] == state.last_voltage[None, :] if state.started \
            else np.zeros((1, cells), dtype=bool)
        same = np.concatenate([first, voltage[1:] == voltage[:-1]])
        rows = np.arange(T)[:, None]
        reset = np.maximum.accumulate(np.where(~same, rows, -1), axis=0)
        carried = reset < 0  # still in the run the state ended in
        length = np.where(carried, rows + 1 + state.run_length[None, :], rows - reset + 1)
        segment = np.cumsum(~same, axis=0)
        # the log's repeats are counted where the current is steady from one sample to
        # the next (a drive's changing current moves the voltage every sample; a steady
        # one may leave it inside one step)
        previous = np.concatenate([state.last_current[None, :] if state.started
                                   else current[:1], current[:-1]])
        tolerance = self.settings.stuck_steady * np.abs(current)
        pairs = (np.abs(current) > self.load_current) & (np.abs(current - previous) <= tolerance)
        if not state.started:  # the record's first sample follows nothing
            pairs &= rows > 0
        repeat = same & pairs
        # the current at each run's first sample: a steady run stays near it
        start = np.where(carried, state.run_first[None, :],
                         np.take_along_axis(current, np.maximum(reset, 0), 0))
        # the charge of each interval inside a run (the one before a run's first sample
        # is not in it)
        moved_charge = np.where(same, current * dts[:, None], 0.0)
        # the running extremes, counts and charges inside each run (compiled)
        low, high, in_run, charge = running_in_runs(
            np.ascontiguousarray(current, dtype=float), np.ascontiguousarray(repeat),
            np.ascontiguousarray(moved_charge, dtype=float), np.ascontiguousarray(segment))
        low = np.where(carried, np.minimum(low, state.run_low[None, :]), low)
        high = np.where(carried, np.maximum(high, state.run_high[None, :]), high)
        in_run = np.where(carried, in_run + state.run_loaded[None, :], in_run)
        charge = np.where(carried, charge + state.run_charge[None, :], charge)
        # a regulated voltage (a charger's constant-voltage phase, logged as one value)
        # holds while the charge current only falls towards zero: inside a run, a charge
        # current below its running maximum (a magnitude that rose back) is no regulator
        rise = same & (current < high - self.settings.stuck_steady * np.abs(start))
        rose = self._in_run_any(rise, reset, carried, state.run_rose)
        rate = self._repeat_rate(pairs, repeat, reset, carried, state)
        # at rest (no current before nor then): the repeats in each run, its duration, and
        # the log's rate of repeats at rest when it started
        resting_pairs = (np.abs(current) <= self.load_current) \
            & (np.abs(previous) <= self.load_current)
        if not state.started:
            resting_pairs &= rows > 0
        rest_repeat = same & resting_pairs
        _, _, in_rest, lasting = running_in_runs(
            np.ascontiguousarray(current, dtype=float), np.ascontiguousarray(rest_repeat),
            np.ascontiguousarray(np.where(same, dts[:, None], 0.0), dtype=float),
            np.ascontiguousarray(segment))
        in_rest = np.where(carried, in_rest + state.run_rested[None, :], in_rest)
        lasting = np.where(carried, lasting + state.run_time[None, :], lasting)
        rested = state.rested[None, :] + np.cumsum(resting_pairs, axis=0)
        rest_repeats = state.rest_repeats[None, :] + np.cumsum(rest_repeat, axis=0)
        at, cols = np.maximum(reset, 0), np.arange(cells)[None, :]
        rest_rate = np.where(carried, state.run_rest_rate[None, :],
                             (rest_repeats[at, cols] + 1.0) / (rested[at, cols] + 2.0))
        state.rested, state.rest_repeats = rested[-1].astype(float), rest_repeats[-1].astype(float)
        state.run_rested, state.run_time = in_rest[-1].astype(float), lasting[-1].copy()
        state.run_rest_rate = rest_rate[-1].copy()
        step = self._typical_step(voltage, state)
        state.last_voltage = voltage[-1].copy()
        state.run_length = length[-1].astype(np.int64)
        state.run_low, state.run_high = low[-1].copy(), high[-1].copy()
        state.run_loaded = in_run[-1].astype(np.int64)
        state.run_rate = rate[-1].copy()
        state.run_charge = charge[-1].copy()
        state.run_first = start[-1].copy()
        state.run_rose = rose[-1].copy()
        long = length >= self.settings.stuck_samples
        regulated = (rose == 0.0) & (high < 0.0) & (voltage >= self.v_regulated)
        stuck = long & (high - low > self.stuck_current) & ~regulated
        # the chance of so many repeats in a row at the log's rate of repeats under load
        with np.errstate(divide="ignore"):
            improbable = in_run * np.log(rate) < np.log(self.settings.stuck_improbable)
        # steady: no drift from the run's first current (a charger's constant-voltage
        # phase holds the voltage while the current falls)
        steady = np.abs(current - start) <= tolerance
        with np.errstate(divide="ignore", invalid="ignore"):
            lasted = np.abs(charge / start) >= self.settings.stuck_min_time
        check = long & ~stuck & improbable & steady & lasted
        if check.any():
            at = np.nonzero(check)
            stuck[at] = self._should_have_moved(voltage[at], current[at], charge[at],
                                                step[at], rate[at])
        # a noisy log's voltage at rest, one value for seconds
        with np.errstate(divide="ignore"):
            at_rest = long & (in_rest == length - 1) & (rest_rate < self.settings.stuck_rare) \
                & (in_rest * np.log(rest_rate) < np.log(self.settings.stuck_improbable)) \
                & (lasting >= self.settings.stuck_min_time)
        return stuck | at_rest

    @staticmethod
    def _in_run_any(event: np.ndarray, reset: np.ndarray, carried: np.ndarray,
                    before: np.ndarray) -> np.ndarray:
        """1.0 from the first ``event`` of each run of repeated voltages on, else 0.0;
        ``reset`` the row each run starts at (negative: the run the state ended in, whose
        value so far is ``before``)."""
        counted = np.cumsum(event, axis=0)
        padded = np.vstack([np.zeros((1, event.shape[1])), counted])
        since = counted - np.take_along_axis(padded, np.maximum(reset, 0), 0)
        seen = (since > 0).astype(float)
        return np.where(carried, np.maximum(seen, before[None, :]), seen)

    def _typical_step(self, voltage: np.ndarray, state: ScreenState) -> np.ndarray:
        """The log's typical voltage step up to each sample (shape (T, cells); inf before
        any): the geometric mean of the changes between consecutive voltages of 1 uV or
        more, so that one odd change (a float's round-off, a glitch) does not set the
        resolution; ``state`` advances."""
        previous = np.concatenate([state.last_voltage[None, :] if state.started
                                   else voltage[:1], voltage[:-1]])
        change = np.abs(voltage - previous)
        counted = change >= MIN_STEP
        count = state.step_count[None, :] + np.cumsum(counted, axis=0)
        logs = state.step_log_sum[None, :] + np.cumsum(
            np.log(np.where(counted, change, 1.0)), axis=0)
        state.step_count, state.step_log_sum = count[-1].astype(float), logs[-1].copy()
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(count >= defaults.STUCK_STEP_COUNT, np.exp(logs / count), np.inf)

    @staticmethod
    def _repeat_rate(pairs: np.ndarray, repeat: np.ndarray, reset: np.ndarray,
                     carried: np.ndarray, state: ScreenState) -> np.ndarray:
        """The log's rate of repeats under load when each sample's run started (shape
        (T, cells)): ``(repeats + 1) / (samples + 2)`` over the samples under load up
        to the run's first one (a run does not vouch for itself); ``state`` advances."""
        loaded = state.loaded[None, :] + np.cumsum(pairs, axis=0)
        repeats = state.repeats[None, :] + np.cumsum(repeat, axis=0)
        at = np.maximum(reset, 0)
        cols = np.arange(pairs.shape[1])[None, :]
        rate = (repeats[at, cols] + 1.0) / (loaded[at, cols] + 2.0)
        state.loaded, state.repeats = loaded[-1].astype(float), repeats[-1].astype(float)
        return np.where(carried, state.run_rate[None, :], rate)
