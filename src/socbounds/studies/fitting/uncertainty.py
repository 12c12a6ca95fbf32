r"""The certified mode's uncertainty model of a fitted cell: from the fit and the sensors.

:func:`uncertainty_model` builds it from a fit (:class:`UncertaintyModel`, saved in
``cell.json``) and :func:`estimate_options` turns it into the keyword arguments of
:func:`socbounds.estimate` for ``mode="certified"``: ``soc0``, ``lam`` (the observer
gain chosen on the pulse test) and ``uncertainty``
(:class:`socbounds.estimation.uncertainty.UncertaintyModel`). The rules (``z`` the
two-sided Gaussian quantile of ``confidence``); only the characterisation tests and
the tester's accuracy enter, never a drive cycle:

- ``eps`` (observer diffusivity scale): ``[exp(-z s), exp(+z s)]``, ``s`` the
  log-scale standard deviation of the fitted diffusion time;
- ``q`` (current-to-stoichiometry gain): ``1 +- g``, ``g`` the larger of the current
  sensor's gain accuracy and the charge-scale mismatch between the pulse test and
  the OCV test (the pulse test's relaxed rests aligned to the fitted OCV: how much
  the charge per unit of cell SOC changed between two tests of the cell). The anode
  capacity ``Q_n`` behind the stoichiometry is poorly identified by the OCV alone
  (see the fit report) but does not enter: the cathode table is refitted to the same
  OCV-against-charge curve for any ``Q_n``;
- ``gamma`` (scale of the inverted surface concentration): ``1 +- z s_g`` with
  ``s_g = sigma_OCV / RMS(|dOCV/dx| x)`` over the cell-SOC window: the OCV table's
  own misfit ``sigma_OCV`` (its residual RMS) as a constant gain on ``phi``, each
  point weighted by how much its voltage says of ``x``. Where the curve is flat the
  misfit's effect on ``phi`` is local, and the model-error band (which holds the OCV
  misfit as the pulse test measured it) covers it through the preimage: the RMS of
  ``sigma_OCV / (|dOCV/dx| x)`` taken before let one near-flat stretch set ``gamma``
  for the whole range (+-32 % on a held-out cell, whose interval was then the whole
  range at every sample while its estimate was within 0.7 %);
- ``delta`` (initial state): the whole cell-SOC window, ``[x_0/x_init,
  x_100/x_init]`` for the observer's initial paper SOC ``x_init`` (the start is
  unknown);
- ``noise_std``: the tester's own voltage noise, measured on the pulse test's rests
  (standard deviation of successive differences over sqrt 2, quantisation
  included);
- ``voltage_band`` (the model-error voltage band ``m0``, both sides): the
  ``confidence`` quantile over time of ``|V_measured - V_model|`` on the whole pulse
  test, the fitted model run open loop from rest on the aligned charge axis (pulses,
  the discharges between them, the rests and their relaxation), plus the voltage
  sensor's repeatability. No resistance term: the band is measured under the pulses
  themselves;
- ``calibrated`` (cell-SOC range where that band was measured): the pulse test's,
  on the aligned charge axis. Outside it the band says nothing (the SPM's
  polarisation near empty is where the fit is weakest, as the 1C check shows): the
  certificate does not hold there, and the certified mode says so with
  :attr:`Flag.UNCALIBRATED` and widens an interval reaching there to the end of the
  range, as a margin, not a guarantee (``UncertaintyModel.calibrated_range``).

The certified mode's voltage map places the cathode by the anode's *surface* for a
cell with one normalised diffusion time (``tie_diffusion``, the default fit):
exact for such a cell (``socbounds.estimation.certified.SurfacePreimage``); another
cell's cathode is placed by the bulk plus its own diffusion gap, bounded from the
current.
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
    noise_std : float
        Voltage noise [V].
    lam : float
        Observer gain chosen on the pulse test.
    voltage_band : float
        The model-error voltage band ``m0`` of the certified mode [V] (module notes).
    observer_error : float
        The nominal observer's largest cell-SOC error on the pulse test after the
        burn-in (reported; not part of the certified model).
    ocv_error : float
        ``sigma_OCV`` [V] behind ``gamma``.
    current_gain : float
        The current sensor's gain accuracy behind part of ``q``.
    confidence : float
        The ``z`` used.
    calibrated : tuple of float
        Cell-SOC range where ``voltage_band`` was measured (the pulse test's).
    """

    eps: tuple[float, float]
    q: tuple[float, float]
    gamma: tuple[float, float]
    noise_std: float
    lam: float
    voltage_band: float
    observer_error: float
    ocv_error: float
    current_gain: float
    confidence: float
    calibrated: tuple[float, float]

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
            if key in ("eps", "q", "gamma", "calibrated"):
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
    pulse_band: float,
    calibrated: tuple[float, float],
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
    pulse_band : float
        The ``confidence`` quantile over time of ``|V_measured - V_model|`` on the
        whole pulse test, the model run open loop from rest [V]: the model-error
        voltage band of the certified mode.
    calibrated : (float, float)
        Cell-SOC range the pulse test covers (where ``pulse_band`` holds).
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
    s_gamma = float(ocv_error / np.sqrt(np.mean((slope * x) ** 2)))
    band = float(pulse_band) + sensor.voltage_repeatability
    q_half = max(sensor.current_gain, float(capacity_mismatch))
    return UncertaintyModel(
        eps=(float(np.exp(-z * tau_log_sd)), float(np.exp(z * tau_log_sd))),
        q=(1.0 - q_half, 1.0 + q_half),
        gamma=(1.0 - z * s_gamma, 1.0 + z * s_gamma),
        noise_std=float(noise_std),
        lam=float(lam),
        voltage_band=band,
        observer_error=float(observer_error),
        ocv_error=float(ocv_error),
        current_gain=sensor.current_gain,
        confidence=float(confidence),
        calibrated=(float(calibrated[0]), float(calibrated[1])),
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
    calibrated = tuple(float(x) for x in reduced.paper_soc(np.array(model.calibrated)))
    certified = CertifiedUncertainty(
        bounds=bounds, noise_std=model.noise_std, model_error_voltage=model.voltage_band,
        model_error_resistance=0.0, model_error_reverse=0.0,
        calibrated_range=(min(calibrated), max(calibrated)),
    )
    return {"soc0": soc0, "lam": model.lam, "uncertainty": certified}
