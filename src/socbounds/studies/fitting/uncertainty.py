r"""The certified mode's uncertainty model of a fitted cell: from the fit and the sensors.

One function, :func:`estimate_options`, turns an :class:`UncertaintyModel` into the
keyword arguments of :func:`socbounds.estimate` for ``mode="certified"`` (today's
options: ``bounds``, ``noise_std``, ``model_error``; ``lam``, the observer gain
chosen on the pulse test, travels with them). :func:`uncertainty_model` builds the
model from a fit, with these rules (``z`` the two-sided Gaussian quantile of
``confidence``):

- ``eps`` (observer diffusivity scale): ``[exp(-z s), exp(+z s)]``, ``s`` the
  log-scale standard deviation of the fitted diffusion time;
- ``q`` (current-to-stoichiometry gain): ``1 +- g``, ``g`` the current sensor's gain
  accuracy: cell SOC counts charge against ``Q_C20``, measured by the same counter;
  the anode capacity ``Q_n`` behind the stoichiometry is poorly identified by the OCV
  alone (see the fit report) but does not enter: the cathode table is refitted to
  the same OCV-against-charge curve for any ``Q_n``;
- ``gamma`` (scale of the inverted surface concentration): ``1 +- z s_g`` with
  ``s_g`` the RMS over the cell-SOC window of ``sigma_OCV / (|dOCV/dx| x)``:
  what the OCV table's own misfit ``sigma_OCV`` (its residual RMS) does to ``phi``;
- ``model_error`` (paper SOC, both sides): what the SPM does not model (hysteresis,
  relaxation beyond one diffusion time, ageing between the tests, temperature),
  measured where the SOC is known: the largest cell-SOC error of the nominal
  observer (the chosen gain, from cell SOC 0.5) on the pulse test after the burn-in,
  in stoichiometry. The voltage errors the fit could not absorb (``sigma_V``: the
  pulse-fit residual, the rest check and the voltage sensor's repeatability, its
  offset cancelling on the same channel) are kept beside it: mapped through the
  OCV slope at ``z`` they would give a far wider allowance, because the observer
  filters the fast part of them (the pulse transients);
- ``noise_std``: the tester's own voltage noise, measured on the pulse test's rests
  (standard deviation of successive differences over sqrt 2, quantisation
  included);
- ``delta`` (initial state): the whole cell-SOC window, ``[x_0/x_init,
  x_100/x_init]`` for the observer's initial paper SOC ``x_init`` (the start is
  unknown).

- ``voltage_band`` (the certified mode's model-error voltage band ``m0``, both
  sides): the ``confidence`` quantile over time of ``|V_measured - V_model|`` on the
  whole pulse test, the fitted model run open loop from rest (pulses, the 1C
  discharges between them, the rests and their relaxation, down to the lowest SOC
  the fit uses), plus the voltage sensor's repeatability. No resistance term: the
  band is measured under the pulses themselves. Drive cycles are not used. The
  older rule ``z sigma_V`` (RMS errors at the Gaussian quantile) is kept for callers
  that do not pass the band.

The certified mode's voltage map places the cathode by the anode's *surface* for a
cell with one normalised diffusion time (``tie_diffusion``, the default fit):
exact for such a cell (``socbounds.estimation.certified.SurfacePreimage``); placing
it by the bulk, as for a cell with a fast cathode, would offset the interval by the
cathode's own diffusion polarisation.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
from scipy.stats import norm

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.errors import InputError, ParameterError
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.uncertainty import UncertaintyModel as CertifiedUncertainty


@dataclass(frozen=True)
class SensorAccuracy:
    """What the tester's channels contribute (defaults: a laboratory cycler).

    Attributes
    ----------
    current_gain : float
        Relative accuracy of the current channel (0.1 % for Kollmeyer's Digatron,
        0.1 % of full scale as he states for this tester family).
    voltage_repeatability : float
        Voltage error that does *not* cancel between characterisation and use on the
        same channel [V].
    """

    current_gain: float = 1e-3
    voltage_repeatability: float = 1e-3


@dataclass(frozen=True)
class UncertaintyModel:
    """The fit's uncertainty, in the certified mode's terms (see the module notes).

    Attributes
    ----------
    eps, q, gamma : tuple of float
        Ranges of the observer's parameters.
    model_error : float
        Allowance in paper SOC (anode stoichiometry).
    noise_std : float
        Voltage noise [V].
    lam : float
        Observer gain chosen on the pulse test.
    voltage_band : float
        The model-error voltage band ``m0`` of the certified mode [V] (module notes).
    observer_error : float
        The observer's largest cell-SOC error on the pulse test, behind ``model_error``.
    ocv_error : float
        ``sigma_OCV`` [V] behind ``gamma``.
    current_gain : float
        The current sensor's gain accuracy behind part of ``q``.
    confidence : float
        The ``z`` used.
    """

    eps: tuple[float, float]
    q: tuple[float, float]
    gamma: tuple[float, float]
    model_error: float
    noise_std: float
    lam: float
    voltage_band: float
    observer_error: float
    ocv_error: float
    current_gain: float
    confidence: float

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> UncertaintyModel:
        """Inverse of :meth:`to_dict` (e.g. the ``uncertainty`` section of ``cell.json``)."""
        names = {f.name for f in fields(cls)}
        if not isinstance(data, dict) or set(data) != names:
            got = sorted(data) if isinstance(data, dict) else type(data).__name__
            raise InputError(f"an uncertainty model needs the keys {sorted(names)}, got {got}")
        values: dict[str, Any] = {}
        for key, value in data.items():
            if key in ("eps", "q", "gamma"):
                if not (isinstance(value, list) and len(value) == 2):
                    raise InputError(f"uncertainty.{key} must be a [low, high] pair")
                values[key] = (float(value[0]), float(value[1]))
            else:
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise InputError(f"uncertainty.{key} must be a number, got {value!r}")
                values[key] = float(value)
        return cls(**values)


def _z(confidence: float) -> float:
    if not 0.0 < confidence < 1.0:
        raise ParameterError(f"confidence must lie in (0, 1), got {confidence!r}")
    return float(norm.ppf(0.5 + confidence / 2.0))


def ocv_slope_profile(cell: CellParameters, points: int = 201) -> tuple[np.ndarray, np.ndarray]:
    """Anode stoichiometries across the cell-SOC window and ``|dOCV/dx|`` there [V]."""
    reduced = ReducedModel(cell)
    x = reduced.paper_soc(np.linspace(0.02, 0.98, points))
    c = x * cell.c_max_n
    slope = np.abs(reduced.dh_dc(c, np.zeros_like(c))) * cell.c_max_n
    return x, slope


def uncertainty_model(
    cell: CellParameters,
    *,
    tau_log_sd: float,
    ocv_error: float,
    pulse_error: float,
    rest_error: float,
    pulse_band: float | None = None,
    capacity_mismatch: float = 0.0,
    observer_error: float,
    noise_std: float,
    lam: float,
    sensor: SensorAccuracy | None = None,
    confidence: float = defaults.CONFIDENCE,
) -> UncertaintyModel:
    """The uncertainty model of a fitted cell (rules in the module notes).

    Parameters
    ----------
    tau_log_sd : float
        Log-scale standard deviation of the fitted diffusion time.
    ocv_error : float
        RMS residual [V] of the fitted OCV against the pseudo-OCV it was fitted to.
    pulse_error, rest_error : float
        RMS voltage errors [V] of the pulse fit and of the rest check.
    pulse_band : float, optional
        The ``confidence`` quantile over time of ``|V_measured - V_model|`` on the
        whole pulse test, the model run open loop from rest [V]: the model-error
        voltage band of the certified mode. Without it (older callers), ``z sigma_V``.
    capacity_mismatch : float
        ``|scale - 1|`` of the pulse test's charge axis against the OCV test's (its
        relaxed rests aligned to the fitted OCV): how much the charge per unit of cell
        SOC changed between two tests of the cell; widens ``q``.
    observer_error : float
        Largest cell-SOC error of the nominal observer on the pulse test after the
        burn-in.
    noise_std : float
        Measured voltage noise [V].
    lam : float
        Observer gain chosen on the pulse test.
    """
    sensor = sensor or SensorAccuracy()
    z = _z(confidence)
    x, slope = ocv_slope_profile(cell)
    s_gamma = float(np.sqrt(np.mean((ocv_error / (slope * x)) ** 2)))
    sigma_v = float(np.sqrt(pulse_error**2 + rest_error**2 + sensor.voltage_repeatability**2))
    band = z * sigma_v if pulse_band is None else float(pulse_band) + sensor.voltage_repeatability
    x0, x100 = ReducedModel(cell).soc_window
    model_error = float(observer_error) * (x100 - x0)
    q_half = max(sensor.current_gain, float(capacity_mismatch))
    return UncertaintyModel(
        eps=(float(np.exp(-z * tau_log_sd)), float(np.exp(z * tau_log_sd))),
        q=(1.0 - q_half, 1.0 + q_half),
        gamma=(1.0 - z * s_gamma, 1.0 + z * s_gamma),
        model_error=model_error,
        noise_std=float(noise_std),
        lam=float(lam),
        voltage_band=band,
        observer_error=float(observer_error),
        ocv_error=float(ocv_error),
        current_gain=sensor.current_gain,
        confidence=float(confidence),
    )


def estimate_options(
    model: UncertaintyModel, cell: CellParameters, *, cell_soc0: float
) -> dict[str, Any]:
    """Keyword arguments of :func:`socbounds.estimate` for ``mode="certified"``.

    Returns ``soc0`` (the paper SOC of ``cell_soc0``), ``lam``, ``bounds`` (with
    ``delta`` spanning the whole cell-SOC window from that start) and the noise and
    model-error band inside ``uncertainty``
    (:class:`socbounds.estimation.uncertainty.UncertaintyModel`).
    """
    if isinstance(cell_soc0, bool) or not isinstance(cell_soc0, int | float) or not (
        0.0 < cell_soc0 < 1.0
    ):
        raise ParameterError(f"cell_soc0 must lie in (0, 1), got {cell_soc0!r}")
    reduced = ReducedModel(cell)
    soc0 = float(reduced.paper_soc(np.array(cell_soc0)))
    x0, x100 = reduced.soc_window
    bounds = Bounds(
        lower=np.array([model.eps[0], model.q[0], model.gamma[0], x0 / soc0]),
        upper=np.array([model.eps[1], model.q[1], model.gamma[1], x100 / soc0]),
    )
    # the certified mode's uncertainty model: the fit's parameter box, the tester's noise,
    # and as the model-error voltage band ``voltage_band`` (the pulse test's residual
    # band, module notes); no resistance term: the band is measured under the pulses
    certified = CertifiedUncertainty(
        bounds=bounds, noise_std=model.noise_std, model_error_voltage=model.voltage_band,
        model_error_resistance=0.0, model_error_reverse=0.0,
    )
    return {"soc0": soc0, "lam": model.lam, "uncertainty": certified}
