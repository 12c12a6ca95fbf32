"""The ``socbounds`` command line.

Every user error (bad file, impossible parameter) ends in a one-line message and
exit code 2, never a traceback.
"""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

from socbounds.errors import SocboundsError

app = typer.Typer(
    name="socbounds",
    help="Interval state-of-charge estimation for lithium-ion cells (Perez & Moura 2015).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(stderr=True)


class Mode(StrEnum):
    paper = "paper"
    hull = "hull"
    certified = "certified"


class Sign(StrEnum):
    discharge = "discharge"
    charge = "charge"


class Experiment(StrEnum):
    pulse = "pulse"
    udds = "udds"
    ranking = "ranking"
    measured = "measured"
    mismatch = "mismatch"
    all = "all"


def _cell(name: str):
    from socbounds.parameters import CellParameters

    return CellParameters.from_name(name)


def resolve_profile(
    spec: str,
    cell,
    repeats: int = 1,
    sign: str = "discharge",
    rest: float = 0.0,
    net_fraction: float | None = None,
):
    """A profile from the command line: ``pulse``, a shipped drive cycle, or a CSV file.

    A CSV with a speed column is driven through the vehicle model; any other CSV is
    read as a current profile.
    """
    from socbounds import drivecycles
    from socbounds.profiles import Profile

    path = Path(spec)
    cycles = [c.lower() for c in drivecycles.available_cycles()]
    if spec.lower() in cycles or (path.is_file() and drivecycles.is_speed_file(path)):
        return drivecycles.drive_cycle(
            spec, repeats=repeats, rest=rest, net_fraction=net_fraction,
            capacity_Ah=cell.Q_nom,
        )
    if spec.lower() == "pulse":
        profile = Profile.pulse(cell.Q_nom)
    elif path.is_file():
        profile = Profile.from_csv(path, sign=sign)
    else:
        known = ", ".join(["pulse", *cycles])
        raise SocboundsError(f"--profile {spec!r} is neither a known profile ({known}) nor a file")
    profile = _repeat(profile, repeats)
    if net_fraction is not None:
        profile = drivecycles.scale_to_net_fraction(profile, net_fraction, cell.Q_nom)
    return drivecycles.append_rest(profile, rest)


def _repeat(profile, repeats: int):
    import numpy as np

    from socbounds.profiles import Profile

    if repeats < 1:
        raise SocboundsError(f"--repeats must be >= 1, got {repeats}")
    if repeats == 1:
        return profile
    dt = np.diff(profile.time)
    step = dt[-1] if dt.size else 1.0
    times = [profile.time + k * (profile.duration + step) for k in range(repeats)]
    return Profile(
        np.concatenate(times), np.tile(profile.current, repeats), f"{profile.name}x{repeats}"
    )


@app.command()
def simulate(
    profile: Annotated[str, typer.Option(help="pulse, a drive cycle (see `cycles`) or a CSV")] =
    "pulse",
    soc0: Annotated[float, typer.Option(help="initial paper SOC (bulk anode stoichiometry)")] = 0.6,
    out: Annotated[Path, typer.Option(help="output table (.csv or .parquet)")] = Path("truth.csv"),
    plot: Annotated[Path | None, typer.Option(help="also write a figure (PNG)")] = None,
    repeats: Annotated[int, typer.Option(help="repeat the profile")] = 1,
    rest: Annotated[float, typer.Option(help="trailing rest [s]")] = 0.0,
    net_fraction: Annotated[float | None, typer.Option(
        help="rescale so the profile removes this fraction of capacity net (authors: 0.4)")] = None,
    sign: Annotated[Sign, typer.Option(help="what a positive current in FILE means")] =
    Sign.discharge,
    noise: Annotated[float, typer.Option(help="std of voltage noise [V] for the "
                                              "'Measured voltage [V]' column")] = 0.0,
    seed: Annotated[int, typer.Option(help="noise seed")] = 0,
    stop_at_cutoff: Annotated[bool, typer.Option(help="stop at the voltage cut-offs")] = False,
    cell: Annotated[str, typer.Option(help="parameter set")] = "Perez2015",
    n_radial: Annotated[int, typer.Option(help="shells per particle")] = 20,
) -> None:
    """Simulate the full SPM plant over a current profile."""
    from socbounds.dataio import write_frame
    from socbounds.plant import simulate as run

    if not noise >= 0:
        raise SocboundsError(f"--noise must be a non-negative number of volts, got {noise}")
    params = _cell(cell)
    prof = resolve_profile(profile, params, repeats, sign.value, rest, net_fraction)
    result = run(params, prof, soc0, n_radial=n_radial, stop_at_cutoff=stop_at_cutoff)
    frame = result.to_frame()
    if noise > 0:
        frame["Measured voltage [V]"] = result.measure(noise, seed).voltage
    write_frame(frame, out)
    console.print(f"wrote {out} ({len(result)} samples)")
    if result.stop_reason:
        console.print(f"stopped: {result.stop_reason}")
    if plot is not None:
        from socbounds.figures import plot_simulation

        plot_simulation(result, plot)
        console.print(f"wrote {plot}")


@app.command()
def estimate(
    telemetry: Annotated[Path, typer.Argument(help="CSV with time, current and voltage")],
    soc0: Annotated[float, typer.Option(help="observer initial paper SOC")] = 0.3,
    out: Annotated[Path, typer.Option(help="output table (.csv or .parquet)")] = Path(
        "estimate.csv"
    ),
    plot: Annotated[Path | None, typer.Option(help="also write a figure (PNG)")] = None,
    mode: Annotated[Mode, typer.Option(help="interval form")] = Mode.paper,
    lam: Annotated[float, typer.Option(help="backstepping damping lambda < 0")] = -5.0,
    sign: Annotated[Sign, typer.Option(help="what a positive current in the file means")] =
    Sign.discharge,
    time_column: Annotated[str | None, typer.Option()] = None,
    current_column: Annotated[str | None, typer.Option()] = None,
    voltage_column: Annotated[str | None, typer.Option()] = None,
    cell: Annotated[str, typer.Option(help="parameter set")] = "Perez2015",
) -> None:
    """Estimate SOC with an interval from measured current and voltage."""
    from socbounds.dataio import write_frame
    from socbounds.estimate import estimate as run
    from socbounds.measurement import Measurement

    meas = Measurement.from_csv(telemetry, time_column, current_column, voltage_column,
                                sign=sign.value)
    est = run(_cell(cell), meas, soc0, lam=lam, mode=mode.value)
    write_frame(est.to_frame(), out)
    flagged = int((est.flags != 0).sum())
    console.print(f"wrote {out} ({len(est)} samples, {flagged} flagged)")
    console.print(f"final paper SOC {est.soc[-1]:.4f} in [{est.soc_lower[-1]:.4f}, "
                  f"{est.soc_upper[-1]:.4f}]; ranking: {' > '.join(est.ranking().index)}")
    if plot is not None:
        from socbounds.figures import plot_estimate

        plot_estimate(est, plot)
        console.print(f"wrote {plot}")


@app.command()
def reproduce(
    experiment: Annotated[Experiment, typer.Argument(help="which experiment")] = Experiment.all,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("results"),
    mode: Annotated[Mode, typer.Option(help="interval form")] = Mode.paper,
) -> None:
    """Reproduce the paper's experiments: figures, metrics.json and a markdown table.

    Beyond the paper: ``measured`` runs the estimator on the paper's measured cell
    voltage (needs the reference data), ``mismatch`` on a PyBaMM DFN of the cell
    (needs PyBaMM). ``all`` runs everything available.
    """
    from socbounds import experiments as ex

    names = ([e.value for e in Experiment if e is not Experiment.all]
             if experiment is Experiment.all else [experiment.value])
    done, notes = [], []
    for name in names:
        target = out / name if experiment is Experiment.all else out
        try:
            with console.status(f"reproducing {name} ..."):
                paths = _reproduce_one(name, mode.value, target, done)
        except SocboundsError as exc:
            if experiment is not Experiment.all:
                raise
            notes.append(f"- {name}: not run ({exc})")
            console.print(f"{name}: skipped: {escape(str(exc))}")
            continue
        console.print(f"{name}: wrote " + ", ".join(str(p) for p in paths.values()))
    if experiment is Experiment.all:
        summary = out / "summary.md"
        text = "# socbounds: reproduction of Perez & Moura (2015)\n\n" + ex.metrics_table(done)
        for extra in ("ranking/ranking.md", "measured/measured.md", "mismatch/mismatch.md"):
            if (out / extra).is_file():
                text += "\n" + (out / extra).read_text()
        if notes:
            text += "\n## Not run\n\n" + "\n".join(notes) + "\n"
        summary.write_text(text)
        console.print(f"wrote {summary}")
    for exp in done:
        typer.echo(json.dumps({exp.name: {k: exp.metrics[k] for k in (
            "soc_within_1pct_s", "voltage_within_3mV_s", "coverage", "rank")}}))


def _reproduce_one(name: str, mode: str, target: Path, done: list) -> dict[str, Path]:
    from socbounds import experiments as ex

    if name == "ranking":
        from socbounds.ranking import run_ranking, write_ranking

        return write_ranking(run_ranking(mode=mode), target)
    if name == "measured":
        return ex.write_study(ex.run_measured(), "measured", target)
    if name == "mismatch":
        try:
            study = ex.run_dfn_mismatch()
        except SocboundsError:
            raise
        except Exception as exc:  # a third-party solver failure, reported in one line
            raise SocboundsError(f"PyBaMM's DFN failed: {str(exc).splitlines()[0]}") from None
        return ex.write_study(study, "mismatch", target)
    exp = ex.run_experiment(name, mode=mode)
    done.append(exp)
    return ex.write_experiment(exp, target)


@app.command()
def validate(
    trials: Annotated[int, typer.Option(help="random true cells")] = 20,
    profile: Annotated[str, typer.Option(help="pulse, udds (the paper's UDDSx2 when "
                                              "present), a drive cycle or a CSV")] = "pulse",
    out: Annotated[Path, typer.Option(help="output folder")] = Path("validation"),
    samples: Annotated[int, typer.Option(help="random parameter vectors in the hull")] = 256,
    noise: Annotated[float, typer.Option(help="voltage noise std [V]")] = 2e-3,
    burn_in: Annotated[float, typer.Option(help="score from this time on [s]")] = 600.0,
    seed: Annotated[int, typer.Option(help="seed")] = 0,
    full_box: Annotated[bool, typer.Option(
        help="draw delta over the whole box, also where the voltage carries no SOC "
             "information (anode stoichiometry above ~0.62)")] = False,
) -> None:
    """Monte Carlo coverage study: do the intervals contain the true SOC?"""
    from rich.progress import Progress

    from socbounds import validation as va
    from socbounds.experiments import udds_profile
    from socbounds.parameters import CellParameters

    cell = CellParameters.perez2015()
    prof = udds_profile(cell)[0] if profile.lower() == "udds" else resolve_profile(profile, cell)
    window = va.FULL_WINDOW if full_box else va.OBSERVABLE_WINDOW
    with Progress(console=console) as bar:
        task = bar.add_task(f"validating on {prof.name}", total=trials)
        result = va.run_validation(
            trials, prof, cell, samples=samples, noise_std=noise, burn_in=burn_in, seed=seed,
            window=window, progress=lambda k: bar.update(task, completed=k),
        )
    paths = va.write_validation(result, out)
    console.print(f"wrote {', '.join(str(p) for p in paths.values())}")
    typer.echo(va.validation_table(result))


@app.command()
def cycles() -> None:
    """List the drive cycles that ship with socbounds."""
    from rich.table import Table

    from socbounds import drivecycles

    table = Table("name", "duration [s]", "distance [mi]", "max speed [mph]", "source")
    for name, meta in drivecycles.cycle_metadata().items():
        table.add_row(name, f"{meta.duration_s:.0f}", f"{meta.distance_mi:.2f}",
                      f"{meta.max_speed_mph:.1f}", escape(meta.source))
    Console().print(table)


@app.command()
def bench(
    duration: Annotated[float, typer.Option(help="profile length [s]")] = 3600.0,
    repeats: Annotated[int, typer.Option(help="best of")] = 5,
    pybamm: Annotated[bool, typer.Option(help="include PyBaMM's SPM as the baseline")] = True,
) -> None:
    """Benchmarks, as ratios against baselines run in the same process."""
    from socbounds.bench import run_all

    report = run_all(duration=duration, repeats=repeats, pybamm=pybamm)
    typer.echo(json.dumps(report, indent=2))


def main() -> None:
    """Entry point of the console script: user errors become one-line messages."""
    try:
        app()
    except SocboundsError as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False, soft_wrap=True)
        raise SystemExit(2) from None
