"""Model mismatch: the estimator on the voltage of PyBaMM's DFN of the same cell."""

from __future__ import annotations

import time as _time
from typing import Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.errors import SocboundsError
from socbounds.plant import simulate
from socbounds.signals.measurement import Measurement
from socbounds.studies.paper import udds_profile
from socbounds.studies.scoring import mode_metrics


def run_dfn_mismatch(cell: CellParameters | None = None) -> dict[str, Any]:
    """The estimator on voltage simulated by PyBaMM's DFN of the same cell (UDDS x2).

    The DFN adds electrolyte transport and a distribution of particles across each
    electrode to the SPM the observer is built on; the true SOC is the DFN's average
    negative particle stoichiometry. The DFN is the same cell: every parameter
    socbounds has, PyBaMM's ``Prada2013`` values only for the electrolyte,
    porosities, Bruggeman exponents and electrode conductivities
    (:func:`socbounds.interop.pybamm.parameter_values`). Its voltage, with the
    experiments' 2 mV noise (seed 0), is what the observer measures. Needs PyBaMM
    (``pip install socbounds[pybamm]``); the DFN solve takes about 30 s.

    Returns
    -------
    dict
        ``profile``, ``profile_source``; ``time`` and ``truth`` (DFN average
        negative particle stoichiometry) per sample; ``voltage_dfn_minus_spm_mV``
        (``rms``, ``max`` of the DFN minus socbounds' SPM plant, noise-free);
        ``dfn_solve_s``; ``settings``; ``results[mode]`` for ``paper``, ``hull``,
        ``certified``: ``metrics`` (:func:`convergence_metrics` plus
        ``coverage_after_10min``, ``rmse_after_10min``) and the ``estimate``.
    """
    from socbounds.interop.pybamm import simulate_pybamm  # optional dependency

    cell = cell or CellParameters.perez2015()
    profile, source = udds_profile(cell)
    start = _time.perf_counter()
    dfn = simulate_pybamm(cell, profile, defaults.PLANT_SOC0, model="DFN")
    dfn_solve_s = _time.perf_counter() - start
    time = profile.time
    truth = dfn["Average negative particle stoichiometry"].to_numpy()
    voltage = dfn["Voltage [V]"].to_numpy()
    if not (np.all(np.isfinite(truth)) and np.all(np.isfinite(voltage))):
        raise SocboundsError("PyBaMM's DFN returned a non-finite voltage or stoichiometry")
    noise = np.random.default_rng(defaults.SEED).normal(0.0, defaults.NOISE_STD, voltage.shape)
    meas = Measurement(time, profile.current, voltage + noise, f"{profile.name} (DFN)")
    spm = simulate(cell, profile, defaults.PLANT_SOC0)
    diff = voltage - spm.voltage
    results = mode_metrics(time, truth, meas, cell)
    return {
        "profile": profile.name,
        "profile_source": source,
        "truth": truth,
        "time": time,
        "voltage_dfn_minus_spm_mV": {
            "rms": float(np.sqrt(np.mean(diff**2)) * 1e3),
            "max": float(np.abs(diff).max() * 1e3),
        },
        "dfn_solve_s": float(dfn_solve_s),
        "settings": {
            "plant": "PyBaMM DFN, contact resistance, 40 volumes per particle, "
                     "20 per electrode/separator, IDAKLU rtol=atol=1e-8",
            "plant_soc0": defaults.PLANT_SOC0,
            "observer_soc0": defaults.OBSERVER_SOC0,
            "lambda": defaults.LAMBDA,
            "noise_std_V": defaults.NOISE_STD,
            "seed": defaults.SEED,
        },
        "results": results,
    }
