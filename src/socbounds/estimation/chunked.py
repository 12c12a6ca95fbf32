"""Estimating a long telemetry file in chunks, in constant memory, resumable after a kill.

``socbounds estimate FILE --checkpoint CKPT`` reads ``FILE`` a chunk at a time
(:func:`socbounds.signals.chunks.read_chunks`), runs the streaming observer on each
chunk as a block (:meth:`~socbounds.estimation.streaming.IntervalObserver.run`) and
appends the chunk's rows to the output CSV. After each chunk the output is flushed to
disk and then the checkpoint is replaced atomically: the observer's state
(:meth:`~socbounds.estimation.streaming.IntervalObserver.state_dict`), the input rows
consumed, and the output's length in bytes and rows. Restarted with the same command
after a kill, the run truncates the output to the length the checkpoint records (rows
written after it are dropped), skips the input rows already consumed and continues:
no sample is lost or repeated, and the result equals the uninterrupted run bit for bit
(the chunk boundaries are the same). A checkpoint is refused when it belongs to
another run (input, output, chunk, how the file is read: sign, columns, units, or the
observer's settings), when a field is damaged, and when the input shrank or its first
bytes changed since (it may grow: appended rows are estimated on resume). A last line
without a line end (a row a logger is still writing, perhaps cut) is estimated but not
checkpointed: a resume reads it again, complete, in place of its estimate.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from socbounds.cell.parameters import CellParameters
from socbounds.errors import InputError, ParameterError
from socbounds.estimation.checkpoint import read_json, write_json
from socbounds.estimation.flags import WARNINGS
from socbounds.estimation.streaming import IntervalObserver
from socbounds.signals.chunks import ChunkReader
from socbounds.signals.io import PARQUET_SUFFIXES
from socbounds.signals.measurement import Measurement
from socbounds.signals.plausibility import (
    check_against_cell,
    check_current_answers,
    check_swing,
    counted_range,
    usual_interval,
)
from socbounds.signals.sign import (
    MIN_STEPS,
    SignTrail,
    check_current_sign,
    current_sign_evidence,
)

CHECKPOINT_FORMAT = "socbounds.chunked-estimate"
# 2: how the file is read, a mark of the input; 3: the checks' state; 4: the charge counted
CHECKPOINT_VERSION = 5
#: rows the observer takes at once: a chunk is estimated in blocks of at most this many,
#: so that the working arrays (the certified engine's: about 26 KB a row) stay bounded
#: whatever ``chunk`` is
BLOCK_ROWS = 2000


@dataclass(frozen=True)
class ChunkedResult:
    """Summary of a chunked run."""

    rows: int
    warned: int
    final: dict[str, float]
    resumed_at: int


def run_chunked(
    cell: CellParameters,
    telemetry: str | Path,
    out: str | Path,
    checkpoint: str | Path,
    *,
    chunk: int,
    options: Mapping[str, Any],
    sign: str | None = None,
    columns: dict[str, str | None] | None = None,
    units: dict[str, str | None] | None = None,
    after_chunk: Callable[[int], None] | None = None,
) -> ChunkedResult:
    """Estimate ``telemetry`` chunk by chunk into ``out`` (CSV), resuming from ``checkpoint``.

    ``sign``, ``columns`` and ``units`` as for a whole file
    (:func:`socbounds.signals.reader.read_record`; ``sign`` None: the format's convention).
    """
    telemetry, out, checkpoint = Path(telemetry), Path(out), Path(checkpoint)
    if out.suffix.lower() != ".csv":
        raise ParameterError(f"--checkpoint writes the output incrementally as CSV, not {out}")
    if checkpoint.resolve() in (out.resolve(), telemetry.resolve()):
        raise ParameterError(f"the checkpoint {checkpoint} must be a file of its own")
    if out.resolve() == telemetry.resolve():
        raise ParameterError(f"the output {out} is the input: write it elsewhere")
    # how the file is read belongs to the run too: a resume must read it as the start did
    run = {"input": str(telemetry.resolve()), "out": str(out.resolve()), "chunk": int(chunk),
           "options": json.loads(json.dumps(dict(options), default=_plain)),
           "read": {"sign": sign, "columns": dict(columns or {}), "units": dict(units or {})}}
    rows_in = rows_out = out_bytes = 0
    last_time = None
    warned = 0
    if checkpoint.exists():
        saved = read_json(checkpoint)
        if saved.get("format") != CHECKPOINT_FORMAT:
            raise ParameterError(f"{checkpoint}: not a checkpoint of `socbounds estimate`")
        if saved.get("version") != CHECKPOINT_VERSION:
            raise ParameterError(
                f"{checkpoint}: a checkpoint of version {saved.get('version')!r}, this "
                f"socbounds resumes version {CHECKPOINT_VERSION}; remove it to start afresh"
            )
        if saved.get("run") != json.loads(json.dumps(run)):
            raise ParameterError(
                f"{checkpoint} belongs to another run (input, output, chunk, reading or "
                "settings differ); remove it to start afresh"
            )
        progress = _progress(saved, checkpoint)
        _check_same_input(telemetry, saved["input"], checkpoint)
        observer = IntervalObserver.from_state_dict(saved["observer"], cell)
        rows_in, rows_out, out_bytes = (progress["rows_in"], progress["rows_out"],
                                        progress["out_bytes"])
        last_time, warned = progress["last_time"], progress["warned"]
        checks = progress["checks"]
        if not out.exists() or out.stat().st_size < out_bytes:
            raise InputError(f"{out} is shorter than {checkpoint} records (it was edited or "
                             f"replaced): cannot resume; remove {checkpoint} to start afresh")
        _check_counts(telemetry, out, out_bytes, rows_in, rows_out, checkpoint)
        with open(out, "r+b") as fh:
            fh.truncate(out_bytes)
    else:
        checks = {"turns": 0, "sign_told": False, "counted": [0.0, 0.0, 0.0],
                  "sign": SignTrail().to_dict()}
        observer = IntervalObserver(cell, **options)
        for path in (out, checkpoint):
            path.parent.mkdir(parents=True, exist_ok=True)
    resumed_at = rows_in
    reader = ChunkReader(telemetry, sign=sign, columns=columns, units=units,
                         resumed=rows_in > 0)
    if rows_in:
        assert last_time is not None  # a checkpoint after a chunk has its last time
        _check_resume_point(reader, rows_in, last_time, out, checkpoint)
    head = reader.head
    told = head.sign if head.sign in ("discharge", "charge") else "discharge"
    # the sign is checked on the first rows, and on the chunks after them until one tells
    # (a record that starts with a long rest)
    sign_told = checks["sign_told"] or \
        current_sign_evidence(head.current, head.voltage).steps >= MIN_STEPS
    turns = checks["turns"]  # the voltage's turns at rest so far (a dead current channel)
    # the charge counted, its least and most so far: the whole record's swing, not only
    # its first rows', against the cell (a time span that does not fit the charge moved)
    counted = tuple(checks["counted"])
    usual = usual_interval(head.time)  # what a gap is, for the swing: the first rows tell
    # the sign evidence so far: every chunk is looked at with the steps before it, for a
    # part signed the other way (logs joined)
    trail = SignTrail.from_dict(checks["sign"])
    if rows_in == 0:  # the record against the cell and the current's sign, on its first rows
        check_against_cell(head.time, head.current, head.voltage, cell, str(telemetry),
                           reader.plan.units, told)
        check_current_sign(head.current, head.voltage, told, str(telemetry))
    final: dict[str, float] = {}
    mark: dict[str, Any] | None = None
    for part in reader.chunks(chunk, skip=rows_in, samples=rows_out):
        time = part.time
        if last_time is not None and not time[0] > last_time:
            raise InputError(
                f"{telemetry}: time is not strictly increasing at sample {rows_out} "
                f"({time[0]:g} s after {last_time:g} s)"
            )
        where = f"{telemetry} (samples {rows_out} to {rows_out + time.size - 1})"
        turns = check_current_answers(time, part.current, part.voltage, cell, where, turns)
        counted = counted_range(time, part.current, counted,
                                None if last_time is None else float(time[0] - last_time),
                                usual)
        check_swing(counted[2] - counted[1], float(cell.Q_nom), where)
        # every chunk: a part signed the other way (logs joined) is refused where it is
        if not sign_told:
            check_current_sign(part.current, part.voltage, told, where)
            sign_told = current_sign_evidence(part.current, part.voltage).steps >= MIN_STEPS
        check_current_sign(part.current, part.voltage, told, where, first_sample=rows_out,
                           trail=trail)
        frames = []
        for start in range(0, time.size, BLOCK_ROWS):
            block = slice(start, start + BLOCK_ROWS)
            meas = Measurement(time[block], part.current[block], part.voltage[block],
                               name=telemetry.stem)
            est = observer.run(meas, None if last_time is None
                               else float(time[block][0] - last_time))
            frames.append(est.to_frame())
            last_time = float(time[block][-1])
            warned += int(((est.flags & int(WARNINGS)) != 0).sum())
        # a fresh run replaces an old output only once its first chunk is estimated
        with open(out, "a" if rows_out else "w", newline="") as fh:
            for frame in frames:
                frame.to_csv(fh, index=False, header=rows_out == 0)
                rows_out += len(frame)
            fh.flush()
            os.fsync(fh.fileno())
            out_bytes = fh.tell()
        rows_in += part.rows
        final = {key: float(getattr(est, key)[-1]) for key in _FINAL_KEYS}
        if not part.complete:  # a last line without a line end may be a row still being
            continue  # written: estimated, but a resume reads it again (the output is cut)
        mark = _input_mark(telemetry, mark)
        write_json({
            "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "run": run,
            "rows_in": rows_in, "rows_out": rows_out, "out_bytes": out_bytes,
            "last_time": last_time, "warned": warned, "final": final,
            "input": mark, "observer": observer.state_dict(),
            "checks": {"turns": turns, "sign_told": sign_told, "counted": list(counted),
                       "sign": trail.to_dict()},
        }, checkpoint)
        if after_chunk is not None:
            after_chunk(rows_in)
    if not final and checkpoint.exists():
        final = _progress(read_json(checkpoint), checkpoint)["final"]
    if rows_out == 0:
        raise InputError(f"{telemetry} has no data rows")
    return ChunkedResult(rows=rows_out, warned=warned, final=final, resumed_at=resumed_at)


#: bytes of the input's start whose digest a resume compares (a replaced file)
_HEAD_BYTES = 1 << 20
_FINAL_KEYS = ("soc", "soc_lower", "soc_upper", "cell_soc", "cell_soc_lower", "cell_soc_upper")


def _count(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _finite(value: object) -> bool:
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value))


def _progress(saved: Mapping[str, Any], checkpoint: Path) -> dict[str, Any]:
    """The progress a checkpoint records, every field checked (a hand-edited file)."""
    progress: dict[str, Any] = {key: saved.get(key) for key in (
        "rows_in", "rows_out", "out_bytes", "last_time", "warned", "final")}
    final = progress["final"]
    bad = [key for key in ("rows_in", "rows_out", "out_bytes", "warned")
           if not _count(progress[key])]
    if not _finite(progress["last_time"]):  # written after a chunk: it has a last time
        bad.append("last_time")
    if not isinstance(final, Mapping) or not all(_finite(final.get(k)) for k in _FINAL_KEYS):
        bad.append("final")
    if not isinstance(saved.get("observer"), Mapping):
        bad.append("observer")
    checks = saved.get("checks")
    if not (isinstance(checks, Mapping) and _count(checks.get("turns"))
            and isinstance(checks.get("sign_told"), bool)
            and isinstance(checks.get("counted"), list) and len(checks["counted"]) == 3
            and all(_finite(c) for c in checks["counted"])
            and checks["counted"][1] <= checks["counted"][0] <= checks["counted"][2]
            and _trail(checks.get("sign"))):
        bad.append("checks")
    progress["checks"] = checks
    mark = saved.get("input")
    if not (isinstance(mark, Mapping) and _count(mark.get("size"))
            and _count(mark.get("head")) and isinstance(mark.get("sha256"), str)):
        bad.append("input")
    if not bad and not 0 < progress["rows_out"] <= progress["rows_in"]:
        bad.append("rows_out")
    if bad:
        raise ParameterError(
            f"{checkpoint}: a damaged checkpoint ({', '.join(dict.fromkeys(bad))} missing "
            "or invalid); remove it to start afresh"
        )
    return progress


def _lines(path: Path, size: int | None = None) -> int:
    """Line ends in the first ``size`` bytes of a file (all of it: None)."""
    count, left = 0, size
    with open(path, "rb") as fh:
        while left is None or left > 0:
            block = fh.read(1 << 22 if left is None else min(1 << 22, left))
            if not block:
                break
            count += max(block.count(b"\n"), block.count(b"\r"))  # CR-only files too
            if left is not None:
                left -= len(block)
    return count


def _input_rows(path: Path) -> int:
    """At least the rows a chunked run can consume from the input: a Parquet file's rows
    (its metadata), a text file's lines (one more: a last line without its end)."""
    if path.suffix.lower() in PARQUET_SUFFIXES:
        import pyarrow.parquet as pq  # type: ignore[import-untyped]

        try:
            return int(pq.ParquetFile(path).metadata.num_rows)
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read {path} as Parquet: {exc}") from None
    return _lines(path) + 1


def _check_counts(telemetry: Path, out: Path, out_bytes: int, rows_in: int, rows_out: int,
                  checkpoint: Path) -> None:
    """The checkpoint's counts against the files (a hand-edited or damaged checkpoint
    would otherwise skip input rows, or leave output rows out, without a word)."""
    written = _lines(out, out_bytes) - 1  # the header
    problem = None
    if written != rows_out:
        problem = (f"it counts {rows_out} estimated samples, {out} holds {written} in the "
                   f"{out_bytes} bytes it records")
    elif rows_in > _input_rows(telemetry):
        problem = f"it counts {rows_in} rows of {telemetry} read, the file has fewer"
    if problem:
        raise ParameterError(f"{checkpoint}: a damaged checkpoint ({problem}); remove it "
                             "to start afresh")


def _input_mark(path: Path, known: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The input's size and a digest of its first bytes (to recognise it on resume);
    ``known``, an earlier mark of the same run whose digest covers all of those bytes,
    is kept and only the size taken again (the digest is not made anew after every
    chunk)."""
    try:
        if known is not None and known["head"] == _HEAD_BYTES:
            return {**known, "size": path.stat().st_size}
        with open(path, "rb") as fh:
            head = fh.read(_HEAD_BYTES)
            size = os.fstat(fh.fileno()).st_size
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc}") from None
    return {"size": size, "head": len(head), "sha256": hashlib.sha256(head).hexdigest()}


def _check_same_input(path: Path, mark: Mapping[str, Any], checkpoint: Path) -> None:
    """Refuse a resume on a file that shrank or whose start changed (it may grow)."""
    now = _input_mark(path)
    if now["size"] < mark["size"]:
        raise InputError(
            f"{path} is shorter ({now['size']} bytes) than when {checkpoint} was written "
            f"({mark['size']} bytes): not the same record; remove the checkpoint to start "
            "afresh"
        )
    with open(path, "rb") as fh:
        head = fh.read(mark["head"])
    if hashlib.sha256(head).hexdigest() != mark["sha256"]:
        raise InputError(
            f"{path} has changed since {checkpoint} was written (its first bytes differ): "
            "not the same record; remove the checkpoint to start afresh"
        )


def _plain(value: object) -> object:
    """Settings objects (an uncertainty model) as plain values, for the run's fingerprint."""
    to_dict = getattr(value, "to_dict", None)
    return to_dict() if callable(to_dict) else repr(value)


def _check_resume_point(reader: ChunkReader, rows_in: int, last_time: float, out: Path,
                        checkpoint: Path) -> None:
    """The input row the checkpoint says it ended with is a sample at its last time, and
    the output ends there too (a hand-edited count or time would lose or repeat rows)."""
    fresh = f"remove {checkpoint} (and {out}) to start afresh"
    row = next(reader.chunks(1, skip=rows_in - 1), None)
    if row is not None and row.rows == 1 and row.time.size and row.time[-1] != last_time:
        raise InputError(
            f"{checkpoint}: it ends at input row {rows_in} and {last_time:.9g} s, but that "
            f"row of {reader.path} is at {row.time[-1]:.9g} s: the checkpoint or the input "
            f"changed since; {fresh}")
    with open(out, "rb") as fh:
        fh.seek(max(fh.seek(0, os.SEEK_END) - 4096, 0))
        lines = fh.read().splitlines()
    try:
        written = float(lines[-1].split(b",", 1)[0])
    except (IndexError, ValueError):
        written = math.nan
    if not abs(written - last_time) <= 1e-9 * max(1.0, abs(last_time)):
        raise InputError(
            f"{checkpoint}: it ends at {last_time:.9g} s, but {out} ends at "
            f"{written:.9g} s: the checkpoint or the output changed since; {fresh}")


def _trail(value: object) -> bool:
    try:
        SignTrail.from_dict(value)
    except (KeyError, TypeError, ValueError, OverflowError):
        return False
    return True
