"""Measured data: the estimator on the paper's measured UDDS x2 cell voltage."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from socbounds.cell.parameters import FARADAY, CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.errors import InputError
from socbounds.signals.measurement import Measurement
from socbounds.studies.scoring import mode_metrics
from socbounds.studies.shared_data import find_shared_data


def run_measured(
    path: str | Path | None = None, cell: CellParameters | None = None
) -> dict[str, Any]:
    """The estimator on the paper's measured UDDS x2 cell voltage.

    The reference is coulomb counting from the paper SOC implied by the initial
    rest voltage (inverse OCV at zero current): ``SOC_cc(t) = x0 - int I dt /
    (F eps_s_n L_n A c_max_n)``.
    """
    cell = cell or CellParameters.perez2015()
    if path is None:
        shared = find_shared_data()
        path = shared / "paper-currents" / "UDDSx2.csv" if shared else None
    if path is None or not Path(path).is_file():
        raise InputError(
            "the measured-data study needs ../shared/data/paper-currents/UDDSx2.csv "
            "(a measured cell voltage); it is not shipped with socbounds"
        )
    meas = Measurement.from_csv(path, "t_s", "I_A_positive_discharge", "V_V",
                                name="UDDSx2 measured")
    c0, clamped = ReducedModel(cell).phi(meas.voltage[:1], np.zeros(1))
    if clamped[0]:
        raise InputError(f"initial voltage {meas.voltage[0]:.4f} V is outside the OCV range")
    x0 = float(c0[0] / cell.c_max_n)
    charge = np.concatenate([[0.0], np.cumsum(meas.current[1:] * np.diff(meas.time))])
    reference = x0 - charge / (FARADAY * cell.anode_capacity)
    results = mode_metrics(meas.time, reference, meas, cell)
    return {
        "path": str(path),
        "initial_rest_voltage_V": float(meas.voltage[0]),
        "initial_paper_soc_from_ocv": x0,
        "time": meas.time,
        "truth": reference,
        "results": results,
    }
