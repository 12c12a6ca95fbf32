"""Cell parameters of the single particle model (SPM), in SI units.

The built-in set ``Perez2015`` is the A123 26650 LiFePO4/graphite cell of Forman
et al. (2012) as used by Perez & Moura (ACC 2015), with the values of the authors'
own code (docs/model.md §2).

Symbols follow the paper: ``_n`` is the negative electrode (graphite, "-"), ``_p``
the positive electrode (LiFePO4 for ``Perez2015``, "+").

Any other graphite-anode SPM cell is described the same way: its own OCPs (analytic
or tabulated), stoichiometry windows (through the capacities and the lithium
inventory), kinetics, diffusivities, film resistance, voltage limits and
temperature. Sources of such cells: :meth:`CellParameters.from_pybamm` (a PyBaMM
parameter set), :func:`socbounds.fit_cell` (a cell's own test data) and
:meth:`CellParameters.load` (a ``cell.json`` written by :meth:`CellParameters.save`).

Temperature (optional): the values are those at ``T``. With activation energies
``E_D_n, E_D_p, E_k_n, E_k_p, E_R_f`` (J/mol, default 0 = no dependence),
:meth:`CellParameters.at_temperature` gives the cell at another temperature by
Arrhenius' law, ``D(T') = D(T) exp(-E/R (1/T' - 1/T))`` for the diffusivities and
rate constants, ``R_f(T') = R_f(T) exp(+E/R (1/T' - 1/T))`` for the film
resistance. The OCPs carry no entropic term.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np

from socbounds import defaults
from socbounds.cell.ocp import OCP, graphite_chen2020, lfp_afshar2017
from socbounds.checks import plain
from socbounds.errors import ParameterError

#: Faraday constant [C/mol], as in the authors' code.
FARADAY = 96487.0
#: Universal gas constant [J/(mol K)].
GAS_CONSTANT = 8.314472
#: 0 degC [K]
ZERO_CELSIUS = 273.15
#: temperatures [K] a cell is used or tested at, with a wide margin (-100 to 150 degC):
#: outside them a temperature is a unit slip (25 for 298.15 K), not a cell
TEMPERATURE_RANGE = (173.15, 423.15)

#: diffusion times R^2/D [s] a particle may have (LiFePO4's nano-particles: 0.3 s; a
#: graphite flake's: hours); beyond them the discretised observer is no longer exact
DIFFUSION_TIME = (1e-3, 1e9)
#: the largest activation energy [J/mol] taken (cells' are 10-100 kJ/mol)
MAX_ACTIVATION = 1e6
#: the largest Arrhenius exponent a change of temperature may give (e^50: 5e21)
ARRHENIUS_EXPONENT = 50.0


def _finite(value: object, label: str) -> float:
    """``value`` as a finite float, or a :class:`ParameterError` naming it."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Real):
        raise ParameterError(f"{label} must be a finite number, got {plain(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise ParameterError(f"{label} must be a finite number, got {plain(value)}")
    return number


#: attribute -> PyBaMM-style name
_PYBAMM_NAMES: dict[str, str] = {
    "L_n": "Negative electrode thickness [m]",
    "L_sep": "Separator thickness [m]",
    "L_p": "Positive electrode thickness [m]",
    "R_n": "Negative particle radius [m]",
    "R_p": "Positive particle radius [m]",
    "eps_s_n": "Negative electrode active material volume fraction",
    "eps_s_p": "Positive electrode active material volume fraction",
    "D_n": "Negative particle diffusivity [m2.s-1]",
    "D_p": "Positive particle diffusivity [m2.s-1]",
    "c_max_n": "Maximum concentration in negative electrode [mol.m-3]",
    "c_max_p": "Maximum concentration in positive electrode [mol.m-3]",
    "c_e": "Initial concentration in electrolyte [mol.m-3]",
    "k_n": "Negative electrode reaction rate constant [A.m-2.(m3.mol-1)1.5]",
    "k_p": "Positive electrode reaction rate constant [A.m-2.(m3.mol-1)1.5]",
    "alpha": "Charge transfer coefficient",
    "R_f_n": "Negative electrode film resistivity [Ohm.m2]",
    "A": "Electrode area [m2]",
    "T": "Ambient temperature [K]",
    "n_Li": "Cyclable lithium [mol]",
    "Q_nom": "Nominal cell capacity [A.h]",
    "V_min": "Lower voltage cut-off [V]",
    "V_max": "Upper voltage cut-off [V]",
}

_FRACTIONS = ("eps_s_n", "eps_s_p", "alpha")
_NON_NEGATIVE = ("R_f_n",)

#: activation energies [J/mol] (attribute -> name); 0 means no temperature dependence
_ARRHENIUS_NAMES: dict[str, str] = {
    "E_D_n": "Negative particle diffusivity activation energy [J.mol-1]",
    "E_D_p": "Positive particle diffusivity activation energy [J.mol-1]",
    "E_k_n": "Negative electrode reaction rate constant activation energy [J.mol-1]",
    "E_k_p": "Positive electrode reaction rate constant activation energy [J.mol-1]",
    "E_R_f": "Film resistance activation energy [J.mol-1]",
}


@dataclass(frozen=True)
class CellParameters:
    """Immutable parameter set of the single particle model.

    All values are SI (metres, seconds, mol/m^3, A, K); see ``docs/model.md`` §2 for
    their meaning. Derive a modified copy with :meth:`replace`.

    Attributes
    ----------
    L_n, L_sep, L_p : float
        Electrode and separator thicknesses [m].
    R_n, R_p : float
        Particle radii [m].
    eps_s_n, eps_s_p : float
        Solid (active material) volume fractions [-].
    D_n, D_p : float
        Solid diffusivities [m^2/s].
    c_max_n, c_max_p : float
        Maximum solid concentrations [mol/m^3].
    c_e : float
        Electrolyte concentration [mol/m^3], constant in the SPM.
    k_n, k_p : float
        Reaction rate constants [A m^-2 (m^3/mol)^1.5].
    alpha : float
        Charge-transfer coefficient [-].
    R_f_n : float
        Film resistivity [Ohm m^2]; the lumped resistance is :attr:`R_f`.
    A : float
        Electrode area [m^2].
    T : float
        Temperature [K].
    n_Li : float
        Cyclable lithium inventory [mol].
    Q_nom : float
        Nominal capacity [Ah]; 1C is ``Q_nom`` amperes.
    V_min, V_max : float
        Voltage cut-offs [V]; they also define the cell SOC window.
    ocp_n, ocp_p : OCP
        Open-circuit potentials of the negative and positive electrode.
    name : str
        Label of the parameter set.
    E_D_n, E_D_p, E_k_n, E_k_p, E_R_f : float
        Activation energies [J/mol] of the diffusivities, the rate constants and the
        film resistance, for :meth:`at_temperature`; 0 (default) = independent of
        temperature.
    """

    L_n: float
    L_sep: float
    L_p: float
    R_n: float
    R_p: float
    eps_s_n: float
    eps_s_p: float
    D_n: float
    D_p: float
    c_max_n: float
    c_max_p: float
    c_e: float
    k_n: float
    k_p: float
    alpha: float
    R_f_n: float
    A: float
    T: float
    n_Li: float
    Q_nom: float
    V_min: float = 2.0
    V_max: float = 3.6
    ocp_n: OCP = field(default_factory=graphite_chen2020)
    ocp_p: OCP = field(default_factory=lfp_afshar2017)
    name: str = "custom"
    E_D_n: float = 0.0
    E_D_p: float = 0.0
    E_k_n: float = 0.0
    E_k_p: float = 0.0
    E_R_f: float = 0.0

    def __post_init__(self) -> None:
        for attr in _PYBAMM_NAMES:
            label = f"{attr} ({_PYBAMM_NAMES[attr]})"
            value = _finite(getattr(self, attr), label)
            object.__setattr__(self, attr, value)  # a float, whatever number it was given as
            if attr == "T":
                continue  # its range below (a temperature in degC is the likely slip)
            if attr in _NON_NEGATIVE:
                if value < 0:
                    raise ParameterError(f"{label} must be non-negative, got {value!r}")
            elif value <= 0:
                raise ParameterError(f"{label} must be positive, got {value!r}")
            if attr in _FRACTIONS and not value < 1:
                raise ParameterError(f"{label} must lie in (0, 1), got {value!r}")
        low, high = TEMPERATURE_RANGE
        if not low <= self.T <= high:
            raise ParameterError(
                f"T ({_PYBAMM_NAMES['T']}) must be a cell's temperature in kelvin, "
                f"{low:g}-{high:g} K ({low - ZERO_CELSIUS:g} to {high - ZERO_CELSIUS:g} "
                f"degC), got {self.T:g}"
                + (f": {self.T:g} degC is {self.T + ZERO_CELSIUS:g} K" if self.T < low else "")
            )
        if not self.V_min < self.V_max:
            raise ParameterError(
                f"voltage cut-offs out of order: V_min={self.V_min!r} must be below "
                f"V_max={self.V_max!r}"
            )
        for attr in ("ocp_n", "ocp_p"):
            if not isinstance(getattr(self, attr), OCP):
                raise ParameterError(f"{attr} must be an OCP, got {getattr(self, attr)!r}")
        for attr, label in _ARRHENIUS_NAMES.items():
            value = _finite(getattr(self, attr), f"{attr} ({label})")
            if not 0.0 <= value <= MAX_ACTIVATION:
                raise ParameterError(f"{attr} ({label}) must lie in [0, {MAX_ACTIVATION:g}] "
                                     f"J/mol, got {value:g}")
            object.__setattr__(self, attr, value)
        for electrode, radius, diffusivity in (("negative", self.R_n, self.D_n),
                                               ("positive", self.R_p, self.D_p)):
            seconds = radius**2 / diffusivity
            if not DIFFUSION_TIME[0] <= seconds <= DIFFUSION_TIME[1]:
                raise ParameterError(
                    f"the {electrode} particle's diffusion time R^2/D = {seconds:.3g} s "
                    f"(R = {radius:.3g} m, D = {diffusivity:.3g} m2/s) lies outside "
                    f"[{DIFFUSION_TIME[0]:g}, {DIFFUSION_TIME[1]:g}] s, where no cell's "
                    "does: a unit slip (R in m, D in m2/s)?"
                )
        if not isinstance(self.name, str):
            raise ParameterError(f"a cell's name must be text, got {plain(self.name)}")

    # -- construction --------------------------------------------------------------

    @classmethod
    def perez2015(cls) -> CellParameters:
        """The A123 26650 LiFePO4/graphite cell of Perez & Moura (2015)."""
        return cls(
            L_n=2.885e-5,
            L_sep=1.697e-5,
            L_p=6.521e-5,
            R_n=3.596e-6,
            R_p=1.637e-7,
            eps_s_n=0.3810,
            eps_s_p=0.4800,
            D_n=1.736e-14,
            D_p=8.256e-14,
            c_max_n=29480.0,
            c_max_p=10350.0,
            c_e=1000.0,
            k_n=8.696e-7,
            k_p=1.127e-7,
            alpha=0.5,
            R_f_n=3.391e-3,
            A=0.3108,
            T=298.15,
            n_Li=0.100687787424,
            Q_nom=defaults.PAPER_CAPACITY_AH,
            name="Perez2015",
        )

    @classmethod
    def from_pybamm(cls, parameter_values: Any, *, name: str | None = None) -> CellParameters:
        """A cell from a PyBaMM parameter set (needs PyBaMM).

        Parameters
        ----------
        parameter_values : pybamm.ParameterValues or str
            The values, or the name of a PyBaMM set (``"NCA_Kim2011"``,
            ``"Chen2020"``, ``"Prada2013"``, ...).
        name : str, optional
            Label of the cell; default the set's name (or ``"pybamm"``).

        Notes
        -----
        Function parameters are evaluated at the reference state (the ambient
        temperature, the stoichiometries of 50 % cell SOC); OCPs that are not a
        built-in curve are tabulated. Whatever socbounds cannot represent is a
        :class:`~socbounds.errors.ParameterError` naming it. Details in
        :func:`socbounds.interop.pybamm.cell_from_pybamm`.
        """
        from socbounds.interop.pybamm import cell_from_pybamm

        # (a curve evaluated where it is singular, 1/x at 0, is judged by its values:
        # numpy's warnings there only print ahead of the one-line error)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return cell_from_pybamm(parameter_values, name=name)

    @classmethod
    def from_bpx(cls, path: str | Path, *, name: str | None = None) -> CellParameters:
        """A cell from a BPX (Battery Parameter eXchange) JSON file (needs PyBaMM and bpx).

        Read by PyBaMM's ``ParameterValues.create_from_bpx``, then as
        :meth:`from_pybamm`; details in :mod:`socbounds.interop.bpx`.
        """
        from socbounds.interop.bpx import cell_from_bpx

        cell: CellParameters = cell_from_bpx(path, name=name)
        return cell

    def save(self, path: str | Path, /, **sections: Any) -> Path:
        """Write the cell to a JSON file (``cell.json``; :mod:`socbounds.cell.serialization`).

        Extra keyword arguments are JSON-able sections stored beside the cell (a fit
        report, an uncertainty model) and returned by :func:`read_cell_file`.
        """
        from socbounds.cell.serialization import write_cell

        return write_cell(self, path, **sections)

    @classmethod
    def load(cls, path: str | Path) -> CellParameters:
        """Read a cell written by :meth:`save` (validated; the exact same numbers)."""
        from socbounds.cell.serialization import read_cell

        return read_cell(path)

    @classmethod
    def from_name(cls, name: str) -> CellParameters:
        """A built-in parameter set by name (case-insensitive): ``"Perez2015"``."""
        builders = {"perez2015": cls.perez2015}
        try:
            return builders[name.lower()]()
        except (KeyError, AttributeError):
            raise ParameterError(
                f"unknown parameter set {name!r}; built-in sets: Perez2015"
            ) from None

    def replace(self, **changes: Any) -> CellParameters:
        """A copy with some values changed (validated like the original)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ParameterError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)

    def at_temperature(self, temperature: float) -> CellParameters:
        """The cell at another temperature [K], by Arrhenius' law (see module notes).

        With all activation energies 0 only ``T`` (the thermal voltage) changes.
        """
        temperature = _finite(temperature, "temperature [K]")
        low, high = TEMPERATURE_RANGE
        if not low <= temperature <= high:
            self.replace(T=temperature)  # its message: the range, and degC taken for K

        def factor(energy: float) -> float:
            exponent = -energy / GAS_CONSTANT * (1.0 / temperature - 1.0 / self.T)
            if abs(exponent) > ARRHENIUS_EXPONENT:
                raise ParameterError(
                    f"an activation energy of {energy:g} J/mol changes a rate by e^{exponent:.3g} "
                    f"from {self.T:g} K to {temperature:g} K: beyond any cell"
                )
            return math.exp(exponent)

        return self.replace(
            T=float(temperature),
            D_n=self.D_n * factor(self.E_D_n),
            D_p=self.D_p * factor(self.E_D_p),
            k_n=self.k_n * factor(self.E_k_n),
            k_p=self.k_p * factor(self.E_k_p),
            R_f_n=self.R_f_n / factor(self.E_R_f),
        )

    # -- derived quantities --------------------------------------------------------

    @property
    def a_n(self) -> float:
        """Specific interfacial area of the negative electrode, 3 eps_s/R [1/m]."""
        return 3.0 * self.eps_s_n / self.R_n

    @property
    def a_p(self) -> float:
        """Specific interfacial area of the positive electrode, 3 eps_s/R [1/m]."""
        return 3.0 * self.eps_s_p / self.R_p

    @property
    def R_f(self) -> float:
        """Lumped film resistance R_f_n/(a_n L_n A) [Ohm]."""
        return self.R_f_n / (self.a_n * self.L_n * self.A)

    @property
    def thermal_voltage(self) -> float:
        """RT/(alpha F) [V], the scale of the Butler-Volmer overpotentials."""
        return GAS_CONSTANT * self.T / (self.alpha * FARADAY)

    @property
    def tau_n(self) -> float:
        """Negative particle diffusion time R_n^2/D_n [s]."""
        return self.R_n**2 / self.D_n

    @property
    def tau_p(self) -> float:
        """Positive particle diffusion time R_p^2/D_p [s]."""
        return self.R_p**2 / self.D_p

    @property
    def rho(self) -> float:
        """Boundary input gain R_n/(D_n F a_n A L_n) [(mol/m^3)/A] of eq. 16."""
        return self.R_n / (self.D_n * FARADAY * self.a_n * self.A * self.L_n)

    @property
    def anode_capacity(self) -> float:
        """Lithium the negative electrode holds per unit stoichiometry [mol]."""
        return self.eps_s_n * self.L_n * self.A * self.c_max_n

    @property
    def cathode_capacity(self) -> float:
        """Lithium the positive electrode holds per unit stoichiometry [mol]."""
        return self.eps_s_p * self.L_p * self.A * self.c_max_p

    def open_circuit_curve(self, points: int = 501) -> tuple[np.ndarray, np.ndarray]:
        """Cell SOC (0 to 1, evenly spaced) and the open-circuit voltage there [V]."""
        from socbounds.cell.reduced import ReducedModel  # it builds on this module

        reduced = ReducedModel(self)
        soc = np.linspace(0.0, 1.0, points)
        return soc, np.asarray(reduced.ocv(reduced.paper_soc(soc)), dtype=float)

    def instantaneous_resistance(self, points: int = 21) -> float:
        """The voltage's immediate drop per ampere of a 1C discharge step [ohm]: film and
        reaction overpotentials of the reduced model (no diffusion yet), the least over
        the cell-SOC window (its ends left out)."""
        from socbounds.cell.reduced import ReducedModel

        reduced = ReducedModel(self)
        c = reduced.paper_soc(np.linspace(0.0, 1.0, points)[1:-1]) * self.c_max_n
        drop = np.asarray(reduced.h(c, 0.0) - reduced.h(c, self.Q_nom), dtype=float)
        return float(np.min(drop)) / float(self.Q_nom)

    # -- interoperability ----------------------------------------------------------

    def to_dict(self) -> dict[str, float]:
        """The numerical parameters under PyBaMM-style names (OCPs excluded)."""
        values = {name: float(getattr(self, attr)) for attr, name in _PYBAMM_NAMES.items()}
        values["Contact resistance [Ohm]"] = self.R_f
        return values

    @classmethod
    def from_dict(cls, values: Mapping[str, float], **kwargs: Any) -> CellParameters:
        """Inverse of :meth:`to_dict` (derived entries are ignored)."""
        if not isinstance(values, Mapping):
            raise ParameterError(f"a cell's values must be a mapping of names to numbers, "
                                 f"got {type(values).__name__}")
        by_name = {name: attr for attr, name in _PYBAMM_NAMES.items()}
        known: dict[str, Any] = {by_name[k]: _finite(v, k) for k, v in values.items()
                                 if k in by_name}
        twice = set(known) & set(kwargs)
        if twice:
            raise ParameterError(f"given both in the values and as keywords: "
                                 f"{', '.join(sorted(twice))}")
        missing = set(_PYBAMM_NAMES) - set(known) - {"V_min", "V_max"}
        if missing:
            names = ", ".join(sorted(_PYBAMM_NAMES[m] for m in missing))
            raise ParameterError(f"missing parameter(s): {names}")
        return cls(**known, **kwargs)


#: PyBaMM-style name of every numerical attribute of :class:`CellParameters`.
PYBAMM_NAMES: Mapping[str, str] = dict(_PYBAMM_NAMES)
#: name of every activation energy of :class:`CellParameters`.
ARRHENIUS_NAMES: Mapping[str, str] = dict(_ARRHENIUS_NAMES)
