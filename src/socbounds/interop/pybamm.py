"""The same cell in PyBaMM: parameter values and a solve on a socbounds profile.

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

from socbounds.cell.ocp import OCP, AnalyticOCP, TabulatedOCP
from socbounds.cell.parameters import PYBAMM_NAMES, CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.errors import SocboundsError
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


def _exchange_current(k: float) -> Any:
    """``i0 = k sqrt(c_e c_ss (c_max - c_ss))`` [A/m^2] as a PyBaMM function."""

    def i0(c_e: Any, c_s_surf: Any, c_s_max: Any, T: Any) -> Any:
        return k * (c_e * c_s_surf * (c_s_max - c_s_surf)) ** 0.5

    return i0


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
    shared = ("L_n", "L_sep", "L_p", "R_n", "R_p", "eps_s_n", "eps_s_p", "D_n", "D_p",
              "c_max_n", "c_max_p", "c_e", "Q_nom")
    values.update(
        {
            **{PYBAMM_NAMES[attr]: getattr(cell, attr) for attr in shared},
            "Electrode height [m]": cell.A,
            "Electrode width [m]": 1.0,
            "Negative electrode charge transfer coefficient": cell.alpha,
            "Positive electrode charge transfer coefficient": cell.alpha,
            "Negative electrode exchange-current density [A.m-2]": _exchange_current(cell.k_n),
            "Positive electrode exchange-current density [A.m-2]": _exchange_current(cell.k_p),
            "Negative electrode OCP [V]": _ocp_expression(cell.ocp_n, "negative"),
            "Positive electrode OCP [V]": _ocp_expression(cell.ocp_p, "positive"),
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
    values = parameter_values(cell, soc0)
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
