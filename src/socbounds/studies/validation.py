"""Do the intervals contain the truth? A Monte Carlo coverage study.

Each trial draws true parameters in the box of docs/model.md §10 and builds a
"true" cell and measurement that realise them:

- ``eps``: the plant's anode diffusivity is ``eps_true D_n``;
- ``q``: the plant sees ``q_true`` times the measured current (a current-sensor
  gain error);
- ``gamma``: the voltage channel is biased so that inverting it at the true current
  returns ``gamma_true`` times the true inversion:
  ``V_meas = h(gamma_true phi(V_true, I_true), I_true)``;
- ``delta``: the plant starts at ``delta_true`` times the observer's initial SOC,
  restricted to the values for which the profile keeps the plant inside its
  stoichiometry range;

plus Gaussian voltage noise. The observer then runs once per mode, and the
**sampled hull** is the ground truth of what the parameter uncertainty allows: the
observer run at ``samples`` random parameter vectors and at the 16 box vertices
(exactly, using the affinity in ``q, gamma, delta``: one column run per ``eps``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import FARADAY, CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.errors import InputError
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.estimate import estimate
from socbounds.estimation.observer import THETA_NAMES, ObserverModel, held_inputs
from socbounds.estimation.settings import MODES
from socbounds.plant import simulate
from socbounds.signals.measurement import Measurement
from socbounds.signals.profile import Profile
from socbounds.studies.reporting import write_report

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: anode stoichiometries where the voltage determines the SOC: above ~0.65 the
#: graphite and LiFePO4 plateaus are both flat and h(c, I) is not even monotone
#: under discharge (see ReducedModel.phi), so no observer on this output can be
#: certified there; the full box is available with window=FULL_WINDOW
OBSERVABLE_WINDOW = (0.05, 0.62)
FULL_WINDOW = (0.05, 0.95)


@dataclass(frozen=True)
class Trial:
    """One randomised true cell and what it produced."""

    theta: np.ndarray
    measurement: Measurement
    true_soc: np.ndarray
    stop_reason: str | None = None


def delta_range(
    cell: CellParameters,
    profile: Profile,
    bounds: Bounds,
    q_max: float,
    window: tuple[float, float] = OBSERVABLE_WINDOW,
) -> tuple[float, float]:
    """The ``delta`` values whose plant stays inside ``window`` over the whole profile."""
    capacity = cell.anode_capacity * FARADAY / 3600.0  # Ah per unit stoichiometry
    charge = np.concatenate([[0.0], np.cumsum(profile.current[1:] * np.diff(profile.time))])
    swing = q_max * charge / 3600.0 / capacity
    low = (window[0] + max(swing.max(), 0.0)) / defaults.OBSERVER_SOC0
    high = (window[1] + min(swing.min(), 0.0)) / defaults.OBSERVER_SOC0
    lo, hi = max(bounds.lower[3], low), min(bounds.upper[3], high)
    if lo >= hi:
        raise InputError(
            f"profile {profile.name!r} moves the anode stoichiometry by "
            f"{swing.max() - swing.min():.2f}: no initial state in the delta box keeps "
            f"the plant inside the window {window}"
        )
    return lo, hi


def draw_thetas(
    rng: np.random.Generator, count: int, bounds: Bounds, delta: tuple[float, float]
) -> np.ndarray:
    """Uniform random parameter vectors in the box (``delta`` in its feasible range)."""
    lo, hi = bounds.lower.copy(), bounds.upper.copy()
    lo[3], hi[3] = delta
    return rng.uniform(lo, hi, size=(count, 4))


def make_trial(
    cell: CellParameters, profile: Profile, theta: np.ndarray, noise_std: float, seed: int
) -> Trial:
    """Simulate the true cell of ``theta`` and measure it through the biased channel."""
    eps, q, gamma, delta = theta
    plant = cell.replace(D_n=cell.D_n * eps)
    truth = simulate(plant, Profile(profile.time, q * profile.current, profile.name),
                     defaults.OBSERVER_SOC0 * delta, stop_at_cutoff=True)
    reduced = ReducedModel(cell)
    c_true, _ = reduced.phi(truth.voltage, truth.current)
    lo, hi = (x * cell.c_max_n for x in reduced.x_n_range)
    voltage = reduced.h(np.clip(gamma * c_true, lo, hi), truth.current)
    current = profile.current[: len(truth)]
    noise = np.random.default_rng(seed).normal(0.0, noise_std, voltage.shape)
    measurement = Measurement(truth.time, current, voltage + noise, profile.name)
    return Trial(np.asarray(theta, dtype=float), measurement, truth.soc, truth.stop_reason)


def sampled_hull(
    cell: CellParameters,
    measurement: Measurement,
    thetas: np.ndarray,
    soc0: float = defaults.OBSERVER_SOC0,
    lam: float = defaults.LAMBDA,
    n_radial: int = defaults.OBSERVER_N_RADIAL,
) -> np.ndarray:
    """Paper SOC of the observer run at each parameter vector, shape (runs, samples).

    Exact: for each distinct ``eps`` the observer's ``S2, S3, S4`` are computed once
    and ``SOC(theta) = q a_2 + gamma a_3 + delta a_4``.
    """
    model = ObserverModel(cell, lam, n_radial)
    reduced = ReducedModel(cell)
    y, _ = reduced.phi(measurement.voltage, measurement.current)
    inputs = held_inputs(measurement.current, y)
    dts = np.diff(measurement.time)
    start = model.initial_sensitivities(soc0).reshape(4, -1)[1:].T
    runs = np.empty((len(thetas), len(measurement)))
    for eps in np.unique(thetas[:, 0]):
        rows = np.flatnonzero(thetas[:, 0] == eps)
        system = model.sensitivity_system(np.array([eps, 1.0, 1.0, 1.0]))
        a = np.einsum("tnc,n->tc", system.columns(start, inputs, dts), model.soc_weights)
        runs[rows] = thetas[rows, 1:] @ a.T
    return runs


@dataclass
class ValidationResult:
    """Per-trial and pooled coverage, width and cost of each mode against the sampled hull."""

    trials: list[dict[str, Any]] = field(default_factory=list)
    settings: dict[str, Any] = field(default_factory=dict)

    def plot(self, ax: Sequence[Axes] | None = None) -> Figure:
        """Coverage and width per mode (two axes; :mod:`socbounds.studies.figures`)."""
        from socbounds.studies.figures import plot_validation

        return plot_validation(self.summary(), ax=ax)

    def summary(self) -> dict[str, Any]:
        modes = {}
        for mode in (*MODES, "sampled_hull"):
            inside = sum(t[mode]["inside"] for t in self.trials)
            count = sum(t[mode]["count"] for t in self.trials)
            width = np.mean([t[mode]["mean_width"] for t in self.trials])
            hull = np.mean([t["sampled_hull"]["mean_width"] for t in self.trials])
            seconds = np.mean([t[mode]["seconds"] for t in self.trials])
            hull_s = np.mean([t["sampled_hull"]["seconds"] for t in self.trials])
            modes[mode] = {
                "coverage": inside / count if count else None,
                "worst_trial_coverage": min(t[mode]["coverage"] for t in self.trials),
                "mean_width": float(width),
                "width_ratio_to_sampled_hull": float(width / hull),
                "seconds_per_trial": float(seconds),
                "cost_ratio_to_sampled_hull": float(seconds / hull_s),
            }
        parts = {k: float(np.mean([t["certified"]["breakdown"][k] for t in self.trials]))
                 for k in self.trials[0]["certified"]["breakdown"]}
        return {"modes": modes, "certified_width_breakdown": parts}

    def to_json(self) -> dict[str, Any]:
        return {"settings": self.settings, "summary": self.summary(), "trials": self.trials}


def _score(lower, upper, truth, after, seconds) -> dict[str, Any]:
    inside = (truth >= lower) & (truth <= upper)
    return {
        "coverage": float(inside[after].mean()),
        "inside": int(inside[after].sum()),
        "count": int(after.sum()),
        "mean_width": float((upper - lower)[after].mean()),
        "max_miss": float(np.maximum(lower - truth, truth - upper)[after].max()),
        "seconds": seconds,
    }


def run_trial(
    cell: CellParameters,
    trial: Trial,
    bounds: Bounds,
    hull_thetas: np.ndarray,
    noise_std: float,
    burn_in: float,
) -> dict[str, Any]:
    """Score every mode and the sampled hull on one trial."""
    meas, truth = trial.measurement, trial.true_soc
    after = meas.time - meas.time[0] >= burn_in
    if not after.any():
        raise InputError(f"the profile is shorter than the burn-in of {burn_in:g} s")
    record: dict[str, Any] = {
        "theta_true": dict(zip(THETA_NAMES, map(float, trial.theta), strict=True)),
        "samples": len(meas),
        "stop_reason": trial.stop_reason,
    }
    for mode in MODES:
        start = time.perf_counter()
        extra: dict[str, Any] = {"noise_std": noise_std} if mode == "certified" else {}
        est = estimate(
            cell, meas, soc0=defaults.OBSERVER_SOC0, bounds=bounds, mode=mode, **extra
        )
        record[mode] = _score(est.soc_lower, est.soc_upper, truth, after,
                              time.perf_counter() - start)
        record[mode]["rmse"] = float(np.sqrt(np.mean((est.soc - truth)[after] ** 2)))
        if est.certified is not None:
            terms = est.certified
            record[mode]["breakdown"] = {
                "parametric_width": float(terms.parametric_width[after].mean()),
                "noise_width": float(terms.noise_width[after].mean()),
                "bias_shift": float(np.abs(terms.bias[after]).mean()),
            }
    start = time.perf_counter()
    runs = sampled_hull(cell, meas, hull_thetas)
    record["sampled_hull"] = _score(runs.min(0), runs.max(0), truth, after,
                                    time.perf_counter() - start)
    record["sampled_hull"]["runs"] = len(hull_thetas)
    return record


def run_validation(
    trials: int = 20,
    profile: Profile | None = None,
    cell: CellParameters | None = None,
    bounds: Bounds | None = None,
    samples: int = 256,
    noise_std: float = defaults.NOISE_STD,
    burn_in: float = defaults.BURN_IN,
    seed: int = 0,
    window: tuple[float, float] = OBSERVABLE_WINDOW,
    progress: Callable[[int], None] | None = None,
) -> ValidationResult:
    """Run the coverage study.

    Parameters
    ----------
    trials : int
        Randomised true cells.
    profile : Profile, optional
        Current profile; default the pulse cycle.
    samples : int
        Random parameter vectors of the sampled hull (plus the 16 box vertices).
    noise_std : float
        Voltage noise [V] of the measurement and assumed by the certified mode.
    burn_in : float
        Coverage and width are scored from this time on [s] (observer convergence).
    seed : int
        Seed of everything random.
    window : (float, float)
        Anode stoichiometries the true cell must stay within (through its initial
        state, i.e. ``delta_true``): the observable window by default.
    progress : callable, optional
        Called with the number of finished trials.
    """
    if trials < 1 or samples < 1:
        raise InputError(f"trials and samples must be >= 1, got {trials} and {samples}")
    if not (np.isfinite(noise_std) and noise_std >= 0):
        raise InputError(f"noise_std must be a non-negative number of volts, got {noise_std!r}")
    cell = cell or CellParameters.perez2015()
    bounds = bounds or Bounds.paper()
    profile = profile or Profile.pulse(cell.Q_nom)
    rng = np.random.default_rng(seed)
    delta = delta_range(cell, profile, bounds, bounds.upper[1], window)
    truths = draw_thetas(rng, trials, bounds, delta)
    hull_thetas = np.vstack([draw_thetas(rng, samples, bounds, (bounds.lower[3],
                                                                bounds.upper[3])),
                             bounds.vertices()])
    result = ValidationResult(settings={
        "trials": trials, "profile": profile.name, "samples": samples,
        "vertices": 16, "noise_std_V": noise_std, "burn_in_s": burn_in, "seed": seed,
        "bounds": bounds.to_dict(), "delta_true_range": list(map(float, delta)),
        "observer_soc0": defaults.OBSERVER_SOC0, "window": list(window),
    })
    for k, theta in enumerate(truths):
        trial = make_trial(cell, profile, theta, noise_std, seed + 1000 + k)
        result.trials.append(run_trial(cell, trial, bounds, hull_thetas, noise_std, burn_in))
        if progress is not None:
            progress(k + 1)
    return result


def validation_table(result: ValidationResult) -> str:
    """Markdown: pooled coverage, width and cost of each mode against the sampled hull."""
    summary = result.summary()
    s = result.settings
    lines = [
        "## Coverage study", "",
        f"{s['trials']} random true cells on `{s['profile']}`, {s['noise_std_V'] * 1e3:g} mV "
        f"noise, sampled hull of {s['samples']} parameter vectors + 16 vertices, scored "
        f"after {s['burn_in_s']:g} s; true cell kept in the anode window {s['window']}.", "",
        "| mode | coverage | worst trial | mean width | width / sampled hull | "
        "cost / sampled hull |",
        "|---|---|---|---|---|---|",
    ]
    for mode, m in summary["modes"].items():
        lines.append(
            f"| {mode} | {100 * m['coverage']:.2f} % | {100 * m['worst_trial_coverage']:.1f} % "
            f"| {100 * m['mean_width']:.2f} % | {m['width_ratio_to_sampled_hull']:.2f} | "
            f"{m['cost_ratio_to_sampled_hull']:.3f} |"
        )
    parts = summary["certified_width_breakdown"]
    lines += ["", "Certified width, mean after burn-in: parameters "
              f"{100 * parts['parametric_width']:.2f} %, noise {100 * parts['noise_width']:.2f} %, "
              f"bias correction {100 * parts['bias_shift']:.2f} % (shift).", ""]
    return "\n".join(lines)


def write_validation(result: ValidationResult, out_dir) -> dict:
    """Write ``validation.json``, ``validation.md`` and ``validation.png``."""
    from socbounds.plotting import save_figure

    return write_report(
        out_dir,
        {"json": "validation.json", "table": "validation.md", "figure": "validation.png"},
        result.to_json(), validation_table(result),
        lambda path: save_figure(result.plot(), path),
    )
