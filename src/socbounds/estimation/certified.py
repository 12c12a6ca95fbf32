r"""Certified interval bounds: a set-membership bound on the true cell's SOC.

The derivation, the assumptions and what is guaranteed are in
``docs/certified-bounds.md``; in short:

1. **The truth is the observer driven by the truth.** An SPM anode obeys the
   observer's own equation with the output injection fed its own surface
   concentration, ``y = c_ss``: the true state is the observer's response to the
   true current, the true surface concentration and the true initial state, at the
   true ``eps``.
2. **Voltage side: a band of admissible surface concentrations per sample.** The
   sensors' errors, the noise bound and the model-error band make a band on the
   cell's voltage; its preimage under the SPM output map (over the current band and
   the bands of the anode's and the cathode's surface-minus-bulk gaps, which place the
   cathode) is the
   set of surface concentrations consistent with the sample. Where the voltage
   curve is flat the preimage is wide; where it is not monotone it may have several
   branches, of which those the surface can reach from the previous sample's are
   kept. Scaled by the ``gamma`` range this is ``[y_lo, y_hi]``.
3. **Linear propagation, causal and exact in sign.** For each ``eps`` level the
   observer's state matrix has real negative eigenvalues, so in modal coordinates
   every mode's response to an input sequence is a positive weighting of it. The
   output's range over interval-valued inputs is then a bank of first-order filters
   of the inputs' lower and upper edges (exact when all modes' weights share a sign,
   as they do here; conservative otherwise), for any sample intervals. The bank is
   carried on a few rates shared by every level and output, each output's response
   fitted there with its L1 error times the largest input added
   (:mod:`~socbounds.estimation.exponential_sums`): a cell's state is a few hundred
   numbers, not every mode of every level.
4. **Noise.** Zero-mean Gaussian voltage noise moves the band's edges randomly: their
   bias is removed (Gauss-Hermite quadrature at the observer's own voltage estimate and
   over the reading +- ``z`` standard deviations) and their spread, propagated through
   the observer (the modes split onto a grid of rates by convexity, whose covariance
   bounds the variance), widens the bound by ``z`` standard deviations.
5. **``eps``** is taken on a grid of levels; between levels a margin from the grid's
   second differences is added.

Everything is computed sample by sample from the past only: the batch run and the
streaming observer (:class:`~socbounds.estimation.streaming.IntervalObserver`)
share :class:`CertifiedEngine` and give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

from socbounds.cell.electrochemistry import kinetic_scales
from socbounds.cell.parameters import FARADAY
from socbounds.cell.reduced import STOICHIOMETRY_EDGE, ReducedModel, diffusion_tied, reduced_model
from socbounds.errors import ParameterError
from socbounds.estimation.observer import ObserverModel
from socbounds.estimation.uncertainty import UncertaintyModel

#: stoichiometry grid of the preimage search, and the sub-points of a cell where an
#: edge of the deterministic band is pinned down
GRID = 401
REFINE = 16
#: the noise-inclusive band that decides which branches of the preimage are kept is
#: the deterministic band widened by this many noise standard deviations
SELECT_Z = 4.0
#: added to the surface's reach per interval (stoichiometry)
REACH_FLOOR = 1e-3
#: Gauss-Hermite nodes of the noise expectations
QUADRATURE = 7
#: rows per block of the vectorised preimage (memory)
CHUNK = 1024
#: rows of the preimage's curves (a whole grid each) from which they are split across
#: the cores' threads (:func:`socbounds.threads.by_rows`)
PREIMAGE_ROWS = 64
#: filtered inputs per mode: current lo/hi, surface lo/hi, band width, branch gaps
CHANNELS = 6
#: the voltage band [V] of a sample whose voltage is rejected: admits everything
UNINFORMED = 1e3
#: each particle's exact sphere modes kept for its surface-minus-bulk gap (the rest
#: bounded by their weight: 1.7 % of the steady gap)
GAP_MODES = 60
#: the modal bank's shared rates: each level's slowest modes exactly and a geometric
#: grid over the rest (:func:`~socbounds.estimation.exponential_sums.shared_rates`)
BANK_SLOWEST, BANK_GRID = 3, 16
#: the gap modes' shared rates, per particle
GAP_SLOWEST, GAP_GRID = 3, 24
#: rates of the grid that carries the noise's covariance
NOISE_RATES = 10
#: where the noise's bias and spread are evaluated besides the observer's own voltage
#: estimate: this many voltages evenly over the reading -+ ``z`` noise standard deviations
#: (where the true voltage is, at ``confidence``)
NOISE_CENTRES = 7
#: flag bits (see socbounds.estimation.flags.Flag)
F_CLAMPED, F_AMBIGUOUS, F_WEAK, F_INCONSISTENT, F_UNCALIBRATED = 1, 2, 8, 16, 2048


def _modes(A: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Real eigen-decomposition ``A = V diag(lam) V^-1`` (an error if it is not real)."""
    lam, V = np.linalg.eig(A)
    if np.abs(lam.imag).max() > 1e-9 * np.abs(lam).max():
        raise ParameterError(
            f"the {what} has complex eigenvalues: the certified bound needs real ones "
            "(try another lam or n_radial)"
        )
    order = np.argsort(lam.real)
    lam, V = lam.real[order], V.real[:, order]
    try:
        return lam, V, np.linalg.inv(V)
    except np.linalg.LinAlgError:
        raise ParameterError(
            f"the {what} has no basis of modes (its eigenvectors are dependent): the "
            "certified bound needs one; check the cell's diffusion time and the eps "
            "bounds (a fitted cell's uncertainty), or try another lam or n_radial"
        ) from None


def _resolved(dts: np.ndarray) -> np.ndarray:
    """Sample intervals resolved to 1 us, as the observer resolves them (``nan`` stays:
    no interval)."""
    return np.round(np.asarray(dts, dtype=float) * 1e6) * 1e-6


def sphere_roots(count: int) -> np.ndarray:
    """The first ``count`` positive roots of ``tan(b) = b`` (a sphere's diffusion modes
    under a flux boundary: 4.4934, 7.7253, ...), by Newton's method from
    ``(k + 1/2) pi`` below."""
    k = np.arange(1, count + 1)
    b = (k + 0.5) * np.pi - 1.0 / ((k + 0.5) * np.pi)
    for _ in range(50):  # f = b cos b - sin b, f' = -b sin b
        step = (b * np.cos(b) - np.sin(b)) / (-b * np.sin(b))
        b = b - step
        if np.max(np.abs(step)) < 1e-14 * b.max():
            break
    return b


def _readout_bounds(kappa: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (T, eps extremes) on ``sum_n kappa z`` from the low and high edge of each
    mode's state, ``z`` of shape (T, eps extremes, edge, mode): the states driven by the
    current band's edges (every mode's filter weights the past positively, so its state
    lies between the edges'), or bounds on their change over an interval."""
    kp, kn = _pos(kappa), _neg(kappa)
    lows = np.einsum("en,ten->te", kp, z[:, :, 0]) + np.einsum("en,ten->te", kn, z[:, :, 1])
    highs = np.einsum("en,ten->te", kp, z[:, :, 1]) + np.einsum("en,ten->te", kn, z[:, :, 0])
    return lows, highs


def _noise(edge: np.ndarray, w: np.ndarray, lower: bool) -> tuple[np.ndarray, np.ndarray]:
    """Bias and spread of one edge of the band, ``edge`` of shape (T, 1 + C + C nodes): at
    the measured voltage, at the C centres, at the nodes around each centre. The true
    voltage is not known: the bias that keeps the bound on its side (the largest for
    the lower edge, the smallest for the upper) and the largest spread over the
    centres."""
    n = w.size
    count = (edge.shape[1] - 1) // (n + 1)
    around = edge[:, 1 + count:].reshape(edge.shape[0], count, n)
    mean = around @ w
    bias = mean - edge[:, 1:1 + count]
    sd = np.sqrt(np.maximum(((around - mean[:, :, None]) ** 2) @ w, 0.0))
    return (bias.max(1) if lower else bias.min(1)), sd.max(1)


def _largest(state: CertifiedState, i_lo: np.ndarray, i_hi: np.ndarray) -> np.ndarray:
    """The largest magnitude of the current band's edges up to each sample (the state's
    before the block included)."""
    return np.maximum.accumulate(np.concatenate([
        [state.largest_current], np.maximum(np.abs(i_lo), np.abs(i_hi))]))[1:]


def _pos(a: np.ndarray) -> np.ndarray:
    return np.where(a > 0.0, a, 0.0)


def _neg(a: np.ndarray) -> np.ndarray:
    return np.where(a < 0.0, a, 0.0)


class SurfacePreimage:
    """Anode surface stoichiometries consistent with a voltage band.

    The voltage model is the SPM's with the cathode's bulk in equilibrium with the
    anode's *bulk*, ``x_b = x_s - gap``, and the cathode's surface its bulk plus its own
    surface-minus-bulk gap ``gap_p``::

        x_p = x_p(x_b) + gap_p
        V = U_p(x_p) - U_n(x_s) + eta_p(x_p, I) - eta_n(x_s, I) - R_f I

    (a cell with one normalised diffusion time, ``tau_n = tau_p``: by the surface,
    ``x_p = x_p(x_s)``, exactly). On a grid of ``x_s`` it is evaluated at the corners of
    the current band and of the cathode's stoichiometry over the two gap bands (``x_p``
    grows with either gap: both low, both high); ``vmin, vmax`` bound it there (it is
    monotone in ``I`` and in the cathode's OCP, and the overpotentials' magnitude peaks
    at the corners). Without a cathode gap band the cathode's surface is taken as its
    bulk.
    """

    def __init__(self, cell, grid: int = GRID) -> None:
        self.cell = cell
        self.reduced = reduced_model(cell)
        lo, hi = self.reduced.x_n_range
        self.x = np.linspace(lo, hi, grid)
        self.u_n = cell.ocp_n(self.x)
        self.s_n, self.s_p = kinetic_scales(cell)
        self.g_n = self.s_n * np.sqrt(self.x * (1.0 - self.x))
        self.vt = cell.thermal_voltage
        # both particles with one normalised dynamics (tau_n = tau_p): the cathode's
        # surface follows the anode's surface exactly (lithium conservation shell by
        # shell), so it is placed by x_s, not by the bulk
        self.tied = diffusion_tied(cell)

    def curves(
        self,
        i_lo: np.ndarray,
        i_hi: np.ndarray,
        gap_lo: np.ndarray,
        gap_hi: np.ndarray,
        cathode_lo: np.ndarray | None = None,
        cathode_hi: np.ndarray | None = None,
        x: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``vmin, vmax`` of shape (rows, points) on the grid, or at ``x`` (rows, points).

        ``gap_lo, gap_hi`` bound the anode's surface-minus-bulk stoichiometry,
        ``cathode_lo, cathode_hi`` the cathode's (none: zero).
        """
        from socbounds.estimation.preimage_kernels import cathode_points, corner_voltages
        from socbounds.threads import by_rows

        cell = self.cell
        if x is None:
            x, u_n, g_n = self.x[None, :], self.u_n[None, :], self.g_n[None, :]
        else:
            u_n, g_n = cell.ocp_n(x), self.s_n * np.sqrt(x * (1.0 - x))
        x_lo, x_hi = self.reduced.x_n_range
        zero = np.zeros_like(gap_lo)
        if cathode_lo is None or cathode_hi is None:
            cathode_lo = cathode_hi = zero
        # the cathode's stoichiometry grows with either gap: its range over both bands
        # is spanned by the two where they are low together and high together
        corners = ((zero, zero),) if self.tied else ((gap_lo, cathode_lo), (gap_hi, cathode_hi))
        gaps = np.ascontiguousarray(np.stack([c[0] for c in corners], axis=1), dtype=float)
        cathode = np.ascontiguousarray(np.stack([c[1] for c in corners], axis=1), dtype=float)
        x, u_n, g_n = (np.ascontiguousarray(a, dtype=float) for a in (x, u_n, g_n))
        i_lo, i_hi = (np.ascontiguousarray(a, dtype=float) for a in (i_lo, i_hi))
        shared = x.shape[0] == 1  # one grid for every row

        def part(rows: slice) -> tuple[np.ndarray, np.ndarray]:
            at = slice(None) if shared else rows
            xr, ur, gr = x[at], u_n[at], g_n[at]
            xp = cathode_points(xr, gaps[rows], cathode[rows], cell.n_Li, cell.anode_capacity,
                                cell.cathode_capacity, x_lo, x_hi, STOICHIOMETRY_EDGE)
            # a surface no anode gap of the band puts inside the range (its bulk would put
            # the cathode outside its own) is impossible; where one does, a corner beyond
            # the range stands at the range's end, inside the band (its cathode gap is free)
            return corner_voltages(xr, ur, gr, xp,
                                   np.ascontiguousarray(cell.ocp_p(xp), dtype=float),
                                   i_lo[rows], i_hi[rows],
                                   np.ascontiguousarray(gaps[rows, 0]),
                                   np.ascontiguousarray(gaps[rows, -1]),
                                   self.vt, cell.R_f, self.s_p, x_lo, x_hi)

        # the rows are independent: on the cores' threads (the cathode's curve in numpy,
        # which releases the GIL too)
        return by_rows(part, gaps.shape[0], PREIMAGE_ROWS)

    @staticmethod
    def admissible(
        vmin: np.ndarray, vmax: np.ndarray, v_lo: np.ndarray, v_hi: np.ndarray
    ) -> np.ndarray:
        """Grid cells (rows, grid - 1) where the band can be met (monotone within a cell)."""
        cmax = np.maximum(vmax[:, :-1], vmax[:, 1:])
        cmin = np.minimum(vmin[:, :-1], vmin[:, 1:])
        return (cmax >= v_lo[:, None]) & (cmin <= v_hi[:, None])

    def edges(
        self,
        vmin: np.ndarray,
        vmax: np.ndarray,
        v_lo: np.ndarray,
        v_hi: np.ndarray,
        window: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest stoichiometry of the band's preimage inside ``window``.

        Parameters
        ----------
        v_lo, v_hi : ndarray, shape (rows, m)
            ``m`` voltage bands per row.
        window : ndarray of int, shape (rows, 2)
            First and last grid cell searched.

        Returns
        -------
        lo, hi : ndarray, shape (rows, m)
            Where no point of the window reaches ``v_lo`` (the band is above), ``lo``
            is the window's top; where none gets below ``v_hi``, ``hi`` is its bottom.
        """
        from socbounds.estimation.preimage_kernels import preimage_edges

        return preimage_edges(*(np.ascontiguousarray(a, dtype=float) for a in (
            vmin, vmax, v_lo, v_hi)),
            np.ascontiguousarray(window, dtype=np.int64), self.x)

    def refine(
        self,
        bands: tuple[np.ndarray, ...],
        v_lo: np.ndarray,
        v_hi: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Edges from :meth:`edges` made safe against the curves' bending inside a cell.

        The cell holding each edge is resampled at :data:`REFINE` points on the exact
        curves; the edge moves out to the last sub-point before the crossing (lower)
        or the first after it (upper): at most a cell's ``1/REFINE`` beyond the crossing.
        ``bands`` are :meth:`curves`' bands: current and anode gap, then optionally the
        cathode gap.
        """
        from socbounds.estimation.preimage_kernels import refine_cells, refine_edges

        i_lo, i_hi, gap_lo, gap_hi, *cathode = (np.concatenate([a, a]) for a in bands)
        cathode_lo, cathode_hi = cathode if cathode else (None, None)
        x = self.x
        lo, hi = (np.ascontiguousarray(a, dtype=float) for a in (lo, hi))
        cells = refine_cells(x, lo, hi)
        t = np.linspace(0.0, 1.0, REFINE + 1)
        sub = x[cells][:, :, None] + t[None, None, :] * (x[1] - x[0])  # (rows, 2, points)
        # both edges' cells in one evaluation: the bands twice over
        vmin, vmax = self.curves(i_lo, i_hi, gap_lo, gap_hi, cathode_lo, cathode_hi,
                                 x=np.concatenate([sub[:, 0], sub[:, 1]]))
        rows = lo.size
        return refine_edges(x, cells, np.ascontiguousarray(sub),
                            np.ascontiguousarray(vmax[:rows]), np.ascontiguousarray(vmin[rows:]),
                            *(np.ascontiguousarray(a, dtype=float) for a in (v_lo, v_hi)),
                            lo, hi)


@dataclass
class CertifiedState:
    """What the engine carries from one sample to the next (all of it causal)."""

    samples: int = 0
    last_current: float = 0.0
    peak: tuple[float, float] = (0.0, 0.0)
    gap: np.ndarray = field(default_factory=lambda: np.zeros(0))
    band: tuple[float, float] | None = None
    #: the band from before a sample contradicted it, while in doubt (see ``_select``)
    doubt: tuple[float, float] | None = None
    #: the filtered inputs on the shared rates (channel, rate)
    z: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the nominal observer's bias filter, at its own modes
    z_bias: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the noise's covariance on a grid of rates, per band edge, symmetric: its entries
    #: ``i <= j`` (in the order of ``numpy.triu_indices``)
    noise: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: time since the first sample [s] (the initial state's free response is read at it)
    clock: float = 0.0
    #: the largest magnitude of the current band's edges so far [A] (the shared rates'
    #: fit errors scale with it)
    largest_current: float = 0.0
    #: the gaps' left-out modes: how far their states may be from the current (anode,
    #: cathode) [A] and the last current band (low, high) [A]
    tail: np.ndarray = field(default_factory=lambda: np.zeros(4))


@dataclass(frozen=True)
class CertifiedTerms:
    """Certified bounds and their parts, per sample.

    Attributes
    ----------
    soc_lower, soc_upper : ndarray
        Bounds on the paper SOC.
    surf_lower, surf_upper : ndarray
        Bounds on the anode surface concentration [mol/m^3].
    y_lower, y_upper : ndarray
        The admissible surface concentrations of each sample (voltage side, with the
        ``gamma`` range and the noise bias removed) [mol/m^3].
    voltage_width : ndarray
        Paper-SOC width that the voltage side adds at ``gamma = 1`` (the band of
        admissible surface concentrations and the noise spread, through the observer).
    ambiguity_width : ndarray
        Paper-SOC width that separate branches of the preimage add (their gaps, through
        the observer at ``gamma = 1``): what :attr:`Flag.INVERSION_AMBIGUOUS` is judged on.
    noise_width : ndarray
        The noise spread's share of the width (``2 z sd``).
    bias, surf_bias : ndarray
        The nominal observer's bias from inverting a noisy voltage (SOC, surface).
    flags : ndarray of int
        :class:`Flag` bits raised by the certified evaluation.
    """

    soc_lower: np.ndarray
    soc_upper: np.ndarray
    surf_lower: np.ndarray
    surf_upper: np.ndarray
    y_lower: np.ndarray
    y_upper: np.ndarray
    voltage_width: np.ndarray
    ambiguity_width: np.ndarray
    noise_width: np.ndarray
    bias: np.ndarray
    surf_bias: np.ndarray
    flags: np.ndarray


class CertifiedEngine:
    """The certified bound, sample by sample (batch: one call; streaming: one per sample).

    Parameters
    ----------
    model : ObserverModel
    theta : ndarray
        The nominal observer's ``(eps, q, gamma, delta)`` (for its bias correction).
    uncertainty : UncertaintyModel
    soc0 : float
        The observer's initial paper SOC (``delta`` scales it).
    """

    def __init__(
        self, model: ObserverModel, theta: np.ndarray, uncertainty: UncertaintyModel, soc0: float
    ) -> None:
        self.model = model
        self.cell = cell = model.cell
        self.unc = unc = uncertainty
        box = unc.bounds
        levels = unc.eps_levels if box.upper[0] > box.lower[0] else 1
        self.eps = np.linspace(box.lower[0], box.upper[0], levels)
        n = model.n_radial
        readout = np.stack([model.soc_weights, np.eye(n)[-1]])  # SOC, surface
        lam, c, b, free = [], [], [], []
        chat0 = model.initial_profile(soc0)
        for k, e in enumerate([*self.eps, float(theta[0])]):
            A, B = model.observer_system(e)
            if k < len(self.eps):
                # the observer's eps scales the flux with the diffusion (its current enters
                # as eps rho I); a cell whose diffusivity is eps times the nominal takes
                # the flux its current sets, rho I: the observer at eps driven by I / eps
                B = B * np.array([1.0 / e, 1.0])
            lam_e, V, Vi = _modes(A, "observer's state matrix")
            lam.append(lam_e)
            c.append(readout @ V)
            b.append(Vi @ B)
            free.append(Vi @ chat0)
        self.lam = np.array(lam[:-1])  # (L, N)
        self.c = np.array(c[:-1])  # (L, 2, N)
        self.b = np.array(b[:-1])  # (L, N, 2)
        self.kappa = self.c[:, :, None, :] * np.moveaxis(self.b, 2, 1)[:, None, :, :]
        self.nominal = (lam[-1], c[-1], b[-1], float(theta[2]))
        # the initial state's free response, read at the time since the first sample
        self.free_readout = self.c * np.array(free[:-1])[:, None, :]  # (L, output, N)
        self._shared_bank()
        self._gap_modes()
        self.preimage = SurfacePreimage(cell)
        self.ocv = cell.ocp_p(self.preimage.reduced.cathode_stoichiometry(self.preimage.x)) \
            - self.preimage.u_n  # increasing in x
        self.z = unc.z
        self.nodes, self.weights = _quadrature()

    def _shared_bank(self) -> None:
        """The levels' modal bank on shared rates (:mod:`~socbounds.estimation.exponential_sums`).

        Each output's weights of each input, split by sign, are fitted on the rates
        (``fit_pos``, ``fit_neg``: shape (L, output, input, R)) with a bound on what the
        fit loses per unit input (``fit_error``, (L, output, input): the current's [1/A],
        the surface's [m^3/mol], in the output's units); the noise functionals' modes are
        split onto a grid of rates whose covariance bounds their variances
        (``noise_squares``, (L, 4, P)).
        """
        from socbounds.estimation.exponential_sums import (
            convex_split,
            fit_sum,
            fit_sums,
            geometric_rates,
            shared_rates,
        )

        levels = self.lam.shape[0]
        self.rates = shared_rates(list(self.lam), BANK_GRID, BANK_SLOWEST)
        shape = (levels, 2, 2, self.rates.size)
        self.fit_pos, self.fit_neg = np.zeros(shape), np.zeros(shape)
        self.fit_error = np.zeros(shape[:3])
        for lv in range(levels):
            k = self.kappa[lv].reshape(4, -1)  # (output x input, N)
            residues, errors = fit_sums(self.lam[lv], np.concatenate([_pos(k), _neg(k)]),
                                        self.rates)
            self.fit_pos[lv] = residues[:4].reshape(2, 2, -1)
            self.fit_neg[lv] = residues[4:].reshape(2, 2, -1)
            self.fit_error[lv] = (errors[:4] + errors[4:]).reshape(2, 2)
        mid = levels // 2
        # the band width's and the branch gaps' share of the SOC (diagnostics: no margin)
        self.width_fit, _ = fit_sum(self.lam[mid], np.abs(self.kappa[mid, 0, 1]), self.rates)
        self.noise_rates = geometric_rates(self.lam, NOISE_RATES)
        ky = self.kappa[:, :, 1, :]  # (L, output, N): the surface input's noise
        split = np.array([[convex_split(self.lam[lv], part(ky[lv, f]), self.noise_rates)
                           for f in range(2) for part in (_pos, _neg)]
                          for lv in range(levels)])  # (L, 4: output x sign, M)
        # the grid's covariance is kept packed (i <= j): each variance one dot product
        # with the split weights' products (twice off the diagonal)
        self.noise_pairs = np.array(np.triu_indices(NOISE_RATES), dtype=np.int64)
        first, second = self.noise_pairs
        self.noise_squares = split[:, :, first] * split[:, :, second] \
            * np.where(first == second, 1.0, 2.0)  # (L, 4, P)

    def _gap_modes(self) -> None:
        """The plant's surface-minus-bulk gaps at the ``eps`` extremes, both particles.

        A sphere under a flux boundary: its gap is a sum of modes at rates
        ``e beta_k^2 / tau`` (``tan(beta_k) = beta_k``), each fed by ``(2/3) I / Q`` of
        stoichiometry per second (``Q = F x capacity``; the anode empties on discharge,
        the cathode fills), the same relative ``e`` on both. The exact modes, not the
        observer's grid: a gap builds in a boundary layer thinner than a grid cell after a
        current step (on the grid the anode's band missed a finely resolved plant by up
        to 5 % of the gap at 10 Hz, the slow cathode's by a third). The first
        :data:`GAP_MODES` of each particle are kept; the rest are bounded by their total
        steady weight (:meth:`_gap_band`).
        """
        cell = self.cell
        roots = sphere_roots(GAP_MODES + 1)  # the kept modes, and the first left out
        beta, first = roots[:-1], float(roots[-1])
        m = beta.size
        q_n, q_p = FARADAY * cell.anode_capacity, FARADAY * cell.cathode_capacity
        self.gap_lam = np.array([np.concatenate([-e * beta**2 / cell.tau_n,
                                                 -e * beta**2 / cell.tau_p])
                                 for e in (self.eps[0], self.eps[-1])])  # (2, 2 M)
        zero = np.zeros(m)
        self.gap_kappa = np.tile(np.concatenate([np.full(m, -2.0 / (3.0 * q_n)), zero]), (2, 1))
        self.gap_kappa_p = np.tile(np.concatenate([zero, np.full(m, 2.0 / (3.0 * q_p))]), (2, 1))
        # the modes left out: their steady weight at either eps extreme [1/A] (anode,
        # cathode) and their slowest rate [1/s]
        left = (2.0 / 3.0) * max(0.1 - float(np.sum(1.0 / beta**2)), 0.0)
        taus = np.array([cell.tau_n / q_n, cell.tau_p / q_p])
        self.tail_weight = left * taus[None, :] / np.array([self.eps[0], self.eps[-1]])[:, None]
        self.tail_rate = self.eps[0] * first**2 / np.array([cell.tau_n, cell.tau_p])
        self._shared_gaps(m)

    def _shared_gaps(self, m: int) -> None:
        """The kept gap modes on shared rates: one filter per rate and current edge for
        both particles and ``eps`` extremes (``gap_lam`` becomes (1, G), ``gap_kappa`` and
        ``gap_kappa_p`` the fits' residues (extreme, G)), and ``gap_error`` (extreme,
        particle) the fits' L1 errors [1/A]."""
        from socbounds.estimation.exponential_sums import fit_sums, shared_rates

        modes = self.gap_lam
        rates = np.unique(np.concatenate([
            shared_rates([modes[0, :m], modes[1, :m]], GAP_GRID, GAP_SLOWEST),
            shared_rates([modes[0, m:], modes[1, m:]], GAP_GRID, GAP_SLOWEST)]))
        fits = [fit_sums(modes[e], np.stack([self.gap_kappa[e], self.gap_kappa_p[e]]), rates)
                for e in range(2)]  # per extreme: anode, cathode
        self.gap_lam = rates[None, :]
        self.gap_kappa = np.array([residues[0] for residues, _ in fits])
        self.gap_kappa_p = np.array([residues[1] for residues, _ in fits])
        self.gap_error = np.array([errors for _, errors in fits])  # (extreme, particle)

    def initial_state(self) -> CertifiedState:
        return CertifiedState(
            gap=np.zeros((1, 2, self.gap_lam.shape[1])),
            z=np.zeros((CHANNELS, self.rates.size)),
            z_bias=np.zeros(self.lam.shape[1]),
            noise=np.zeros((2, self.noise_pairs.shape[1])),
        )

    # -- bands ------------------------------------------------------------------------------

    def _current_bands(self, current: np.ndarray, state: CertifiedState):
        unc, box = self.unc, self.unc.bounds
        q_lo, q_hi = box.lower[1], box.upper[1]
        lo = np.minimum(q_lo * current, q_hi * current) - unc.current_offset
        hi = np.maximum(q_lo * current, q_hi * current) + unc.current_offset
        if not unc.current_averaged:
            return lo, hi, lo, hi
        previous = np.concatenate([[state.last_current if state.samples else current[0]],
                                   current[:-1]])
        spread = q_hi * (unc.averaged_step_factor * np.abs(current - previous)
                         + unc.averaged_floor_c_rate * self.cell.Q_nom)
        # the current anywhere inside the interval is unknown within the spread: for the
        # inversion, the gap and the observer's input alike (the average still carries
        # the charge, and lies inside)
        return lo - spread, hi + spread, lo - spread, hi + spread

    def run(
        self,
        current: np.ndarray,
        voltage: np.ndarray,
        dts: np.ndarray,
        v_hat: np.ndarray,
        x_hat: np.ndarray,
        phi_bias: np.ndarray,
        state: CertifiedState,
        *,
        reject: np.ndarray | None = None,
        current_low: np.ndarray | None = None,
        current_high: np.ndarray | None = None,
    ) -> CertifiedTerms:
        """Bounds at a block of consecutive samples; ``state`` is advanced in place.

        Parameters
        ----------
        current, voltage : ndarray, shape (T,)
            The measurement.
        dts : ndarray, shape (T,)
            Interval before each sample [s]; ``nan`` for the record's first sample.
        v_hat, x_hat : ndarray, shape (T,)
            The nominal observer's voltage estimate (where the noise is evaluated) and
            surface stoichiometry estimate (where observability is judged).
        phi_bias : ndarray, shape (T,)
            Bias of the nominal inversion at ``v_hat`` (for the nominal estimate).
        reject : ndarray of bool, shape (T,), optional
            Samples whose voltage says nothing (screened out): their voltage side admits
            every surface concentration, so the kept set is the previous one widened by
            the surface's reach (it only grows).
        current_low, current_high : ndarray, shape (T,), optional
            Bounds on the true current over the interval before a sample [A] where the
            record does not give it (``nan`` elsewhere): they replace the interval's
            current band there (the sample's own current, which its voltage answers,
            keeps its band).
        """
        unc, cell = self.unc, self.cell
        c_max = cell.c_max_n
        T = current.size
        i_lo, i_hi, inv_lo, inv_hi = self._current_bands(current, state)
        if current_low is not None and current_high is not None:
            # the interval's current (the observer's input); the sample's own current,
            # which its voltage answers, keeps its band
            known = np.isnan(current_low)
            i_lo = np.where(known, i_lo, current_low)
            i_hi = np.where(known, i_hi, current_high)
        # 1. the recent peak discharge and charge currents (sequential), the gap band
        # and the surface's reach
        from socbounds.estimation.kernels import recent_peaks

        peak = recent_peaks(np.ascontiguousarray(inv_lo, dtype=float),
                            np.ascontiguousarray(inv_hi, dtype=float),
                            np.exp(-_resolved(dts) / unc.model_error_time),
                            np.array(state.peak, dtype=float))
        state.peak = (float(peak[-1, 0]), float(peak[-1, 1]))
        # the largest current so far: the shared rates' fits lose at most their L1 error
        # times it
        largest = _largest(state, i_lo, i_hi)
        state.largest_current = float(largest[-1])
        gap_lo, gap_hi, cathode_lo, cathode_hi, step = self._gap_band(state, dts, i_lo, i_hi,
                                                                       largest)
        reach = self._reach(dts, i_lo, i_hi, step)
        state.last_current = float(current[-1])
        # 2. the voltage band: V_m = (1 + g) V + a + n with V = h + e. The model's voltage
        # h lies above the cell's by up to the polarisation the model misses in the
        # direction of the recent discharge, below it by that of the recent charge
        r_on, r_off = unc.model_error_resistance, unc.model_error_reverse
        below = unc.model_error_voltage + r_on * peak[:, 1] + r_off * peak[:, 0]
        above = unc.model_error_voltage + r_on * peak[:, 0] + r_off * peak[:, 1]
        g, offset = unc.voltage_gain, unc.voltage_offset + unc.noise_bound

        def band(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return ((v - offset) / (1.0 + g) - below[:, None],
                    (v + offset) / (1.0 - g) + above[:, None])

        sigma = unc.noise_std
        wide = SELECT_Z * sigma
        # voltages per row: measured, then (with Gaussian noise) the centres and the
        # quadrature nodes around each. The noise's bias and spread are wanted at the true
        # voltage, which is not known: at the observer's estimate (close to it once
        # converged, but not from a wrong start or under heavy noise) and over the
        # reading -+ z sd (where the true voltage is at `confidence`); each edge takes
        # its worst
        volts = voltage[:, None]
        if sigma > 0:
            offsets = np.linspace(-self.z, self.z, NOISE_CENTRES)
            centres = np.column_stack([v_hat, voltage[:, None] + sigma * offsets[None, :]])
            volts = np.column_stack([
                voltage, centres,
                (centres[:, :, None] + sigma * self.nodes[None, None, :]).reshape(T, -1)])
        v_lo, v_hi = band(volts)
        rejected = np.zeros(T, dtype=bool) if reject is None else reject
        if rejected.any():
            # no voltage information: every concentration is admissible (finite, so that
            # the preimage's edges stay those of the kept window)
            v_lo[rejected], v_hi[rejected] = -UNINFORMED, UNINFORMED
        lo = np.empty(volts.shape)
        hi = np.empty(volts.shape)
        flags = np.zeros(T, dtype=np.int64)
        holes = np.zeros(T)
        doubt = np.empty((T, 2))
        for start in range(0, T, CHUNK):
            sl = slice(start, min(start + CHUNK, T))
            bands = (inv_lo[sl], inv_hi[sl], gap_lo[sl], gap_hi[sl], cathode_lo[sl],
                     cathode_hi[sl])
            vmin, vmax = self.preimage.curves(*bands)
            ok = self.preimage.admissible(vmin, vmax, v_lo[sl, 0] - wide, v_hi[sl, 0] + wide)
            window, flags[sl], doubt[sl] = self._select(
                ok, (vmin, vmax), (v_lo[sl, 0] - wide, v_hi[sl, 0] + wide), state, reach[sl],
                np.isnan(dts[sl]), rejected[sl])
            lo[sl], hi[sl] = self.preimage.edges(vmin, vmax, v_lo[sl], v_hi[sl], window)
            lo[sl, 0], hi[sl, 0] = self.preimage.refine(bands, v_lo[sl, 0], v_hi[sl, 0],
                                                        lo[sl, 0], hi[sl, 0])
            holes[sl] = self._holes(vmin, vmax, v_lo[sl, 0], v_hi[sl, 0], window)
        # in a doubt the band before the contradiction is admissible too (every column:
        # the doubted band carries no noise of this sample's voltage)
        doubted = ~np.isnan(doubt[:, 0])
        lo[doubted] = np.minimum(lo[doubted], doubt[doubted, :1])
        hi[doubted] = np.maximum(hi[doubted], doubt[doubted, 1:])
        lo *= c_max
        hi *= c_max
        # 3. the noise: bias and spread of the band's edges
        if sigma > 0:
            bias_lo, sd_lo = _noise(lo, self.weights, lower=True)
            bias_hi, sd_hi = _noise(hi, self.weights, lower=False)
        else:
            bias_lo = bias_hi = sd_lo = sd_hi = np.zeros(T)
        box = unc.bounds
        x_lo, x_hi = (x * c_max for x in self.preimage.reduced.x_n_range)
        # the observer holds each sample's band over the interval before it, while the
        # true surface moves inside the interval: by at most the change bound
        moved = self._change(dts, i_lo, i_hi, step) * c_max
        y_lo = np.clip(box.lower[2] * (lo[:, 0] - bias_lo - moved), x_lo, x_hi)
        y_hi = np.clip(box.upper[2] * (hi[:, 0] - bias_hi + moved), x_lo, x_hi)
        s_lo, s_hi = box.lower[2] * sd_lo, box.upper[2] * sd_hi
        # 4. observability at rest: the rest-state errors on the open-circuit curve
        rest = (unc.voltage_offset + unc.noise_bound + unc.model_error_voltage
                + unc.voltage_gain * np.abs(voltage))
        x, ocv = self.preimage.x, self.ocv
        v0 = np.interp(x_hat, x, ocv)
        spread = np.interp(v0 + rest, ocv, x) - np.interp(v0 - rest, ocv, x)
        flags |= np.where(spread > unc.weak_observability, F_WEAK, 0)
        # 5. the modal bank
        # at a cut-off the cell is at (or past) where a pulse test ends: the band's
        # calibration there is no better than outside its range
        edges = (voltage <= cell.V_min, voltage >= cell.V_max)
        return self._propagate(state, dts, i_lo, i_hi, y_lo, y_hi, s_lo, s_hi,
                               hi[:, 0] - lo[:, 0], holes, phi_bias, flags, edges, largest)

    def _gap_band(self, state, dts, i_lo, i_hi, largest=None):
        """Bounds on the plant's surface-minus-bulk stoichiometries after every sample:
        the anode's, then the cathode's (each in its own stoichiometry; :meth:`_gap_modes`).

        Also returns, per interval, a bound on how much the anode's true gap can change
        over it: with the filters' states ``z`` (of the current band's edges, on the shared
        rates, ordered since every filter weights the past positively),
        ``dz = (a - 1) z + b I`` is bounded rate by rate. The fits on the shared rates
        lose at most their L1 error times the ``largest`` current so far (twice over for
        a change).
        """
        from socbounds.estimation.kernels import gap_histories

        if largest is None:
            largest = _largest(state, i_lo, i_hi)
        before = state.gap
        state.gap = np.array(before, dtype=float)  # advanced in place: a copy
        z, ga, gb = gap_histories(self.gap_lam, _resolved(dts), np.ascontiguousarray(i_lo),
                                  np.ascontiguousarray(i_hi), state.gap)
        extremes = (z.shape[0], 2, 2, z.shape[-1])
        lows, highs = _readout_bounds(self.gap_kappa, np.broadcast_to(z, extremes))
        lows_p, highs_p = _readout_bounds(self.gap_kappa_p, np.broadcast_to(z, extremes))
        lost = self.gap_error[None, :, :] * largest[:, None, None]  # (T, extreme, particle)
        lows, highs = lows - lost[:, :, 0], highs + lost[:, :, 0]
        lows_p, highs_p = lows_p - lost[:, :, 1], highs_p + lost[:, :, 1]
        spread, moved = self._tails(state, dts, i_lo, i_hi)
        # the left-out modes' states lie within spread of the current (their weights
        # differ with eps: the extremes of weight x (current -+ spread) over both)
        w = self.tail_weight  # (eps extreme, particle)
        low_i = (i_lo[:, None] - spread)[:, None, :] * w[None]
        high_i = (i_hi[:, None] + spread)[:, None, :] * w[None]
        low_i, high_i = np.minimum(low_i, high_i).min(1), np.maximum(low_i, high_i).max(1)
        lows, highs = lows - high_i[:, :1], highs - low_i[:, :1]  # the anode empties
        lows_p, highs_p = lows_p + low_i[:, 1:], highs_p + high_i[:, 1:]
        previous = np.concatenate([before[None], z[:-1]])
        d_lo = (ga - 1.0) * previous[:, :, 1] + gb * i_lo[:, None, None]
        d_hi = (ga - 1.0) * previous[:, :, 0] + gb * i_hi[:, None, None]
        step_lo, step_hi = _readout_bounds(self.gap_kappa, np.broadcast_to(
            np.stack([d_lo, d_hi], axis=2), extremes))
        step = np.maximum(np.abs(step_lo), np.abs(step_hi)).max(1) \
            + self.tail_weight[:, 0].max() * moved[:, 0] + 2.0 * lost[:, :, 0].max(1)
        return lows.min(1), highs.max(1), lows_p.min(1), highs_p.max(1), step

    def _tails(self, state, dts, i_lo, i_hi) -> tuple[np.ndarray, np.ndarray]:
        """How far the gaps' left-out modes may be from the current, per sample and
        particle, and how far they may move over each interval [A].

        Each left-out mode, as the current it would settle at, relaxes to the interval's
        current ``I_k`` at a rate of at least ``tail_rate``: if it was within ``V`` of
        ``I_(k-1)``, it is within ``V + |I_k - I_(k-1)|`` of ``I_k``, moves by at most
        that over the interval, and ends within that times ``exp(-tail_rate dt)``. The
        jump is bounded by the current bands' edges (the cell starts at rest: ``V = 0``
        from a current of 0).
        """
        T = dts.size
        known = ~np.isnan(dts)
        rows = np.flatnonzero(known)
        # the band of the last sample with an interval before each one (the state's
        # before any)
        before = np.searchsorted(rows, np.arange(T)) - 1
        take = rows[np.maximum(before, 0)] if rows.size else np.zeros(T, dtype=int)
        lo_before = np.where(before >= 0, i_lo[take], state.tail[2])
        hi_before = np.where(before >= 0, i_hi[take], state.tail[3])
        jump = np.where(known, np.maximum(np.abs(i_hi - lo_before), np.abs(i_lo - hi_before)),
                        0.0).tolist()
        decay = np.exp(-np.nan_to_num(dts)[:, None] * self.tail_rate[None, :]).tolist()
        spread = np.empty((T, 2))
        moved = np.zeros((T, 2))
        v0, v1 = float(state.tail[0]), float(state.tail[1])
        for k in rows.tolist():  # V_k = (V_(k-1) + jump_k) exp(-rate dt_k)
            m0, m1 = v0 + jump[k], v1 + jump[k]
            moved[k] = m0, m1
            v0, v1 = m0 * decay[k][0], m1 * decay[k][1]
            spread[k] = v0, v1
        # a sample without an interval keeps the spread before it
        carried = np.maximum.accumulate(np.where(known, np.arange(T), -1))
        spread = np.where((carried >= 0)[:, None], spread[np.maximum(carried, 0)],
                          state.tail[None, :2])
        if rows.size:
            state.tail = np.array([v0, v1, i_lo[rows[-1]], i_hi[rows[-1]]])
        return spread, moved

    def _reach(self, dts, i_lo, i_hi, step) -> np.ndarray:
        """Largest change of the true surface stoichiometry over each interval.

        The surface is the bulk plus the gap: the bulk moves by the charge (at most
        ``max|I| dt`` over the anode's capacity), the gap by at most ``step``
        (:meth:`_gap_band`). Half as much again is allowed, plus ``REACH_FLOOR``.
        """
        return 1.5 * self._change(dts, i_lo, i_hi, step) + REACH_FLOOR

    def _change(self, dts, i_lo, i_hi, step) -> np.ndarray:
        """Bound on the surface stoichiometry's change over each interval (no margin)."""
        charge = np.maximum(np.abs(i_lo), np.abs(i_hi)) * np.nan_to_num(dts) / (
            self.cell.anode_capacity * FARADAY)
        return step + charge

    def _holes(self, vmin, vmax, v_lo, v_hi, window) -> np.ndarray:
        """Stoichiometry between separate branches of the kept window, per row [mol/m^3].

        Judged on the deterministic band at the measured voltage: the gaps its
        admissible cells leave inside the kept window, where the band of admissible
        surface concentrations covers branches the voltage cannot tell apart.
        """
        from socbounds.estimation.preimage_kernels import preimage_holes

        step = self.preimage.x[1] - self.preimage.x[0]
        ok = self.preimage.admissible(vmin, vmax, v_lo, v_hi)
        return preimage_holes(ok, np.ascontiguousarray(window, dtype=np.int64),
                              step) * self.cell.c_max_n

    def _select(self, ok, curves, volts, state, reach, first, rejected):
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
        from socbounds.estimation.preimage_kernels import select_branches

        band, doubt = state.band, state.doubt
        window, flags, held, band_out, doubt_out = select_branches(
            np.ascontiguousarray(ok), *(np.ascontiguousarray(a, dtype=float) for a in (
                curves[0], curves[1], volts[0], volts[1], self.preimage.x, reach)),
            np.ascontiguousarray(first), np.ascontiguousarray(rejected),
            np.array(band if band is not None else (np.nan, np.nan), dtype=float),
            np.array(doubt if doubt is not None else (np.nan, np.nan), dtype=float),
            F_CLAMPED, F_INCONSISTENT)
        state.band = None if np.isnan(band_out[0]) else (float(band_out[0]), float(band_out[1]))
        state.doubt = None if np.isnan(doubt_out[0]) else (float(doubt_out[0]),
                                                           float(doubt_out[1]))
        return window, flags, held

    def _bank(self, state, dts, inputs, s_lo, s_hi, largest):
        """The bank on the shared rates after every sample, read out (one interval at a
        time, any intervals; compiled: :func:`~socbounds.estimation.kernels.certified_bank`)."""
        from socbounds.estimation.kernels import certified_bank

        # the state is advanced in place: copies, so that nothing else holding the arrays
        # (a saved state) sees them change
        state.z, state.z_bias, state.noise = (
            np.array(a, dtype=float) for a in (state.z, state.z_bias, state.noise))
        clock = np.array([state.clock])
        out = certified_bank(
            *self._bank_constants, _resolved(dts), np.ascontiguousarray(inputs, dtype=float),
            np.ascontiguousarray(s_lo, dtype=float), np.ascontiguousarray(s_hi, dtype=float),
            np.ascontiguousarray(largest, dtype=float), state.z, state.z_bias, state.noise,
            clock)
        state.clock = float(clock[0])
        return out

    @cached_property
    def _bank_constants(self) -> tuple:
        """The bank's fixed arrays, contiguous, made once (not once per streaming update):
        the shared and the noise grid's rates, the levels' and the nominal modes, the
        fits' residues and errors, the width's residues, the noise functionals' weights of
        the grid's covariance, the free response's readout, the largest surface
        concentration [mol/m^3], the covariance's packed pairs."""
        arrays = (self.rates, self.noise_rates, self.lam, self.nominal[0], self.fit_pos,
                  self.fit_neg, self.fit_error, self.width_fit, self.noise_squares,
                  self.free_readout)
        surface = self.preimage.reduced.x_n_range[1] * self.cell.c_max_n
        return (*(np.ascontiguousarray(a, dtype=float) for a in arrays), float(surface),
                np.ascontiguousarray(self.noise_pairs))

    def _uncalibrated(self, lower: np.ndarray, upper: np.ndarray, at_v_min: np.ndarray,
                      at_v_max: np.ndarray) -> np.ndarray:
        """Widen the SOC interval where it leaves the calibrated range (in place); flags.

        The model-error band holds only where it was measured, and so does the
        certificate. Where the interval reaches below ``calibrated_range[0]`` it is
        widened down to the bottom of the stoichiometry range and up to the calibrated
        edge at least (likewise above ``calibrated_range[1]``) and flagged: a margin
        for the part the band cannot speak for, not a guarantee (a model error beyond
        the band there could also hold the interval wrongly inside the range). A
        voltage at or past a cut-off (``at_v_min``, ``at_v_max``) counts as leaving the
        range on that side: the cell is where a characterisation test stops, and a model
        that over-polarises there (a fitted cell at 1C near empty) holds its interval
        inside the range while the cell is already below it.
        """
        cal_lo, cal_hi = self.unc.calibrated_range
        x_lo, x_hi = self.preimage.reduced.x_n_range
        # the default (0, 1) is everywhere: nothing to widen (bounds beyond the physical
        # range are clipped later, as BOUNDS_CLIPPED)
        below = ((lower < cal_lo) | at_v_min) if cal_lo > 0.0 \
            else np.zeros(lower.shape, dtype=bool)
        above = ((upper > cal_hi) | at_v_max) if cal_hi < 1.0 \
            else np.zeros(upper.shape, dtype=bool)
        upper[below] = np.maximum(upper[below], cal_lo)
        lower[below] = x_lo
        lower[above] = np.minimum(lower[above], cal_hi)
        upper[above] = x_hi
        return np.where(below | above, F_UNCALIBRATED, 0)

    def _propagate(self, state, dts, i_lo, i_hi, y_lo, y_hi, s_lo, s_hi, width, holes,
                   phi_bias, flags, edges, largest=None) -> CertifiedTerms:
        T = dts.size
        if largest is None:
            largest = _largest(state, i_lo, i_hi)
        levels = self.lam.shape[0]
        inputs = np.column_stack([i_lo, i_hi, y_lo, y_hi, width, holes, phi_bias])
        low, high, unit, modal_width, ambiguity, zb, var = self._bank(state, dts, inputs,
                                                                       s_lo, s_hi, largest)
        var = var.reshape(T, 2, levels, 2, 2)
        state.samples += T
        sd = np.sqrt(np.maximum(var, 0.0))
        d_lo, d_hi = self.unc.bounds.lower[3], self.unc.bounds.upper[3]
        low += np.minimum(d_lo * unit, d_hi * unit)
        high += np.maximum(d_lo * unit, d_hi * unit)
        spread_lo = sd[:, 0, :, :, 0] + sd[:, 1, :, :, 1]
        spread_hi = sd[:, 1, :, :, 0] + sd[:, 0, :, :, 1]
        low -= self.z * spread_lo
        high += self.z * spread_hi
        if levels >= 3:
            def second(f):
                return np.abs(f[:, 2:] - 2.0 * f[:, 1:-1] + f[:, :-2]).max(1) / 8.0
            margin = np.maximum(second(low), second(high))
        else:
            margin = np.zeros((T, 2))
        lower = low.min(1) - margin
        upper = high.max(1) + margin
        flags = flags | self._uncalibrated(lower[:, 0], upper[:, 0], *edges)
        mid = levels // 2
        noise_width = self.z * (spread_lo[:, mid, 0] + spread_hi[:, mid, 0])
        voltage_width = modal_width + noise_width
        flags = flags | np.where(ambiguity > self.unc.weak_observability, F_AMBIGUOUS, 0)
        _, c0, b0, gamma0 = self.nominal
        bias = gamma0 * (zb * b0[:, 1]) @ c0.T  # (T, 2)
        return CertifiedTerms(
            soc_lower=lower[:, 0], soc_upper=upper[:, 0],
            surf_lower=lower[:, 1], surf_upper=upper[:, 1],
            y_lower=y_lo, y_upper=y_hi,
            voltage_width=voltage_width, ambiguity_width=ambiguity,
            noise_width=noise_width,
            bias=bias[:, 0], surf_bias=bias[:, 1], flags=flags,
        )


@lru_cache(maxsize=1)
def _quadrature() -> tuple[np.ndarray, np.ndarray]:
    """The Gauss-Hermite nodes (probabilists') and their normalised weights."""
    z, weights = np.polynomial.hermite_e.hermegauss(QUADRATURE)
    weights = weights / weights.sum()
    z.flags.writeable = weights.flags.writeable = False  # shared
    return z, weights


def inversion_noise(
    reduced: ReducedModel, voltage: np.ndarray, current: np.ndarray, noise_std: float
) -> tuple[np.ndarray, np.ndarray]:
    """Bias and standard deviation of ``phi(V + n, I)`` for ``n ~ N(0, noise_std^2)``."""
    z, weights = _quadrature()
    v = np.asarray(voltage, dtype=float)
    nodes = np.concatenate([[0.0], noise_std * z])
    c, _ = reduced.phi((v[None, :] + nodes[:, None]).ravel(),
                       np.tile(np.broadcast_to(current, v.shape), nodes.size))
    c = c.reshape(nodes.size, v.size)
    mean = weights @ c[1:]
    sd = np.sqrt(np.maximum(weights @ (c[1:] - mean) ** 2, 0.0))
    return mean - c[0], sd
