r"""Compiled kernels of the estimator's recursions along time (numba).

What runs sample after sample, each sample depending on the one before, cannot be
handed to numpy or BLAS without a Python call per sample; compiled, a sample costs its
arithmetic and no call at all. The kernels:

- :func:`run_sensitivities`: the observer and its four sensitivities. Per sample
  interval ``k -> k + 1``, with the maps ``E, F, Gc, G1`` of that interval
  (:class:`~socbounds.estimation.observer.SensitivitySystem`)::

      chat = q S2 + gamma S3 + delta S4
      S1+ = E S1 + F chat + G1 [q I, gamma phi]
      S2+ = E S2 + Gc[:, 0] I
      S3+ = E S3 + Gc[:, 1] phi
      S4+ = E S4

  about ``5 N^2`` multiply-adds a sample. The loops run over the rows of the maps'
  transposes, so that the innermost loop is an ``axpy`` over contiguous memory, which
  the compiler vectorises without reordering any sum's terms beyond the order of
  ``j``. :func:`step_cells` is one interval of it for a few cells (a streaming step);
  one step of many cells is a matrix product across the cells, which BLAS does best
  (:meth:`~socbounds.estimation.observer.SensitivitySystem.step` chooses).
- :func:`screen_time`, :func:`screen_stuck` and :func:`screen_samples`: the screening's
  rules, sample after sample, each carrying its state from one to the next
  (:mod:`socbounds.estimation.screening`).
- :func:`exponential_recursion`: the exponential average at the observer's rate, of the
  re-anchoring's scatter (:func:`scatter_averages`, :mod:`socbounds.estimation.anchoring`)
  and, step by step, of the screening's missed share of the correction.
- :func:`certified_bank` and :func:`gap_histories`: the certified engine's filters on
  shared rates, noise covariance on a grid of rates and gap filters
  (:mod:`socbounds.estimation.certified`; its preimage's scans are in
  :mod:`socbounds.estimation.preimage_kernels`).

Each is checked against a plain numpy form of the same maths in
``tests/test_hot_path_oracles.py``. numba is imported with this module, which its
users import on first use (not at ``import socbounds``); the machine code is cached on
disk (``cache=True``): the first run on a machine compiles (several seconds), later
ones load it.
"""

from __future__ import annotations

import numpy as np

from socbounds.estimation.flags import Flag
from socbounds.jit import compiled

#: the screening's flag bits (compile-time constants of the kernels)
_VOLTAGE_REJECTED, _VOLTAGE_STUCK, _CURRENT_REJECTED = (
    int(Flag.VOLTAGE_REJECTED), int(Flag.VOLTAGE_STUCK), int(Flag.CURRENT_REJECTED))
_TIME_GAP, _COARSE, _TIME_INVALID, _RECOVERING = (
    int(Flag.TIME_GAP), int(Flag.COARSE_SAMPLING), int(Flag.TIME_INVALID), int(Flag.RECOVERING))


@compiled
def run_sensitivities(  # pragma: no cover - compiled (checked against an oracle)
    e_t: np.ndarray,
    f_t: np.ndarray,
    gc: np.ndarray,
    g1: np.ndarray,
    index: np.ndarray,
    theta: np.ndarray,
    x0: np.ndarray,
    inputs: np.ndarray,
) -> np.ndarray:
    """Stacked states after every interval of one cell.

    Parameters
    ----------
    e_t, f_t : ndarray, shape (K, N, N)
        ``E^T`` and ``F^T`` of the ``K`` distinct intervals.
    gc, g1 : ndarray, shape (K, N, 2)
    index : ndarray of int64, shape (T,)
        The distinct interval of each interval.
    theta : ndarray, shape (4,)
        ``(eps, q, gamma, delta)``.
    x0 : ndarray, shape (4 N,)
    inputs : ndarray, shape (T, 2)
        ``(I, phi)`` held over each interval.

    Returns
    -------
    ndarray, shape (T + 1, 4 N)
    """
    n = e_t.shape[1]
    steps = inputs.shape[0]
    out = np.empty((steps + 1, 4 * n))
    out[0] = x0
    acc = np.empty((5, n))
    for k in range(steps):
        _interval(e_t, f_t, gc, g1, index[k], theta, out[k], inputs[k, 0], inputs[k, 1], acc,
                  out[k + 1])
    return out


@compiled(inline="always")
def _interval(e_t, f_t, gc, g1, m, theta, prev, current, phi, acc, nxt):  # pragma: no cover
    """One interval of the recursion of :func:`run_sensitivities` (maps ``m``): ``prev``
    to ``nxt``, ``acc`` (5, N) scratch."""
    n = e_t.shape[1]
    q, gamma, delta = theta[1], theta[2], theta[3]
    acc[:] = 0.0
    for j in range(n):
        s1, s2, s3, s4 = prev[j], prev[n + j], prev[2 * n + j], prev[3 * n + j]
        chat = q * s2 + gamma * s3 + delta * s4
        for i in range(n):
            e = e_t[m, j, i]
            acc[0, i] += e * s1
            acc[1, i] += e * s2
            acc[2, i] += e * s3
            acc[3, i] += e * s4
            acc[4, i] += f_t[m, j, i] * chat
    qi, gp = q * current, gamma * phi
    for i in range(n):
        nxt[i] = acc[0, i] + acc[4, i] + (g1[m, i, 0] * qi + g1[m, i, 1] * gp)
        nxt[n + i] = acc[1, i] + gc[m, i, 0] * current
        nxt[2 * n + i] = acc[2, i] + gc[m, i, 1] * phi
        nxt[3 * n + i] = acc[3, i]


@compiled
def step_cells(e_t, f_t, gc, g1, theta, x, current, phi):  # pragma: no cover - compiled
    """One interval of :func:`run_sensitivities` for each of a few cells: stacked states
    ``x`` (4 N, cells) driven by ``current, phi`` (cells,), the maps (1, N, N) and
    (1, N, 2) of the interval."""
    out = np.empty(x.shape)
    acc = np.empty((5, e_t.shape[1]))
    prev, nxt = np.empty(x.shape[0]), np.empty(x.shape[0])
    for c in range(x.shape[1]):
        prev[:] = x[:, c]
        _interval(e_t, f_t, gc, g1, 0, theta, prev, current[c], phi[c], acc, nxt)
        out[:, c] = nxt
    return out


@compiled(inline="always")
def _finite(dt):  # pragma: no cover - compiled
    """An interval as numpy's ``nan_to_num`` makes it (nan: none, 0)."""
    if np.isnan(dt):
        return 0.0
    return min(dt, 1.7976931348623157e308)


@compiled
def screen_time(dts, last_dt, rate, hold, max_interval, gap_ratio, gap_limit, min_gap,
                coarse_limit):  # pragma: no cover - compiled (checked against an oracle)
    """The screening's rules on the sample intervals ``dts`` (T,), ``last_dt`` the one
    before them (nan: none): ``invalid``, ``gap`` and ``coarse`` per sample
    (:mod:`socbounds.estimation.screening`)."""
    T = dts.size
    invalid = np.zeros(T, dtype=np.bool_)
    gap = np.zeros(T, dtype=np.bool_)
    coarse = np.zeros(T, dtype=np.bool_)
    previous = last_dt
    for t in range(T):
        dt = dts[t]
        scaled = rate * dt
        invalid[t] = dt > max_interval
        # an outage: many times the interval before it, and many times the finest
        # coarse interval (a logger's hiccup of a second or two stays coarse sampling)
        outage = dt > gap_ratio * previous and dt > gap_ratio * hold
        gap[t] = not invalid[t] and ((scaled > gap_limit and dt > min_gap) or outage)
        coarse[t] = not invalid[t] and not gap[t] and scaled > coarse_limit
        previous = dt
    return invalid, gap, coarse


@compiled
def screen_stuck(  # pragma: no cover - compiled (checked against an oracle)
    current, voltage, dts, started, limits, last_voltage, last_current, run_length,
    run_low, run_high, run_loaded, run_rate, loaded, repeats, run_charge, run_first,
    step_count, step_log_sum, run_rose, rested, rest_repeats, run_rested, run_rest_rate,
    run_time,
):
    """The stuck-voltage rule along time, per cell (columns of ``current, voltage``
    (T, cells)); the state arrays (per cell) advance in place.

    ``limits`` holds ``stuck_samples, stuck_steady, stuck_current [A], load_current [A],
    v_regulated [V], stuck_improbable, stuck_min_time [s], step_count`` (the changes
    needed before a typical step is known), ``min_step [V]``, ``stuck_rare``. Returns
    ``stuck`` (the voltage repeated while the current moved, or at rest for at least
    ``stuck_min_time`` in a log whose voltage at rest repeats less often than
    ``stuck_rare``, more often in a row than its rate of repeats at rest makes likely:
    a noisy sensor does not read one value for seconds), ``check`` (repeated under a
    steady current for long and improbably: the caller asks whether the charge moved
    should have shown, ``Screener._should_have_moved``), and per sample the run's charge
    [C], the log's typical step [V] and its rate of repeats under load at the run's start.
    """
    T, cells = current.shape
    (stuck_samples, steady_share, stuck_current, load_current, v_regulated, improbable,
     min_time, step_needed, min_step, rare) = limits
    log_improbable = np.log(improbable)
    stuck = np.zeros((T, cells), dtype=np.bool_)
    check = np.zeros((T, cells), dtype=np.bool_)
    charge_out, step_out, rate_out = np.empty((T, cells)), np.empty((T, cells)), \
        np.empty((T, cells))
    for c in range(cells):
        v_before, i_before = last_voltage[c], last_current[c]
        length, low, high, in_run = run_length[c], run_low[c], run_high[c], run_loaded[c]
        rate, n_loaded, n_repeats, charge = run_rate[c], loaded[c], repeats[c], run_charge[c]
        first, count, log_sum, rose = run_first[c], step_count[c], step_log_sum[c], run_rose[c]
        n_rested, n_rest_repeats, in_rest = rested[c], rest_repeats[c], run_rested[c]
        rest_rate, lasting = run_rest_rate[c], run_time[c]
        for t in range(T):
            i, v = current[t, c], voltage[t, c]
            follows = started or t > 0  # the record's first sample follows nothing
            if not follows:
                v_before, i_before = v, i
            same = follows and v == v_before
            tolerance = steady_share * abs(i)
            # the log's repeats are counted where the current is steady from one sample
            # to the next (a drive's changing current moves the voltage every sample)
            pair = follows and abs(i) > load_current and abs(i - i_before) <= tolerance
            repeat = same and pair
            n_loaded += pair
            n_repeats += repeat
            # and at rest (no current before nor now): a noisy sensor seldom repeats
            rest_pair = follows and abs(i) <= load_current and abs(i_before) <= load_current
            n_rested += rest_pair
            n_rest_repeats += same and rest_pair
            if same:
                length += 1
                low, high = min(low, i), max(high, i)
                in_run += repeat
                in_rest += rest_pair
                charge += i * _finite(dts[t])
                lasting += _finite(dts[t])
            else:  # a run starts: its first current, and the log's rates of repeats so far
                length, low, high, in_run, charge, rose = 1, i, i, 0, 0.0, 0.0
                in_rest, lasting = 0.0, 0.0
                first = i
                rate = (n_repeats + 1.0) / (n_loaded + 2.0)
                rest_rate = (n_rest_repeats + 1.0) / (n_rested + 2.0)
            # a charge current below its run's running maximum (a magnitude that rose
            # back) is no regulator's constant-voltage phase
            if same and i < high - steady_share * abs(first):
                rose = 1.0
            change = abs(v - v_before)
            if change >= min_step:
                count += 1.0
                log_sum += np.log(change)
            step = np.exp(log_sum / count) if count >= step_needed else np.inf
            long = length >= stuck_samples
            regulated = rose == 0.0 and high < 0.0 and v >= v_regulated
            moved = long and high - low > stuck_current and not regulated
            lasted = (abs(charge / first) >= min_time) if first != 0.0 else charge != 0.0
            check[t, c] = (long and not moved and in_run * np.log(rate) < log_improbable
                           and abs(i - first) <= tolerance and lasted)
            resting = (long and in_rest == length - 1 and rest_rate < rare
                       and in_rest * np.log(rest_rate) < log_improbable and lasting >= min_time)
            stuck[t, c] = moved or resting
            charge_out[t, c], step_out[t, c], rate_out[t, c] = charge, step, rate
            v_before, i_before = v, i
        last_voltage[c], last_current[c] = v_before, i_before
        run_length[c], run_low[c], run_high[c], run_loaded[c] = length, low, high, in_run
        run_rate[c], loaded[c], repeats[c], run_charge[c] = rate, n_loaded, n_repeats, charge
        run_first[c], step_count[c], step_log_sum[c], run_rose[c] = first, count, log_sum, rose
        rested[c], rest_repeats[c], run_rested[c] = n_rested, n_rest_repeats, in_rest
        run_rest_rate[c], run_time[c] = rest_rate, lasting
    return stuck, check, charge_out, step_out, rate_out


@compiled
def screen_samples(  # pragma: no cover - compiled (checked against an oracle)
    current, voltage, dts, invalid, gap, coarse, stuck, limits, last_good_current, missed,
    since_gap, elapsed, start_missed,
):
    """The screening's decisions per sample and cell (arrays (T, cells)) from the rules'
    findings; the state (per cell) advances in place.

    ``limits`` holds ``i_max [A], v_low, v_high [V], rate [1/s], hold [s], window charge
    [C], recovery time constants, start tolerance``. A used reading is recovering within
    that many time constants after a gap, while the share of the correction rejected
    readings made the observer miss exceeds ``exp(-recovery)``, or while the share of
    the start's error (which may span the whole window) they kept it from correcting,
    decayed since at the observer's rate, exceeds the start tolerance. Returns the flags,
    the current the observer is driven with, whether the voltage is used, the current's
    bounds where the record does not give it (nan elsewhere) and each sample's hold.
    """
    T, cells = current.shape
    i_max, v_low, v_high, rate, hold, window_charge, recovery, start_tolerance = limits
    recovery_time, threshold = recovery / rate, np.exp(-recovery)
    flags = np.zeros((T, cells), dtype=np.int64)
    used = np.empty((T, cells))
    use_voltage = np.empty((T, cells), dtype=np.bool_)
    low, high = np.full((T, cells), np.nan), np.full((T, cells), np.nan)
    holds = np.empty(T)
    since = since_gap[0] if since_gap.size else np.inf
    # the record's clock: from a given start the observer converges from an error that may
    # span the whole window, exp(-rate t) of it left at time t; a reading rejected then
    # keeps it from correcting its share of that
    clock = elapsed[0] if elapsed.size else 0.0
    for t in range(T):
        dt_used = 0.0 if invalid[t] else dts[t]
        holds[t] = hold if gap[t] or coarse[t] else dt_used
        since = 0.0 if gap[t] else since + _finite(dt_used)
        left = np.exp(-rate * clock)  # of the start's error, before this sample
        clock += _finite(dt_used)
        beta = np.exp(-rate * _finite(holds[t]))
        # the current over a gap may have moved the cell across its whole window
        reach = min(i_max, window_charge / dts[t]) if gap[t] else 0.0
        for c in range(cells):
            i, v = current[t, c], voltage[t, c]
            current_bad = abs(i) > i_max
            voltage_bad = v < v_low or v > v_high
            use = not (voltage_bad or stuck[t, c] or current_bad or invalid[t])
            # the last good current is held over a rejected one; none over a gap
            used[t, c] = 0.0 if gap[t] or invalid[t] else (
                last_good_current[c] if current_bad else i)
            if not current_bad:
                last_good_current[c] = i
            if current_bad:
                low[t, c], high[t, c] = -i_max, i_max
            if gap[t]:
                low[t, c], high[t, c] = -reach, reach
            if invalid[t]:
                low[t, c], high[t, c] = 0.0, 0.0
            # the share of the observer's correction the rejected readings made it miss
            rejected = 1.0 if not use and not gap[t] else 0.0
            missed[c] = _averaged(rejected, beta, missed[c])
            start_missed[c] = _averaged(rejected * left, beta, start_missed[c])
            recovering = (not gap[t] and since <= recovery_time) or (
                use and (missed[c] > threshold or start_missed[c] > start_tolerance))
            use_voltage[t, c] = use
            flags[t, c] = ((_VOLTAGE_REJECTED if voltage_bad else 0)
                           | (_VOLTAGE_STUCK if stuck[t, c] and not voltage_bad else 0)
                           | (_CURRENT_REJECTED if current_bad else 0)
                           | (_TIME_GAP if gap[t] else 0) | (_COARSE if coarse[t] else 0)
                           | (_TIME_INVALID if invalid[t] else 0)
                           | (_RECOVERING if recovering else 0))
    since_gap[:] = since
    elapsed[:] = clock
    return flags, used, use_voltage, low, high, holds


@compiled
def recent_peaks(i_lo, i_hi, decays, peak):  # pragma: no cover - compiled (checked)
    """The certified engine's recent peak discharge and charge currents [A] after each
    sample (T, 2): each sample's own, or the one before decayed by ``decays`` (nan: the
    record's first sample, where it starts), whichever is larger; ``peak`` the one
    before the first sample."""
    out = np.empty((i_lo.size, 2))
    discharge, charge = peak[0], peak[1]
    for k in range(i_lo.size):
        size_d, size_c = max(i_hi[k], 0.0), max(-i_lo[k], 0.0)
        if np.isnan(decays[k]):
            discharge, charge = size_d, size_c
        else:
            discharge = max(size_d, decays[k] * discharge)
            charge = max(size_c, decays[k] * charge)
        out[k, 0], out[k, 1] = discharge, charge
    return out


@compiled
def _zoh(lam, dt):  # pragma: no cover - compiled
    """``exp(lam dt)`` and the held-input gain ``(exp(lam dt) - 1)/lam`` of one mode."""
    x = lam * dt
    if x == 0.0:
        return np.exp(x), dt
    return np.exp(x), np.expm1(x) / lam


@compiled
def certified_bank(  # pragma: no cover - compiled (checked against an oracle)
    rates, noise_rates, modes, nominal, fit_pos, fit_neg, fit_error, width_fit, noise_squares,
    free_readout, surface, pairs, dts, inputs, s_lo, s_hi, largest, z, z_bias, noise, clock,
):
    """The certified engine's bank on shared rates after every sample, one interval at a
    time, read out as it goes (the states of every sample are never stored).

    Per interval ``dt`` (``nan``: none, the record's first sample) and rate ``nu``, with
    ``a = exp(nu dt)`` and ``beta = (a - 1)/nu``::

        z+ = a z + beta u                              (the filtered inputs, per channel)
        noise+ = a_i a_j noise + s^2 beta_i beta_j     (per band edge, on the noise rates)

    the nominal observer's bias filter at its own modes, and the clock. ``z, z_bias,
    noise, clock`` (the state) are advanced in place
    (:mod:`socbounds.estimation.exponential_sums` for the maths).

    Parameters
    ----------
    rates, noise_rates : ndarray, shapes (R,), (M,)
        The shared rates and the noise grid's.
    modes : ndarray, shape (L, N)
        The levels' modes (of the initial state's free response).
    nominal : ndarray, shape (N,)
        The nominal observer's modes.
    fit_pos, fit_neg : ndarray, shape (L, 2, 2, R)
        Per level, output (SOC, surface) and input (current, surface), the residues of
        the weights' positive and negative parts.
    fit_error : ndarray, shape (L, 2, 2)
        The fits' L1 errors, per unit current and unit surface concentration.
    width_fit : ndarray, shape (R,)
        The SOC's weights of the band width and the branch gaps at the middle level.
    noise_squares : ndarray, shape (L, 4, P)
        The four noise functionals' (SOC and surface, each by the sign of its weights)
        split weights' products over the pairs ``i <= j`` (twice off the diagonal).
    free_readout : ndarray, shape (L, 2, N)
        The outputs' weights of each mode's free response.
    surface : float
        The largest surface concentration the surface channels carry.
    pairs : ndarray of int64, shape (2, P)
        The rate pairs ``i <= j`` of the packed noise covariance.
    dts : ndarray, shape (T,)
    inputs : ndarray, shape (T, 7)
        The filtered channels (current low and high, surface low and high, band width,
        branch gaps), then the bias input.
    s_lo, s_hi : ndarray, shape (T,)
        The noise's standard deviation at the band's lower and upper edge.
    largest : ndarray, shape (T,)
        The largest current magnitude up to each sample.
    z, z_bias, noise, clock : ndarray, shapes (6, R), (N,), (2, P), (1,)

    Returns
    -------
    low, high : ndarray, shape (T, L, 2)
        The outputs' bounds from the filtered bands (each rate's state lies between the
        states of its input's edges; positive residues take the low edge for the low
        bound, negative ones the high edge), widened by the fits' errors.
    unit : ndarray, shape (T, L, 2)
        The outputs' free response (per unit ``delta``).
    width, ambiguity : ndarray, shape (T,)
        The SOC's share of the band width and of the branch gaps at the middle level.
    z_bias : ndarray, shape (T, N)
    var : ndarray, shape (T, 2, L, 4)
        Upper bounds on the noise functionals' variances.
    """
    steps = dts.size
    channels, count = z.shape
    levels, n = modes.shape
    kinds, count_pairs = noise_rates.size, pairs.shape[1]
    first, second = pairs[0], pairs[1]
    na_ = np.empty(kinds)
    nb_ = np.empty(kinds)
    low = np.zeros((steps, levels, 2))
    high = np.zeros((steps, levels, 2))
    unit = np.zeros((steps, levels, 2))
    width = np.zeros(steps)
    ambiguity = np.zeros(steps)
    zb_out = np.empty((steps, n))
    var = np.zeros((steps, 2, levels, 4))
    decay = np.empty(n)
    for k in range(steps):
        dt = dts[k]
        if not np.isnan(dt):
            clock[0] += dt
            for q in range(count):
                a, beta = _zoh(rates[q], dt)
                for ch in range(channels):
                    z[ch, q] = a * z[ch, q] + beta * inputs[k, ch]
            s2_lo, s2_hi = s_lo[k] ** 2, s_hi[k] ** 2
            for m in range(kinds):
                na_[m], nb_[m] = _zoh(noise_rates[m], dt)
            for p in range(count_pairs):
                i, j = first[p], second[p]
                aa, bb = na_[i] * na_[j], nb_[i] * nb_[j]
                noise[0, p] = aa * noise[0, p] + s2_lo * bb
                noise[1, p] = aa * noise[1, p] + s2_hi * bb
            for i in range(n):
                na, nb = _zoh(nominal[i], dt)
                z_bias[i] = na * z_bias[i] + nb * inputs[k, channels]
        zb_out[k] = z_bias
        t = clock[0]
        for lv in range(levels):
            for i in range(n):
                decay[i] = np.exp(modes[lv, i] * t)
            for f in range(2):
                lo_sum = hi_sum = free_sum = 0.0
                for q in range(count):
                    # the current channels (0, 1), then the surface channels (2, 3)
                    pi, ni = fit_pos[lv, f, 0, q], fit_neg[lv, f, 0, q]
                    ps, ns = fit_pos[lv, f, 1, q], fit_neg[lv, f, 1, q]
                    lo_sum += pi * z[0, q] + ni * z[1, q] + ps * z[2, q] + ns * z[3, q]
                    hi_sum += pi * z[1, q] + ni * z[0, q] + ps * z[3, q] + ns * z[2, q]
                for i in range(n):
                    free_sum += free_readout[lv, f, i] * decay[i]
                lost = fit_error[lv, f, 0] * largest[k] + fit_error[lv, f, 1] * surface
                low[k, lv, f], high[k, lv, f] = lo_sum - lost, hi_sum + lost
                unit[k, lv, f] = free_sum
        for q in range(count):
            width[k] += width_fit[q] * z[4, q]
            ambiguity[k] += width_fit[q] * z[5, q]
        for e in range(2):
            for lv in range(levels):
                for fn in range(4):
                    total = 0.0
                    for p in range(count_pairs):
                        total += noise_squares[lv, fn, p] * noise[e, p]
                    var[k, e, lv, fn] = total
    return low, high, unit, width, ambiguity, zb_out, var


@compiled
def gap_histories(gap_lam, dts, i_lo, i_hi, gap):  # pragma: no cover - compiled
    """The plant's gap modes driven by the current band's edges, one interval at a time.

    ``gap`` (shape (E, 2, M): ``eps`` extreme, current edge, mode) is advanced in place;
    returns its value after every sample (T, E, 2, M) and each interval's ``exp(lam dt)``
    and held-input gain (T, E, M; 1 and 0 where there is no interval).
    """
    steps = dts.size
    extremes, m = gap_lam.shape
    z = np.empty((steps, extremes, 2, m))
    ga = np.ones((steps, extremes, m))
    gb = np.zeros((steps, extremes, m))
    for k in range(steps):
        if not np.isnan(dts[k]):
            for e in range(extremes):
                for i in range(m):
                    a, b = _zoh(gap_lam[e, i], dts[k])
                    ga[k, e, i], gb[k, e, i] = a, b
                    gap[e, 0, i] = a * gap[e, 0, i] + b * i_lo[k]
                    gap[e, 1, i] = a * gap[e, 1, i] + b * i_hi[k]
        z[k] = gap
    return z, ga, gb


@compiled(inline="always")
def _averaged(x, b, previous):  # pragma: no cover - compiled
    """One step of the exponential average: ``(1 - b) x + b previous``."""
    return (1.0 - b) * x + b * previous


@compiled
def exponential_recursion(  # pragma: no cover - compiled (checked against an oracle)
    x: np.ndarray, beta: np.ndarray, last: np.ndarray
) -> np.ndarray:
    """``y_k = (1 - b_k) x_k + b_k y_(k-1)`` after each row of ``x`` (T, cells), from
    ``y_(-1) = last``."""
    rows, cells = x.shape
    y = np.empty((rows, cells))
    previous = last.copy()
    for k in range(rows):
        b = beta[k]
        for c in range(cells):
            previous[c] = _averaged(x[k, c], b, previous[c])
            y[k, c] = previous[c]
    return y


@compiled
def scatter_averages(residual, used, dts, rate, scatter, weight):  # pragma: no cover
    """The re-anchoring's averages after the last row of ``residual`` and ``used`` (T,
    cells): the exponential averages at ``rate`` (:func:`exponential_recursion`, decay
    ``exp(-rate dt)``, no interval: none) of the squared residuals where ``used`` (0
    elsewhere) and of ``used``, from ``scatter`` and ``weight``."""
    beta = np.empty(dts.size)
    for k in range(dts.size):
        beta[k] = np.exp(-rate * (0.0 if np.isnan(dts[k]) else dts[k]))
    squares = np.where(used, residual * residual, 0.0)
    return (exponential_recursion(squares, beta, scatter)[-1],
            exponential_recursion(used.astype(np.float64), beta, weight)[-1])
