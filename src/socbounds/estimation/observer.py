r"""Backstepping PDE observer of the anode and its four sensitivity systems.

Normalised coordinates (paper eqs. 12-16): ``r = r/R_n``, ``t = D_n t/R_n^2`` and
``c(r, t) = r c_s_n``. The observer (eqs. 23-26), with ``y = gamma phi(V, I)``::

    chat_t = eps chat_rr + p1(r) (y - chat(1))
    chat(0) = 0,  chat_r(1) - chat(1) = -q rho I + p10 (y - chat(1))
    chat(r, 0) = delta chat0(r)

with the backstepping gains (``z = sqrt(lambda (r^2 - 1))``, ``lambda < 0``)::

    p1(r) = -(lambda r / (2 z)) [I1(z) - (2 lambda / z) I2(z)],   p10 = (3 - lambda) / 2

They map the estimation error onto the target system ``w_t = w_rr + lambda w``,
``w(0) = 0``, ``w_r(1) = -w(1)/2`` (the paper prints ``p10 = (3 - lambda)/x``: a
misprint, see docs/model.md §7).

**Discretisation.** Second-order central differences on ``r_i = i/N``
(``i = 1..N``), the Robin condition through a ghost node. The SOC weights are the
trapezoid rule of ``3 r chat`` rescaled by ``1/(1 + 1/(2 N^2))`` so that a uniform
particle (``chat = r c``) reads exactly ``c/c_max`` for any ``N``; the same weights
annihilate every interior column of the diffusion operator, so the discrete bulk
stoichiometry changes only through the boundary, and the current enters the ghost
node scaled by the same factor, so that it is counted exactly (``d/dt SOC =
-3 q rho I D/(R^2 c_max)`` without injection). The observer is then
``dx/dt = A(eps) x + B(eps) [q I, gamma phi]`` with ``A(eps) = A0 + eps A1`` and
``B(eps) = B0 + eps B1`` (physical time).

**Sensitivities** (eqs. 37-52) are the exact derivatives of this discretised
observer::

    S1' = A S1 + A1 chat + B1 [q I, gamma phi]     (d/d eps, S1(0) = 0)
    S2' = A S2 + B[:, I] I                        (d/d q,   S2(0) = 0)
    S3' = A S3 + B[:, y] phi                      (d/d gamma, S3(0) = 0)
    S4' = A S4                                     (d/d delta, S4(0) = chat0)

The observer is affine in ``(q, gamma, delta)``: ``chat = q S2 + gamma S3 +
delta S4`` exactly, so ``chat`` needs no state of its own. The stack
``(S1, S2, S3, S4)`` is one linear time-invariant system with inputs ``(I, phi)``,
discretised exactly (zero-order hold) once per sample interval.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from numbers import Real

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.checks import plain, real_number
from socbounds.errors import ParameterError
from socbounds.estimation.blas import SMALL_PRODUCT
from socbounds.lti import DT_RESOLUTION, BoundedCache, DiscretisedLTI, interval_keys

#: the uncertain observer parameters, in the paper's order
THETA_NAMES: tuple[str, ...] = ("eps", "q", "gamma", "delta")
NOMINAL_THETA = np.ones(4)


def backstepping_gains(lam: float, r: np.ndarray) -> tuple[np.ndarray, float]:
    """Observer gains ``p1(r)`` and ``p10`` (paper eqs. 21-22, corrected p10).

    Parameters
    ----------
    lam : float
        Target-system damping ``lambda < 0``.
    r : array_like
        Normalised radii in [0, 1].

    Returns
    -------
    p1 : ndarray
        Domain gain at ``r``; ``p1(1) = -lambda/4 + lambda^2/8``.
    p10 : float
        Boundary gain ``(3 - lambda)/2``.
    """
    from scipy.special import iv  # scipy.special loads in ~0.3 s: not at import

    r = np.asarray(r, dtype=float)
    z = np.sqrt(lam * (r**2 - 1.0))
    safe = np.where(z > 0.0, z, 1.0)
    p1 = -(lam * r / (2.0 * safe)) * (iv(1, safe) - (2.0 * lam / safe) * iv(2, safe))
    p1 = np.where(z > 0.0, p1, -lam / 4.0 + lam**2 / 8.0)
    return p1, (3.0 - lam) / 2.0


def parse_theta(theta: Mapping[str, float] | None) -> np.ndarray:
    """``(eps, q, gamma, delta)`` as an array; missing keys stay nominal (1)."""
    values = NOMINAL_THETA.copy()
    if theta is None:
        return values
    if not isinstance(theta, Mapping):
        raise ParameterError(
            f"theta must be a mapping of parameter names to numbers, got {type(theta).__name__}")
    unknown = set(theta) - set(THETA_NAMES)
    if unknown:
        raise ParameterError(
            f"unknown observer parameter(s) {sorted(unknown)}; known: {list(THETA_NAMES)}"
        )
    for i, name in enumerate(THETA_NAMES):
        if name in theta:
            values[i] = real_number(theta[name], f"theta[{name!r}]")
    if values[0] <= 0:
        raise ParameterError(f"theta['eps'] scales the diffusivity: must be > 0, got {values[0]}")
    return values


def second_difference(n: int, injection: float = 0.0) -> np.ndarray:
    """The second difference of ``chat = r c`` on ``N`` nodes, with the ghost-node boundary.

    At the surface the ghost node is ``c_{N+1} = c_{N-1} + 2 h (c_N (1 - injection) + ...)``:
    ``injection = p10`` for the observer, 0 for the plain anode (the terms driven by the
    inputs are added by the callers). Times ``1/h^2`` it is the diffusion operator.
    """
    h = 1.0 / n
    diffusion = np.zeros((n, n))
    idx = np.arange(n - 1)
    diffusion[idx, idx] = -2.0
    diffusion[idx[1:], idx[:-1]] = 1.0
    diffusion[idx, idx + 1] = 1.0
    diffusion[-1, -2] = 2.0
    diffusion[-1, -1] = -2.0 + 2.0 * h * (1.0 - injection)
    return diffusion


def held_inputs(current: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The observer's inputs ``(I, phi)`` held over each interval ``k -> k + 1``.

    Sample ``k + 1``'s current flowed over ``(t_k, t_{k+1}]`` and its voltage is read
    at ``t_{k+1}``, so the interval is driven by sample ``k + 1``; shape
    ``(samples - 1, 2)``.
    """
    return np.stack([current, y], axis=1)[1:]


@dataclass(frozen=True)
class ObserverModel:
    """The discretised observer operator of a cell, shared by observer and sensitivities.

    Parameters
    ----------
    cell : CellParameters
    lam : float
        Target-system damping ``lambda < 0`` (the paper uses -5).
    n_radial : int
        Grid intervals ``N`` on the normalised radius.
    injection : bool
        With the output injection (the observer); without it (``p1 = p10 = 0``) the
        same grid is the plain anode driven by the current alone: the observer run
        open loop over samples whose voltage is rejected.
    """

    cell: CellParameters
    lam: float = defaults.LAMBDA
    n_radial: int = defaults.OBSERVER_N_RADIAL
    injection: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.lam, Real) or not np.isfinite(self.lam) or self.lam >= 0:
            raise ParameterError(f"lam must be a finite number < 0, got {plain(self.lam)}")
        if (isinstance(self.n_radial, bool | np.bool_)
                or not isinstance(self.n_radial, int | np.integer)
                or not 4 <= self.n_radial <= defaults.OBSERVER_MAX_N_RADIAL):
            raise ParameterError(
                f"n_radial must be an integer from 4 to {defaults.OBSERVER_MAX_N_RADIAL}, "
                f"got {plain(self.n_radial)}")

    # -- grid -----------------------------------------------------------------------

    @property
    def r(self) -> np.ndarray:
        """Normalised radii of the unknowns, ``i/N`` for ``i = 1..N``."""
        return np.arange(1, self.n_radial + 1) / self.n_radial

    @property
    def time_scale(self) -> float:
        """``D_n/R_n^2`` [1/s]: normalised time per second."""
        return self.cell.D_n / self.cell.R_n**2

    @property
    def soc_weights(self) -> np.ndarray:
        """Weights ``w`` with paper SOC = ``w @ chat``, exact for a uniform particle.

        The trapezoid rule of ``3 r chat / c_max`` over ``r_i = i/N`` gives
        ``sum w_i r_i = 1 + 1/(2 N^2)`` (the rule is not exact for ``r^2``); dividing by
        that makes ``w @ (r c) = c / c_max`` exactly. Only the scale changes, so the
        weights still annihilate the interior columns of the diffusion operator
        (charge conservation; see :meth:`current_scale`).
        """
        w = self._trapezoid()
        return w / (w @ self.r) / self.cell.c_max_n

    def _trapezoid(self) -> np.ndarray:
        h = 1.0 / self.n_radial
        w = 3.0 * h * self.r
        w[-1] *= 0.5
        return w

    @property
    def current_scale(self) -> float:
        """Factor on the current's boundary input: ``1 + 1/(2 N^2)``.

        With the rescaled :attr:`soc_weights`, this keeps ``w . B_I = -3 rho D/(R^2 c_max)``:
        the discrete observer counts the charge exactly.
        """
        return float(self._trapezoid() @ self.r)

    def initial_profile(self, soc0: float) -> np.ndarray:
        """``chat0(r) = r c_s0``: a uniform particle at bulk stoichiometry ``soc0``."""
        return self.r * soc0 * self.cell.c_max_n

    # -- operator -------------------------------------------------------------------

    def operators(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``A0, A1, B0, B1`` with ``A(eps) = A0 + eps A1`` and ``B(eps) = B0 + eps B1``.

        Physical time. Input columns of ``B`` are ``(q I, gamma phi)``.
        """
        n, h, k = self.n_radial, 1.0 / self.n_radial, self.time_scale
        p1, p10 = backstepping_gains(self.lam, self.r)
        if not self.injection:
            p1, p10 = np.zeros_like(p1), 0.0
        # ghost node c_{N+1} = c_{N-1} + 2 h (c_N + g), g = -rho I + p10 (y - c_N)
        A1 = k * second_difference(n, p10) / h**2
        B1 = np.zeros((n, 2))
        B1[-1] = k * 2.0 * h * np.array([-self.cell.rho * self.current_scale, p10]) / h**2
        A0 = np.zeros((n, n))
        A0[:, -1] = -k * p1
        B0 = np.zeros((n, 2))
        B0[:, 1] = k * p1
        return A0, A1, B0, B1

    def observer_system(self, eps: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``A(eps), B(eps)`` of the observer alone."""
        A0, A1, B0, B1 = self.operators()
        return A0 + eps * A1, B0 + eps * B1

    def sensitivity_system(self, theta: np.ndarray) -> SensitivitySystem:
        """The stacked LTI system of ``(S1, S2, S3, S4)`` with inputs ``(I, phi)``.

        Cached per model and ``theta``, with its discretisations: a second run of
        the same observer reuses them.
        """
        return _sensitivity_system(self, tuple(float(v) for v in theta))

    def initial_sensitivities(self, soc0: float) -> np.ndarray:
        """Stacked initial state: ``S1 = S2 = S3 = 0``, ``S4 = chat0``."""
        state = np.zeros(4 * self.n_radial)
        state[3 * self.n_radial :] = self.initial_profile(soc0)
        return state


class SensitivitySystem:
    """The observer and its sensitivities as one LTI system, discretised exactly.

    The state is ``(S1, S2, S3, S4)`` (``4 N``), the inputs ``(I, phi)``. Only the
    observer and its ``eps``-derivative are discretised (Van Loan, ``2 N`` states)::

        d/dt [chat; S1] = [[A, 0], [A1, A]] [chat; S1] + [[B], [B1]] [q I, gamma phi]

    giving, per interval, ``E = exp(A dt)``, the coupling ``F`` and the input maps
    ``Gc, G1``. Then ``S1+ = E S1 + F chat + G1 [q I, gamma phi]``, ``S2+ = E S2 +
    Gc[:, 0] I``, ``S3+ = E S3 + Gc[:, 1] phi``, ``S4+ = E S4``, with ``chat = q S2
    + gamma S3 + delta S4``: the exact discretisation of the stacked system.

    Parameters
    ----------
    model : ObserverModel
    theta : tuple of 4 floats
        ``(eps, q, gamma, delta)`` at which the observer runs.
    """

    def __init__(self, model: ObserverModel, theta: tuple[float, ...]) -> None:
        self.theta = np.asarray(theta, dtype=float)
        eps = self.theta[0]
        self.n = n = model.n_radial
        A0, A1, B0, B1 = model.operators()
        A, B = A0 + eps * A1, B0 + eps * B1
        pair_a = np.zeros((2 * n, 2 * n))
        pair_a[:n, :n] = pair_a[n:, n:] = A
        pair_a[n:, :n] = A1
        self.pair = DiscretisedLTI(pair_a, np.vstack([B, B1]))
        self._stacked: BoundedCache = BoundedCache(64)
        self._transposed: BoundedCache = BoundedCache()

    def _stack_inputs(self, gc: np.ndarray, g1: np.ndarray) -> np.ndarray:
        _, q, gamma, _ = self.theta
        n = self.n
        big = np.zeros((4 * n, 2))
        big[:n] = g1 * np.array([q, gamma])
        big[n : 2 * n, 0] = gc[:, 0]
        big[2 * n : 3 * n, 1] = gc[:, 1]
        return big

    def blocks(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``E, F, Gc, G1`` for the interval ``dt``."""
        phi, gamma = self.pair(dt)
        n = self.n
        return phi[:n, :n], phi[n:, :n], gamma[:n], gamma[n:]

    def __call__(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Dense ``(Ad, Bd)`` of the stack for the interval ``dt`` (``docs/model.md`` §8.3;
        the oracle the compiled recursion is tested against)."""
        key = round(float(dt) / DT_RESOLUTION)
        hit = self._stacked.get(key)
        if hit is None:
            E, F, gc, g1 = self.blocks(dt)
            _, q, gamma, delta = self.theta
            n = self.n
            ad = np.kron(np.eye(4), E)
            for j, weight in ((1, q), (2, gamma), (3, delta)):
                ad[:n, j * n : (j + 1) * n] = weight * F
            hit = (ad, self._stack_inputs(gc, g1))
            self._stacked[key] = hit
        return hit

    def _kernel_map(self, key: int) -> tuple[np.ndarray, ...]:
        """``E^T, F^T, Gc, G1`` of the interval ``key`` (in us), for the compiled
        recursion (:mod:`socbounds.estimation.kernels`)."""
        hit = self._transposed.get(key)
        if hit is None:
            E, F, gc, g1 = self.blocks(key * DT_RESOLUTION)
            hit = (np.ascontiguousarray(E.T), np.ascontiguousarray(F.T),
                   np.ascontiguousarray(gc), np.ascontiguousarray(g1))
            self._transposed[key] = hit
        return hit

    def step(self, x: np.ndarray, current: np.ndarray, phi: np.ndarray | float,
             dt: float) -> np.ndarray:
        """Stacked states of many cells (columns of ``x``) one interval ``dt`` on, driven
        by ``(I, phi)`` per cell: ``Ad x + Bd [I, phi]`` by blocks (``E`` on each
        sensitivity, ``F`` on ``chat``), a third of the dense product's work. Across
        cells this is a matrix product, which BLAS does best; along time (a record) the
        recursion is compiled (:meth:`propagate`)."""
        n = self.n
        if x.ndim == 2 and x.shape[1] * n * n <= SMALL_PRODUCT:
            # a few cells: the compiled recursion's own interval (the batch run's), with
            # no numpy call per block
            from socbounds.estimation.kernels import step_cells

            e_t, f_t, gc_c, g1_c = self._kernel_map(round(float(dt) / DT_RESOLUTION))
            shape = (1, x.shape[1])  # the inputs broadcast as they do against the maps below
            return step_cells(e_t[None], f_t[None], gc_c[None], g1_c[None], self.theta,
                              np.ascontiguousarray(x, dtype=float),
                              np.ascontiguousarray(np.broadcast_to(current, shape), dtype=float)[0],
                              np.ascontiguousarray(np.broadcast_to(phi, shape), dtype=float)[0])
        E, F, gc, g1 = self.blocks(dt)
        _, q, gamma, delta = self.theta
        s = x.reshape(4, n, -1)
        chat = q * s[1] + gamma * s[2] + delta * s[3]
        out = E @ s
        out[0] += F @ chat + g1[:, :1] * (q * current) + g1[:, 1:] * (gamma * phi)
        out[1] += gc[:, :1] * current
        out[2] += gc[:, 1:] * phi
        return out.reshape(x.shape)

    def propagate(self, x0: np.ndarray, inputs: np.ndarray, dts: np.ndarray) -> np.ndarray:
        """Stacked states at every sample: ``x[0] = x0`` and, per interval ``dts[k]``, the
        recursion of the class docstring driven by ``inputs[k] = (I, phi)``, compiled
        (:func:`~socbounds.estimation.kernels.run_sensitivities`).

        Parameters
        ----------
        x0 : ndarray, shape (4 N,)
        inputs : ndarray, shape (intervals, 2)
        dts : ndarray, shape (intervals,)

        Returns
        -------
        ndarray, shape (intervals + 1, 4 N)

        Only the ``2 N`` maps are kept per distinct interval, never the dense ``4 N``
        ones, so that long jittered logs stay small in memory.
        """
        from socbounds.estimation.kernels import run_sensitivities

        x0 = np.ascontiguousarray(x0, dtype=float)
        inputs = np.ascontiguousarray(inputs, dtype=float).reshape(-1, 2)
        if inputs.shape[0] != dts.size or x0.shape != (4 * self.n,):
            # the compiled loop reads what it is given: its sizes are checked here
            raise ValueError(f"propagate: {inputs.shape[0]} inputs, {dts.size} intervals and a "
                             f"state of shape {x0.shape} (want (4 N,) = ({4 * self.n},))")
        if dts.size == 0:
            return x0[None, :].copy()
        unique, index = interval_keys(dts)
        maps = [self._kernel_map(int(key)) for key in unique]
        e_t, f_t, gc, g1 = (np.stack(part) for part in zip(*maps, strict=True))
        return run_sensitivities(e_t, f_t, gc, g1, np.ascontiguousarray(index, dtype=np.int64),
                                 self.theta, x0, inputs)

    def columns(self, start: np.ndarray, inputs: np.ndarray, dts: np.ndarray) -> np.ndarray:
        """``S2, S3, S4`` as the columns of one ``N``-state recursion.

        Parameters
        ----------
        start : ndarray, shape (N, 3)
            Initial ``S2, S3, S4`` (normally ``0, 0, chat0``).
        inputs : ndarray, shape (intervals, 2)
            ``(I, phi)`` held over each interval.
        dts : ndarray, shape (intervals,)

        Returns
        -------
        ndarray, shape (intervals + 1, N, 3)
            Since the observer is affine in ``(q, gamma, delta)``, ``chat = q S2 +
            gamma S3 + delta S4`` for any of them at this ``eps``.
        """
        n = self.n
        x0 = np.concatenate([np.zeros(n), np.asarray(start, dtype=float).T.ravel()])
        states = self.propagate(x0, inputs, np.asarray(dts, dtype=float))
        return states[:, n:].reshape(-1, 3, n).transpose(0, 2, 1)


@lru_cache(maxsize=16)
def _sensitivity_system(model: ObserverModel, theta: tuple[float, ...]) -> SensitivitySystem:
    return SensitivitySystem(model, theta)
