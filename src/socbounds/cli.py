"""The ``socbounds`` command line.

Every user error (bad file, impossible parameter) ends in a one-line message and
exit code 2, never a traceback.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.markup import escape

from socbounds import defaults
from socbounds.errors import SocboundsError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from socbounds.cell.parameters import CellParameters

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
    panasonic = "panasonic"
    all = "all"


def _cell(name: str) -> CellParameters:
    """A built-in parameter set by name, or a cell file (``cell.json``)."""
    from socbounds.cell.parameters import CellParameters

    if name.lower().endswith(".json") or Path(name).is_file():
        from socbounds.interop.bpx import is_bpx_file

        if is_bpx_file(name):
            return CellParameters.from_bpx(name)
        return CellParameters.load(name)
    return CellParameters.from_name(name)


@contextmanager
def _notes() -> Iterator[None]:
    """Print the readers' stated conversions (``TelemetryWarning``) as ``note: ...`` lines,
    and a cell the model does not represent well (``ModelWarning``) as ``warning: ...``."""
    import warnings

    from socbounds.errors import ModelWarning
    from socbounds.signals.notices import TelemetryWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", TelemetryWarning)
        warnings.simplefilter("once", ModelWarning)
        yield
    for warning in caught:
        if issubclass(warning.category, TelemetryWarning):
            console.print(f"note: {escape(str(warning.message))}", highlight=False,
                          soft_wrap=True)
        elif issubclass(warning.category, ModelWarning):
            console.print(f"warning: {escape(str(warning.message))}", highlight=False,
                          soft_wrap=True)
        else:
            warnings.warn_explicit(warning.message, warning.category, warning.filename,
                                   warning.lineno)


def _cell_uncertainty(name: str) -> object | None:
    """The uncertainty model stored in a fitted cell file, if any."""
    if not (name.lower().endswith(".json") or Path(name).is_file()):
        return None
    from socbounds.interop.bpx import is_bpx_file

    if is_bpx_file(name):
        return None
    from socbounds.cell.serialization import read_cell_file
    from socbounds.studies.fitting.uncertainty import UncertaintyModel

    section = read_cell_file(name).sections.get("uncertainty")
    return None if section is None else UncertaintyModel.from_dict(section)


def _check_output(path: Path, option: str, suffixes: tuple[str, ...] | None) -> None:
    """Refuse, before any work, an output path that cannot be written as asked
    (``suffixes`` None: any name)."""
    if path.is_dir():
        raise SocboundsError(f"{option} {path} is a folder, not a file")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise SocboundsError(
            f"{option} {path}: the suffix must be one of {', '.join(suffixes)}"
        )
    if path.suffix.lower() == ".xlsx":
        import importlib.util

        if importlib.util.find_spec("openpyxl") is None:
            raise SocboundsError(f"{option} {path}: writing .xlsx needs openpyxl "
                                 "(pip install openpyxl); or use .csv or .parquet")
    _check_writable(path.parent if str(path.parent) else Path("."), path, option)


def _check_not_inputs(inputs: list[Path], outputs: dict[str, Path | None]) -> None:
    """Refuse, before any work, an output that is one of the input files (it would be
    overwritten before or while it is read)."""
    import os

    for option, path in outputs.items():
        if path is None:
            continue
        for source in inputs:
            same = (os.path.samefile(path, source) if path.exists() and source.exists()
                    else path.resolve() == source.resolve())  # samefile: hard links too
            if same:
                raise SocboundsError(f"{option} {path} is an input file: write it elsewhere")


def _check_distinct(outputs: dict[str, Path | None]) -> None:
    """Refuse, before any work, two outputs given the same path (the one written last
    would replace, or fail on, the other)."""
    given = [(option, path.resolve()) for option, path in outputs.items() if path is not None]
    for k, (option, path) in enumerate(given):
        for other, same in given[k + 1:]:
            if path == same:
                raise SocboundsError(f"{option} and {other} are the same path ({path}): give "
                                     "each its own")


def _check_folder(path: Path, option: str) -> None:
    """Refuse, before any work, an output folder that is a file or cannot be made."""
    if path.exists() and not path.is_dir():
        raise SocboundsError(f"{option} {path} is a file, not a folder")
    _check_writable(path, path, option)


def _check_writable(parent: Path, path: Path, option: str) -> None:
    """Refuse ``path`` when its nearest existing ancestor from ``parent`` up is not a
    writable folder."""
    existing = parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as exc:
        raise SocboundsError(f"{option} {path}: cannot write into {existing} "
                             f"({exc.strerror or exc})") from None


#: figure formats matplotlib writes
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")
#: rows per chunk of `estimate --checkpoint` by default
CHUNK_ROWS = 10000
#: table formats the commands write
TABLE_SUFFIXES = (".csv", ".parquet", ".pq", ".xlsx")


def _write_table(frame: object, path: Path) -> None:
    """CSV or Parquet via :func:`write_frame`; ``.xlsx`` as a real workbook (openpyxl)."""
    from socbounds.signals.io import write_frame

    if path.suffix.lower() == ".xlsx":
        try:
            frame.to_excel(path, index=False)  # type: ignore[attr-defined]
        except OSError as exc:
            raise SocboundsError(f"cannot write {path}: {exc}") from None
        return
    write_frame(frame, path)  # type: ignore[arg-type]


#: simulate refuses a run whose state history would need more than this [bytes]
SIMULATE_MEMORY_LIMIT = 4 * 2**30


def _save_plot(fig: Figure, path: Path) -> None:
    from socbounds.plotting import save_figure

    save_figure(fig, path)
    console.print(escape(f"wrote {path}"))


@app.command()
def simulate(
    profile: Annotated[str, typer.Option(help="pulse, a drive cycle (see `cycles`) or a CSV")] =
    "pulse",
    soc0: Annotated[float, typer.Option(help="initial paper SOC (bulk anode stoichiometry)")] =
    defaults.PLANT_SOC0,
    out: Annotated[Path, typer.Option(help="output table (.csv, .parquet or .xlsx)")] = Path(
        "truth.csv"),
    plot: Annotated[Path | None, typer.Option(
        help="also write a figure (.png, .pdf, .svg or .jpg)")] = None,
    repeats: Annotated[int, typer.Option(help="repeat the profile")] = 1,
    rest: Annotated[float, typer.Option(help="trailing rest [s]")] = 0.0,
    net_fraction: Annotated[float | None, typer.Option(
        help="rescale so the profile removes this fraction of capacity net (authors: 0.4)")] = None,
    sign: Annotated[Sign | None, typer.Option(
        help="what a positive current in a profile file means (default: the format's "
             "convention, else discharge)")] = None,
    noise: Annotated[float, typer.Option(help="std of voltage noise [V] for the "
                                              "'Measured voltage [V]' column")] = 0.0,
    seed: Annotated[int, typer.Option(help="noise seed", min=0)] = defaults.SEED,
    stop_at_cutoff: Annotated[bool, typer.Option(help="stop at the voltage cut-offs")] = False,
    cell: Annotated[str, typer.Option(help="parameter set")] = "Perez2015",
    n_radial: Annotated[int, typer.Option(help="shells per particle")] = defaults.PLANT_N_RADIAL,
) -> None:
    """Simulate the full SPM plant over a current profile."""
    from socbounds.drivecycles.catalogue import profile_from_spec
    from socbounds.plant import simulate as run

    if not noise >= 0:
        raise SocboundsError(f"--noise must be a non-negative number of volts, got {noise}")
    if repeats < 1:
        raise SocboundsError(f"--repeats must be a whole number >= 1, got {repeats}")
    if not 0.0 <= rest < float("inf"):
        raise SocboundsError(f"--rest must be a finite number of seconds >= 0, got {rest:g}")
    _check_output(out, "--out", TABLE_SUFFIXES)
    if plot is not None:
        _check_output(plot, "--plot", PLOT_SUFFIXES)
    _check_not_inputs([Path(profile)], {"--out": out, "--plot": plot})
    params = _cell(cell)
    once = profile_from_spec(profile, params, repeats=1, rest=0.0,
                             sign=None if sign is None else sign.value,
                             net_fraction=net_fraction)
    # the plant keeps every state (2 n_radial shells) and the outputs per sample
    samples = len(once.time) * repeats + max(rest, 0.0)
    need = samples * 8 * (4 * n_radial + 40)
    if need > SIMULATE_MEMORY_LIMIT:
        raise SocboundsError(
            f"--repeats {repeats}, --rest {rest:g}, --n-radial {n_radial}: about "
            f"{samples:.3g} samples, {need / 2**30:.1f} GiB of results (limit "
            f"{SIMULATE_MEMORY_LIMIT / 2**30:.0f} GiB); use fewer repeats, a shorter rest or "
            "fewer shells"
        )
    with _notes():
        prof = profile_from_spec(profile, params, repeats=repeats, rest=rest,
                                 sign=None if sign is None else sign.value,
                                 net_fraction=net_fraction)
    result = run(params, prof, soc0, n_radial=n_radial, stop_at_cutoff=stop_at_cutoff)
    frame = result.to_frame()
    if noise > 0:
        frame["Measured voltage [V]"] = result.measure(noise_std=noise, seed=seed).voltage
    _write_table(frame, out)
    console.print(escape(f"wrote {out} ({len(result)} samples)"))
    if result.stop_reason:
        console.print(escape(f"stopped: {result.stop_reason}"))
    if plot is not None:
        _save_plot(result.plot(), plot)


@app.command()
def estimate(
    telemetry: Annotated[Path, typer.Argument(
        help="CSV, Parquet or MATLAB .mat file with time, current and voltage")],
    soc0: Annotated[float | None, typer.Option(
        help="observer initial paper SOC (default 0.3, the paper's)")] = None,
    cell_soc0: Annotated[float | None, typer.Option(
        help="observer initial cell SOC (0..1), instead of --soc0")] = None,
    from_readings: Annotated[bool, typer.Option(
        help="start the observer from the first readings, instead of --soc0 (the start "
             "is flagged RECOVERING; docs/faults.md)")] = False,
    out: Annotated[Path, typer.Option(help="output table (.csv, .parquet or .xlsx)")] = Path(
        "estimate.csv"
    ),
    plot: Annotated[Path | None, typer.Option(
        help="also write a figure (.png, .pdf, .svg or .jpg)")] = None,
    mode: Annotated[Mode, typer.Option(help="interval form")] = Mode.paper,
    lam: Annotated[float | None, typer.Option(
        help="backstepping damping lambda < 0 (default: the fitted cell's, else -5); a "
             "larger |lambda| forgets a wrong start sooner and passes more voltage noise "
             "into the SOC (docs/faults.md)")] = None,
    sign: Annotated[Sign | None, typer.Option(
        help="what a positive current in the file means (default: the format's convention, "
             "else discharge; docs/telemetry.md)")] = None,
    time_column: Annotated[str | None, typer.Option(help="the time column")] = None,
    current_column: Annotated[str | None, typer.Option(help="the current column")] = None,
    voltage_column: Annotated[str | None, typer.Option(help="the voltage column")] = None,
    time_unit: Annotated[str | None, typer.Option(
        help="unit of the time column (s, ms, min, h, h:mm:ss), overriding its name")] = None,
    current_unit: Annotated[str | None, typer.Option(
        help="unit of the current column (A, mA, uA), overriding its name")] = None,
    voltage_unit: Annotated[str | None, typer.Option(
        help="unit of the voltage column (V, mV), overriding its name")] = None,
    cell: Annotated[str, typer.Option(
        help="parameter set, a cell file written by `socbounds fit`, or a BPX file")] =
    "Perez2015",
    report: Annotated[Path | None, typer.Option(help="also write an interactive page (HTML)")]
    = None,
    counted_from: Annotated[float | None, typer.Option(
        help="cell SOC at the record's start: add a coulomb-counted reference (the file's "
             "charge counter, else the current, against the charge of the cell-SOC window), "
             "scored on the page")] = None,
    noise: Annotated[float | None, typer.Option(
        help="certified mode: voltage noise std [V] (default 2 mV)")] = None,
    voltage_offset: Annotated[float | None, typer.Option(
        help="certified mode: bound on the voltage sensor's offset [V]")] = None,
    voltage_gain: Annotated[float | None, typer.Option(
        help="certified mode: bound on the voltage sensor's relative gain error")] = None,
    current_offset: Annotated[float | None, typer.Option(
        help="certified mode: bound on the current sensor's offset [A]")] = None,
    current_averaged: Annotated[bool | None, typer.Option(
        "--current-averaged/--current-instantaneous",
        help="certified mode: each current sample is its interval's average")] = None,
    checkpoint: Annotated[Path | None, typer.Option(
        help="process the file in chunks (constant memory) and keep the state here; "
             "run the same command again after an interruption to resume")] = None,
    chunk: Annotated[int | None, typer.Option(
        help="rows per chunk with --checkpoint (default 10000)")] = None,
) -> None:
    """Estimate SOC with an interval from measured current and voltage.

    ``--mode certified`` bounds the true SOC under an explicit uncertainty model
    (docs/certified-bounds.md); its sensor options apply to that mode only. With a
    fitted cell file, the observer gain is the fit's and, in certified mode, the
    uncertainty model is the fit's (parameter intervals, OCV-fit residual, sensor
    accuracy; the initial state anywhere in the cell-SOC window).
    """
    import numpy as np

    from socbounds.cell.reduced import ReducedModel
    from socbounds.estimation.estimate import estimate as run
    from socbounds.signals.measurement import Measurement
    from socbounds.studies.report import SETTINGS_ATTR, estimate_settings

    if counted_from is not None and not 0.0 <= counted_from <= 1.0:
        raise SocboundsError(f"--counted-from is a cell SOC in [0, 1], got {counted_from:g}")
    if sum((soc0 is not None, cell_soc0 is not None, from_readings)) > 1:
        raise SocboundsError("--soc0, --cell-soc0 and --from-readings all set the initial "
                             "state: give one")
    if cell_soc0 is not None and not 0.0 < cell_soc0 < 1.0:
        raise SocboundsError(f"--cell-soc0 must lie in (0, 1), got {cell_soc0:g}")
    _check_output(out, "--out", (".csv",) if checkpoint is not None else TABLE_SUFFIXES)
    if plot is not None:
        _check_output(plot, "--plot", PLOT_SUFFIXES)
    if report is not None:
        _check_output(report, "--report", (".html", ".htm"))
    _check_not_inputs([telemetry], {"--out": out, "--plot": plot, "--report": report,
                                    "--checkpoint": checkpoint})
    if chunk is not None and checkpoint is None:
        raise SocboundsError("--chunk applies with --checkpoint (a file read whole is not "
                             "chunked): add --checkpoint CKPT, or drop --chunk")
    chunk = CHUNK_ROWS if chunk is None else chunk
    if checkpoint is not None:
        if plot is not None or report is not None or counted_from is not None:
            raise SocboundsError("--plot, --report and --counted-from need the whole record "
                                 "in memory: not with --checkpoint")
        if chunk < 2:
            raise SocboundsError(f"--chunk must be a whole number >= 2, got {chunk}")
        _check_output(checkpoint, "--checkpoint", None)
        if telemetry.suffix.lower() == ".mat":
            raise SocboundsError("--checkpoint reads text tables and Parquet in chunks, not "
                                 ".mat: run without --checkpoint (a .mat file is read whole)")
    params = _cell(cell)
    units = {"time": time_unit, "current": current_unit, "voltage": voltage_unit}
    if cell_soc0 is not None:
        soc0 = float(ReducedModel(params).paper_soc(np.array(cell_soc0)))
    elif soc0 is None:
        soc0 = defaults.OBSERVER_SOC0
    uncertainty = _cell_uncertainty(cell)
    options: dict[str, object] = {"soc0": soc0}
    if uncertainty is not None:
        from socbounds.studies.fitting.uncertainty import estimate_options

        start = (cell_soc0 if cell_soc0 is not None
                 else float(ReducedModel(params).cell_soc(np.array(soc0))))
        fitted = estimate_options(uncertainty, params, cell_soc0=start)  # type: ignore[arg-type]
        options["lam"] = fitted.pop("lam")
        if mode is Mode.certified:
            options.update(fitted)
    if from_readings:
        options["soc0"] = None
    if lam is not None:
        options["lam"] = lam
    options.setdefault("lam", defaults.LAMBDA)
    sensors = {"noise_std": noise, "voltage_offset": voltage_offset, "voltage_gain": voltage_gain,
               "current_offset": current_offset, "current_averaged": current_averaged}
    options.update({k: v for k, v in sensors.items() if v is not None})
    # the observer's settings checked before the file is read (a long file is work)
    from socbounds.estimation.streaming import IntervalObserver

    IntervalObserver(params, mode=mode.value, **options)  # type: ignore[arg-type]
    meas = None
    if checkpoint is None:
        with _notes():
            meas = Measurement.from_file(
                telemetry, sign=None if sign is None else sign.value, time_column=time_column,
                current_column=current_column, voltage_column=voltage_column, cell=params,
                units={k: v for k, v in units.items() if v is not None})
    if meas is None:
        from socbounds.estimation.chunked import run_chunked

        options["mode"] = mode.value
        columns = {"time": time_column, "current": current_column, "voltage": voltage_column}
        with console.status("estimating in chunks ..."), _notes():
            done = run_chunked(params, telemetry, out, checkpoint,  # type: ignore[arg-type]
                               chunk=chunk, options=options,
                               sign=None if sign is None else sign.value, columns=columns,
                               units={k: v for k, v in units.items() if v is not None})
        resumed = f", resumed at row {done.resumed_at}" if done.resumed_at else ""
        console.print(escape(f"wrote {out} ({done.rows} samples, {done.warned} with a "
                             f"warning flag{resumed})"), highlight=False)
        f = done.final
        console.print(escape(f"final paper SOC {f['soc']:.4f} in [{f['soc_lower']:.4f}, "
                             f"{f['soc_upper']:.4f}]"), highlight=False)
        console.print(escape(f"final cell SOC {f['cell_soc']:.4f} in "
                             f"[{f['cell_soc_lower']:.4f}, {f['cell_soc_upper']:.4f}]"),
                      highlight=False)
        return
    with _notes():
        est = run(params, meas, mode=mode.value, **options)  # type: ignore[call-overload]
    frame = est.to_frame()
    settings = estimate_settings(est, cell, soc0="from the readings" if from_readings else soc0,
                                 telemetry=str(telemetry))
    temperature = None
    if meas.temperature is not None:  # kept beside the estimate, drawn on its page
        frame["Temperature [K]"] = meas.temperature
        temperature = ("Temperature [K]", meas.temperature)
    reference = None
    if counted_from is not None:
        capacity = ReducedModel(params).capacity_window()  # the charge of the cell-SOC scale
        reference = meas.counted_soc(counted_from, capacity)
        beyond = np.flatnonzero((reference < -0.01) | (reference > 1.01))
        if beyond.size:  # a wrong start, or another cell's capacity: said, not scored away
            from socbounds.signals.notices import notice

            k = int(beyond[0])
            with _notes():
                notice(f"the coulomb-counted reference leaves the cell-SOC window [0, 1] at "
                       f"sample {k} ({float(reference[k]):.3f}): --counted-from "
                       f"{counted_from:g} is not where the record started, or the cell's "
                       f"{capacity:.4g} Ah is not this cell's (--cell)")
        frame["Reference cell SOC"] = reference
        settings["reference"] = (f"coulomb-counted from cell SOC {counted_from:g} against "
                                 f"{capacity:.4g} Ah")
    frame.attrs[SETTINGS_ATTR] = settings  # kept by Parquet, read back by `socbounds report`
    _write_table(frame, out)
    from socbounds.estimation.flags import WARNINGS

    warned = int(((est.flags & int(WARNINGS)) != 0).sum())
    console.print(escape(f"wrote {out} ({len(est)} samples, {warned} with a warning flag)"),
                  highlight=False)
    console.print(escape(f"final paper SOC {est.soc[-1]:.4f} in [{est.soc_lower[-1]:.4f}, "
                         f"{est.soc_upper[-1]:.4f}]; ranking: "
                         f"{' > '.join(est.ranking().index)}"), highlight=False)
    console.print(escape(f"final cell SOC {est.cell_soc[-1]:.4f} in "
                         f"[{est.cell_soc_lower[-1]:.4f}, {est.cell_soc_upper[-1]:.4f}]"),
                  highlight=False)
    if plot is not None:
        _save_plot(est.plot(), plot)
    if report is not None:
        from socbounds.studies.report import estimate_report

        page = estimate_report(est, reference, settings=settings,
                               soc="paper" if reference is None else "cell",
                               reference_name="coulomb-counted reference",
                               temperature=temperature)
        console.print(escape(f"wrote {page.write(report)}"))


class SocKind(StrEnum):
    paper = "paper"
    cell = "cell"


@app.command("report")
def report_command(
    result: Annotated[Path, typer.Argument(help="an estimate written by `socbounds estimate` "
                                                "(.csv or .parquet)")],
    out: Annotated[Path, typer.Option(help="the page (HTML)")] = Path("report.html"),
    truth: Annotated[Path | None, typer.Option(
        help="true or reference SOC: a table with the time and a 'Paper SOC' or 'Cell SOC' "
             "column (e.g. from `socbounds simulate`)")] = None,
    soc: Annotated[SocKind | None, typer.Option(
        help="which SOC to show and score (default: that of the file's reference column, "
             "else paper)")] = None,
) -> None:
    """An interactive HTML page of an estimate: one file that works offline.

    Linked, zoomable panels of SOC with its interval (and the truth when known), the
    error, voltage, current, sensitivities and flags; settings and metrics on top.
    """
    from socbounds.studies.report import estimate_report, read_estimate, reference_kind

    _check_output(out, "--out", (".html", ".htm"))
    _check_not_inputs([result, *([truth] if truth is not None else [])], {"--out": out})
    frame = read_estimate(result)
    kind = soc.value if soc is not None else ("paper" if truth else reference_kind(frame))
    page = estimate_report(frame, truth, soc=kind, source=str(result),
                           title=f"Interval SOC estimate: {result.name}",
                           reference_name="truth" if truth is not None else "reference")
    console.print(escape(f"wrote {page.write(out)}"))


@app.command()
def fit(
    ocv: Annotated[Path, typer.Option(help="low-rate (C/20) OCV test: CSV, Parquet or .mat")],
    pulses: Annotated[list[Path], typer.Option(
        help="pulse (HPPC) test; repeat for the files of one test, joined on timestamps")],
    out: Annotated[Path, typer.Option(help="cell file to write")] = Path("cell.json"),
    check: Annotated[Path | None, typer.Option(
        help="a discharge from full (1C), simulated as an unfitted check")] = None,
    plot: Annotated[Path | None, typer.Option(help="write the fit's figures into this folder")]
    = None,
    sign: Annotated[Sign, typer.Option(help="what a positive current in the files means")] =
    Sign.discharge,
    name: Annotated[str, typer.Option(help="name of the fitted cell")] = "fitted",
    pulses_start_soc: Annotated[float, typer.Option(
        help="cell SOC at the start of the pulse test")] = 1.0,
    v_min: Annotated[float, typer.Option(help="lower voltage limit (0 % cell SOC) [V]")] = 2.5,
    v_max: Annotated[float, typer.Option(help="upper voltage limit (100 % cell SOC) [V]")] =
    4.2,
    report: Annotated[Path | None, typer.Option(help="also write an interactive page (HTML)")]
    = None,
) -> None:
    """Fit an SPM to a cell's own tests (OCV, pulses) and write it as a cell file.

    Starting points: graphite (Chen 2020) and NCA (Kim 2011) OCPs; the tests start from
    a full charge (CC-CV to --v-max).
    """
    from socbounds.signals.join import join_records
    from socbounds.signals.measurement import Measurement
    from socbounds.studies.fitting import default_template, fit_cell

    def read(path: Path) -> Measurement:
        return Measurement.from_file(path, sign=sign.value)

    _check_output(out, "--out", (".json",))
    if report is not None:
        _check_output(report, "--report", (".html", ".htm"))
    if plot is not None:
        _check_folder(plot, "--plot")
    _check_not_inputs([ocv, *pulses, *([check] if check is not None else [])],
                      {"--out": out, "--report": report, "--plot": plot})
    _check_distinct({"--out": out, "--report": report, "--plot": plot})
    with _notes(), console.status("fitting ..."):
        template = default_template(name=name).replace(V_min=v_min, V_max=v_max)
        result = fit_cell(read(ocv), join_records([read(p) for p in pulses]),
                          check=read(check) if check is not None else None, name=name,
                          template=template, pulses_start_soc=pulses_start_soc, plot_dir=plot)
    result.save(out)
    console.print(escape(f"wrote {out}"))
    if report is not None:
        from socbounds.studies.report import cell_fit_report

        sources = {"OCV test": ocv, **{f"pulse test ({k + 1})": p for k, p in enumerate(pulses)},
                   **({"check": check} if check is not None else {})}
        console.print(escape(f"wrote {cell_fit_report(result, sources=sources).write(report)}"))
    typer.echo(fit_summary(result.report))


def fit_summary(report: dict[str, object]) -> str:
    """A few lines: residual RMS per test, each parameter with its interval."""
    from socbounds.studies.fitting.report import summary_text

    return summary_text(report)


@app.command()
def reproduce(
    experiment: Annotated[Experiment, typer.Argument(help="which experiment")] = Experiment.all,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("results"),
    mode: Annotated[Mode, typer.Option(help="interval form")] = Mode.paper,
    report: Annotated[Path | None, typer.Option(
        help="also write an interactive page (HTML); with `all`, one per study beside it "
             "and this one links to them")] = None,
) -> None:
    """Reproduce the paper's experiments: figures, metrics.json and a markdown table.

    Beyond the paper: ``measured`` runs the estimator on the paper's measured cell
    voltage (needs the reference data), ``mismatch`` on a PyBaMM DFN of the cell
    (needs PyBaMM), ``panasonic`` fits a real cell (Panasonic 18650PF) to its own tests
    and estimates its SOC on six drive cycles (needs the reference data). ``all`` runs
    everything available.
    """
    from socbounds.studies.reproduce import reproduce_all, reproduce_one

    _check_folder(out, "--out")
    if report is not None:
        _check_output(report, "--report", (".html", ".htm"))
    if experiment is Experiment.all:
        def report_done(name: str, paths: dict[str, Path] | None, reason: str | None) -> None:
            if paths is None:
                console.print(f"{name}: skipped: {escape(str(reason))}")
            else:
                console.print(escape(f"{name}: wrote " + ", ".join(str(p) for p in paths.values())))

        with console.status("reproducing ..."):
            done, summary = reproduce_all(out, mode.value, report_done, report=report)
        console.print(escape(f"wrote {summary}"))
        if report is not None:
            console.print(escape(f"wrote {report}"))
    else:
        done = []
        with console.status(f"reproducing {experiment.value} ..."):
            paths = reproduce_one(experiment.value, mode.value, out, done, report=report)
        written = ", ".join(str(p) for p in paths.values())
        console.print(escape(f"{experiment.value}: wrote {written}"))
    for exp in done:
        typer.echo(json.dumps({exp.name: {k: exp.metrics[k] for k in (
            "soc_within_1pct_s", "voltage_within_3mV_s", "coverage", "rank")}}))


@app.command()
def validate(
    out: Annotated[Path, typer.Option(help="output folder")] = Path("validation"),
    condition: Annotated[list[str] | None, typer.Option(
        help="run only this condition (repeatable); default the whole matrix")] = None,
    ci: Annotated[bool, typer.Option(help="the CI subset: one trial per group")] = False,
    trials: Annotated[int | None, typer.Option(help="at most this many trials per condition")]
    = None,
    hull_samples: Annotated[int, typer.Option(help="random realisations in the sampled hull")]
    = 64,
    burn_in: Annotated[float, typer.Option(help="score from this time on [s]")] =
    defaults.BURN_IN,
    seed: Annotated[int, typer.Option(help="seed", min=0)] = defaults.SEED,
    report: Annotated[Path | None, typer.Option(help="also write an interactive page (HTML)")]
    = None,
    list_conditions: Annotated[bool, typer.Option("--list", help="list the conditions")] = False,
    calibrate: Annotated[bool, typer.Option(
        help="instead: calibrate the model-error band against PyBaMM's DFN")] = False,
) -> None:
    """Monte Carlo coverage study over the condition matrix: do the intervals hold the truth?"""
    from socbounds.studies import validation as va

    ignored = [option for option, given in (
        ("--condition", bool(condition)), ("--trials", trials is not None),
        ("--report", report is not None)) if given]
    if calibrate and ignored:
        raise SocboundsError(f"--calibrate runs its own DFN conditions: {', '.join(ignored)} "
                             "do not apply to it")
    if ci and (condition or trials is not None):
        raise SocboundsError("--ci runs its own subset, one trial per group: give --ci or "
                             "--condition / --trials")
    if calibrate:
        _check_folder(out, "--out")
        with console.status("calibrating the model-error band against the DFN ..."):
            calibration = va.calibrate_model_error()
        out.mkdir(parents=True, exist_ok=True)
        (out / "calibration.json").write_text(json.dumps(calibration, indent=2) + "\n")
        console.print(escape(f"wrote {out / 'calibration.json'}"))
        typer.echo(json.dumps({k: calibration[k] for k in (
            "resistance_needed_ohm", "resistance_in_use_ohm", "max_abs_error_V")}))
        return
    if list_conditions:
        for c in va.MATRIX:
            typer.echo(f"{c.name} [{c.group}, {c.trials} trials]: {c.describe()}")
        return
    if trials is not None and trials < 1:
        raise SocboundsError(f"--trials must be a whole number >= 1, got {trials}")
    if not 0.0 <= burn_in < float("inf"):
        raise SocboundsError(f"--burn-in must be a finite number of seconds >= 0, got "
                             f"{burn_in:g}")
    _check_folder(out, "--out")
    if report is not None:
        _check_output(report, "--report", (".html", ".htm"))
    names = list(va.CI_SUBSET) if ci else (condition or None)
    chosen = va.select(names, 1 if ci else trials)
    with console.status("validating ...") as status:
        result = va.run_validation(
            chosen, burn_in=burn_in, seed=seed, hull_samples=hull_samples,
            progress=lambda name, k: status.update(f"validating: {name}, trial {k}"),
        )
    paths = va.write_validation(result, out)
    if report is not None:
        from socbounds.studies.report import validation_report

        paths["report"] = validation_report(result.to_json()).write(report)
    console.print(escape(f"wrote {', '.join(str(p) for p in paths.values())}"))
    typer.echo(va.validation_table(result))


@app.command()
def cycles() -> None:
    """List the drive cycles that ship with socbounds."""
    from rich.table import Table

    from socbounds.drivecycles import catalogue

    table = Table("name", "duration [s]", "distance [mi]", "max speed [mph]", "source")
    for name, meta in catalogue.cycle_metadata().items():
        table.add_row(name, f"{meta.duration_s:.0f}", f"{meta.distance_mi:.2f}",
                      f"{meta.max_speed_mph:.1f}", escape(meta.source))
    Console().print(table)


@app.command()
def bench(
    json_out: Annotated[Path | None, typer.Option("--json", help="write the report (JSON)")] =
    None,
    table: Annotated[Path | None, typer.Option(help="write the table (markdown)")] = None,
    quick: Annotated[bool, typer.Option(help="short form: 10 min profile, fewer repeats")] =
    False,
) -> None:
    """Speed, as ratios against PyBaMM's SPM run as its users run a drive cycle."""
    from socbounds.studies.bench import bench_table, run_bench

    for path, option, suffixes in ((json_out, "--json", (".json",)),
                                   (table, "--table", (".md", ".markdown", ".txt"))):
        if path is not None:
            _check_output(path, option, suffixes)
    with console.status("benchmarking ..."):
        report = run_bench(quick=quick)
    text = bench_table(report)
    for path, content in ((json_out, json.dumps(report, indent=2) + "\n"), (table, text)):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(content)
            console.print(escape(f"wrote {path}"))
    typer.echo(text)


#: a LocalCluster beyond this many workers (one thread each) is a typing slip
MAX_WORKERS = 512


@app.command()
def fleet(
    telemetry: Annotated[Path, typer.Argument(
        help="Parquet dataset partitioned by cell (cell_id=... folders or a file per cell)")],
    out: Annotated[Path, typer.Option(help="results dataset (Parquet, cell_id=... folders)")] =
    Path("fleet-results"),
    scheduler: Annotated[str | None, typer.Option(
        help="Dask scheduler address (tcp://host:8786); default a LocalCluster")] = None,
    workers: Annotated[int, typer.Option(
        help="LocalCluster workers (1 thread each); 0: in this process, no Dask")] = 2,
    soc0: Annotated[float, typer.Option(help="observer initial paper SOC")] =
    defaults.OBSERVER_SOC0,
    from_readings: Annotated[bool, typer.Option(
        help="start every cell's observer from its first readings, instead of --soc0")] = False,
    mode: Annotated[Mode, typer.Option(help="interval form")] = Mode.paper,
    cell: Annotated[str, typer.Option(help="parameter set or cell file")] = "Perez2015",
    timeout: Annotated[float, typer.Option(help="seconds to wait for --scheduler")] = 10.0,
) -> None:
    """Estimate every cell of a fleet's telemetry, on Dask (dask.distributed)."""
    from socbounds.studies.fleet import run_fleet

    if from_readings and soc0 != defaults.OBSERVER_SOC0:
        raise SocboundsError("--soc0 and --from-readings both set the observer's start: "
                             "give one")
    if not 0.0 < soc0 < 1.0:  # before the results folder is touched
        raise SocboundsError(f"--soc0 (observer initial paper SOC) must lie in (0, 1), got "
                             f"{soc0:g}")
    if not 0 <= workers <= MAX_WORKERS:
        raise SocboundsError(f"--workers must be a whole number from 0 to {MAX_WORKERS}, got "
                             f"{workers} (or give --scheduler for a cluster)")
    with _notes():  # run_fleet says what it warns of once, before the cells run
        run = run_fleet(telemetry, out, _cell(cell), scheduler=scheduler, workers=workers,
                        connect_timeout=timeout, soc0=None if from_readings else soc0,
                        mode=mode.value)
    console.print(escape(f"wrote {out} ({len(run.cells)} cells, {run.samples} samples in "
                         f"{run.seconds:.1f} s, {run.startup:.1f} s of it starting up: "
                         f"{run.throughput:.3g} cell-samples/s, {run.where})"))


@app.command("fleet-demo")
def fleet_demo(
    out: Annotated[Path, typer.Option(help="telemetry dataset to write")] = Path("fleet"),
    cells: Annotated[int, typer.Option(help="number of cells")] = 8,
    seed: Annotated[int, typer.Option(help="seed of the profiles, states and noise",
                                      min=0)] =
    defaults.SEED,
    duration: Annotated[float, typer.Option(help="record length per cell [s]")] = 1200.0,
) -> None:
    """Write a synthetic fleet: each cell its own profile, initial state and noise."""
    from socbounds.studies.fleet import write_demo_fleet

    meta = write_demo_fleet(out, cells, seed=seed, duration=duration, progress=True)
    samples = sum(c["samples"] for c in meta["per_cell"].values())
    console.print(escape(f"wrote {out} ({cells} cells, {samples} samples)"))


def main() -> None:
    """Entry point of the console script: user errors become one-line messages."""
    try:
        app()
    except SocboundsError as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False, soft_wrap=True)
        raise SystemExit(2) from None
