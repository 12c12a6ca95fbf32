"""The simulated "true" cell: the full single particle model (docs/model.md §5).

Model -> discretise -> solve:

- **model**: spherical diffusion ``dc/dt = D (1/r^2) d/dr (r^2 dc/dr)`` in one
  particle per electrode, ``dc/dr(0) = 0``, surface flux ``D_n dc_n/dr(R_n) =
  -I/(F a_n A L_n)`` and ``D_p dc_p/dr(R_p) = +I/(F a_p A L_p)`` (I > 0 discharge),
  voltage from :func:`~socbounds.cell.electrochemistry.terminal_voltage`;
- **discretise**: finite volumes on equal-width spherical shells. The fluxes between
  shells cancel in pairs, so the lithium inventory is conserved to round-off. The
  surface concentration is reconstructed from a quadratic through the two outer
  shell averages with the prescribed surface gradient (second order);
- **solve**: the discretised system is linear time-invariant in the current, which
  is held between samples, so each sample interval is integrated *exactly* (zero-
  order hold, :class:`~socbounds.lti.DiscretisedLTI`). That is stable and exact
  with 1 s samples although the cathode's time constant is 0.3 s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from socbounds import defaults
from socbounds.cell.electrochemistry import terminal_voltage
from socbounds.cell.parameters import FARADAY, CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.checks import plain, real_number, whole_number
from socbounds.errors import InputError, OutOfRangeError, ParameterError
from socbounds.lti import DiscretisedLTI
from socbounds.signals.measurement import Measurement
from socbounds.signals.profile import Profile

#: a voltage this far beyond a limit [V] is a cut-off (a cell at rest at full sits at
#: V_max up to round-off)
CUTOFF_TOLERANCE = 1e-6

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


@dataclass(frozen=True)
class Particle:
    """Finite-volume discretisation of one spherical particle.

    ``dc/dt = A c + b j`` with ``j`` the molar flux *into* the particle at its
    surface [mol m^-2 s^-1]; ``c_surf = surface @ c + surface_flux * j``.
    """

    radius: float
    diffusivity: float
    n_shells: int
    A: np.ndarray = field(init=False)
    b: np.ndarray = field(init=False)
    volume_fraction: np.ndarray = field(init=False)
    surface: np.ndarray = field(init=False)
    surface_flux: float = field(init=False)

    def __post_init__(self) -> None:
        n, R, D = self.n_shells, self.radius, self.diffusivity
        faces = np.linspace(0.0, R, n + 1)
        dr = R / n
        volume = (faces[1:] ** 3 - faces[:-1] ** 3) / 3.0
        conductance = D * faces[1:-1] ** 2 / dr  # between shell i and i+1
        A = np.zeros((n, n))
        idx = np.arange(n - 1)
        A[idx, idx] -= conductance
        A[idx, idx + 1] += conductance
        A[idx + 1, idx + 1] -= conductance
        A[idx + 1, idx] += conductance
        A /= volume[:, None]
        b = np.zeros(n)
        b[-1] = R**2 / volume[-1]
        surface, surface_flux = _surface_reconstruction(faces, D)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "volume_fraction", volume / volume.sum())
        object.__setattr__(self, "surface", surface)
        object.__setattr__(self, "surface_flux", surface_flux)


def _surface_reconstruction(faces: np.ndarray, D: float) -> tuple[np.ndarray, float]:
    """Weights of ``c(R)`` on the shell averages and on the surface flux.

    Fits ``c(s) = a0 + (j/D) s + a2 s^2`` (``s = r - R``) to the volume averages of
    the two outer shells and returns the linear map to ``a0``.
    """
    R = faces[-1]
    moments = []
    for lo, hi in ((faces[-2], faces[-1]), (faces[-3], faces[-2])):
        r = np.linspace(lo, hi, 201)
        weight = r**2
        moments.append(
            [np.trapezoid((r - R) ** m * weight, r) / np.trapezoid(weight, r) for m in (1, 2)]
        )
    (m1a, m2a), (m1b, m2b) = moments
    # [1 m2a; 1 m2b] [a0; a2] = [cbar_a - g m1a; cbar_b - g m1b], g = j / D
    det = m2b - m2a
    w_a, w_b = m2b / det, -m2a / det
    weights = np.zeros(faces.size - 1)
    weights[-1], weights[-2] = w_a, w_b
    return weights, -(w_a * m1a + w_b * m1b) / D


class SPM:
    """The full SPM of a cell, discretised on ``n_radial`` shells per particle.

    Parameters
    ----------
    cell : CellParameters
    n_radial : int
        Shells per particle (>= 4). 20 shells reproduce 80 to 0.03 mV on the pulse
        cycle and to about 0.1 mV RMS (0.7 mV peak, on 1 s pulses of 6C) on UDDS x2.
    """

    def __init__(self, cell: CellParameters, n_radial: int = defaults.PLANT_N_RADIAL) -> None:
        if isinstance(n_radial, bool) or not isinstance(n_radial, int | np.integer) \
                or not 4 <= n_radial <= defaults.OBSERVER_MAX_N_RADIAL:
            raise ParameterError(f"n_radial must be an integer from 4 to "
                                 f"{defaults.OBSERVER_MAX_N_RADIAL}, got {plain(n_radial)}")
        self.cell = cell
        self.n_radial = int(n_radial)
        self.reduced = ReducedModel(cell)
        self.negative = Particle(cell.R_n, cell.D_n, self.n_radial)
        self.positive = Particle(cell.R_p, cell.D_p, self.n_radial)
        # molar flux into each particle per ampere (I > 0 empties the anode)
        self.flux_per_amp_n = -1.0 / (FARADAY * cell.a_n * cell.A * cell.L_n)
        self.flux_per_amp_p = 1.0 / (FARADAY * cell.a_p * cell.A * cell.L_p)
        n = self.n_radial
        A = np.zeros((2 * n, 2 * n))
        A[:n, :n] = self.negative.A
        A[n:, n:] = self.positive.A
        B = np.concatenate(
            [self.negative.b * self.flux_per_amp_n, self.positive.b * self.flux_per_amp_p]
        )[:, None]
        # each particle's lithium content changes only through its surface flux
        W = np.zeros((2, 2 * n))
        W[0, :n] = self.negative.volume_fraction
        W[1, n:] = self.positive.volume_fraction
        self.system = DiscretisedLTI(A, B, invariants=W)

    # -- state layout ----------------------------------------------------------------

    def split(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Anode and cathode shell concentrations [mol/m^3] of ``states[..., 2n]``."""
        return states[..., : self.n_radial], states[..., self.n_radial :]

    def uniform_state(self, x_n: float) -> np.ndarray:
        """Rest state at anode stoichiometry ``x_n``, cathode from the inventory."""
        cell = self.cell
        x_p = float(self.reduced.cathode_stoichiometry(x_n))
        lo, hi = self.reduced.x_n_range
        if not lo < hi:
            raise OutOfRangeError(
                f"cell {cell.name!r} has no stoichiometry range where both electrodes lie "
                f"inside (0, 1) (its lithium inventory n_Li = {float(cell.n_Li):.6g} mol/m^2 "
                "does not fit)"
            )
        for label, x in (("negative", x_n), ("positive", x_p)):
            if not 0.0 < x < 1.0:
                raise OutOfRangeError(
                    f"initial {label} electrode stoichiometry {x:.6g} is outside (0, 1); "
                    f"paper SOC must lie in ({self.reduced.x_n_range[0]:.4g}, "
                    f"{self.reduced.x_n_range[1]:.4g}) for this cell"
                )
        n = self.n_radial
        return np.concatenate([np.full(n, x_n * cell.c_max_n), np.full(n, x_p * cell.c_max_p)])

    # -- outputs ----------------------------------------------------------------------

    def bulk_stoichiometry(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c_n, c_p = self.split(states)
        return (
            c_n @ self.negative.volume_fraction / self.cell.c_max_n,
            c_p @ self.positive.volume_fraction / self.cell.c_max_p,
        )

    def surface_stoichiometry(
        self, states: np.ndarray, current: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Surface stoichiometries, ``current`` being what flowed into ``states``.

        The surface value is continuous in time, so it is reconstructed with the
        flux that shaped the profile (the current of the interval that just ended).
        """
        c_n, c_p = self.split(states)
        neg, pos = self.negative, self.positive
        cs_n = c_n @ neg.surface + neg.surface_flux * self.flux_per_amp_n * current
        cs_p = c_p @ pos.surface + pos.surface_flux * self.flux_per_amp_p * current
        return cs_n / self.cell.c_max_n, cs_p / self.cell.c_max_p

    def lithium(self, states: np.ndarray) -> np.ndarray:
        """Cyclable lithium inventory [mol] (paper eq. 9)."""
        x_n, x_p = self.bulk_stoichiometry(states)
        return x_n * self.cell.anode_capacity + x_p * self.cell.cathode_capacity

    def run(self, x0: np.ndarray, profile: Profile) -> np.ndarray:
        """Shell concentrations at every sample of ``profile`` from state ``x0``.

        Sample ``k``'s current flows over the interval that ends at ``t_k``.
        """
        return self.system.propagate(x0, profile.current[1:, None], np.diff(profile.time))

    @staticmethod
    def shaping_current(current: np.ndarray) -> np.ndarray:
        """Current that shaped each sample's profile: none before the first sample."""
        shaping = np.array(current, dtype=float)
        shaping[0] = 0.0
        return shaping


@dataclass(frozen=True)
class SimulationResult:
    """What the simulated cell did, per sample.

    Attributes
    ----------
    time, current, voltage : ndarray
        Sample times [s], held current [A] (positive on discharge), terminal voltage [V].
    x_surf_n, x_surf_p, x_bulk_n, x_bulk_p : ndarray
        Surface and bulk (volume-average) stoichiometry of each electrode.
    cell_soc : ndarray
        Cell SOC (0..1) between the OCV cut-offs.
    lithium : ndarray
        Cyclable lithium inventory [mol].
    stop_reason : str or None
        Why the run ended before the profile did (cut-off reached), else None.
    """

    time: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    x_surf_n: np.ndarray
    x_surf_p: np.ndarray
    x_bulk_n: np.ndarray
    x_bulk_p: np.ndarray
    cell_soc: np.ndarray
    lithium: np.ndarray
    cell: CellParameters
    name: str = "simulation"
    stop_reason: str | None = None
    states: np.ndarray | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return self.time.size

    @property
    def soc(self) -> np.ndarray:
        """Paper SOC (eq. 8): the bulk anode stoichiometry, :attr:`x_bulk_n` by its paper name."""
        return self.x_bulk_n

    def plot(self, ax: Sequence[Axes] | None = None) -> Figure:
        """Current, voltage and SOC (three axes; :func:`socbounds.plotting.plot_simulation`)."""
        from socbounds.plotting import plot_simulation

        return plot_simulation(self, ax=ax)

    def measure(
        self, *, noise_std: float = defaults.NOISE_STD, seed: int | None = defaults.SEED
    ) -> Measurement:
        """What a cycler would log: current and voltage with Gaussian voltage noise.

        Parameters
        ----------
        noise_std : float
            Standard deviation of the zero-mean voltage noise [V] (paper: 2 mV).
        seed : int or None
            Seed of the noise generator (reproducible by default).
        """
        noise_std = real_number(noise_std, "noise_std")
        if noise_std < 0:
            raise InputError(f"noise_std must be >= 0 V, got {noise_std:g}")
        if seed is not None:
            seed = whole_number(seed, "seed", minimum=0)
        noise = np.random.default_rng(seed).normal(0.0, noise_std, self.voltage.shape)
        return Measurement(self.time, self.current, self.voltage + noise, self.name)

    def to_frame(self) -> pd.DataFrame:
        """Per-sample results with PyBaMM-style column names."""
        import pandas as pd

        return pd.DataFrame(
            {
                "Time [s]": self.time,
                "Current [A]": self.current,
                "Voltage [V]": self.voltage,
                "Negative particle surface stoichiometry": self.x_surf_n,
                "Positive particle surface stoichiometry": self.x_surf_p,
                "Average negative particle stoichiometry": self.x_bulk_n,
                "Average positive particle stoichiometry": self.x_bulk_p,
                "Paper SOC": self.soc,
                "Cell SOC": self.cell_soc,
                "Total lithium in particles [mol]": self.lithium,
            }
        )


def _initial_anode_stoichiometry(
    model: SPM, soc0: float | None, cell_soc0: float | None, rest_voltage: float | None
) -> float:
    given = {k: v for k, v in (("soc0", soc0), ("cell_soc0", cell_soc0),
                               ("rest_voltage", rest_voltage)) if v is not None}
    if len(given) > 1:
        raise InputError(f"give one initial state, not {' and '.join(given)}")
    if not given:
        return defaults.PLANT_SOC0
    (key, value), = given.items()
    try:
        value = real_number(value, key)
    except ParameterError as exc:  # an initial state is the input's, as the profile is
        raise InputError(str(exc)) from None
    if key == "rest_voltage":
        c, clamped = model.reduced.phi(np.array([value]), np.zeros(1))
        if clamped[0]:
            lo, hi = model.reduced.voltage_range(np.array(0.0))
            raise InputError(
                f"rest_voltage {value} V is outside the open-circuit range "
                f"[{float(lo):.3f}, {float(hi):.3f}] V"
            )
        return float(c[0] / model.cell.c_max_n)
    if not 0.0 <= value <= 1.0:
        raise InputError(f"{key} must lie in [0, 1] (a fraction, not percent), got {value!r}")
    return float(model.reduced.paper_soc(value)) if key == "cell_soc0" else float(value)


def _first_violation(
    x_surf: dict[str, np.ndarray], x_shell: dict[str, np.ndarray]
) -> tuple[int, str] | None:
    """First sample where a stoichiometry leaves (0, 1), with a description."""
    first: tuple[int, str] | None = None
    for label, x in (*x_surf.items(), *x_shell.items()):
        outside = ~((x > 0.0) & (x < 1.0))
        bad = outside.any(axis=1) if x.ndim > 1 else np.asarray(outside)
        k = np.flatnonzero(bad)
        if k.size and (first is None or k[0] < first[0]):
            first = (int(k[0]), label)
    return first


def simulate(
    cell: CellParameters,
    profile: Profile,
    soc0: float | None = None,
    *,
    cell_soc0: float | None = None,
    rest_voltage: float | None = None,
    n_radial: int = defaults.PLANT_N_RADIAL,
    stop_at_cutoff: bool = False,
    keep_states: bool = False,
) -> SimulationResult:
    """Simulate the full SPM over a current profile.

    Parameters
    ----------
    cell : CellParameters
        The true cell.
    profile : Profile
        Current profile (positive on discharge), held between samples.
    soc0 : float, optional
        Initial paper SOC (bulk anode stoichiometry), default
        :data:`socbounds.defaults.PLANT_SOC0`. The cell starts
        at rest (uniform concentrations).
    cell_soc0 : float, optional
        Initial cell SOC (0..1) instead of ``soc0``.
    rest_voltage : float, optional
        Initial open-circuit voltage [V] instead of ``soc0``.
    n_radial : int
        Finite-volume shells per particle.
    stop_at_cutoff : bool
        Stop at the first sample whose voltage leaves ``[V_min, V_max]`` (or whose
        stoichiometry leaves (0, 1)) and say why in ``stop_reason``. Otherwise
        leaving the stoichiometry range is an :class:`OutOfRangeError`.
    keep_states : bool
        Keep the shell concentrations (samples x 2 n_radial) in ``states``.

    Returns
    -------
    SimulationResult
    """
    if not isinstance(cell, CellParameters):
        raise ParameterError(f"cell must be CellParameters, got {type(cell).__name__}")
    if not isinstance(profile, Profile):
        raise InputError(f"profile must be a Profile (sb.Profile.pulse(), sb.Profile(time, "
                         f"current)...), got {type(profile).__name__}")
    model = SPM(cell, n_radial)
    x_n0 = _initial_anode_stoichiometry(model, soc0, cell_soc0, rest_voltage)
    states = model.run(model.uniform_state(x_n0), profile)
    current = profile.current
    xs_n, xs_p = model.surface_stoichiometry(states, model.shaping_current(current))
    c_n, c_p = model.split(states)
    violation = _first_violation(
        {"negative surface": xs_n, "positive surface": xs_p},
        {"negative shell": c_n / cell.c_max_n, "positive shell": c_p / cell.c_max_p},
    )
    stop_reason = None
    end = len(profile)
    if violation is not None:
        k, label = violation
        message = (
            f"profile {profile.name!r} drives the {label} stoichiometry out of (0, 1) at "
            f"sample {k} (t = {profile.time[k]:g} s)"
        )
        if not stop_at_cutoff:
            raise OutOfRangeError(
                message + "; pass stop_at_cutoff=True (--stop-at-cutoff) to stop there"
            )
        end, stop_reason = k, message
    voltage = terminal_voltage(cell, xs_n[:end], xs_p[:end], current[:end])
    if stop_at_cutoff:
        outside = np.flatnonzero((voltage < cell.V_min - CUTOFF_TOLERANCE)
                                 | (voltage > cell.V_max + CUTOFF_TOLERANCE))
        if outside.size:
            k = int(outside[0])
            edge = "lower" if voltage[k] < cell.V_min else "upper"
            end = k + 1
            stop_reason = (
                f"{edge} voltage cut-off reached at sample {k} "
                f"(t = {profile.time[k]:g} s, V = {voltage[k]:.4f} V)"
            )
    if end == 0:
        raise OutOfRangeError(stop_reason or "empty simulation")
    sl = slice(0, end)
    xb_n, xb_p = model.bulk_stoichiometry(states[sl])
    return SimulationResult(
        time=profile.time[sl],
        current=current[sl],
        voltage=voltage[sl],
        x_surf_n=xs_n[sl],
        x_surf_p=xs_p[sl],
        x_bulk_n=xb_n,
        x_bulk_p=xb_p,
        cell_soc=model.reduced.cell_soc(xb_n),
        lithium=model.lithium(states[sl]),
        cell=cell,
        name=profile.name,
        stop_reason=stop_reason,
        states=states[sl] if keep_states else None,
    )
