"""The estimator's settings, validated once at the API edge (batch and streaming alike).

Every check raises a :class:`~socbounds.errors.ParameterError` with a one-line message
before any work is done; the numerical core behind it assumes valid settings.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.cell.reduced import ReducedModel, reduced_model
from socbounds.checks import plain, real_number
from socbounds.errors import ParameterError
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.observer import THETA_NAMES, ObserverModel, parse_theta
from socbounds.estimation.screening import Screening
from socbounds.estimation.uncertainty import UncertaintyModel

#: interval forms: the paper's symmetric bounds, the box hull of the linearisation,
#: and the certified bounds of :mod:`socbounds.estimation.certified`
MODES = ("paper", "hull", "certified")


def observer_settings(
    cell: CellParameters,
    soc0: float,
    bounds: Bounds | None,
    lam: float,
    mode: str,
    theta: Mapping[str, float] | None,
    n_radial: int,
) -> tuple[ObserverModel, np.ndarray, Bounds]:
    """The observer model, its parameter vector and the parameter box, validated."""
    if not isinstance(cell, CellParameters):
        raise ParameterError(f"cell must be CellParameters, got {type(cell).__name__}")
    soc0 = real_number(soc0, "soc0 (observer initial paper SOC)")
    if not 0.0 < soc0 < 1.0:
        raise ParameterError(f"soc0 (observer initial paper SOC) must lie in (0, 1), got {soc0:g}")
    if not isinstance(mode, str) or mode not in MODES:
        raise ParameterError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    bounds = Bounds.paper() if bounds is None else bounds
    if not isinstance(bounds, Bounds):
        raise ParameterError(f"bounds must be a Bounds, got {type(bounds).__name__}")
    lo, hi = reduced_model(cell).x_n_range
    if not lo < hi:
        raise ParameterError(
            f"cell {cell.name!r} has no stoichiometry range where both electrodes lie inside "
            f"(0, 1) (its lithium inventory n_Li = {float(cell.n_Li):.6g} mol/m^2 does not fit)"
        )
    if not lo <= soc0 <= hi:
        raise ParameterError(
            f"soc0 (observer initial paper SOC) {soc0:.6g} is outside this cell's range "
            f"({lo:.4g}, {hi:.4g}) where both electrodes lie inside (0, 1)"
        )
    theta_arr = parse_theta(theta)
    outside = (theta_arr < bounds.lower) | (theta_arr > bounds.upper)
    if outside.any():  # the nominal theta too (the estimate would leave its own hull)
        k = int(np.flatnonzero(outside)[0])
        lower, upper = f"{float(bounds.lower[k]):.6g}", f"{float(bounds.upper[k]):.6g}"
        value = f"{float(theta_arr[k]):.6g}"
        if value in (lower, upper):  # just outside (a float32 0.9 is 0.8999999761581421)
            value = repr(float(theta_arr[k]))
        given = "" if theta is not None else \
            " (the nominal value, theta not given: give a theta inside the bounds)"
        raise ParameterError(
            f"theta[{THETA_NAMES[k]!r}] = {value} is outside the bounds [{lower}, {upper}]"
            f"{given}"
        )
    model = ObserverModel(cell, real_number(lam, "lam"), n_radial)
    check_lambda(model)
    return model, theta_arr, bounds


@lru_cache(maxsize=4)
def target_wavenumbers(count: int = 3) -> np.ndarray:
    """``k_n`` of the target system's modes ``sin(k r)``: ``k cos k + sin(k)/2 = 0``."""
    from scipy.optimize import brentq  # scipy.optimize loads in ~0.3 s: not at import

    f = lambda k: k * np.cos(k) + 0.5 * np.sin(k)  # noqa: E731
    return np.array([brentq(f, a, a + np.pi - 1e-9)
                     for a in np.pi / 2 + np.pi * np.arange(count)])


@lru_cache(maxsize=64)  # one check per observer, not per cell of a fleet
def check_lambda(model: ObserverModel) -> None:
    """Refuse a ``lambda`` the discretised observer cannot realise.

    The backstepping gains map the estimation error onto the target system
    ``w_t = w_rr + lambda w`` (``w(0) = 0``, ``w_r(1) = -w(1)/2``), whose modes
    ``sin(k_n r)`` decay at ``lambda - k_n^2`` (normalised time). The discretised error
    system is the observer's state matrix ``A`` (nominal ``eps``); its slowest eigenvalues must be
    real and match the target's within :data:`~socbounds.defaults.LAMBDA_TOLERANCE`,
    otherwise the grid no longer resolves the gain kernel (whose boundary layer is
    ``1/sqrt(-lambda)`` thick) and the estimate is wrong however the data look. With
    30 grid intervals this accepts ``lambda`` down to about -90; how fast the observer
    may correct at a given sample interval is the screening's coarse-sampling rule
    (:mod:`socbounds.estimation.screening`).
    """
    miss = _missed_modes(model)
    if miss is None:
        return
    raise ParameterError(_lambda_message(model, miss))


def _missed_modes(model: ObserverModel) -> str | None:
    """How the discretised error system's slowest modes miss the target system's, or None
    when they match (see :func:`check_lambda`)."""
    k = target_wavenumbers()
    target = model.lam - k**2
    try:  # a huge |lambda| overflows the gain kernel (lambda^2, its Bessel functions)
        with np.errstate(over="ignore", invalid="ignore"):
            A, _ = model.observer_system(1.0)
    except OverflowError:
        A = np.full((1, 1), np.inf)
    if not np.isfinite(A).all():
        return "cannot be computed: its gains overflow"
    eig = np.linalg.eigvals(A) / model.time_scale
    slow = eig[np.argsort(-eig.real)[: k.size]]
    error = float((np.abs(slow - target) / np.abs(target)).max())
    if np.abs(eig.imag).max() <= 1e-9 * np.abs(eig).max() \
            and error <= defaults.LAMBDA_TOLERANCE:
        return None
    return (f"miss the target system's by {100 * error:.1f} %, allowed "
            f"{100 * defaults.LAMBDA_TOLERANCE:g} %")


#: grids up to this many intervals are searched for the largest |lambda| they realise
#: (some fifteen trials of a few milliseconds; a finer grid's take up to a second each)
_SEARCHED_N_RADIAL = 200


def _lambda_message(model: ObserverModel, miss: str) -> str:
    """The error of a ``lambda`` the grid misses, with what to change: a finer grid (the
    coarsest that realises it) and a smaller ``|lambda|`` (about the largest this grid
    realises), whichever exist; both searched on the observer's own check (a finer grid
    and a smaller ``|lambda|`` only ever help)."""
    n, lam = model.n_radial, model.lam
    finer = _coarsest_grid(model)
    grid = f"n_radial >= {finer}" if finer is not None else "a larger n_radial"
    searched = n <= _SEARCHED_N_RADIAL
    smaller = _largest_lambda(model) if searched else None
    if searched and smaller is None:  # lambda is not the problem: the grid is
        return (f"the observer's grid of {n} intervals is too coarse for any lam (at "
                f"lam = {lam:g} its slowest error modes {miss}): use {grid}")
    fix = "a smaller |lam|" + ("" if smaller is None
                               else f" (this grid realises lam down to about {smaller:.2g})")
    fix += f" or {grid}" if finer is not None else (
        f"; no n_radial up to {defaults.OBSERVER_MAX_N_RADIAL} realises lam = {lam:g}")
    return (f"lam = {lam:g} is beyond what the observer's grid of {n} intervals realises "
            f"(its slowest error modes {miss}); use {fix}")


def _coarsest_grid(model: ObserverModel) -> int | None:
    """The fewest intervals above ``model.n_radial`` that realise its ``lambda`` (doubled,
    then bisected), or None when the finest allowed grid does not."""
    def realises(n: int) -> bool:
        return _missed_modes(ObserverModel(model.cell, model.lam, n)) is None

    low, high = model.n_radial, model.n_radial
    while not realises(high):
        if high >= defaults.OBSERVER_MAX_N_RADIAL:
            return None
        low, high = high, min(2 * high, defaults.OBSERVER_MAX_N_RADIAL)
    while high - low > 1:  # low fails, high realises
        middle = (low + high) // 2
        low, high = (low, middle) if realises(middle) else (middle, high)
    return high


def _largest_lambda(model: ObserverModel) -> float | None:
    """About the largest ``|lambda|`` (2 digits, rounded towards 0) below the model's that
    its grid realises, bisected in ``log |lambda|`` to 1 %; None when not even ``-1e-3``
    is."""
    def realises(lam: float) -> bool:
        return _missed_modes(ObserverModel(model.cell, lam, model.n_radial)) is None

    low, high = 1e-3, abs(model.lam)  # |lambda|: low realised, high missed
    if not realises(-low):
        return None
    while high > 1.01 * low:
        middle = float(np.sqrt(low * high))
        low, high = (middle, high) if realises(-middle) else (low, middle)
    digits = 10.0 ** (np.floor(np.log10(low)) - 1)
    return -float(np.floor(low / digits) * digits)


def screening_settings(screening: Screening | None) -> Screening:
    """The screening thresholds (default :class:`Screening`)."""
    if screening is None:
        return Screening()
    if not isinstance(screening, Screening):
        raise ParameterError(f"screening must be a Screening, got {type(screening).__name__}")
    return screening


#: the keywords of :func:`~socbounds.estimation.estimate.estimate` (and of the streaming
#: observer) that set the certified mode's :class:`UncertaintyModel`
CERTIFIED_KEYWORDS = (
    "noise_std", "noise_bound", "voltage_offset", "voltage_gain", "current_offset",
    "current_averaged", "confidence",
)


#: the C-rate at which the cathode's left-out error is compared with the model-error band
#: (both grow with the current: a drive cycle's peaks reach it)
MISMATCH_C_RATE = 2.0


def check_model_applies(reduced: ReducedModel, *, certified: bool) -> None:
    """Warn (:class:`~socbounds.errors.ModelWarning`) when the voltage error from the
    cathode's own diffusion that ``h`` leaves out (:meth:`ReducedModel.cathode_mismatch`)
    exceeds, at :data:`MISMATCH_C_RATE`, the default model-error band. The certified
    mode's voltage model carries the cathode's gap: nothing to warn of."""
    if certified:
        return
    cell = reduced.cell
    current = MISMATCH_C_RATE * float(cell.Q_nom)
    error = reduced.cathode_mismatch(current)
    band = defaults.MODEL_ERROR_VOLTAGE + defaults.MODEL_ERROR_RESISTANCE * current
    if error <= band:
        return
    import warnings

    from socbounds.errors import ModelWarning

    warnings.warn(
        f"cell {cell.name!r}: the model leaves out its cathode's diffusion (R^2/D "
        f"{float(cell.tau_p):.3g} s against the anode's {float(cell.tau_n):.3g} s): "
        f"{error * 1e3:.3g} mV at {MISMATCH_C_RATE:g}C of steady current, beyond its "
        f"model-error band ({band * 1e3:.3g} mV there); the estimate is biased under load "
        "(the certified mode carries the cathode's diffusion), or fit the cell "
        "(socbounds fit ties its diffusion times)",
        ModelWarning, stacklevel=4)


def check_noise(cell: CellParameters, uncertainty: UncertaintyModel) -> None:
    """A noise the cell's voltage window cannot show is an error: at ``z`` standard
    deviations (or as a bound) wider than ``V_max - V_min`` the voltage says nothing of
    the SOC (a unit slip, mV given as V, more likely than such a sensor)."""
    window = float(cell.V_max - cell.V_min)
    z = uncertainty.z
    for name, reach in (("noise_std", z * uncertainty.noise_std),
                        ("noise_bound", uncertainty.noise_bound)):
        if reach >= window:
            raise ParameterError(
                f"{name} = {plain(getattr(uncertainty, name))} V spans the cell's whole "
                f"voltage window (V_max - V_min = {window:g} V"
                + (f", at {z:.3g} standard deviations" if name == "noise_std" else "")
                + "): the voltage would say nothing of the SOC; give it in volts (mV / 1000)")


def uncertainty_settings(
    mode: str,
    bounds: Bounds | None,
    uncertainty: UncertaintyModel | None,
    given: Mapping[str, object],
) -> UncertaintyModel | None:
    """The certified mode's :class:`UncertaintyModel`, or ``None`` in the other modes.

    ``given`` holds the certified keywords the caller set (``None`` = not set); they
    override the fields of ``uncertainty`` (default: the defaults' model on ``bounds``).
    A certified-only setting in another mode is an error, not silently ignored.
    """
    set_ = {name: value for name, value in given.items() if value is not None}
    if mode != "certified":
        names = [*set_, *(["uncertainty"] if uncertainty is not None else [])]
        if names:
            raise ParameterError(
                f"{', '.join(names)} {'applies' if len(names) == 1 else 'apply'} only to "
                f"mode='certified' (--mode certified), not mode={mode!r}"
            )
        return None
    if uncertainty is None:
        uncertainty = UncertaintyModel(bounds=Bounds.paper() if bounds is None else bounds)
    elif not isinstance(uncertainty, UncertaintyModel):
        raise ParameterError(
            f"uncertainty must be an UncertaintyModel, got {type(uncertainty).__name__}"
        )
    elif bounds is not None and not (
        np.array_equal(bounds.lower, uncertainty.bounds.lower)
        and np.array_equal(bounds.upper, uncertainty.bounds.upper)
    ):
        raise ParameterError(
            "bounds and uncertainty.bounds differ: give the box once (in the UncertaintyModel)"
        )
    unknown = set(set_) - set(CERTIFIED_KEYWORDS)
    if unknown:
        raise ParameterError(f"unknown certified setting(s) {sorted(unknown)}")
    return uncertainty.replace(**set_)
