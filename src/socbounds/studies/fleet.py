"""``socbounds fleet``: a fleet's telemetry estimated cell by cell, on Dask or in process.

Telemetry is a Parquet dataset partitioned by cell: either one ``cell_id=<id>/``
folder per cell (hive partitioning, e.g. written by
``DataFrame.to_parquet(path, partition_cols=["cell_id"])``; a cell's folder may be
partitioned further, ``cell_id=<id>/day=<d>/``, its files read in the natural order of
their paths), or one ``.parquet`` (``.pq``) file per cell holding a ``cell_id`` column.
Each file has the columns ``Time [s]``, ``Current [A]`` and ``Voltage [V]`` (current
positive on discharge), the rows in increasing time.

Each partition is one task: read, check, :func:`~socbounds.estimate` (the same
function as :func:`~socbounds.estimation.fleet.estimate_fleet` runs on one machine,
so the results are identical), write ``RESULTS/cell_id=<id>/part-0.parquet`` with the
columns of :meth:`Estimate.to_frame`. Tasks run on a Dask ``LocalCluster`` (one
thread per worker, BLAS pinned to one thread in every task) or on any scheduler
given by its address; the workers read and write the paths themselves, so on a
real cluster TELEMETRY and RESULTS must be on storage every worker sees.

:func:`write_demo_fleet` writes a synthetic fleet (``socbounds fleet-demo``).
"""

from __future__ import annotations

import contextlib
import json
import logging
import re
import time
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.checks import whole_number
from socbounds.errors import InputError, ModelWarning, ParameterError, first_line
from socbounds.signals.fleet import CELL_COLUMN, SIGNAL_COLUMNS, FleetMeasurement, cell_ids_of
from socbounds.signals.io import PARQUET_SUFFIXES

if TYPE_CHECKING:
    import pandas as pd

    from socbounds.signals.measurement import Measurement

#: seconds to wait for a scheduler given by its address
CONNECT_TIMEOUT = 10.0
#: the results' file in each cell's folder
RESULT_FILE = "part-0.parquet"
#: the demo's per-cell record length [s]
DEMO_DURATION = 1200.0


@dataclass(frozen=True)
class Partition:
    """One cell's telemetry: its files and, for a ``cell_id=`` folder, the cell's id."""

    files: tuple[Path, ...]
    cell_id: str | None = None

    @property
    def label(self) -> str:
        """The cell's ``cell_id=`` folder (above any further partitions), or its file."""
        if self.cell_id is None:
            return str(self.files[0])
        folder = next((p for p in self.files[0].parents
                       if p.name.startswith(CELL_COLUMN + "=")), self.files[0].parent)
        return str(folder)


@dataclass(frozen=True)
class FleetRun:
    """What a fleet run did: per-cell summaries, wall time and where it ran."""

    cells: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0
    where: str = "in process"
    startup: float = 0.0

    @property
    def samples(self) -> int:
        return int(sum(c["samples"] for c in self.cells))

    @property
    def throughput(self) -> float:
        """Cell-samples per second of wall time, reading and writing included (start-up not)."""
        busy = self.seconds - self.startup
        return self.samples / busy if busy > 0 else float("nan")


# -- the telemetry dataset --------------------------------------------------------------


def find_partitions(root: str | Path) -> list[Partition]:
    """The partitions of a telemetry dataset, in id / file-name order.

    Raises
    ------
    InputError
        When ``root`` is missing or holds no Parquet files, or a ``cell_id=`` folder
        holds none (a cell is never left out without a word).
    """
    root = Path(root)
    if not root.exists():
        raise InputError(f"no such telemetry dataset: {root}")
    root = root.resolve()  # workers on other hosts or in other folders see the same paths
    if root.is_file():
        return [Partition((root,))]
    parts: list[Partition] = []
    folders = sorted(p for p in root.iterdir() if p.is_dir() and not _hidden(p))
    for folder in folders:
        if folder.name.startswith(CELL_COLUMN + "="):
            parts.append(Partition(_cell_files(folder), folder.name.split("=", 1)[1]))
    parts += [Partition((f,)) for f in sorted(root.iterdir()) if _is_parquet(f)]
    if not parts:
        others = ", ".join(f.name for f in folders[:3])
        hint = (f"; its folders ({others}{', ...' if len(folders) > 3 else ''}) are not "
                "cell_id=... folders: partition the telemetry by cell_id first"
                if folders else "")
        raise InputError(f"{root}: empty telemetry dataset (no cell_id=... folders, no "
                         f".parquet or .pq files){hint}")
    return parts


def _cell_files(folder: Path) -> tuple[Path, ...]:
    """A ``cell_id=`` folder's Parquet files, in folders below it too (a dataset partitioned
    further: ``cell_id=a/day=1/part.0.parquet``), in natural order of their paths."""
    files = [f for f in folder.rglob("*") if _is_parquet(f)
             and not any(_hidden(Path(p)) for p in f.relative_to(folder).parts)]
    if not files:
        raise InputError(f"{folder}: a cell's folder without Parquet files (.parquet, .pq): "
                         "add the cell's telemetry or remove the folder")
    return tuple(sorted(files, key=lambda f: tuple(
        _natural(Path(p)) for p in f.relative_to(folder).parts)))


def _is_parquet(path: Path) -> bool:
    return path.suffix.lower() in PARQUET_SUFFIXES and path.is_file() and not _hidden(path)


def _natural(path: Path) -> tuple[tuple[int, int | str], ...]:
    """A file's name in natural order: ``part.2`` before ``part.10`` (as Dask numbers its
    parts), numbers before text in the same place."""
    return tuple((0, int(piece)) if piece.isdigit() else (1, piece)
                 for piece in re.split(r"(\d+)", path.name) if piece)


def _hidden(path: Path) -> bool:
    return path.name.startswith(("_", "."))


def _check_model(cell: CellParameters, settings: Mapping[str, Any]) -> None:
    """Warn here, once, where the cell lies outside what the model represents
    (:func:`~socbounds.estimation.settings.check_model_applies`; the tasks do not)."""
    from socbounds.cell.reduced import ReducedModel
    from socbounds.estimation.settings import check_model_applies

    check_model_applies(ReducedModel(cell), certified=settings.get("mode") == "certified")


def read_partition(part: Partition) -> FleetMeasurement:
    """One partition's telemetry as a one-cell fleet, checked.

    Raises
    ------
    InputError
        For an unreadable file, a missing column, no rows, times not increasing, or
        rows of another cell than the partition's (or of several cells in one file).
    """
    import pandas as pd

    frames = []
    for path in part.files:
        try:
            frame = pd.read_parquet(path)
        except (OSError, ValueError, ImportError) as exc:
            raise InputError(f"cannot read {path} as Parquet: {exc}") from None
        if CELL_COLUMN in frame.columns:
            ids = cell_ids_of(frame[CELL_COLUMN], str(path))
            frame[CELL_COLUMN] = ids
            expected = part.cell_id if part.cell_id is not None else (ids[0] if ids.size else None)
            other = np.flatnonzero(ids != expected)
            if other.size:
                k = int(other[0])
                if part.cell_id is not None:
                    raise InputError(f"{path}: row {k} is of cell {ids[k]!r}, unknown in the "
                                     f"partition of cell {part.cell_id!r}")
                raise InputError(f"{path}: holds cells {expected!r} and {ids[k]!r} (row {k}); "
                                 f"the telemetry is partitioned by cell: one file or "
                                 f"cell_id=... folder per cell")
        elif part.cell_id is not None:
            frame[CELL_COLUMN] = part.cell_id
        else:
            raise InputError(f"{path}: missing column(s) {[CELL_COLUMN]} (columns: "
                             f"{[str(c) for c in frame.columns]}); name the cell in a "
                             f"cell_id column or a cell_id=... folder")
        frames.append(frame)
    table = frames[0] if len(frames) == 1 else pd.concat(frames, ignore_index=True)
    fleet = FleetMeasurement.from_frame(table, what=part.label)
    if len(fleet) != 1:  # several files of one folder cannot disagree (checked above)
        raise InputError(f"{part.label}: holds {len(fleet)} cells, expected one")
    return fleet


def read_telemetry(root: str | Path) -> FleetMeasurement:
    """The whole telemetry dataset as one fleet (the single-machine path)."""
    found = find_partitions(root)
    parts = [read_partition(p) for p in found]
    ids = _check_unique([p.cell_ids[0] for p in parts], found)
    return FleetMeasurement(tuple(p.measurements[0] for p in parts), tuple(ids))


def _check_unique(ids: list[str], parts: list[Partition]) -> list[str]:
    seen: dict[str, str] = {}
    for cid, part in zip(ids, parts, strict=True):
        if cid in seen:
            raise InputError(f"cell {cid!r} appears in two partitions: {seen[cid]} and "
                             f"{part.label}")
        seen[cid] = part.label
    return ids


# -- one task ---------------------------------------------------------------------------


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """BLAS and the kernels over rows (:mod:`socbounds.threads`) limited to one thread
    while a task runs: a worker's thread is its core."""
    from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

    from socbounds.threads import one_thread

    with threadpool_limits(limits=1), one_thread():
        yield


def _check_plausible(meas: Measurement, cell: CellParameters, where: str) -> None:
    """The checks a file gets from ``socbounds estimate`` (a voltage in mV, a current in
    mA, a time span that does not fit the charge moved, an inverted current), for one
    cell of a fleet."""
    from socbounds.signals.plausibility import check_against_cell
    from socbounds.signals.sign import check_current_sign

    try:
        check_against_cell(meas.time, meas.current, meas.voltage, cell, where)
        check_current_sign(meas.current, meas.voltage, "discharge", where)
    except InputError as exc:
        raise InputError(f"{exc} (a fleet's telemetry is written in s, A and V, the "
                         "current positive on discharge: convert it before)") from None


def estimate_partition(
    part: Partition, cell: CellParameters, out: str | Path, settings: Mapping[str, Any]
) -> dict[str, Any]:
    """Read, estimate and write one partition; a summary of the cell comes back."""
    from socbounds.estimation.estimate import estimate

    start = time.perf_counter()
    with one_blas_thread():
        fleet = read_partition(part)
        cid, meas = next(iter(fleet))
        _check_plausible(meas, cell, f"cell {cid!r} ({part.label})")
        with warnings.catch_warnings():  # said once, by run_fleet, not per cell
            warnings.simplefilter("ignore", ModelWarning)
            est = estimate(cell, meas, **settings)
        frame = est.to_frame()
    folder = Path(out) / f"{CELL_COLUMN}={cid}"
    folder.mkdir(parents=True, exist_ok=True)
    try:
        frame.to_parquet(folder / RESULT_FILE, index=False)
    except OSError as exc:
        raise InputError(f"cannot write {folder / RESULT_FILE}: {exc}") from None
    return {"cell_id": cid, "partition": part.label, "samples": len(meas),
            "flagged": int(np.count_nonzero(est.flags)),
            "final_soc": float(est.soc[-1]), "final_width": float(est.soc_upper[-1]
                                                                  - est.soc_lower[-1]),
            "seconds": time.perf_counter() - start}


def read_results(out: str | Path) -> pd.DataFrame:
    """A results dataset as one long table (``cell_id`` first), cells in id order."""
    import pandas as pd

    out = Path(out)
    folders = sorted(p for p in out.glob(f"{CELL_COLUMN}=*") if (p / RESULT_FILE).is_file())
    if not folders:
        raise InputError(f"{out}: no results (no cell_id=.../{RESULT_FILE})")
    frames = []
    for folder in folders:
        frame = pd.read_parquet(folder / RESULT_FILE)
        frame.insert(0, CELL_COLUMN, folder.name.split("=", 1)[1])
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)


# -- the run ----------------------------------------------------------------------------


def run_fleet(
    telemetry: str | Path,
    out: str | Path,
    cell: CellParameters,
    *,
    scheduler: str | None = None,
    workers: int = 2,
    connect_timeout: float = CONNECT_TIMEOUT,
    progress: bool = True,
    **settings: Any,
) -> FleetRun:
    """Estimate every cell of a telemetry dataset and write the results dataset.

    Parameters
    ----------
    telemetry : str or Path
        The telemetry dataset (see the module's docstring).
    out : str or Path
        The results dataset (``cell_id=<id>/part-0.parquet``).
    cell : CellParameters
        The observer's cell model.
    scheduler : str, optional
        A Dask scheduler's address (``tcp://host:8786``); default a ``LocalCluster``.
    workers : int
        Worker processes of the ``LocalCluster`` (one thread each); 0 runs every
        partition in this process without Dask.
    connect_timeout : float
        Seconds to wait for ``scheduler``.
    progress : bool
        Show a progress bar (stderr).
    **settings
        Keywords of :func:`~socbounds.estimate` (``soc0``, ``mode``, ...).
    """
    if not (isinstance(workers, int) and workers >= 0):
        raise ParameterError(f"workers must be a whole number >= 0, got {workers!r}")
    if scheduler is not None and not (
            isinstance(connect_timeout, int | float) and not isinstance(connect_timeout, bool)
            and 0 < connect_timeout < np.inf):
        raise ParameterError(f"connect_timeout must be a positive number of seconds, got "
                             f"{connect_timeout!r}")
    parts = find_partitions(telemetry)
    _check_model(cell, settings)
    out = Path(out).resolve()
    source = Path(telemetry).resolve()
    if out == source or source in out.parents or out in source.parents:
        why = ("the results folder holds the telemetry: a dataset read from it would mix "
               "the two" if out in source.parents else
               "the results would overwrite the telemetry")
        raise ParameterError(f"the results {out} and the telemetry {source} must be separate "
                             f"folders ({why})")
    _output_folder(out, "results")
    start = time.perf_counter()
    startup = 0.0
    if scheduler is None and workers == 0:
        cells = [estimate_partition(p, cell, out, settings)
                 for p in _progress(parts, len(parts), progress)]
        where = "in process"
    else:
        with _client(scheduler, workers, connect_timeout) as client:
            startup = time.perf_counter() - start
            where = f"Dask scheduler {client.scheduler.address}" if scheduler else \
                f"Dask LocalCluster, {workers} worker(s) x 1 thread"
            cells = _submit(client, parts, cell, out, settings, progress)
    _check_unique([c["cell_id"] for c in cells], parts)
    return FleetRun(cells, time.perf_counter() - start, where, startup)


def _submit(client: Any, parts: list[Partition], cell: CellParameters, out: str | Path,
            settings: Mapping[str, Any], progress: bool) -> list[dict[str, Any]]:
    from dask.distributed import as_completed

    futures = [client.submit(estimate_partition, p, cell, str(out), dict(settings),
                             key=f"socbounds-partition-{k}-{time.time_ns()}", pure=False)
               for k, p in enumerate(parts)]
    index = {f.key: k for k, f in enumerate(futures)}
    results: list[dict[str, Any] | None] = [None] * len(parts)
    try:
        for future in _progress(as_completed(futures), len(futures), progress):
            results[index[future.key]] = future.result()
    finally:
        client.cancel(futures)
    return [r for r in results if r is not None]


@contextlib.contextmanager
def _client(scheduler: str | None, workers: int, timeout: float) -> Iterator[Any]:
    """A Dask client on ``scheduler``, or on a LocalCluster started (and closed) here."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ParameterError("the fleet runs on Dask: pip install 'socbounds[fleet]' "
                             "(dask[distributed])") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            reason = first_line(exc)
            raise InputError(f"cannot reach the Dask scheduler at {scheduler} within "
                             f"{timeout:g} s: {reason}") from None
        try:
            yield client
        finally:
            client.close()
        return
    if workers < 1:
        raise ParameterError(f"a LocalCluster needs workers >= 1, got {workers}")
    one = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                  "MKL_NUM_THREADS")}
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None, env=one, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


def _progress(items: Any, total: int, show: bool) -> Iterator[Any]:
    if not show:
        yield from items
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    columns = ("cells", BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("cells", total=total)
        for item in items:
            yield item
            bar.advance(task)


# -- the demo fleet ---------------------------------------------------------------------


def demo_cell(
    cell: CellParameters, k: int, seed: int, duration: float = DEMO_DURATION
) -> tuple[Any, dict[str, Any]]:
    """Cell ``k`` of the demo fleet: its measurement and what it was made from.

    Its own profile (a shipped drive cycle, started at a random point and scaled to
    a random net discharge, or the paper's pulses at random C-rates and sample
    interval), its own initial paper SOC and its own voltage noise (std and seed),
    simulated with the SPM plant. Everything is drawn from ``(seed, k)``.
    """
    from socbounds.drivecycles.catalogue import drive_cycle
    from socbounds.plant import simulate
    from socbounds.signals.profile import Profile

    rng = np.random.default_rng([seed, k])
    kind = str(rng.choice(["udds", "us06", "hwfet", "pulse"]))
    if kind == "pulse":
        dt = float(rng.choice([1.0, 2.0]))
        profile = Profile.pulse(cell.Q_nom, duration=duration, dt=dt,
                                discharge_c_rate=float(rng.uniform(0.5, 1.5)),
                                charge_c_rate=float(rng.uniform(0.25, 0.75)))
    else:
        one = drive_cycle(kind)
        net = float(rng.uniform(0.05, 0.25))  # of capacity over the record (at most half
        per_cycle = min(net * one.duration / duration, 0.5)  # a cycle's worth for short ones)
        cycle = drive_cycle(kind, net_fraction=per_cycle, capacity_Ah=cell.Q_nom).repeat(
            int(np.ceil(2 * duration / one.duration)) + 1)
        t0 = float(np.floor(rng.uniform(0.0, one.duration)))
        keep = (cycle.time >= t0) & (cycle.time <= t0 + duration + 1e-9)
        profile = Profile(cycle.time[keep] - t0, cycle.current[keep], kind)
    soc0 = float(rng.uniform(0.5, 0.8))
    noise = float(rng.uniform(1e-3, 3e-3))
    noise_seed = int(rng.integers(2**31))
    truth = simulate(cell, profile, soc0)
    meas = truth.measure(noise_std=noise, seed=noise_seed)
    return meas, {"profile": kind, "samples": len(meas), "plant_soc0": soc0,
                  "noise_std_V": noise, "noise_seed": noise_seed,
                  "final_true_soc": float(truth.soc[-1])}


#: the file that marks a dataset folder as written by socbounds (a demo or results)
MARKER = "_socbounds.json"


def _output_folder(path: Path, kind: str) -> None:
    """Create the dataset folder ``path`` (``kind``: "telemetry" or "results"); a file
    there or an unwritable place, one line. The cells an earlier socbounds run wrote there
    (the folder carries :data:`MARKER`) are removed first, so that none is read with the
    new ones; cell folders of any other origin are refused, never removed."""
    if path.exists() and not path.is_dir():
        raise ParameterError(f"{path} is a file, not a dataset folder")
    earlier = sorted(p for p in path.glob(f"{CELL_COLUMN}=*")) if path.is_dir() else []
    ours = _marked(path) == kind  # (a demo's telemetry is never taken for old results)
    foreign = [p for p in earlier if not ours
               or any(f.name != RESULT_FILE for f in p.iterdir())]
    if foreign:
        raise ParameterError(
            f"{path} already holds cell folders ({foreign[0].name}, ...) that are not an "
            f"earlier socbounds {kind} dataset: give a new or empty folder, or remove them"
        )
    try:
        for folder in earlier:
            (folder / RESULT_FILE).unlink(missing_ok=True)
            folder.rmdir()
        path.mkdir(parents=True, exist_ok=True)
        (path / MARKER).write_text(json.dumps({"written_by": "socbounds", "dataset": kind})
                                   + "\n")
    except OSError as exc:
        raise InputError(f"cannot create the dataset folder {path}: "
                         f"{exc.strerror or exc}") from None


def _marked(path: Path) -> str | None:
    """The kind of dataset socbounds wrote at ``path`` (its marker), or None."""
    try:
        return str(json.loads((path / MARKER).read_text()).get("dataset"))
    except (OSError, ValueError, AttributeError):
        return None


#: the most cells a demo fleet holds (10^5 cells of 20 min: hours and about 3 GB)
DEMO_MAX_CELLS = 100_000


def write_demo_fleet(
    out: str | Path,
    cells: int,
    *,
    seed: int = defaults.SEED,
    cell: CellParameters | None = None,
    duration: float = DEMO_DURATION,
    progress: bool = False,
) -> dict[str, Any]:
    """Write a synthetic telemetry dataset of ``cells`` cells (``cell_id=cell-NNNNN/``).

    Each folder holds ``part-0.parquet`` with ``Time [s]``, ``Current [A]``,
    ``Voltage [V]``; ``_fleet.json`` records each cell's profile, initial state and
    noise (ignored by Parquet readers: its name starts with ``_``).
    """
    if not (isinstance(cells, int) and not isinstance(cells, bool)
            and 1 <= cells <= DEMO_MAX_CELLS):
        raise ParameterError(f"cells must be a whole number from 1 to {DEMO_MAX_CELLS} "
                             f"(a demo: each cell is simulated and written), got {cells!r}")
    if not 60.0 <= duration <= 36_000.0:
        raise ParameterError(f"duration must be in [60, 36000] s, got {duration!r}")
    seed = whole_number(seed, "seed", minimum=0)
    cell = cell or CellParameters.perez2015()
    root = Path(out)
    _output_folder(root, "telemetry")
    meta: dict[str, Any] = {"cells": cells, "seed": seed, "cell": cell.name,
                            "duration_s": duration, "per_cell": {}}
    for k in _progress(range(cells), cells, progress):
        meas, info = demo_cell(cell, k, seed, duration)
        cid = f"cell-{k:05d}"
        folder = root / f"{CELL_COLUMN}={cid}"
        folder.mkdir(exist_ok=True)
        frame = meas.to_frame()[list(SIGNAL_COLUMNS)]
        try:
            frame.to_parquet(folder / "part-0.parquet", index=False)
        except OSError as exc:
            raise InputError(f"cannot write {folder}: {exc}") from None
        meta["per_cell"][cid] = info
    (root / "_fleet.json").write_text(json.dumps(meta, indent=1) + "\n")
    return meta
