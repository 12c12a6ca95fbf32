"""Do the intervals contain the truth? A Monte Carlo coverage study over a condition matrix.

Each **condition** (profile, sampling, noise, ``lambda``, sensor errors, true cell)
runs a few **trials**. A trial draws a true cell and measures it:

- true ``eps, q, gamma`` uniform in the paper's box: the plant's anode diffusivity
  is ``eps D_n``; it carries ``q I_m + a_I`` for the logged current ``I_m`` (a
  current-sensor gain and offset error, ``|a_I| <= current_offset``); its voltage is
  shown as that of a surface concentration ``1/gamma`` times its own, so that the
  observer's ``y = gamma phi`` is right at the true ``gamma``;
- the true initial paper SOC uniform over the whole range the plant can run (the
  anode stoichiometries of 0 % and 100 % cell SOC, within the ``delta`` box); a
  draw whose run leaves the plant's range or hits a voltage cut-off is drawn again,
  and the redraws are counted;
- the voltage sensor's gain error ``g`` and offset ``a_V`` uniform within their bounds,
  then Gaussian noise: ``V_m = (1 + g) V + a_V + n``;
- the log at 1 Hz, or at 0.1 Hz with the current sampled at the log's instants or
  averaged over each 10 s interval;
- or PyBaMM's DFN as the true cell (nominal parameters, given initial SOC).

The modes then run with the sensor bounds stated (the certified mode's
:class:`~socbounds.estimation.uncertainty.UncertaintyModel`; the paper's mode has no
place for them). The **sampled hull** is what the uncertainty model allows the
observer to be: the observer run at random realisations of it (``eps`` on a grid,
``q, gamma, delta``, the sensor errors, a constant fraction of the model-error band)
and at the 16 vertices of the paper's box (sensor errors at random signs). Coverage,
widths and the hull are scored after a burn-in.
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.checks import whole_number
from socbounds.errors import InputError, OutOfRangeError
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.estimate import estimate
from socbounds.estimation.observer import ObserverModel
from socbounds.estimation.uncertainty import UncertaintyModel
from socbounds.plant import simulate
from socbounds.signals.measurement import Measurement
from socbounds.signals.profile import Profile
from socbounds.studies.reporting import write_report
from socbounds.studies.shared_data import find_shared_data

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

OBSERVER_SOC0 = defaults.OBSERVER_SOC0
#: the modes scored
SCORED_MODES = ("paper", "certified")
#: sensor error bounds of the study's true cells (and stated to the certified mode)
VOLTAGE_OFFSET = 2e-3
VOLTAGE_GAIN = 5e-4
CURRENT_OFFSET = 0.02
#: sampled hull: random realisations of the uncertainty model, plus the box vertices
HULL_SAMPLES = 64
#: eps levels of the sampled hull's draws (the observer is discretised once per level)
HULL_EPS_LEVELS = 5
#: the paper's drive cycles (``shared/data/paper-currents``) and their substitutes
PAPER_CYCLES = ("UDDSx2", "US06x3", "SC04x4", "LA92x2", "DC1", "DC2")
SUBSTITUTES = {"UDDSx2": ("UDDS", 2), "US06x3": ("US06", 3)}
#: redraws of the initial SOC allowed per trial
MAX_REDRAWS = 200


@dataclass(frozen=True)
class Condition:
    """One cell of the condition matrix.

    Attributes
    ----------
    name, group : str
        Label, and the group it belongs to (CI runs one trial per group).
    profile : str
        ``pulse``, ``const1C``, ``rest2h`` or one of :data:`PAPER_CYCLES`.
    trials : int
    noise_std : float
        Voltage noise [V] of the measurement (and stated to the certified mode).
    lam : float
        The observer's ``lambda``.
    sampling : {"1Hz", "0.1Hz", "0.1Hz-averaged"}
    voltage_offset, voltage_gain, current_offset : float
        Sensor error bounds of the true cell (and stated to the certified mode).
    soc_range : (float, float) or None
        Range of the true initial paper SOC; ``None`` is the whole range.
    truth : {"spm", "dfn"}
    dfn_soc0 : float
        Initial paper SOC of the DFN truth.
    """

    name: str
    group: str
    profile: str
    trials: int = 6
    noise_std: float = 2e-3
    lam: float = defaults.LAMBDA
    sampling: str = "1Hz"
    voltage_offset: float = VOLTAGE_OFFSET
    voltage_gain: float = VOLTAGE_GAIN
    current_offset: float = CURRENT_OFFSET
    soc_range: tuple[float, float] | None = None
    truth: str = "spm"
    dfn_soc0: float = 0.6

    def uncertainty(self) -> UncertaintyModel:
        """What the certified mode is told: the defaults plus this condition's bounds."""
        return UncertaintyModel(
            noise_std=self.noise_std, voltage_offset=self.voltage_offset,
            voltage_gain=self.voltage_gain, current_offset=self.current_offset,
            current_averaged=self.sampling == "0.1Hz-averaged",
        )

    def describe(self) -> str:
        parts = [self.profile, self.sampling, f"{self.noise_std * 1e3:g} mV",
                 f"lambda {self.lam:g}"]
        if self.truth == "dfn":
            parts.append(f"DFN truth from SOC {self.dfn_soc0:g}")
        else:
            parts.append("true SOC0 " + ("whole range" if self.soc_range is None else
                                         f"{self.soc_range[0]:g}-{self.soc_range[1]:g}"))
        if self.voltage_offset or self.voltage_gain or self.current_offset:
            parts.append(f"sensors +-{self.voltage_offset * 1e3:g} mV, +-{self.voltage_gain:g},"
                         f" +-{self.current_offset:g} A")
        return ", ".join(parts)


def _matrix() -> tuple[Condition, ...]:
    cycles = [Condition(p, "profiles", p) for p in
              ("pulse", *PAPER_CYCLES, "const1C", "rest2h")]
    return (
        *cycles,
        Condition("rest2h plateau +-2.5 mV", "plateau rest", "rest2h", voltage_offset=2.5e-3,
                  soc_range=(0.75, 0.9)),
        Condition("UDDSx2 0.1 Hz", "0.1 Hz logs", "UDDSx2", sampling="0.1Hz"),
        Condition("UDDSx2 0.1 Hz averaged", "0.1 Hz logs", "UDDSx2",
                  sampling="0.1Hz-averaged"),
        Condition("pulse 5 mV", "noise", "pulse", noise_std=5e-3),
        Condition("UDDSx2 5 mV", "noise", "UDDSx2", noise_std=5e-3),
        Condition("pulse lambda -2", "lambda", "pulse", lam=-2.0),
        Condition("pulse lambda -10", "lambda", "pulse", lam=-10.0),
        Condition("UDDSx2 lambda -10", "lambda", "UDDSx2", lam=-10.0),
        *(Condition(f"DFN {p} from {s:g}", "DFN", p, trials=1, truth="dfn", dfn_soc0=s,
                    voltage_offset=0.0, voltage_gain=0.0, current_offset=0.0)
          for p in ("UDDSx2", "US06x3") for s in (0.6, 0.8)),
    )


#: the full condition matrix of ``socbounds validate``
MATRIX: tuple[Condition, ...] = _matrix()
#: the CI subset: one trial of one condition per group (short profiles)
CI_SUBSET: tuple[str, ...] = (
    "pulse", "rest2h plateau +-2.5 mV", "UDDSx2 0.1 Hz averaged", "pulse 5 mV",
    "pulse lambda -2", "DFN UDDSx2 from 0.6",
)


def select(names: Sequence[str] | None = None, trials: int | None = None) -> list[Condition]:
    """Conditions of :data:`MATRIX` by name (all by default), optionally with ``trials``."""
    by_name = {c.name: c for c in MATRIX}
    if names is None:
        chosen = list(MATRIX)
    else:
        unknown = [n for n in names if n not in by_name]
        if unknown:
            raise InputError(f"unknown condition(s) {unknown}; known: {list(by_name)}")
        chosen = [by_name[n] for n in names]
    if trials is not None:
        if trials < 1:
            raise InputError(f"trials must be >= 1, got {trials}")
        chosen = [replace(c, trials=min(c.trials, trials)) for c in chosen]
    return chosen


def load_profile(name: str, cell: CellParameters) -> Profile | None:
    """The condition's current profile; ``None`` when its reference data is absent."""
    if name == "pulse":
        return Profile.pulse(cell.Q_nom)
    if name == "const1C":
        return Profile.constant(cell.Q_nom, 2400.0, name="const1C")
    if name == "rest2h":
        return Profile.constant(0.0, 7200.0, name="rest2h")
    if name not in PAPER_CYCLES:
        raise InputError(f"unknown profile {name!r}")
    shared = find_shared_data()
    path = shared / "paper-currents" / f"{name}.csv" if shared else None
    if path is not None and path.is_file():
        return Profile.from_csv(path, "t_s", "I_A_positive_discharge", name=name)
    if name in SUBSTITUTES:
        from socbounds.drivecycles.catalogue import drive_cycle

        cycle, repeats = SUBSTITUTES[name]
        profile = drive_cycle(cycle, repeats=repeats, net_fraction=0.4, capacity_Ah=cell.Q_nom)
        return Profile(profile.time, profile.current, name)
    return None


@dataclass(frozen=True)
class Trial:
    """One true cell and what it produced (the log and the true paper SOC at its samples)."""

    theta: dict[str, float]
    sensors: dict[str, float]
    soc0: float
    measurement: Measurement
    true_soc: np.ndarray
    redraws: int = 0


def _resample(time_: np.ndarray, current: np.ndarray, voltage: np.ndarray, sampling: str):
    """The log at the condition's rate: rows of the 1 Hz arrays, current as logged."""
    if sampling == "1Hz":
        return np.arange(time_.size), current
    step = 10
    rows = np.arange(0, time_.size, step)
    if sampling == "0.1Hz":
        return rows, current[rows]
    averaged = np.array([current[max(r - step + 1, 0): r + 1].mean() if r else current[0]
                         for r in rows])
    return rows, averaged


def make_trial(
    cell: CellParameters, condition: Condition, profile: Profile, rng: np.random.Generator,
    seed: int,
) -> Trial:
    """Draw a true cell for ``condition`` and measure it (see the module docstring)."""
    reduced = ReducedModel(cell)
    c_max = cell.c_max_n
    box = Bounds.paper()
    if condition.truth == "dfn":
        from socbounds.interop.pybamm import simulate_pybamm

        frame = simulate_pybamm(cell, profile, condition.dfn_soc0, model="DFN")
        v_true = frame["Voltage [V]"].to_numpy()
        true_soc = frame["Average negative particle stoichiometry"].to_numpy()
        theta = {"eps": 1.0, "q": 1.0, "gamma": 1.0}
        sensors = {"voltage_offset": 0.0, "voltage_gain": 0.0, "current_offset": 0.0}
        soc0, redraws, t, i_m = condition.dfn_soc0, 0, profile.time, profile.current
    else:
        eps, q, gamma = rng.uniform(box.lower[:3], box.upper[:3])
        sensors = {
            "voltage_offset": float(rng.uniform(-1, 1) * condition.voltage_offset),
            "voltage_gain": float(rng.uniform(-1, 1) * condition.voltage_gain),
            "current_offset": float(rng.uniform(-1, 1) * condition.current_offset),
        }
        theta = {"eps": float(eps), "q": float(q), "gamma": float(gamma)}
        plant = cell.replace(D_n=cell.D_n * eps)
        lo, hi = condition.soc_range or reduced.soc_window
        hi = min(hi, OBSERVER_SOC0 * box.upper[3])
        i_true = q * profile.current + sensors["current_offset"]
        for attempt in range(MAX_REDRAWS):
            soc0, redraws = float(rng.uniform(lo, hi)), attempt
            try:
                truth = simulate(plant, Profile(profile.time, i_true, profile.name), soc0,
                                 stop_at_cutoff=True)
            except OutOfRangeError:
                continue
            if truth.stop_reason is None:
                break
        else:
            raise InputError(
                f"profile {profile.name!r}: no initial SOC in [{lo:g}, {hi:g}] ran to the "
                f"end in {MAX_REDRAWS} draws"
            )
        c = truth.x_surf_n * c_max
        edge = (reduced.x_n_range[0] * c_max, reduced.x_n_range[1] * c_max)
        # (both inside the reduced model's range: at its edges h is undefined, and the
        # gamma term is a difference of two of its values)
        v_true = truth.voltage + reduced.h(np.clip(c / gamma, *edge), truth.current) \
            - reduced.h(np.clip(c, *edge), truth.current)
        true_soc = truth.soc
        t, i_m = truth.time, profile.current
    noise = np.random.default_rng(seed).normal(0.0, condition.noise_std, v_true.shape)
    v_m = (1.0 + sensors["voltage_gain"]) * v_true + sensors["voltage_offset"] + noise
    rows, logged = _resample(t, i_m, v_m, condition.sampling)
    meas = Measurement(t[rows], logged, v_m[rows], profile.name)
    return Trial(theta, sensors, soc0, meas, true_soc[rows], redraws)


def hull_realisations(
    rng: np.random.Generator, condition: Condition, unc: UncertaintyModel, count: int
) -> list[dict[str, float]]:
    """Random realisations of the uncertainty model, and the box's 16 vertices."""
    box = unc.bounds
    eps_levels = np.linspace(box.lower[0], box.upper[0], HULL_EPS_LEVELS)
    out = []
    for k in range(count + 16):
        if k < count:
            eps = float(rng.choice(eps_levels))
            q, gamma, delta = rng.uniform(box.lower[1:], box.upper[1:])
            signs = rng.uniform(-1, 1, 4)
        else:
            eps, q, gamma, delta = box.vertices()[k - count]
            signs = rng.choice([-1.0, 1.0], 4)
        out.append({
            "eps": float(eps), "q": float(q), "gamma": float(gamma), "delta": float(delta),
            "voltage_offset": float(signs[0] * condition.voltage_offset),
            "voltage_gain": float(signs[1] * condition.voltage_gain),
            "current_offset": float(signs[2] * condition.current_offset),
            "model_error": float(signs[3]),
        })
    return out


def sampled_hull(
    cell: CellParameters,
    measurement: Measurement,
    realisations: Sequence[dict[str, float]],
    unc: UncertaintyModel,
    lam: float = defaults.LAMBDA,
    soc0: float = OBSERVER_SOC0,
) -> np.ndarray:
    """Paper SOC of the observer under each realisation, shape (runs, samples).

    A realisation corrects the log as the uncertainty model says the truth may be:
    the current ``q I + a_I``, the voltage ``(V - a_V)/(1 + g)`` minus a constant
    fraction of the model-error band, then runs the observer at ``eps`` with
    ``y = gamma phi(V, I)`` from ``delta`` times its initial state (exact: one column
    run per realisation, affine in ``gamma`` and ``delta``).
    """
    model = ObserverModel(cell, lam, defaults.OBSERVER_N_RADIAL)
    reduced = ReducedModel(cell)
    dts = np.diff(measurement.time)
    start = model.initial_sensitivities(soc0).reshape(4, -1)[1:].T
    i_m, v_m = measurement.current, measurement.voltage
    # the model-error band's size along the record, as the certified mode takes it
    peak = _peaks(i_m, dts, unc.model_error_time)
    above = unc.model_error_voltage + unc.model_error_resistance * peak[:, 0] \
        + unc.model_error_reverse * peak[:, 1]
    below = unc.model_error_voltage + unc.model_error_resistance * peak[:, 1] \
        + unc.model_error_reverse * peak[:, 0]
    runs = np.empty((len(realisations), len(measurement)))
    for k, r in enumerate(realisations):
        current = r["q"] * i_m + r["current_offset"]
        shift = np.where(r["model_error"] >= 0, r["model_error"] * above,
                         r["model_error"] * below)
        voltage = (v_m - r["voltage_offset"]) / (1.0 + r["voltage_gain"]) + shift
        y, _ = reduced.phi(voltage, current)
        inputs = np.stack([current, y], axis=1)[1:]
        system = model.sensitivity_system(np.array([r["eps"], 1.0, 1.0, 1.0]))
        a = np.einsum("tnc,n->tc", system.columns(start, inputs, dts), model.soc_weights)
        runs[k] = a[:, 0] + r["gamma"] * a[:, 1] + r["delta"] * a[:, 2]
    return runs


def _peaks(current: np.ndarray, dts: np.ndarray, tau: float) -> np.ndarray:
    """Recent peak discharge and charge current (decaying with ``tau``), per sample."""
    out = np.empty((current.size, 2))
    p = (max(current[0], 0.0), max(-current[0], 0.0))
    out[0] = p
    for k in range(1, current.size):
        d = np.exp(-dts[k - 1] / tau)
        p = (max(current[k], 0.0, d * p[0]), max(-current[k], 0.0, d * p[1]))
        out[k] = p
    return out


def _score(lower, upper, truth, after, seconds) -> dict[str, Any]:
    inside = (truth >= lower) & (truth <= upper)
    return {
        "coverage": float(inside[after].mean()),
        "inside": int(inside[after].sum()),
        "count": int(after.sum()),
        "mean_width": float((upper - lower)[after].mean()),
        "max_miss": float(np.maximum(lower - truth, truth - upper)[after].max()),
        "seconds": float(seconds),
    }


def run_trial(
    cell: CellParameters, condition: Condition, trial: Trial,
    realisations: Sequence[dict[str, float]], burn_in: float,
) -> dict[str, Any]:
    """Score the modes and the sampled hull on one trial."""
    meas, truth = trial.measurement, trial.true_soc
    after = meas.time - meas.time[0] >= burn_in
    if not after.any():
        raise InputError(f"the profile is shorter than the burn-in of {burn_in:g} s")
    unc = condition.uncertainty()
    record: dict[str, Any] = {"theta_true": trial.theta, "sensors_true": trial.sensors,
                              "soc0_true": trial.soc0, "redraws": trial.redraws,
                              "samples": len(meas)}
    for mode in SCORED_MODES:
        start = time.perf_counter()
        est = estimate(cell, meas, soc0=OBSERVER_SOC0, lam=condition.lam, mode=mode,
                       uncertainty=unc if mode == "certified" else None)
        record[mode] = _score(est.soc_lower, est.soc_upper, truth, after,
                              time.perf_counter() - start)
        record[mode]["rmse"] = float(np.sqrt(np.mean((est.soc - truth)[after] ** 2)))
        if mode == "certified" and est.certified is not None:
            terms = est.certified
            record[mode]["voltage_width"] = float(terms.voltage_width[after].mean())
            record[mode]["noise_width"] = float(terms.noise_width[after].mean())
            warn = (est.flags[after] & 0b11011) != 0
            record[mode]["warning_fraction"] = float(warn.mean())
    start = time.perf_counter()
    runs = sampled_hull(cell, meas, realisations, unc, lam=condition.lam)
    record["sampled_hull"] = _score(runs.min(0), runs.max(0), truth, after,
                                    time.perf_counter() - start)
    return record


def _summary(trials: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    hull = float(np.mean([t["sampled_hull"]["mean_width"] for t in trials]))
    for mode in (*SCORED_MODES, "sampled_hull"):
        width = float(np.mean([t[mode]["mean_width"] for t in trials]))
        out[mode] = {
            "coverage": sum(t[mode]["inside"] for t in trials)
            / max(sum(t[mode]["count"] for t in trials), 1),
            "worst_trial_coverage": min(t[mode]["coverage"] for t in trials),
            "mean_width": width,
            "width_ratio_to_sampled_hull": width / hull if hull > 0 else float("nan"),
            "max_miss": max(t[mode]["max_miss"] for t in trials),
            "seconds_per_trial": float(np.mean([t[mode]["seconds"] for t in trials])),
        }
    out["redraws"] = int(sum(t["redraws"] for t in trials))
    return out


@dataclass
class ValidationResult:
    """Per condition: its trials and their summary."""

    conditions: dict[str, dict[str, Any]] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, dict[str, Any]]:
        return {name: c["summary"] for name, c in self.conditions.items() if "summary" in c}

    def plot(self, ax: Sequence[Axes] | None = None) -> Figure:
        """Coverage and width ratio per condition (:func:`plot_validation`)."""
        from socbounds.studies.figures import plot_validation

        return plot_validation(self.summary(), ax=ax)

    def to_json(self) -> dict[str, Any]:
        return {"settings": self.settings, "conditions": self.conditions}


def run_validation(
    conditions: Sequence[Condition] | None = None,
    cell: CellParameters | None = None,
    *,
    burn_in: float = defaults.BURN_IN,
    seed: int = defaults.SEED,
    hull_samples: int = HULL_SAMPLES,
    progress: Callable[[str, int], None] | None = None,
) -> ValidationResult:
    """Run the coverage study over ``conditions`` (default: the whole :data:`MATRIX`).

    Every condition draws from its own generator, seeded by ``seed`` and its name,
    so a condition's numbers do not depend on which others run. Conditions whose
    reference data (``shared/data``) or PyBaMM is absent are recorded as skipped.
    """
    if hull_samples < 1:
        raise InputError(f"hull_samples must be >= 1, got {hull_samples}")
    seed = whole_number(seed, "seed", minimum=0)
    cell = cell or CellParameters.perez2015()
    conditions = list(MATRIX if conditions is None else conditions)
    result = ValidationResult(settings={
        "seed": seed, "burn_in_s": burn_in, "observer_soc0": OBSERVER_SOC0,
        "hull": {"samples": hull_samples, "vertices": 16, "eps_levels": HULL_EPS_LEVELS},
        "uncertainty_defaults": UncertaintyModel().to_dict(),
    })
    for condition in conditions:
        entry: dict[str, Any] = {"group": condition.group, "description": condition.describe()}
        result.conditions[condition.name] = entry
        profile = load_profile(condition.profile, cell)
        if profile is None:
            entry["skipped"] = "the paper's current profile (shared/data) is absent"
            continue
        if condition.truth == "dfn":
            try:
                import pybamm  # noqa: F401
            except ImportError:
                entry["skipped"] = "PyBaMM is not installed"
                continue
        rng = np.random.default_rng([seed, zlib.crc32(condition.name.encode())])
        realisations = hull_realisations(rng, condition, condition.uncertainty(), hull_samples)
        trials = []
        for k in range(condition.trials):
            trial = make_trial(cell, condition, profile, rng, seed + 1000 + k)
            trials.append(run_trial(cell, condition, trial, realisations, burn_in))
            if progress is not None:
                progress(condition.name, k + 1)
        entry["trials"] = trials
        entry["summary"] = _summary(trials)
    return result


def validation_table(result: ValidationResult) -> str:
    """Markdown: per condition, certified and paper coverage, width ratio and cost."""
    s = result.settings
    lines = [
        "## Coverage study", "",
        f"Seed {s['seed']}, scored after {s['burn_in_s']:g} s; sampled hull of "
        f"{s['hull']['samples']} realisations of the uncertainty model + 16 box vertices.",
        "",
        "| condition | trials | certified coverage | worst trial | width | width / hull "
        "| s/trial | paper coverage | worst trial | width / hull |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, entry in result.conditions.items():
        if "summary" not in entry:
            lines.append(f"| {name} | skipped: {entry.get('skipped', '')} |||||||||")
            continue
        c, p = entry["summary"]["certified"], entry["summary"]["paper"]
        lines.append(
            f"| {name} | {len(entry['trials'])} | {100 * c['coverage']:.2f} % | "
            f"{100 * c['worst_trial_coverage']:.1f} % | {100 * c['mean_width']:.1f} % | "
            f"{c['width_ratio_to_sampled_hull']:.2f} | {c['seconds_per_trial']:.1f} | "
            f"{100 * p['coverage']:.1f} % | {100 * p['worst_trial_coverage']:.1f} % | "
            f"{p['width_ratio_to_sampled_hull']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def write_validation(result: ValidationResult, out_dir) -> dict:
    """Write ``validation.json``, ``validation.md`` and ``validation.png``."""
    return write_report(
        out_dir,
        {"json": "validation.json", "table": "validation.md", "figure": "validation.png"},
        result.to_json(), validation_table(result),
        lambda path: result.plot().savefig(path, dpi=110, bbox_inches="tight"),
    )


#: the model-error calibration: current pulses (C-rates, 20 s each way with 40 s rests)
#: from these initial paper SOCs, the DFN against the SPM
CALIBRATION_C_RATES = (0.5, 1.0, 2.0, 4.0, 6.0)
CALIBRATION_SOCS = (0.2, 0.4, 0.6, 0.8, 0.9)


def calibration_profile(cell: CellParameters) -> Profile:
    """Discharge and charge pulses at :data:`CALIBRATION_C_RATES` (not a validation profile)."""
    steps: list[float] = []
    for rate in CALIBRATION_C_RATES:
        steps += [rate] * 20 + [0.0] * 40 + [-rate] * 20 + [0.0] * 40
    current = np.array([0.0, *steps]) * cell.Q_nom
    return Profile(np.arange(current.size, dtype=float), current, "calibration pulses")


def calibrate_model_error(
    cell: CellParameters | None = None,
    socs: Sequence[float] = CALIBRATION_SOCS,
    unc: UncertaintyModel | None = None,
) -> dict[str, Any]:
    """What the model-error band must hold to cover PyBaMM's DFN of ``cell``.

    On :func:`calibration_profile` from each SOC, ``e = V_DFN - V_SPM`` (same current,
    same initial state). With the floor and the reverse resistance of ``unc`` fixed,
    returns the smallest resistance ``R`` with ``-m0 - R J_d - r J_c <= e <= m0 + R J_c
    + r J_d`` at every sample (``J`` the decaying peaks), and the largest ``|e|``.
    """
    from socbounds.interop.pybamm import simulate_pybamm

    cell = cell or CellParameters.perez2015()
    unc = unc or UncertaintyModel()
    profile = calibration_profile(cell)
    peaks = _peaks(profile.current, np.diff(profile.time), unc.model_error_time)
    jd, jc = peaks[:, 0], peaks[:, 1]
    m0, r = unc.model_error_voltage, unc.model_error_reverse
    needed, largest = 0.0, 0.0
    per_soc = {}
    for soc in socs:
        dfn = simulate_pybamm(cell, profile, soc, model="DFN")["Voltage [V]"].to_numpy()
        e = dfn - simulate(cell, profile, soc).voltage
        with np.errstate(divide="ignore", invalid="ignore"):
            below = np.where(jd > 0, (-e - m0 - r * jc) / jd, 0.0)
            above = np.where(jc > 0, (e - m0 - r * jd) / jc, 0.0)
        uncovered = (jd == 0) & (-e > m0 + r * jc) | (jc == 0) & (e > m0 + r * jd)
        if uncovered.any():
            raise InputError(f"the floor of {m0:g} V does not cover the DFN at rest (SOC {soc})")
        need = float(max(np.nanmax(below), np.nanmax(above), 0.0))
        per_soc[str(soc)] = {"resistance_needed_ohm": need, "max_abs_error_V":
                             float(np.abs(e).max())}
        needed, largest = max(needed, need), max(largest, float(np.abs(e).max()))
    return {
        "profile": "pulses at " + ", ".join(f"{c:g}C" for c in CALIBRATION_C_RATES),
        "socs": list(socs), "floor_V": m0, "reverse_ohm": r,
        "time_constant_s": unc.model_error_time,
        "resistance_needed_ohm": needed, "max_abs_error_V": largest,
        "resistance_in_use_ohm": unc.model_error_resistance, "per_soc": per_soc,
    }
