"""The same cell in PyBaMM: parameter values and a solve on a socbounds profile, and
the reverse, a socbounds cell from a PyBaMM parameter set (:func:`cell_from_pybamm`,
behind :meth:`CellParameters.from_pybamm`).

PyBaMM is an optional dependency (``pip install socbounds[pybamm]``); it is imported
inside the functions, so this module imports without it.

What maps to what (docs/model.md §2-5):

- every numerical attribute of :class:`~socbounds.cell.parameters.CellParameters`
  overrides PyBaMM's ``Prada2013`` set (the same A123 cell), which supplies only what
  the SPM/DFN need and socbounds lacks (electrolyte transport, porosities,
  conductivities, ...). The electrode area is ``height * width`` with
  ``height = A`` and ``width = 1 m``;
- the OCPs are PyBaMM expressions of exactly the formulas in :mod:`socbounds.cell.ocp`
  (tabulated OCPs become linear :class:`pybamm.Interpolant` s);
- ``i0 = k sqrt(c_e c_ss (c_max - c_ss))`` with socbounds' ``k_n, k_p``;
- the lumped film resistance ``R_f`` is PyBaMM's ``"Contact resistance [Ohm]"``,
  active with the model option ``{"contact resistance": "true"}``;
- PyBaMM's SPM inverts a *symmetric* Butler-Volmer law, ``eta = 2RT/F
  asinh(j/(2 j0))``, which is socbounds' ``RT/(alpha F) asinh(I/(2 a A L i0))`` for
  ``alpha = 0.5`` (``j = I/(a A L)``); for another ``alpha`` the two differ;
- the current is a step function honouring the :class:`~socbounds.Profile`
  convention (sample ``k``'s current over ``(t_{k-1}, t_k]``): a linear
  :class:`pybamm.Interpolant` through doubled nodes, ``I_k`` at ``t_{k-1} + 1 us``
  and at ``t_k`` (:func:`step_current_nodes`). The IDAKLU solver stops at every
  sample time; for the DFN also at the end of every 1 us ramp
  (:func:`solver_stop_times`), where it re-initialises the algebraic variables, so
  each held current is integrated from a state consistent with it. The outputs
  are read at the sample times only.

Why the DFN needs more than the SPM (:meth:`PyBaMMRun.make_solver`): the SPM is an
ODE, but the DFN is a DAE whose electrolyte and electrode potentials are algebraic
variables. At a current step they jump, within the 1 us ramp, by the change in
overpotential and ohmic drop (tens of mV). IDA's local error test includes the
algebraic variables by default; the BDF predictor extrapolates the old potentials,
so the estimated error of any step touching the ramp is the whole jump, far above
``rtol |phi|`` (1e-8 x 3 V): IDA cuts the step until it gives up (``IDA_ERR_FAIL``
/ ``IDA_BAD_K`` at ``t = 0`` on the first step of a pulse; CasadiSolver's "Maximum
number of decreased steps" on UDDS). The algebraic variables are therefore
excluded from the error test (IDAKLU ``"suppress_algebraic_error"``, SUNDIALS
``IDASetSuppressAlg``): for this index-1 DAE they are determined by the
differential states and the current through the algebraic equations, which the
Newton corrector solves at every step, so their accuracy follows from that of the
error-controlled differential states (particle and electrolyte concentrations).
The option has no effect on the SPM, which has no algebraic variables.

PyBaMM's constants are CODATA: ``F = 96485.332 C/mol`` (socbounds uses 96487, as the
paper's authors did: a relative difference of 1.7e-5, a few microvolts over a
discharge) and ``R = 8.3144626`` (socbounds 8.314472, 1.2e-6 relative).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from socbounds.cell.ocp import BUILTIN_OCPS, OCP, AnalyticOCP, TabulatedOCP
from socbounds.cell.parameters import FARADAY, PYBAMM_NAMES, CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.errors import ParameterError, SocboundsError
from socbounds.signals.profile import Profile

if TYPE_CHECKING:  # pragma: no cover
    import pybamm

#: width of the ramp [s] that joins two held currents at each sample boundary
STEP_RAMP = 1e-6


def _import_pybamm() -> Any:
    try:
        import pybamm
    except ImportError:
        raise SocboundsError(
            "PyBaMM is not installed: install socbounds[pybamm] "
            "(pip install 'socbounds[pybamm]') to use socbounds.interop.pybamm"
        ) from None
    return pybamm


# -- parameters ------------------------------------------------------------------------


def _ocp_expression(curve: OCP, label: str) -> Any:
    """A function of the PyBaMM stoichiometry symbol implementing ``curve``."""
    pybamm = _import_pybamm()
    if isinstance(curve, AnalyticOCP) and curve.symbolic:
        return lambda sto: curve.expression(sto, pybamm)
    if isinstance(curve, TabulatedOCP):
        x, u = curve.stoichiometry, curve.potential

        def table(sto: Any) -> Any:
            return pybamm.Interpolant(
                x, u, sto, name=f"{label} OCP {curve.name}", interpolator="linear"
            )

        return table
    raise SocboundsError(
        f"cannot express the {label} OCP {curve!r} in PyBaMM: only analytic curves written "
        "for numpy and PyBaMM alike (AnalyticOCP(symbolic=True)) and TabulatedOCP are supported"
    )


def _exchange_current(k: float, energy: float = 0.0, t_ref: float = 298.15) -> Any:
    """``i0 = k sqrt(c_e c_ss (c_max - c_ss))`` [A/m^2] as a PyBaMM function.

    With an activation energy ``k`` follows Arrhenius' law around ``t_ref``.
    """
    def i0(c_e: Any, c_s_surf: Any, c_s_max: Any, T: Any) -> Any:
        value = k * (c_e * c_s_surf * (c_s_max - c_s_surf)) ** 0.5
        if energy:
            pybamm = _import_pybamm()
            value = value * pybamm.exp(-energy / pybamm.constants.R * (1 / T - 1 / t_ref))
        return value

    return _tagged(i0, (k, energy))


def _diffusivity(d: float, energy: float, t_ref: float) -> Any:
    """A constant diffusivity, Arrhenius in temperature when ``energy`` is not 0."""
    if not energy:
        return d
    pybamm = _import_pybamm()

    def diffusivity(sto: Any, T: Any) -> Any:
        return d * pybamm.exp(-energy / pybamm.constants.R * (1 / T - 1 / t_ref))

    return _tagged(diffusivity, (d, energy))


#: attribute carrying, on a function made by :func:`parameter_values`, the socbounds
#: object it implements (an OCP or a rate constant): :func:`cell_from_pybamm` reads it
#: back, so that a cell survives the trip through PyBaMM exactly
_SOURCE = "_socbounds_source"


def _tagged(function: Any, source: Any) -> Any:
    setattr(function, _SOURCE, source)
    return function


def initial_stoichiometries(cell: CellParameters, soc0: float) -> tuple[float, float]:
    """Uniform initial stoichiometries ``(x_n, x_p)`` at paper SOC ``soc0``.

    The cathode is at the stoichiometry the lithium inventory implies, as in
    :func:`socbounds.simulate`.
    """
    x_n = float(soc0)
    x_p = float(ReducedModel(cell).cathode_stoichiometry(x_n))
    for label, x in (("negative", x_n), ("positive", x_p)):
        if not 0.0 < x < 1.0:
            raise SocboundsError(
                f"initial {label} electrode stoichiometry {x:.6g} (paper SOC {soc0!r}) is "
                "outside (0, 1)"
            )
    return x_n, x_p


def parameter_values(cell: CellParameters, soc0: float = 0.6) -> pybamm.ParameterValues:
    """PyBaMM parameter values for ``cell``, starting at rest at paper SOC ``soc0``.

    Parameters
    ----------
    cell : CellParameters
        The cell.
    soc0 : float
        Initial paper SOC (uniform bulk anode stoichiometry); the cathode starts
        uniform at the stoichiometry of the lithium inventory.

    Returns
    -------
    pybamm.ParameterValues
        ``Prada2013`` overridden with every parameter socbounds has. Use the model
        option ``{"contact resistance": "true"}`` for the film resistance ``R_f``.
        The voltage cut-offs are widened to 0-5 V so that PyBaMM does not stop
        where socbounds would not; ``"Current function [A]"`` is left as in
        ``Prada2013`` (1C).

    Notes
    -----
    From socbounds (:class:`~socbounds.cell.parameters.CellParameters`): thicknesses
    ``L_n, L_sep, L_p``, electrode area ``A``, particle radii, active material
    fractions ``eps_s``, solid diffusivities, ``c_max``, the electrolyte
    concentration ``c_e`` (the DFN's *initial*, uniform value; its kinetics use the
    local concentration in the same ``i0`` formula), rate constants ``k_n, k_p``,
    ``alpha``, ``R_f``, ``T``, the OCPs (no entropic term), the lithium inventory
    (through the initial cathode stoichiometry) and ``Q_nom``.

    PyBaMM's ``Prada2013`` defaults, for what socbounds does not define (the SPM
    uses none of them; the DFN uses those marked *):

    - electrolyte*: diffusivity ``2e-10 m^2/s``, conductivity
      ``electrolyte_conductivity_Prada2013(c_e, T)``, cation transference number
      0.36, thermodynamic factor 1;
    - porosities* (electrolyte volume fractions): negative 0.36, separator 0.45,
      positive 0.426 (with socbounds' ``eps_s`` the rest, 0.259 and 0.094, is
      inert); Bruggeman exponents* 1.5 for electrolyte and electrode;
    - electrode conductivities*: negative 215 S/m, positive 0.33795 S/m;
    - double-layer capacities 0.2 F/m^2 and all thermal parameters (unused: no
      ``"surface form"``, isothermal model).

    On UDDS x2 (peaks 6.7C) these keep the DFN's electrolyte between about 895
    and 1160 mol/m^3: no depletion.

    Raises
    ------
    SocboundsError
        If PyBaMM is missing, an OCP cannot be expressed or ``soc0`` is out of range.
    """
    pybamm = _import_pybamm()
    x_n, x_p = initial_stoichiometries(cell, soc0)
    values = pybamm.ParameterValues("Prada2013")
    shared = ("L_n", "L_sep", "L_p", "R_n", "R_p", "eps_s_n", "eps_s_p", "c_max_n", "c_max_p",
              "c_e", "Q_nom")
    values.update(
        {
            **{PYBAMM_NAMES[attr]: getattr(cell, attr) for attr in shared},
            "Electrode height [m]": cell.A,
            "Electrode width [m]": 1.0,
            "Negative particle diffusivity [m2.s-1]": _diffusivity(cell.D_n, cell.E_D_n, cell.T),
            "Positive particle diffusivity [m2.s-1]": _diffusivity(cell.D_p, cell.E_D_p, cell.T),
            "Negative electrode charge transfer coefficient": cell.alpha,
            "Positive electrode charge transfer coefficient": cell.alpha,
            "Negative electrode exchange-current density [A.m-2]": _exchange_current(
                cell.k_n, cell.E_k_n, cell.T),
            "Positive electrode exchange-current density [A.m-2]": _exchange_current(
                cell.k_p, cell.E_k_p, cell.T),
            "Negative electrode OCP [V]": _tagged(
                _ocp_expression(cell.ocp_n, "negative"), cell.ocp_n),
            "Positive electrode OCP [V]": _tagged(
                _ocp_expression(cell.ocp_p, "positive"), cell.ocp_p),
            "Negative electrode OCP entropic change [V.K-1]": 0.0,
            "Positive electrode OCP entropic change [V.K-1]": 0.0,
            "Contact resistance [Ohm]": cell.R_f,
            "Reference temperature [K]": cell.T,
            "Ambient temperature [K]": cell.T,
            "Initial temperature [K]": cell.T,
            "Number of electrodes connected in parallel to make a cell": 1.0,
            "Number of cells connected in series to make a battery": 1.0,
            "Lower voltage cut-off [V]": 0.0,
            "Upper voltage cut-off [V]": 5.0,
            "Open-circuit voltage at 0% SOC [V]": cell.V_min,
            "Open-circuit voltage at 100% SOC [V]": cell.V_max,
            "Initial concentration in negative electrode [mol.m-3]": x_n * cell.c_max_n,
            "Initial concentration in positive electrode [mol.m-3]": x_p * cell.c_max_p,
        },
        check_already_exists=False,
    )
    return values


# -- current profile -------------------------------------------------------------------


def step_current_nodes(profile: Profile, ramp: float = STEP_RAMP) -> tuple[np.ndarray, np.ndarray]:
    """Nodes of a linear interpolant that holds each sample's current over its interval.

    The current of sample ``k`` flows over ``(t_{k-1}, t_k]``: the interpolant is
    ``I_k`` at ``t_k`` and at ``t_{k-1} + ramp``, and ramps linearly from ``I_{k-1}``
    over ``(t_{k-1}, t_{k-1} + ramp)``. At ``t_0`` it is ``I_0`` (the cell is at rest,
    voltage[0] is the overpotential response to ``I_0``). Times are relative to
    ``t_0``.

    Parameters
    ----------
    profile : Profile
    ramp : float
        Ramp width [s]; must be below every sample interval. The charge it misplaces
        is ``ramp * |I_k - I_{k-1}| / 2`` per step.

    Returns
    -------
    times, currents : ndarray
    """
    t = profile.time - profile.time[0]
    current = profile.current
    if t.size > 1 and not ramp < 0.5 * float(np.min(np.diff(t))):
        raise SocboundsError(f"step ramp {ramp!r} s is not small against the sample interval")
    times = [t[:1]]
    values = [current[:1]]
    if t.size > 1:
        pairs_t = np.column_stack([t[:-1] + ramp, t[1:]]).ravel()
        pairs_i = np.repeat(current[1:], 2)
        times.append(pairs_t)
        values.append(pairs_i)
    return np.concatenate(times), np.concatenate(values)


def solver_stop_times(profile: Profile, ramp: float = STEP_RAMP) -> np.ndarray:
    """Where the solver stops and re-initialises: every sample time and ramp end.

    With the nodes of :func:`step_current_nodes`, the current is smooth on
    ``[t_{k-1} + ramp, t_k]`` and ramps on ``[t_{k-1}, t_{k-1} + ramp]``; stopping
    at both ends of every ramp gives every held current its own integration window,
    started from a state consistent with that current (IDAKLU re-initialises at
    each stop time), so no BDF step history is carried across a current step.

    Returns
    -------
    ndarray
        Sorted times relative to ``t_0``.
    """
    t = profile.time - profile.time[0]
    return np.union1d(t, t[:-1] + ramp)


# -- model, solve ----------------------------------------------------------------------


@dataclass
class PyBaMMRun:
    """A discretised PyBaMM model ready to solve on one profile.

    Attributes
    ----------
    model : pybamm.BaseModel
        The discretised model.
    profile : Profile
        The profile it was built for (its current is baked into the model).
    t_eval : ndarray
        The sample times (relative to ``t_0``), where :meth:`solve` reads the
        outputs.
    build_s : float
        Wall time of model creation, parameter processing and discretisation [s].
    t_stop : ndarray, optional
        Solver stop times, a superset of ``t_eval``: the integrator stops and
        re-initialises at each. Default ``t_eval``; :func:`build_pybamm` adds the
        ramp ends (:func:`solver_stop_times`) for a DAE (the DFN).
    """

    model: Any
    profile: Profile
    t_eval: np.ndarray
    build_s: float
    t_stop: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.t_stop is None:
            self.t_stop = self.t_eval

    def make_solver(self, rtol: float = 1e-8, atol: float = 1e-8) -> Any:
        """An IDAKLU solver returning only the variables :meth:`solve` reads.

        The algebraic variables (the DFN's potentials) are kept out of the local
        error test (``"suppress_algebraic_error"``): they jump at every current
        step, which no step size can pass (see the module notes). No effect on the
        SPM (an ODE).
        """
        pybamm = _import_pybamm()
        return pybamm.IDAKLUSolver(
            rtol=rtol,
            atol=atol,
            output_variables=list(OUTPUTS),
            options={"suppress_algebraic_error": True},
        )

    def solve(self, solver: Any | None = None) -> pd.DataFrame:
        """Solve and sample the outputs at the profile's sample times.

        Parameters
        ----------
        solver : pybamm.BaseSolver, optional
            Default :meth:`make_solver`. Reusing one solver skips its set-up.

        Returns
        -------
        pandas.DataFrame
            One row per sample: the columns of :data:`OUTPUTS`, time in the
            profile's own clock.

        Raises
        ------
        SocboundsError
            If the solver stops before the end of the profile.
        """
        solver = solver or self.make_solver()
        solution = solver.solve(self.model, t_eval=self.t_stop, t_interp=self.t_eval)
        t = np.asarray(solution.t)
        if t[-1] < self.t_eval[-1]:
            raise SocboundsError(
                f"PyBaMM stopped early at t = {t[-1]:g} s "
                f"({solution.termination}) on profile {self.profile.name!r}"
            )
        # the solution holds the sample times and the ramp ends: keep the samples
        rows = np.minimum(np.searchsorted(t, self.t_eval), t.size - 1)
        if not np.array_equal(t[rows], self.t_eval):
            raise SocboundsError(
                f"PyBaMM returned no state at some sample times of {self.profile.name!r}"
            )
        frame = pd.DataFrame(
            {name: np.asarray(solution[name].entries)[rows] for name in OUTPUTS}
        )
        frame["Time [s]"] = self.profile.time
        return frame


#: variables returned by :func:`simulate_pybamm`
OUTPUTS = (
    "Time [s]",
    "Current [A]",
    "Voltage [V]",
    "X-averaged negative particle surface stoichiometry",
    "X-averaged positive particle surface stoichiometry",
    "Average negative particle stoichiometry",
    "Average positive particle stoichiometry",
)


def build_pybamm(
    cell: CellParameters,
    profile: Profile,
    soc0: float = 0.6,
    model: str = "SPM",
    n_radial: int = 40,
    n_x: int = 20,
    ramp: float = STEP_RAMP,
    surface_order: str = "quadratic",
    values: Any = None,
) -> PyBaMMRun:
    """Create, parametrise and discretise a PyBaMM model for ``profile``.

    Parameters
    ----------
    cell : CellParameters
    profile : Profile
        Current profile (positive on discharge), each sample's current held over the
        interval ending at it (:func:`step_current_nodes`).
    soc0 : float
        Initial paper SOC (see :func:`parameter_values`).
    model : {"SPM", "DFN"}
        PyBaMM model, with ``{"contact resistance": "true"}``.
    n_radial : int
        Finite volumes per particle (``r_n``, ``r_p``).
    n_x : int
        Finite volumes per electrode/separator in x (DFN only).
    ramp : float
        Width of the current ramp at each sample boundary [s].
    surface_order : {"quadratic", "linear"}
        How PyBaMM's finite volumes extrapolate the particle surface concentration.
        ``"quadratic"`` (default) fits a quadratic through the two outer nodes with
        the prescribed surface flux (second order, like socbounds' reconstruction);
        ``"linear"`` is PyBaMM's own default (first order, ignores the flux: it
        needs ~4x more volumes for the same accuracy on 1 s current pulses).

    values : pybamm.ParameterValues, optional
        Use these instead of :func:`parameter_values` of ``cell`` (e.g. a PyBaMM set
        as published, to check :meth:`CellParameters.from_pybamm`); they must hold
        the initial state and wide enough voltage cut-offs.

    Returns
    -------
    PyBaMMRun

    Notes
    -----
    With the quadratic reconstruction the surface value at ``t_0`` already carries
    the flux of ``I_0`` (tens of microvolts at 1C), where socbounds reads the rest
    state; from the second sample on both use the flux of the interval that ended.
    """
    pybamm = _import_pybamm()
    start = _time.perf_counter()
    builders = {"SPM": pybamm.lithium_ion.SPM, "DFN": pybamm.lithium_ion.DFN}
    if model not in builders:
        raise SocboundsError(f"model must be 'SPM' or 'DFN', got {model!r}")
    values = parameter_values(cell, soc0) if values is None else values.copy()
    t_nodes, i_nodes = step_current_nodes(profile, ramp)
    if t_nodes.size < 2:
        raise SocboundsError("a PyBaMM run needs a profile of at least two samples")
    values["Current function [A]"] = pybamm.Interpolant(
        t_nodes, i_nodes, pybamm.t, name="socbounds profile", interpolator="linear"
    )
    if surface_order not in ("linear", "quadratic"):
        raise SocboundsError(
            f"surface_order must be 'linear' or 'quadratic', got {surface_order!r}"
        )
    battery = builders[model](options={"contact resistance": "true"})
    geometry = battery.default_geometry
    values.process_geometry(geometry)
    values.process_model(battery)
    var_pts = {"r_n": n_radial, "r_p": n_radial, "x_n": n_x, "x_s": n_x, "x_p": n_x}
    mesh = pybamm.Mesh(geometry, battery.default_submesh_types, var_pts)
    methods = dict(battery.default_spatial_methods)
    if surface_order != "linear":
        for domain in ("negative particle", "positive particle"):
            methods[domain] = pybamm.FiniteVolume(
                {
                    "extrapolation": {
                        "order": {"gradient": "quadratic", "value": surface_order},
                        "use bcs": True,
                    }
                }
            )
    disc = pybamm.Discretisation(mesh, methods)
    disc.process_model(battery)
    t_eval = profile.time - profile.time[0]
    # a DAE restarts after each ramp with potentials consistent with the new current;
    # an ODE (the SPM) just steps across it (the stops would cost ~25 % solve time)
    t_stop = solver_stop_times(profile, ramp) if battery.algebraic else t_eval
    return PyBaMMRun(battery, profile, t_eval, _time.perf_counter() - start, t_stop)


def simulate_pybamm(
    cell: CellParameters,
    profile: Profile,
    soc0: float = 0.6,
    model: str = "SPM",
    n_radial: int = 40,
    n_x: int = 20,
    rtol: float = 1e-8,
    atol: float = 1e-8,
    surface_order: str = "quadratic",
) -> pd.DataFrame:
    """Simulate ``cell`` over ``profile`` with PyBaMM (IDAKLU solver).

    Parameters
    ----------
    cell : CellParameters
    profile : Profile
        Current profile, positive on discharge; sample ``k``'s current flows over
        ``(t_{k-1}, t_k]`` and the voltage of sample ``k`` is read at ``t_k``.
    soc0 : float
        Initial paper SOC (uniform bulk anode stoichiometry).
    model : {"SPM", "DFN"}
    n_radial, n_x : int
        Finite volumes per particle and per electrode (DFN).
    rtol, atol : float
        IDAKLU tolerances.
    surface_order : {"quadratic", "linear"}
        Surface-concentration extrapolation (see :func:`build_pybamm`).

    Returns
    -------
    pandas.DataFrame
        Columns ``Time [s]``, ``Current [A]``, ``Voltage [V]`` and the surface and
        average stoichiometries, one row per sample.

    Raises
    ------
    SocboundsError
        If PyBaMM is missing or stops before the end of the profile.

    Notes
    -----
    The DFN on the paper's UDDS x2 (3482 samples, peaks 6.7C) takes about 30 s with
    the defaults. Measured on that profile: ``rtol = atol = 1e-10`` moves the
    voltage by under 1 uV, ``n_x = 40`` by 0.02 mV at most, ``n_radial = 80`` by
    0.23 mV at most (0.03 mV RMS); the bulk stoichiometry matches ``int I dt`` to
    1e-9.
    """
    run = build_pybamm(
        cell, profile, soc0, model=model, n_radial=n_radial, n_x=n_x, surface_order=surface_order
    )
    return run.solve(run.make_solver(rtol=rtol, atol=atol))


# -- a socbounds cell from PyBaMM parameter values -------------------------------------

#: stoichiometry grid on which OCPs that are not built-in curves are tabulated
OCP_TABLE_POINTS = 2001
#: stoichiometries at which a function parameter's dependence on stoichiometry is probed
_PROBE = np.array([0.1, 0.3, 0.5, 0.7, 0.9])
#: temperature step [K] of the finite difference behind the activation energies
_DT_ARRHENIUS = 1.0
#: an OCP equal to a built-in curve within this [V] on the table grid is that curve
_BUILTIN_MATCH = 1e-9
#: an OCP that rises with stoichiometry by no more than this [V] (a fitted curve's wiggle)
#: is levelled to its non-increasing envelope; a larger rise is refused
_RISE_TOLERANCE = 1e-4
#: relative spread of k = i0 / sqrt(c_e c_s (c_max - c_s)) over stoichiometry tolerated
_FORM_TOLERANCE = 1e-6


class _Reader:
    """Numbers out of a ``pybamm.ParameterValues``, with errors naming the parameter."""

    def __init__(self, values: Any) -> None:
        self.pybamm = _import_pybamm()
        self.values = values

    def has(self, key: str) -> bool:
        return key in self.values.keys()

    def number(self, key: str) -> float:
        if not self.has(key):
            raise ParameterError(f"PyBaMM parameter {key!r} is missing")
        value = self.values[key]
        if callable(value) and not isinstance(value, int | float):
            raise ParameterError(
                f"PyBaMM parameter {key!r} is a function; socbounds needs a number here"
            )
        try:
            out = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"PyBaMM parameter {key!r} is not a number: {value!r}") from None
        if not np.isfinite(out):
            raise ParameterError(f"PyBaMM parameter {key!r} is not finite: {out!r}")
        return out

    def function(self, key: str, inputs: dict[str, Any]) -> np.ndarray:
        """A (function) parameter evaluated at ``inputs`` (name -> number or array)."""
        pybamm = self.pybamm
        if not self.has(key):
            raise ParameterError(f"PyBaMM parameter {key!r} is missing")
        args = {
            name: pybamm.Vector(np.asarray(v, dtype=float)) if np.ndim(v) else pybamm.Scalar(v)
            for name, v in inputs.items()
        }
        try:
            result = self.values.evaluate(pybamm.FunctionParameter(key, args))
        except Exception as exc:  # a third-party evaluation failure, reported in one line
            raise ParameterError(
                f"cannot evaluate PyBaMM parameter {key!r}: {str(exc).splitlines()[0]}"
            ) from None
        size = max((np.size(v) for v in inputs.values()), default=1)
        out = np.broadcast_to(np.asarray(result, dtype=float).ravel(), (size,)).copy()
        if not np.isfinite(out).all():
            raise ParameterError(f"PyBaMM parameter {key!r} is not finite at the reference state")
        return out

    def source(self, key: str) -> Any:
        value = self.values[key] if self.has(key) else None
        return getattr(value, _SOURCE, None)


def _arrhenius_energy(low: float, high: float, temperature: float) -> float:
    """Activation energy [J/mol] from values at ``T`` and ``T + dT`` (0 if not increasing)."""
    if not (low > 0 and high > 0) or high <= low:
        return 0.0
    from socbounds.cell.parameters import GAS_CONSTANT

    inverse = 1.0 / temperature - 1.0 / (temperature + _DT_ARRHENIUS)
    return float(GAS_CONSTANT * np.log(high / low) / inverse)


def _read_ocp(reader: _Reader, electrode: str, temperature: float) -> OCP:
    """The electrode's OCP at the cell's (isothermal) ``temperature``: PyBaMM's
    ``U_ref(x) + (T - T_ref) dU/dT(x)``, the entropic term folded in (nothing at the
    reference temperature)."""
    key = f"{electrode} electrode OCP [V]"
    tagged = reader.source(key)
    x = np.linspace(0.0, 1.0, OCP_TABLE_POINTS)
    stoichiometry = {f"{electrode} particle stoichiometry": x}
    entropic = f"{electrode} electrode OCP entropic change [V.K-1]"
    shift = np.zeros_like(x)
    if reader.has(entropic) and reader.has("Reference temperature [K]"):
        offset = temperature - reader.number("Reference temperature [K]")
        if offset != 0.0:
            shift = offset * reader.function(entropic, stoichiometry)
    if isinstance(tagged, OCP) and not shift.any():
        return tagged
    u = reader.function(key, stoichiometry) + shift
    inner = slice(1, -1)  # PyBaMM clips the stoichiometry at the ends
    for curve in BUILTIN_OCPS.values():
        if np.max(np.abs(curve(x[inner]) - u[inner])) < _BUILTIN_MATCH:
            return curve
    level = np.minimum.accumulate(u)
    if 0.0 < np.max(u - level) <= _RISE_TOLERANCE:
        # a fitted curve's wiggle (each rise above the curve's running minimum) far
        # below any voltage sensor's accuracy: levelled
        u = level
    rises = np.flatnonzero(np.diff(u) > 0)
    if rises.size:
        k = int(rises[0])
        raise ParameterError(
            f"PyBaMM's {electrode.lower()} electrode OCP increases with stoichiometry near "
            f"{x[k]:.4f} ({u[k]:.6f} V to {u[k + 1]:.6f} V): socbounds needs a "
            "non-increasing OCP"
        )
    return TabulatedOCP(x, u, name=f"{electrode.lower()} OCP (PyBaMM, tabulated)")


def _unsupported(reader: _Reader) -> None:
    """Refuse what socbounds' SPM cannot represent, naming it."""
    keys = list(reader.values.keys())
    composite = [k for k in keys if k.startswith(("Primary: ", "Secondary: "))]
    if composite:
        raise ParameterError(
            f"composite electrodes (particle phases, e.g. {composite[0]!r}) cannot be "
            "represented: socbounds has one active material per electrode"
        )
    radii = [reader.has(f"{e} particle radius [m]") for e in ("Negative", "Positive")]
    if not any(radii):
        raise ParameterError(
            "not a set of two particle electrodes (no particle radius at either electrode): "
            "an equivalent-circuit or lead-acid set? socbounds needs a lithium-ion set for "
            "a single particle model (e.g. 'Chen2020')"
        )
    if not all(radii):
        raise ParameterError(
            "a half-cell set (one electrode a lithium metal counter electrode, no particle "
            "radius there) cannot be represented: socbounds models a full cell"
        )
    msmr = [k for k in keys if "host site occupancy" in k]
    if msmr:
        raise ParameterError(
            f"MSMR open-circuit potentials ({msmr[0]!r}) cannot be represented: socbounds "
            "takes an OCP as a function of stoichiometry"
        )
    hysteresis = [k for k in keys if "lithiation OCP" in k]
    if hysteresis:
        raise ParameterError(
            f"OCP hysteresis ({hysteresis[0]!r}) cannot be represented: socbounds has one "
            "OCP per electrode"
        )
    for key in ("Number of cells connected in series to make a battery",):
        if reader.has(key) and reader.number(key) != 1.0:
            raise ParameterError(f"{key!r} must be 1 (socbounds models one cell)")


def cell_from_pybamm(parameter_values: Any, *, name: str | None = None) -> CellParameters:
    """A :class:`~socbounds.cell.parameters.CellParameters` from PyBaMM parameter values.

    Parameters
    ----------
    parameter_values : pybamm.ParameterValues or str
        The values, or the name of a PyBaMM parameter set.
    name : str, optional
        Label of the cell; default the set's name, or ``"pybamm"``.

    Returns
    -------
    CellParameters

    Notes
    -----
    What maps to what:

    - numbers: thicknesses, particle radii, active material volume fractions,
      maximum concentrations, the initial electrolyte concentration (``c_e``, constant
      in the SPM), the charge-transfer coefficient (one for both electrodes), the
      contact resistance (``R_f``), the nominal capacity and the OCV limits
      (``"Open-circuit voltage at 0% / 100% SOC [V]"``, else the voltage cut-offs);
      the electrode area is height x width x electrodes in parallel; the lithium
      inventory is that of the initial concentrations; ``T`` is the ambient
      temperature;
    - function parameters are evaluated at the *reference state*: the ambient
      temperature and the set's initial stoichiometry of that electrode. A
      diffusivity that varies with stoichiometry is taken at that stoichiometry;
      the temperature dependence of the diffusivities and exchange currents becomes
      an activation energy (``E_D_n``, ``E_k_n``, ...; a local Arrhenius fit over
      1 K, 0 when they do not increase with temperature);
    - ``i0`` must be of socbounds' form ``k sqrt(c_e c_s (c_max - c_s))`` in the
      surface concentration (any dependence on ``c_e`` is fine: the SPM's ``c_e``
      is constant); ``k`` is its ratio at the reference state;
    - the OCPs are taken at the set's ambient temperature (socbounds' cell is
      isothermal): ``U_ref(x) + (T - T_ref) dU/dT(x)``, the entropic term folded in
      (nothing where the ambient temperature is the reference one);
    - OCPs equal (to 1 nV) to a built-in curve become that curve; others are
      tabulated on :data:`OCP_TABLE_POINTS` points over [0, 1] (linear
      interpolation) and must not increase with stoichiometry (a rise of at most
      0.1 mV, a fitted curve's wiggle, is levelled);
    - a cell written by :func:`parameter_values` comes back exactly (its OCP
      objects and rate constants travel with the functions).

    Errors name what cannot be represented: composite electrodes, OCP hysteresis,
    different charge-transfer coefficients, an exchange
    current of another form, an increasing OCP, a missing or non-numeric parameter,
    a battery of several cells.
    """
    from socbounds.cell.parameters import CellParameters

    pybamm = _import_pybamm()
    if isinstance(parameter_values, str):
        name = name or parameter_values
        try:
            parameter_values = pybamm.ParameterValues(parameter_values)
        except Exception:  # an unknown set (PyBaMM's message lists them on many lines)
            import difflib

            known = sorted(pybamm.parameter_sets)
            close = difflib.get_close_matches(parameter_values, known, n=3, cutoff=0.5) or \
                [k for k in known if k.lower() == parameter_values.lower()]
            hint = (f"did you mean {', '.join(map(repr, close))}?" if close else
                    f"the sets are {', '.join(known)}")
            raise ParameterError(
                f"PyBaMM has no parameter set {parameter_values!r}: {hint}"
            ) from None
    if not isinstance(parameter_values, pybamm.ParameterValues):
        raise ParameterError(
            f"parameter_values must be a pybamm.ParameterValues or a set name, got "
            f"{type(parameter_values).__name__}"
        )
    reader = _Reader(parameter_values)
    _unsupported(reader)
    num = reader.number
    alpha_n = num("Negative electrode charge transfer coefficient")
    alpha_p = num("Positive electrode charge transfer coefficient")
    if alpha_n != alpha_p:
        raise ParameterError(
            f"different charge-transfer coefficients ({alpha_n:g} negative, {alpha_p:g} "
            "positive) cannot be represented: socbounds has one alpha"
        )
    temperature = num("Ambient temperature [K]")
    area = (
        num("Electrode height [m]") * num("Electrode width [m]")
        * (num("Number of electrodes connected in parallel to make a cell")
           if reader.has("Number of electrodes connected in parallel to make a cell") else 1.0)
    )
    c_e = num("Initial concentration in electrolyte [mol.m-3]")
    values: dict[str, float] = {"alpha": alpha_n, "T": temperature, "A": area, "c_e": c_e}
    lithium = 0.0
    for electrode, tag in (("Negative", "n"), ("Positive", "p")):
        low = electrode.lower()
        thickness = num(f"{electrode} electrode thickness [m]")
        fraction = num(f"{electrode} electrode active material volume fraction")
        if not 0.0 < fraction < 1.0:  # BPX: the surface area per volume times R / 3
            raise ParameterError(
                f"the {low} electrode's active material volume fraction is {fraction:g}, "
                "not in (0, 1); from a BPX file it is 'Surface area per unit volume [m-1]' "
                "times 'Particle radius [m]' / 3: a unit slip? (the radius in m, not um; "
                "the area per volume in m-1)")
        c_max = num(f"Maximum concentration in {low} electrode [mol.m-3]")
        c0 = num(f"Initial concentration in {low} electrode [mol.m-3]")
        x0 = c0 / c_max
        lithium += fraction * thickness * area * c0
        values.update({
            f"L_{tag}": thickness,
            f"R_{tag}": num(f"{electrode} particle radius [m]"),
            f"eps_s_{tag}": fraction,
            f"c_max_{tag}": c_max,
        })
        d_key = f"{electrode} particle diffusivity [m2.s-1]"
        tagged = reader.source(d_key)
        if isinstance(tagged, tuple):
            values[f"D_{tag}"], values[f"E_D_{tag}"] = tagged
        else:
            diff = reader.function(d_key, {f"{electrode} particle stoichiometry": x0,
                                           "Temperature [K]": [temperature,
                                                               temperature + _DT_ARRHENIUS]})
            values[f"D_{tag}"] = float(diff[0])
            values[f"E_D_{tag}"] = _arrhenius_energy(diff[0], diff[1], temperature)
        i0_key = f"{electrode} electrode exchange-current density [A.m-2]"
        tagged = reader.source(i0_key)
        if isinstance(tagged, tuple):
            values[f"k_{tag}"], values[f"E_k_{tag}"] = tagged
            continue
        stoich = np.append(_PROBE, [x0, x0])
        temps = np.append(np.full(_PROBE.size + 1, temperature), temperature + _DT_ARRHENIUS)
        i0 = reader.function(i0_key, {
            "Electrolyte concentration [mol.m-3]": c_e,
            f"{electrode} particle surface concentration [mol.m-3]": stoich * c_max,
            f"Maximum {low} particle surface concentration [mol.m-3]": c_max,
            "Temperature [K]": temps,
        })
        k = i0 / np.sqrt(c_e * stoich * c_max * (c_max - stoich * c_max))
        spread = float(np.ptp(k[:-1]) / abs(k[-2])) if k[-2] != 0 else np.inf
        if not spread < _FORM_TOLERANCE:
            raise ParameterError(
                f"PyBaMM's {low} electrode exchange-current density is not of socbounds' form "
                f"k sqrt(c_e c_s (c_max - c_s)) (k varies by {100 * spread:.3g} % over "
                "stoichiometry 0.1-0.9): it cannot be represented"
            )
        values[f"k_{tag}"] = float(k[-2])
        values[f"E_k_{tag}"] = _arrhenius_energy(k[-2], k[-1], temperature)
    contact = num("Contact resistance [Ohm]") if reader.has("Contact resistance [Ohm]") else 0.0
    values["R_f_n"] = contact * (3.0 * values["eps_s_n"] / values["R_n"]) * values["L_n"] * area
    values["L_sep"] = num("Separator thickness [m]")
    values["n_Li"] = lithium
    values["Q_nom"] = num("Nominal cell capacity [A.h]")
    for attr, keys in (
        ("V_min", ("Open-circuit voltage at 0% SOC [V]", "Lower voltage cut-off [V]")),
        ("V_max", ("Open-circuit voltage at 100% SOC [V]", "Upper voltage cut-off [V]")),
    ):
        key = next((k for k in keys if reader.has(k)), keys[-1])
        values[attr] = num(key)
    cell = CellParameters(
        **values,
        ocp_n=_read_ocp(reader, "Negative", temperature),
        ocp_p=_read_ocp(reader, "Positive", temperature),
        name=name or "pybamm",
    )
    _check_capacity(cell)
    return cell


#: how far the charge the electrodes hold between the cut-offs may lie from the nominal
#: capacity (PyBaMM's sets: 0.78 to 1.3 times it; a unit slip is orders of magnitude)
_CAPACITY_RATIO = 3.0
#: the largest an electrode may hold from stoichiometry 0 to 1, in nominal capacities
#: (PyBaMM's sets: 1.16 to 2.9; a thickness in um is a million)
_ELECTRODE_RATIO = 20.0
#: what a unit slip that loads as numbers looks like
_SLIPS = ("electrode area in m2, not cm2; thicknesses and radii in m, not um; maximum "
          "concentrations in mol.m-3, not mol/L; the capacity in A.h, not mA.h")


def _check_capacity(cell: CellParameters) -> None:
    """Refuse electrodes that hold far more or less than the stated nominal capacity: an
    area in cm2, a thickness in um, a maximum concentration in mol/L or a capacity in
    mA.h load as numbers but give a cell whose SOC moves 1e4 times too slowly, say."""
    ah = FARADAY / 3600.0
    for electrode, held in (("negative", cell.anode_capacity * ah),
                            ("positive", cell.cathode_capacity * ah)):
        ratio = held / cell.Q_nom
        if not 1.0 / _CAPACITY_RATIO <= ratio <= _ELECTRODE_RATIO:
            raise ParameterError(
                f"the {electrode} electrode holds {held:.4g} A.h from stoichiometry 0 to 1, "
                f"{ratio:.3g} times the 'Nominal cell capacity [A.h]' ({cell.Q_nom:g}): a "
                f"unit slip? ({_SLIPS})")
    try:
        window = ReducedModel(cell).capacity_window()
    except (ValueError, ArithmeticError, ParameterError):
        return  # no window between the cut-offs: refused where a window is needed
    ratio = window / cell.Q_nom
    if np.isfinite(ratio) and 1.0 / _CAPACITY_RATIO <= ratio <= _CAPACITY_RATIO:
        return
    raise ParameterError(
        f"the electrodes hold {window:.4g} A.h between the voltage cut-offs, {ratio:.3g} "
        f"times the 'Nominal cell capacity [A.h]' ({cell.Q_nom:g}): a unit slip? ({_SLIPS})")
