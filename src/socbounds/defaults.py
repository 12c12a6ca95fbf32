"""The one source of default settings: the API, the command line and the studies read them here.

Values are those of the paper's experiments (Perez & Moura, ACC 2015, section V) unless a
line says otherwise; units are SI.
"""

from __future__ import annotations

# -- the estimator ---------------------------------------------------------------------

#: the observer's initial paper SOC (bulk anode stoichiometry), far from the plant's 0.6
OBSERVER_SOC0 = 0.3
#: backstepping target-system damping lambda (< 0)
LAMBDA = -5.0
#: radial grid intervals of the observer
OBSERVER_N_RADIAL = 30
#: interval form of :func:`socbounds.estimate`
MODE = "paper"

# -- certified mode ----------------------------------------------------------------------

#: voltage noise standard deviation [V] assumed by the certified mode
NOISE_STD = 2e-3
#: two-sided confidence of the certified mode's noise widening
CONFIDENCE = 0.997
#: certified mode's allowance for the observer model's own SOC error (stoichiometry)
MODEL_ERROR = 3e-3

# -- the paper's cell and profiles --------------------------------------------------------

#: nominal capacity [Ah] of the paper's A123 26650 cell (``CellParameters.perez2015``);
#: 1C of the paper's pulse cycle
PAPER_CAPACITY_AH = 2.3

# -- the plant and the simulated measurement ---------------------------------------------

#: the plant's (the "true" cell's) initial paper SOC in the paper's experiments
PLANT_SOC0 = 0.6
#: radial shells of the full SPM plant
PLANT_N_RADIAL = 20
#: seed of the simulated voltage noise
SEED = 0

# -- scoring -----------------------------------------------------------------------------

#: studies score intervals from this time on [s] (after the observer's start-up)
BURN_IN = 600.0
#: convergence thresholds of the paper's Fig. 3: SOC error [-] and voltage error [V]
SOC_TOLERANCE = 0.01
VOLTAGE_TOLERANCE = 3e-3
