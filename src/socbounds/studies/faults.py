"""Fault study: each telemetry fault injected into a clean record, and the recovery.

For each fault of ``docs/faults.md`` a clean simulated record (the paper's cell and
pulse cycle, 1 Hz, 2 mV noise, fixed seed) is corrupted over a window; both are
estimated and compared sample by sample at the clean record's times. Reported per fault
and mode: the share of the corrupted samples the screening flags, the largest SOC
deviation from the fault-free run while the fault lasts (how well the estimate is held),
and the **recovery**: samples after the fault's last sample until the cell SOC stays
within :data:`TOLERANCE` of the fault-free run to the end of the record.

The recovery depends on the noise draw: :func:`run_noise_study` repeats every case over
:data:`DRAWS` draws, beside its **noise floor** (:func:`noise_twin`: the recovery of a
run that had readings where the fault hid them, only with other noise) and how closely
the readings after the fault place the cell (:func:`readings_scatter`).

Run ``python -m socbounds.studies.faults [PAGE.md]`` to print the tables (and write them
into the page's ``fault-study``, ``fault-study-other`` and ``fault-study-noise`` blocks:
``docs/faults.md`` holds their output).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.cell.reduced import ReducedModel
from socbounds.estimation.estimate import Estimate, estimate
from socbounds.estimation.flags import SCREENING
from socbounds.estimation.screening import Screening
from socbounds.plant import simulate
from socbounds.signals.measurement import Measurement
from socbounds.signals.profile import Profile

#: a cell SOC within this of the fault-free run counts as recovered
TOLERANCE = 0.01
#: the recovery every fault is held to [samples] (tests/test_fault_catalogue.py)
RECOVERY = 30
#: the faults start here [s] (after the observer's start-up, from its default initial
#: state far from the cell's, has converged)
START = 3600
#: the pulse cycle is repeated this many times
CYCLES = 3
NOISE = 2e-3
MODES = ("paper", "certified")


@dataclass(frozen=True)
class FaultCase:
    """A clean record, its corrupted twin and the corrupted samples' times."""

    name: str
    rule: str
    clean: Measurement
    faulty: Measurement
    fault_times: np.ndarray
    #: times of the faulty record's samples that must carry a screening flag
    flag_times: np.ndarray
    #: the simulated cell's true cell SOC at the clean record's times
    truth: np.ndarray


def _record(cell: CellParameters, rest: float = 0.0,
            soc0: float = defaults.PLANT_SOC0,
            rest_current: float = 0.0, seed: int = defaults.SEED) -> tuple[Measurement, np.ndarray]:
    """The pulse cycle :data:`CYCLES` times, measured at 1 Hz (noise drawn with ``seed``);
    with ``rest`` that many seconds at ``rest_current`` [A] (0: a rest) inserted at
    START."""
    pulse = Profile.pulse()
    t1, i1 = pulse.time, pulse.current
    for _ in range(CYCLES - 1):
        t1 = np.concatenate([t1, t1[-1] + 1.0 + pulse.time])
        i1 = np.concatenate([i1, pulse.current])
    if rest > 0:
        k = int(np.searchsorted(t1, START))
        time = np.concatenate([t1[: k + 1], t1[k] + np.arange(1, int(rest) + 1),
                               t1[k] + rest + (t1[k + 1:] - t1[k])])
        current = np.concatenate([i1[: k + 1], np.full(int(rest), rest_current), i1[k + 1:]])
    else:
        time, current = t1, i1
    profile = Profile(time, current)
    run = simulate(cell, profile, soc0)
    return run.measure(noise_std=NOISE, seed=seed), run.cell_soc


def _edit(meas: Measurement, rows: slice | np.ndarray, *, voltage=None, current=None,
          keep: np.ndarray | None = None, time: np.ndarray | None = None) -> Measurement:
    v, i = meas.voltage.copy(), meas.current.copy()
    if voltage is not None:
        v[rows] = voltage(v[rows]) if callable(voltage) else voltage
    if current is not None:
        i[rows] = current
    t = meas.time if time is None else time
    if keep is not None:
        t, i, v = t[keep], i[keep], v[keep]
    return Measurement(t, i, v, name=meas.name)


def fault_cases(cell: CellParameters | None = None,
                seed: int = defaults.SEED) -> list[FaultCase]:
    """The faults of ``docs/faults.md``, each injected into a clean record (its noise
    drawn with ``seed``)."""
    cell = CellParameters.perez2015() if cell is None else cell
    base, truth = _record(cell, seed=seed)
    cases: list[FaultCase] = []

    def add(name: str, rule: str, rows: slice, **edit: object) -> None:
        faulty = _edit(base, rows, **edit)  # type: ignore[arg-type]
        cases.append(FaultCase(name, rule, base, faulty, base.time[rows], base.time[rows],
                               truth))

    w = slice(START, START + 60)
    add("drop-out to 0 V (60 s)", "voltage implausible", w, voltage=0.0)
    add("spike to 9 V (10 s)", "voltage implausible", slice(START, START + 10), voltage=9.0)
    add("stuck voltage (800 s)", "voltage stuck", slice(START, START + 800),
        voltage=lambda v: np.full(v.shape, v[0]))
    add("current spike 1000 A (5 s)", "current beyond limit", slice(START, START + 5),
        current=1000.0)
    # an absurd interval: every timestamp from the fault on jumps by 1e15 s
    jumped = base.time.copy()
    jumped[START:] += 1e15
    cases.append(FaultCase("timestamp jump 1e15 s", "absurd interval", base,
                           Measurement(jumped, base.current, base.voltage, name=base.name),
                           base.time[START:START + 1], jumped[START:START + 1], truth))
    # 10 min logged every 60 s
    keep = np.ones(len(base), dtype=bool)
    coarse = np.arange(START, START + 600)
    keep[coarse[(coarse - START) % 60 != 0]] = False
    kept = coarse[keep[coarse]][1:]
    cases.append(FaultCase("60 s sampling (10 min)", "coarse sampling", base,
                           _edit(base, slice(0, 0), keep=keep), base.time[coarse],
                           base.time[kept], truth))
    # gaps while the cell rests (the logger sleeps): the fault-free run logs the rest
    for label, seconds in (("5 min", 300), ("3 h", 10800), ("3 days", 259200)):
        cases.append(_gap_case(f"gap of {label} at rest",
                               *_record(cell, rest=seconds + 60, seed=seed), START + 1, seconds))
    return cases


def _gap_case(label: str, clean: Measurement, truth: np.ndarray, first: int,
              seconds: int) -> FaultCase:
    """``seconds`` of ``clean`` from sample ``first`` on missing (a logger outage)."""
    keep = np.ones(len(clean), dtype=bool)
    gap = np.arange(first, first + seconds)
    keep[gap] = False
    return FaultCase(label, "gap in time", clean, _edit(clean, slice(0, 0), keep=keep),
                     clean.time[gap], clean.time[gap[-1] + 1:gap[-1] + 2], truth)


def other_cases(cell: CellParameters | None = None,
                seed: int = defaults.SEED) -> list[FaultCase]:
    """Faults beside the documented ones: other moments, other SOC, gaps under load.

    Not tuned to anything: the same kinds at conditions the rules were not written
    for, to say where the 30-sample recovery holds and where it does not.
    """
    cell = CellParameters.perez2015() if cell is None else cell
    base, truth = _record(cell, seed=seed)
    cases = [_gap_case(f"gap of {s // 60} min while driving (from {a} s)", base, truth, a, s)
             for a, s in ((3600, 300), (3700, 600), (3650, 900))]
    for soc0 in (0.3, 0.9):
        clean, true = _record(cell, rest=360, soc0=soc0, seed=seed)
        cases.append(_gap_case(f"gap of 5 min at rest, plant SOC {soc0}", clean, true,
                               START + 1, 300))
    rest, rest_truth = _record(cell, rest=420, seed=seed)
    stuck = slice(START + 120, START + 220)
    cases.append(FaultCase("stuck voltage at rest (100 s)", "voltage stuck", rest,
                           _edit(rest, stuck, voltage=lambda v: np.full(v.shape, v[0])),
                           rest.time[stuck], rest.time[stuck], rest_truth))
    # a voltage stuck while a constant current flows: the current does not move, the
    # cell's voltage does (0.5 C for 15 minutes, frozen for 200 s in it)
    steady, steady_truth = _record(cell, rest=900, rest_current=0.5 * cell.Q_nom,
                                   seed=seed)
    frozen = slice(START + 300, START + 500)
    cases.append(FaultCase("stuck voltage under constant current (200 s)", "voltage stuck",
                           steady, _edit(steady, frozen, voltage=lambda v: np.full(v.shape, v[0])),
                           steady.time[frozen], steady.time[frozen][1:], steady_truth))
    keep = np.ones(len(base), dtype=bool)
    coarse = np.arange(START + 15, START + 615)
    keep[coarse[(coarse - START - 15) % 89 != 0]] = False
    cases.append(FaultCase("89 s sampling (10 min)", "coarse sampling", base,
                           _edit(base, slice(0, 0), keep=keep), base.time[coarse],
                           base.time[coarse[keep[coarse]][1:]], truth))
    return cases


def _aligned(clean: Estimate, faulty: Estimate, case: FaultCase) -> tuple[np.ndarray, ...]:
    """The faulty run's cell SOC at the clean record's times (with the clean one's and
    the truth)."""
    index = np.arange(len(clean)) if len(faulty) == len(clean) \
        else np.searchsorted(clean.time, faulty.time)
    return (clean.time[index], clean.cell_soc[index], faulty.cell_soc, faulty.flags,
            case.truth[index])


def _recovery(off: np.ndarray) -> int:
    """Samples until ``off`` (True: not recovered) stays False to the end; -1: never."""
    bad = np.flatnonzero(off)
    recovery = 0 if bad.size == 0 else int(bad[-1]) + 1
    return -1 if bad.size and recovery >= off.size else recovery


def measure(case: FaultCase, mode: str, run: Callable[..., Estimate] = estimate) -> dict:
    """Flagged share, largest deviation during the fault, and recovery in samples."""
    cell = CellParameters.perez2015()
    clean = run(cell, case.clean, mode=mode)
    faulty = run(cell, case.faulty, mode=mode)
    time, ref, soc, flags, truth = _aligned(clean, faulty, case)
    end = float(case.fault_times.max())
    during = (time >= case.fault_times.min()) & (time <= end)
    hit = np.isin(faulty.time, case.flag_times)
    # a case with no sample to flag (a noise floor's twin) has them all flagged
    flagged = float(np.mean((flags[hit] & int(SCREENING)) != 0)) if hit.any() else 1.0
    after = np.flatnonzero(time > end)
    dev = np.abs(soc - ref)
    error, clean_error = np.abs(soc - truth)[after], np.abs(ref - truth)[after]
    return {
        "fault": case.name, "rule": case.rule, "mode": mode,
        "samples in fault": int(case.fault_times.size),
        "flagged": flagged,
        "max deviation during": float(dev[during].max()) if during.any() else 0.0,
        "recovery [samples]": _recovery(dev[after] > TOLERANCE),
        # as accurate as the fault-free run, to within the tolerance
        "recovery to accuracy [samples]": _recovery(error > clean_error + TOLERANCE),
        "fault-free error after": float(clean_error[:RECOVERY].max()) if after.size else 0.0,
        "max deviation after 30": float(dev[after[30:]].max()) if after.size > 30 else 0.0,
        "finite": bool(np.isfinite(soc).all()),
    }


def fault_table(rows: list[dict]) -> str:
    """The study's results as a markdown table."""
    lines = ["| fault | rule | mode | flagged | max dev. during | recovery [samples] "
             "| fault-free run's error | recovery to its accuracy [samples] |",
             "|---|---|---|---:|---:|---:|---:|---:|"]

    def samples(n: int) -> str:
        return "never" if n < 0 else str(n)

    for r in rows:
        lines.append(f"| {r['fault']} | {r['rule']} | {r['mode']} | {100 * r['flagged']:.1f} % "
                     f"| {r['max deviation during']:.4f} | {samples(r['recovery [samples]'])} "
                     f"| {r['fault-free error after']:.4f} "
                     f"| {samples(r['recovery to accuracy [samples]'])} |")
    return "\n".join(lines)


#: certified runs of records longer than this [samples] are left out (minutes each)
CERTIFIED_MAX = 20000


def run_fault_study(modes: tuple[str, ...] = MODES) -> list[dict]:
    """Every fault case in every mode (certified: records up to :data:`CERTIFIED_MAX`)."""
    return [measure(case, mode) for case in fault_cases() for mode in modes
            if mode != "certified" or len(case.clean) <= CERTIFIED_MAX]


def run_other_cases() -> list[dict]:
    """:func:`other_cases` in paper mode; the gaps while driving also without the
    re-anchoring (the observer going on from the held estimate), for comparison."""
    rows = []
    rest = Screening(reanchor=False)

    def as_rest(cell: CellParameters, meas: Measurement, *, mode: str) -> Estimate:
        return estimate(cell, meas, mode=mode, screening=rest)

    for case in other_cases():
        rows.append(measure(case, "paper"))
        if "while driving" in case.name:
            row = measure(case, "paper", as_rest)
            rows.append({**row, "fault": f"{case.name}, not re-anchored"})
    return rows


#: noise draws of the recovery's spread (seeds SEED, SEED + 1, ...)
DRAWS = 8
#: the noise floor's second draw of a record is seeded this far from the first
REDRAW = 1000


def noise_twin(case: FaultCase, redrawn: FaultCase) -> FaultCase:
    """The fault-free record with the fault's samples read again: their voltage from
    ``redrawn`` (the same case with another noise draw), the rest as it was.

    An estimator that had readings where the fault hid them, only not these ones, is the
    best any policy can do without them; its recovery to the fault-free run is the
    **noise floor**: how long the fault-free run remembers the noise of what it saw
    there (at 2 mV on a flat curve a few percent of SOC, forgotten at the observer's
    rate).
    """
    hidden = np.isin(case.clean.time, case.fault_times)
    voltage = case.clean.voltage.copy()
    voltage[hidden] = redrawn.clean.voltage[hidden]
    twin = Measurement(case.clean.time, case.clean.current, voltage, name=case.clean.name)
    return FaultCase(f"{case.name}, noise floor", case.rule, case.clean, twin,
                     case.fault_times, case.fault_times[:0], case.truth)


def readings_scatter(case: FaultCase, cell: CellParameters, samples: int = RECOVERY) -> float:
    """How closely ``samples`` readings after the fault place the cell [cell SOC]: a
    reading's noise :data:`NOISE` over the open-circuit voltage's slope at the true cell
    SOC, combined over the readings by least squares. Where it is near
    :data:`TOLERANCE` no estimator can tell in ``samples`` readings where a run that
    saw the hidden ones is, unless it already was there."""
    reduced = ReducedModel(cell)
    after = np.flatnonzero(case.clean.time > case.fault_times.max())[:samples]
    soc = case.truth[after]
    step = 1e-4
    slope = (reduced.ocv(reduced.paper_soc(soc + step))
             - reduced.ocv(reduced.paper_soc(soc - step))) / (2 * step)
    return float(NOISE / np.sqrt(np.sum(slope**2)))


def _noise_cases(seed: int) -> list[FaultCase]:
    return fault_cases(seed=seed) + other_cases(seed=seed)


def run_noise_study(draws: int = DRAWS) -> list[dict]:
    """Every case in paper mode over ``draws`` noise draws: the recovery, and the noise
    floor (:func:`noise_twin`) beside it, per draw."""
    rows: dict[str, dict] = {}
    cell = CellParameters.perez2015()
    for draw in range(draws):
        seed = defaults.SEED + draw
        for case, redrawn in zip(_noise_cases(seed), _noise_cases(seed + REDRAW), strict=True):
            if case.name not in rows:  # the truth, and so the scatter, is every draw's
                rows[case.name] = {"fault": case.name, "rule": case.rule, "draws": draws,
                                   "scatter": readings_scatter(case, cell),
                                   "recovery": [], "floor": []}
            row = rows[case.name]
            row["recovery"].append(measure(case, "paper")["recovery [samples]"])
            row["floor"].append(
                measure(noise_twin(case, redrawn), "paper")["recovery [samples]"])
    return list(rows.values())


def noise_table(rows: list[dict]) -> str:
    """The noise study's results as a markdown table."""
    lines = [f"| fault | rule | recovery over {rows[0]['draws']} draws: median / max "
             "[samples] | draws over 30 | noise floor: median / max [samples] "
             "| draws over 30 | 30 readings place the cell within |",
             "|---|---|---:|---:|---:|---:|---:|"]

    def spread(n: list[int]) -> str:
        worst = "never" if min(n) < 0 else str(max(n))
        return f"{int(np.median(n))} / {worst}"

    def over(n: list[int]) -> int:
        return sum(1 for k in n if k < 0 or k > RECOVERY)

    for r in rows:
        lines.append(f"| {r['fault']} | {r['rule']} | {spread(r['recovery'])} "
                     f"| {over(r['recovery'])} | {spread(r['floor'])} | {over(r['floor'])} "
                     f"| {100 * r['scatter']:.2f} % |")
    return "\n".join(lines)


BLOCKS = {"fault-study": (run_fault_study, fault_table),
          "fault-study-other": (run_other_cases, fault_table),
          "fault-study-noise": (run_noise_study, noise_table)}


def main(argv: list[str] | None = None) -> None:
    """Print the tables; with a markdown file, replace its ``fault-study``,
    ``fault-study-other`` and ``fault-study-noise`` blocks by them."""
    argv = sys.argv[1:] if argv is None else argv
    path = Path(argv[0]) if argv else None
    for name, (run, table) in BLOCKS.items():
        text = table(run())
        print(text)
        if path is not None:
            begin, end = f"<!-- begin: {name} -->", f"<!-- end: {name} -->"
            page = path.read_text() if path.exists() else ""
            if begin not in page:
                page += f"\n{begin}\n{end}\n"
            head, rest = page.split(begin, 1)
            _, tail = rest.split(end, 1)
            path.write_text(f"{head}{begin}\n{text}\n{end}{tail}")


if __name__ == "__main__":
    main()
