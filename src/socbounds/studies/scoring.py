"""Scoring an estimate against a true or reference SOC: convergence, coverage, width, error.

One place for the metrics every study reports (the paper's convergence times, and the
coverage, RMS error and width after a burn-in), so that tables, JSON files and report
pages show the same numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.estimation.estimate import Estimate, estimate
from socbounds.signals.measurement import Measurement


def first_time(time: np.ndarray, mask: np.ndarray) -> float | None:
    """Time from the start until ``mask`` first holds [s], or None if it never does."""
    k = np.flatnonzero(mask)
    return float(time[k[0]] - time[0]) if k.size else None


def convergence_metrics(
    time: np.ndarray, true_soc: np.ndarray, est: Estimate
) -> dict[str, Any]:
    """The paper's convergence metrics (its Fig. 3) for an estimate against the true SOC.

    ``soc_within_1pct_s``: first time ``|SOC_hat - SOC_true| < 0.01``;
    ``soc_settled_1pct_s``: earliest time after which it stays below 0.01 (None if
    never); ``voltage_within_3mV_s``: first time ``|V_hat - V_meas| < 3 mV``;
    ``coverage``: fraction of samples from ``soc_within_1pct_s`` on with the true
    SOC inside the bounds; ``soc_rmse_after``: RMS SOC error over those samples.
    """
    err = np.abs(est.soc - true_soc)
    within = err < defaults.SOC_TOLERANCE
    first = first_time(time, within)
    outside = np.flatnonzero(~within)
    if outside.size == 0:
        settled = 0.0
    elif outside[-1] + 1 < time.size:
        settled = float(time[outside[-1] + 1] - time[0])
    else:
        settled = None
    metrics: dict[str, Any] = {
        "soc_within_1pct_s": first,
        "soc_settled_1pct_s": settled,
        "voltage_within_3mV_s": first_time(
            time, np.abs(est.voltage - est.measured_voltage) < defaults.VOLTAGE_TOLERANCE
        ),
    }
    if first is not None:
        after = time - time[0] >= first
        inside = (true_soc >= est.soc_lower) & (true_soc <= est.soc_upper)
        metrics["coverage"] = float(inside[after].mean())
        metrics["soc_rmse_after"] = float(np.sqrt(np.mean(err[after] ** 2)))
        metrics["mean_width_after"] = float(np.mean((est.soc_upper - est.soc_lower)[after]))
    else:
        metrics.update(coverage=None, soc_rmse_after=None, mean_width_after=None)
    ranking = est.ranking()
    metrics["rank"] = list(ranking.index)
    metrics["S_rank"] = {k: float(v) for k, v in ranking.items()}
    metrics["final_soc_error"] = float(est.soc[-1] - true_soc[-1])
    return metrics


def fmt_minutes(seconds: float | None) -> str:
    """``"4.13 min"``, or ``"never"`` for None."""
    return "never" if seconds is None else f"{seconds / 60:.2f} min"


COMPARED_MODES = ("paper", "hull", "certified")


def mode_metrics(
    time: np.ndarray, reference: np.ndarray, measurement: Measurement, cell: CellParameters
) -> dict[str, dict[str, Any]]:
    """Estimate in every compared mode and score each against ``reference``.

    Adds ``coverage_after_10min`` and ``rmse_after_10min`` (from
    :data:`socbounds.defaults.BURN_IN` on) to :func:`convergence_metrics`.
    """
    results = {}
    for mode in COMPARED_MODES:
        est = estimate(
            cell, measurement, soc0=defaults.OBSERVER_SOC0, lam=defaults.LAMBDA, mode=mode
        )
        m = convergence_metrics(time, reference, est)
        after = time - time[0] >= defaults.BURN_IN
        inside = (reference >= est.soc_lower) & (reference <= est.soc_upper)
        m["coverage_after_10min"] = float(inside[after].mean())
        m["rmse_after_10min"] = float(np.sqrt(np.mean((est.soc - reference)[after] ** 2)))
        results[mode] = {"metrics": m, "estimate": est}
    return results
