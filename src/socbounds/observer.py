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
misprint, see ``spec/MODEL.md`` §5).

**Discretisation.** Second-order central differences on ``r_i = i/N``
(``i = 1..N``), the Robin condition through a ghost node. With trapezoidal weights
the discrete bulk stoichiometry obeys ``d/dt sum w c = c_r(1) - c(1)`` *exactly*,
the discrete image of the PDE's conservation law. The observer is then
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

import numpy as np
from scipy.special import iv

from socbounds.errors import ParameterError
from socbounds.lti import DiscretisedLTI
from socbounds.parameters import CellParameters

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
    unknown = set(theta) - set(THETA_NAMES)
    if unknown:
        raise ParameterError(
            f"unknown observer parameter(s) {sorted(unknown)}; known: {list(THETA_NAMES)}"
        )
    for i, name in enumerate(THETA_NAMES):
        if name in theta:
            value = theta[name]
            if not isinstance(value, int | float) or not np.isfinite(value):
                raise ParameterError(f"theta[{name!r}] must be a finite number, got {value!r}")
            values[i] = float(value)
    if values[0] <= 0:
        raise ParameterError(f"theta['eps'] scales the diffusivity: must be > 0, got {values[0]}")
    return values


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
    """

    cell: CellParameters
    lam: float = -5.0
    n_radial: int = 30

    def __post_init__(self) -> None:
        if not isinstance(self.lam, int | float) or not np.isfinite(self.lam) or self.lam >= 0:
            raise ParameterError(f"lam must be a finite number < 0, got {self.lam!r}")
        if not isinstance(self.n_radial, int | np.integer) or self.n_radial < 4:
            raise ParameterError(f"n_radial must be an integer >= 4, got {self.n_radial!r}")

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
        """Weights ``w`` with paper SOC = ``w @ c`` (trapezoid of ``3 r c / c_max``)."""
        h = 1.0 / self.n_radial
        w = h * self.r
        w[-1] *= 0.5
        return 3.0 * w / self.cell.c_max_n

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
        diffusion = np.zeros((n, n))
        idx = np.arange(n - 1)
        diffusion[idx, idx] = -2.0
        diffusion[idx[1:], idx[:-1]] = 1.0
        diffusion[idx, idx + 1] = 1.0
        # ghost node c_{N+1} = c_{N-1} + 2 h (c_N + g), g = -rho I + p10 (y - c_N)
        diffusion[-1, -2] = 2.0
        diffusion[-1, -1] = -2.0 + 2.0 * h * (1.0 - p10)
        A1 = k * diffusion / h**2
        B1 = np.zeros((n, 2))
        B1[-1] = k * 2.0 * h * np.array([-self.cell.rho, p10]) / h**2
        A0 = np.zeros((n, n))
        A0[:, -1] = -k * p1
        B0 = np.zeros((n, 2))
        B0[:, 1] = k * p1
        return A0, A1, B0, B1

    def observer_system(self, eps: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``A(eps), B(eps)`` of the observer alone."""
        A0, A1, B0, B1 = self.operators()
        return A0 + eps * A1, B0 + eps * B1

    def sensitivity_system(self, theta: np.ndarray) -> DiscretisedLTI:
        """The stacked LTI system of ``(S1, S2, S3, S4)`` with inputs ``(I, phi)``.

        Cached per model and ``theta``, with its discretisations: a second run of
        the same observer reuses them.
        """
        return _sensitivity_system(self, tuple(float(v) for v in theta))

    def _build_sensitivity_system(self, theta: tuple[float, ...]) -> DiscretisedLTI:
        eps, q, gamma, delta = theta
        A0, A1, B0, B1 = self.operators()
        A, B = A0 + eps * A1, B0 + eps * B1
        n = self.n_radial
        big_a = np.zeros((4 * n, 4 * n))
        for j in range(4):
            big_a[j * n : (j + 1) * n, j * n : (j + 1) * n] = A
        # S1 is driven by A1 chat with chat = q S2 + gamma S3 + delta S4
        for j, weight in ((1, q), (2, gamma), (3, delta)):
            big_a[:n, j * n : (j + 1) * n] = weight * A1
        big_b = np.zeros((4 * n, 2))
        big_b[:n, 0] = q * B1[:, 0]
        big_b[:n, 1] = gamma * B1[:, 1]
        big_b[n : 2 * n, 0] = B[:, 0]
        big_b[2 * n : 3 * n, 1] = B[:, 1]
        return DiscretisedLTI(big_a, big_b)

    def initial_sensitivities(self, soc0: float) -> np.ndarray:
        """Stacked initial state: ``S1 = S2 = S3 = 0``, ``S4 = chat0``."""
        state = np.zeros(4 * self.n_radial)
        state[3 * self.n_radial :] = self.initial_profile(soc0)
        return state


@lru_cache(maxsize=64)
def _sensitivity_system(model: ObserverModel, theta: tuple[float, ...]) -> DiscretisedLTI:
    return model._build_sensitivity_system(theta)
