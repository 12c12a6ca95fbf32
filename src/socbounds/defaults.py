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
#: the most radial grid intervals of the observer: its dense (4 N, 4 N) matrices are
#: discretised per sample interval (500: about a minute for a few distinct intervals;
#: 10^6 would ask for terabytes)
OBSERVER_MAX_N_RADIAL = 500
#: interval form of :func:`socbounds.estimate`
MODE = "paper"

# -- screening of telemetry (socbounds.estimation.screening.Screening, docs/faults.md) ------

#: the cell's current limit in C (either direction): beyond it a current is a fault
MAX_C_RATE = 10.0
#: added on both sides of the plausible voltage range [V]
VOLTAGE_MARGIN = 0.1
#: a voltage repeated exactly this many times in a row while the current moves by more
#: than STUCK_C_RATE (in C) is stuck
STUCK_SAMPLES = 2
STUCK_C_RATE = 0.25
#: ... or repeated under load (above STUCK_LOAD_C_RATE) more often in a row than the log's
#: own rate of repeats under load makes likelier than STUCK_IMPROBABLE (a constant
#: current: it does not move, but a reading with noise or fine resolution does)
STUCK_LOAD_C_RATE = 0.05
STUCK_IMPROBABLE = 1e-6
#: ... under a steady current (within STUCK_STEADY of its size: a charger's
#: constant-voltage phase holds the voltage while the current falls) ...
STUCK_STEADY = 0.02
#: ... once the run has lasted this long [s] (a cell's voltage can pause for a moment
#: under a steady current, where its polarisation's growth meets the OCV's fall) ...
STUCK_MIN_TIME = 10.0
#: ... while the charge the run moved should have changed the open-circuit voltage by
#: more than STUCK_STEPS of the log's typical voltage step (its resolution; known after
#: STUCK_STEP_COUNT changes), or of 1 uV where the log repeats under load less often
#: than STUCK_RARE (a noisy or finely resolved one: a repeat alone says it)
STUCK_STEPS = 5.0
STUCK_STEP_COUNT = 10
STUCK_RARE = 0.01
#: a charger's constant-voltage phase holds the voltage within this of the cell's charge
#: limit (V_max) [V]: an exactly repeated reading there, while the charge current only
#: falls, is regulated, not stuck
STUCK_CV_MARGIN = 0.15
#: an interval over which the observer's slowest error mode decays by more than this
#: (rate * dt) is coarse sampling (at lambda = -5: dt > 1.8 s) ...
COARSE_LIMIT = 0.02
#: ... and by more than this a gap (one time constant; at lambda = -5: dt > 89 s)
GAP_LIMIT = 1.0
#: ... but an interval shorter than this [s] is never a gap by the observer's memory
#: alone (only as an outage, below): a cell whose observer forgets within a second (a
#: small particle's short diffusion time) sampled at 1 Hz is coarse sampling, not a
#: record of gaps (the current over a minute of a regular log is taken as held, the
#: same as for the paper's cell at 60 s sampling)
MIN_GAP = 60.0
#: an interval more than this many times the one before it (and the finest coarse one)
#: is a gap too, however slow the observer (an outage in a regular log; an LFP cell's
#: observer remembers for ~17 min)
GAP_RATIO = 10.0
#: after a gap the estimate is flagged RECOVERING for this many observer time constants
RECOVERY_TIME_CONSTANTS = 3.0
#: readings after the start are flagged recovering while the share of the start's error
#: (from a given state, up to the whole cell-SOC window) that rejected readings kept the
#: observer from correcting exceeds this (a lag of up to 1 % of SOC)
START_TOLERANCE = 0.01
#: intervals longer than this [s] (116 days) are absurd: a corrupted timestamp
MAX_INTERVAL = 1e7
#: the backstepping damping lambda is accepted where the discretised observer's three
#: slowest error eigenvalues are real and within this relative error of the target
#: system's (lambda - k_n^2)
LAMBDA_TOLERANCE = 0.02

# -- certified mode (socbounds.estimation.uncertainty.UncertaintyModel) ----------------------

#: voltage noise standard deviation [V] assumed by the certified mode (the paper's 2 mV)
NOISE_STD = 2e-3
#: two-sided confidence of the certified mode's noise spread
CONFIDENCE = 0.997
#: bounds on the voltage sensor's offset [V] and relative gain error, and on the current
#: sensor's offset [A]: none by default (the paper's box has the current gain q)
VOLTAGE_OFFSET = 0.0
VOLTAGE_GAIN = 0.0
CURRENT_OFFSET = 0.0
#: averaged-current logs: the instantaneous current at a voltage sample is assumed within
#: AVERAGED_STEP_FACTOR * |I_k - I_(k-1)| + AVERAGED_FLOOR_C_RATE * Q_nom of the average
AVERAGED_STEP_FACTOR = 3.0
AVERAGED_FLOOR_C_RATE = 1.0
#: model-error band on the voltage (UncertaintyModel): MODEL_ERROR_VOLTAGE, plus
#: MODEL_ERROR_RESISTANCE times the recent peak current on the side the current pushes the
#: voltage (lower on discharge), MODEL_ERROR_REVERSE on the other; peaks decay with
#: MODEL_ERROR_TIME. Calibrated against PyBaMM's DFN of the paper's cell (0.5-6C pulses
#: at SOC 0.2-0.9, ``socbounds validate --calibrate``: R = 1.43 mOhm needed), with margin;
#: the SPM itself stays within 0.1 mV of the certified mode's voltage model
MODEL_ERROR_VOLTAGE = 0.5e-3
MODEL_ERROR_RESISTANCE = 1.6e-3
MODEL_ERROR_REVERSE = 0.2e-3
MODEL_ERROR_TIME = 60.0
#: a sample is flagged WEAKLY_OBSERVABLE where the rest-state voltage errors (sensor
#: offset and gain, hard noise bound, model-error floor) span more than this much anode
#: stoichiometry on the open-circuit curve at the estimated surface
WEAK_OBSERVABILITY = 0.05
#: levels of the eps grid of the certified mode
EPS_LEVELS = 5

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
