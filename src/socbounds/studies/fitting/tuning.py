r"""The observer's gain for a fitted cell, chosen on the pulse test (characterisation data).

The backstepping observer's slowest error mode decays as ``exp(-(mu_1 - lambda) t /
tau_n)`` (``mu_1 ~ 3.4``): with a fitted anode diffusion time of hours, the paper's
``lambda = -5`` needs most of an hour to forget a wrong start, while a large
``|lambda|`` passes more of the model's own error (the pulse transients) into the
estimate. The trade-off is the cell's, so it is settled on the cell's own pulse
test, the only characterisation record with a varying load and a known SOC (the
tester's charge counter): the observer runs (``mode="hull"``, the nominal estimate
does not depend on the interval form) from :data:`START_CELL_SOC` for each
``lambda`` of :data:`LAMBDAS`, and the one with the smallest cell-SOC RMS error
after :data:`socbounds.defaults.BURN_IN` is kept (per segment, for a pulse log with
gaps: each segment is a record of its own). The drive cycles play no part.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.estimation.estimate import Estimate, estimate
from socbounds.signals.measurement import Measurement
from socbounds.studies.fitting.pulses import PulseRecord

#: the observer gains tried
LAMBDAS = (-5.0, -10.0, -20.0, -40.0, -80.0)
#: the observer's initial cell SOC on the pulse test (far from its full start)
START_CELL_SOC = 0.5


@dataclass(frozen=True)
class GainChoice:
    """The chosen gain and the score of every gain tried."""

    lam: float
    rmse: dict[float, float]
    max_error: dict[float, float]
    estimates: list[Estimate]

    def to_dict(self) -> dict[str, object]:
        return {"lambda": self.lam,
                "tried": [{"lambda": k, "cell_soc_rmse": self.rmse[k],
                           "cell_soc_max_error": self.max_error[k]} for k in self.rmse]}


def record_measurements(record: PulseRecord) -> list[Measurement]:
    """The prepared pulse test as measurements (its kept samples), one per segment."""
    return [Measurement(record.time[sl], record.current[sl], record.voltage[sl], "pulse test")
            for sl in record.segment_slices() if sl.stop - sl.start > 1]


def errors_after_burn_in(record: PulseRecord, estimates: Sequence[Estimate],
                         burn_in: float = defaults.BURN_IN) -> np.ndarray:
    """Cell-SOC errors of per-segment estimates from ``burn_in`` into each segment on."""
    errors = []
    slices = [sl for sl in record.segment_slices() if sl.stop - sl.start > 1]
    for sl, est in zip(slices, estimates, strict=True):
        after = record.time[sl] - record.time[sl.start] >= burn_in
        errors.append((est.cell_soc - record.soc[sl])[after])
    return np.concatenate(errors)


def choose_gain(
    cell: CellParameters,
    record: PulseRecord,
    *,
    lambdas: Sequence[float] = LAMBDAS,
    start_cell_soc: float = START_CELL_SOC,
    burn_in: float = defaults.BURN_IN,
) -> GainChoice:
    """Run the observer on the pulse test for each ``lambda`` and keep the best."""
    measurements = record_measurements(record)
    soc0 = float(ReducedModel(cell).paper_soc(np.array(start_cell_soc)))
    rmse: dict[float, float] = {}
    worst: dict[float, float] = {}
    best: tuple[float, list[Estimate]] | None = None
    for lam in lambdas:
        ests = [estimate(cell, m, soc0=soc0, lam=float(lam), mode="hull")
                for m in measurements]
        err = errors_after_burn_in(record, ests, burn_in)
        rmse[float(lam)] = float(np.sqrt(np.mean(err**2)))
        worst[float(lam)] = float(np.max(np.abs(err)))
        if best is None or rmse[float(lam)] < rmse[best[0]]:
            best = (float(lam), ests)
    assert best is not None
    return GainChoice(best[0], rmse, worst, best[1])
