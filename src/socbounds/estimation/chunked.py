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
(the chunk boundaries are the same).
"""

from __future__ import annotations

import json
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
from socbounds.signals.measurement import Measurement
from socbounds.signals.plausibility import check_against_cell
from socbounds.signals.sign import check_current_sign

CHECKPOINT_FORMAT = "socbounds.chunked-estimate"
CHECKPOINT_VERSION = 1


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
    run = {"input": str(telemetry.resolve()), "out": str(out.resolve()), "chunk": int(chunk),
           "options": json.loads(json.dumps(dict(options), default=_plain))}
    rows_in = rows_out = out_bytes = 0
    last_time = None
    warned = 0
    if checkpoint.exists():
        saved = read_json(checkpoint)
        if saved.get("format") != CHECKPOINT_FORMAT or saved.get("version") != CHECKPOINT_VERSION:
            raise ParameterError(f"{checkpoint}: not a checkpoint of `socbounds estimate`")
        if saved.get("run") != run:
            raise ParameterError(
                f"{checkpoint} belongs to another run (input, output, chunk or settings "
                "differ); remove it to start afresh"
            )
        observer = IntervalObserver.from_state_dict(saved["observer"], cell)
        rows_in, rows_out, out_bytes = saved["rows_in"], saved["rows_out"], saved["out_bytes"]
        last_time, warned = saved["last_time"], saved["warned"]
        if not out.exists() or out.stat().st_size < out_bytes:
            raise InputError(f"{out} is shorter than {checkpoint} records: cannot resume")
        with open(out, "r+b") as fh:
            fh.truncate(out_bytes)
    else:
        observer = IntervalObserver(cell, **options)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(b"")
    resumed_at = rows_in
    reader = ChunkReader(telemetry, sign=sign, columns=columns, units=units,
                         resumed=rows_in > 0)
    if rows_in == 0:  # the record against the cell and the current's sign, on its first rows
        head = reader.head
        check_against_cell(head.time, head.current, head.voltage, cell, str(telemetry))
        check_current_sign(head.current, head.voltage,
                           head.sign if head.sign in ("discharge", "charge") else "discharge",
                           str(telemetry))
    final: dict[str, float] = {}
    for part in reader.chunks(chunk, skip=rows_in):
        time = part.time
        meas = Measurement(time, part.current, part.voltage, name=telemetry.stem)
        if last_time is not None and not time[0] > last_time:
            raise InputError(
                f"{telemetry}: time is not strictly increasing at row {rows_in} "
                f"({time[0]:g} s after {last_time:g} s)"
            )
        est = observer.run(meas, None if last_time is None else float(time[0] - last_time))
        frame = est.to_frame()
        with open(out, "a", newline="") as fh:
            frame.to_csv(fh, index=False, header=rows_out == 0)
            fh.flush()
            os.fsync(fh.fileno())
            out_bytes = fh.tell()
        rows_in += part.rows
        rows_out += len(frame)
        last_time = float(time[-1])
        warned += int(((est.flags & int(WARNINGS)) != 0).sum())
        final = {key: float(getattr(est, key)[-1]) for key in (
            "soc", "soc_lower", "soc_upper", "cell_soc", "cell_soc_lower", "cell_soc_upper")}
        write_json({
            "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "run": run,
            "rows_in": rows_in, "rows_out": rows_out, "out_bytes": out_bytes,
            "last_time": last_time, "warned": warned, "final": final,
            "observer": observer.state_dict(),
        }, checkpoint)
        if after_chunk is not None:
            after_chunk(rows_in)
    if not final and checkpoint.exists():
        final = read_json(checkpoint).get("final", {})
    if rows_out == 0:
        raise InputError(f"{telemetry} has no data rows")
    return ChunkedResult(rows=rows_out, warned=warned, final=final, resumed_at=resumed_at)




def _plain(value: object) -> object:
    """Settings objects (an uncertainty model) as plain values, for the run's fingerprint."""
    to_dict = getattr(value, "to_dict", None)
    return to_dict() if callable(to_dict) else repr(value)
