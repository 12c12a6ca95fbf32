"""Reading a long telemetry table in chunks (constant memory), optionally from a row on.

The command line's chunked mode (``socbounds estimate FILE --checkpoint CKPT``) reads a
text table (pandas' chunked reader) or Parquet (pyarrow's record batches) a chunk at a
time, under the same import rules as a whole file (:mod:`socbounds.signals.reader`):
the text layout (preamble, separator, decimal comma, units row, header-less file) is
found from the file's first lines, the format, columns and units from the first chunk,
and every chunk is converted alike: absolute timestamps (Unix, ISO) are counted from the
file's first sample, Maccor's state column signs each chunk, the format's sign
convention holds unless ``sign`` is given. The checks of a whole file run on the first
chunk. Binary cycler files (``.mpr``, ``.xlsx``) are read whole (or converted first).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from itertools import islice
from pathlib import Path
from typing import TextIO

import numpy as np
import pandas as pd

from socbounds.checks import missing_file
from socbounds.errors import InputError, first_line
from socbounds.signals.io import (
    PARQUET_SUFFIXES,
    TextLayout,
    categories_as_values,
    cut_notice,
    decode,
    distinct_names,
    index_as_columns,
    looks_cut,
    text_layout,
)
from socbounds.signals.notices import TelemetryWarning, notice
from socbounds.signals.reader import (
    ReadPlan,
    absolute_notice,
    check_increasing,
    check_planned,
    plan_record,
    read_planned,
    time_text,
)
from socbounds.signals.timestamps import TimeAxis, settle_order

#: rows of a chunk read again with the next one, so that the checks that look at a sample
#: and its neighbours (a day's jump, a clock's change) see across a chunk's start
TAIL_ROWS = 2
#: suffixes read in chunks
CHUNKED_SUFFIXES = (".csv", ".txt", ".tsv", ".dat", ".mpt", *PARQUET_SUFFIXES)
#: lines read to find a text table's layout (its header may follow a long preamble)
_HEAD_LINES = 20_000
#: the whole-file checks (units, time span against the charge moved, current sign) look
#: at this many first rows, whatever the chunk size
CHECK_ROWS = 100_000
#: ``said`` of rows whose notices are never given again (a resumed run, a look ahead)
_EVERY_ROW = 2**62


@dataclass(frozen=True)
class Chunk:
    """Signals of consecutive rows: SI, current positive on discharge.

    ``rows`` counts the table rows the chunk consumed (what a resume skips); ``sign``
    is what a positive current in the file was taken to mean (``"state column"``: Maccor's
    state column gave each sample's direction); ``complete`` False: the chunk is the
    file's last line, which had no line end (a row a logger may still be writing).
    """

    time: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    rows: int
    sign: str
    complete: bool = True


def _parquet_frames(path: Path, chunk: int, skip: int) -> Iterator[pd.DataFrame]:
    import pyarrow.parquet as pq  # type: ignore[import-untyped]

    try:
        reader = pq.ParquetFile(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read {path} as Parquet: {exc}") from None
    seen = 0
    for batch in reader.iter_batches(batch_size=chunk):
        frame = batch.to_pandas()
        if seen + len(frame) <= skip:
            seen += len(frame)
            continue
        start = max(skip - seen, 0)
        seen += len(frame)
        yield categories_as_values(index_as_columns(frame.iloc[start:]))


def _layout(path: Path) -> TextLayout:
    try:
        with open(path, "rb") as fh:
            head = b"".join(islice(fh, _HEAD_LINES))
    except OSError as exc:
        raise InputError(f"cannot read {path} as CSV: {exc}") from None
    text, encoding = decode(head, path)
    lines = text.splitlines()
    try:
        return text_layout(lines, path, encoding)
    except InputError as exc:
        if len(lines) < _HEAD_LINES:
            raise
        raise InputError(f"{first_line(exc)} (chunked reading looks at the first "
                         f"{_HEAD_LINES} lines for the layout: read it whole, without "
                         "--checkpoint, if it is settled further down)") from None


class _Source:
    """A text file handed to pandas, noting whether it ended within a line: a row a
    logger is still writing (``open_end``)."""

    mode = "r"

    def __init__(self, handle: TextIO) -> None:
        self.handle, self.last, self.open_end = handle, "\n", False
        #: the text after the last line end read, and the last whole line before it
        self.tail, self.previous = "", ""

    def _seen(self, data: str) -> str:
        if data:
            self.last = data[-1]
            end = max(data.rfind("\n"), data.rfind("\r"))
            if end < 0:
                self.tail += data
            else:
                lines = (self.tail + data[: end + 1]).splitlines()
                self.previous = lines[-1] if lines else self.previous
                self.tail = data[end + 1:]
        else:
            self.open_end = self.last not in "\r\n"
        return data

    def read(self, size: int = -1) -> str:
        return self._seen(self.handle.read(size))

    def readline(self, size: int = -1) -> str:
        return self._seen(self.handle.readline(size))

    def __iter__(self) -> Iterator[str]:
        return iter(self.readline, "")


def _text_frames(path: Path, layout: TextLayout, chunk: int, skip: int,
                 on_cut: Callable[[str], None]) -> Iterator[tuple[pd.DataFrame, bool]]:
    # row 0 of what pandas reads is the header (no header: the first data row)
    first_data = layout.first_data
    skipped: Callable[[int], bool] | None = (
        (lambda i: first_data <= i < first_data + skip) if skip else None)
    try:
        with open(path, encoding=layout.encoding, newline="") as fh:
            for _ in range(layout.header):
                fh.readline()
            source = _Source(fh)
            # blank lines as (empty) rows: the rows consumed then count every line after
            # the header, as the resumed run's skip does
            held = None
            for frame in layout.read(source, chunksize=chunk, skiprows=skipped,
                                     skip_blank_lines=False):
                if held is not None:
                    yield held, True
                held = frame
            if held is None:
                return
            if not source.open_end:
                yield held, True
                return
            if looks_cut(source.tail, source.previous, layout):
                # cut while written: left for a resume to read whole, as the file's reader
                # leaves it out
                on_cut(cut_notice(path, source.tail))
                if len(held) > 1:
                    yield held.iloc[:-1], True
                return
            # the last line has no line end: a row being written, perhaps cut; its own
            # chunk, marked incomplete (a checkpoint is not written past it)
            if len(held) > 1:
                yield held.iloc[:-1], True
            yield held.iloc[-1:], False
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError,
            ValueError) as exc:
        raise layout.parser_error(exc, path) from None


def _frames(path: Path, layout: TextLayout | None, chunk: int, skip: int,
            said: int | None = None, on_cut: Callable[[str], None] | None = None,
            ) -> Iterator[tuple[pd.DataFrame, int, bool]]:
    """Tidy frames, the table rows each consumed and whether its last row is complete
    (False: the file's last line had no line end; ``layout``: a text table's, found
    once; None for Parquet; ``said``: the rows whose notices were given; ``on_cut``:
    told of a last line left out as cut, default a :class:`TelemetryWarning`)."""
    if layout is None:
        for frame in _parquet_frames(path, chunk, skip):
            frame.columns = distinct_names(frame.columns)
            yield frame, len(frame), True
        return
    for frame, complete in _text_frames(path, layout, chunk, skip, on_cut or notice):
        rows = len(frame)
        yield layout.tidy(frame, path, skip, said), rows, complete


class ChunkReader:
    """A long table read a chunk at a time, under the import rules of a whole file.

    Made from the file's first :data:`CHECK_ROWS` rows, once: the plan (format, columns,
    units, sign), the time origin, the whole-file checks and the stated conversions;
    :attr:`head` holds those rows. ``resumed`` (a run continuing after an interruption):
    the checks and notices were made when the run started, and are not repeated.
    """

    def __init__(self, path: str | Path, *, sign: str | None = None,
                 columns: dict[str, str | None] | None = None,
                 units: dict[str, str | None] | None = None, resumed: bool = False) -> None:
        path = Path(path)
        if not path.is_file():
            raise InputError(missing_file(path))
        if path.suffix.lower() not in CHUNKED_SUFFIXES:
            raise InputError(
                f"{path}: chunked reading takes text tables (CSV, TSV, .mpt) or Parquet, not "
                f"{path.suffix or 'no suffix'}: read it whole (without --checkpoint) or "
                "convert it"
            )
        with warnings.catch_warnings():
            if resumed:
                warnings.simplefilter("ignore", TelemetryWarning)
            # the layout (and its notices: units row, header-less file) once, for every chunk
            self.layout: TextLayout | None = (
                None if path.suffix.lower() in PARQUET_SUFFIXES else _layout(path))
        self._cut_told = False
        frame, rows, _ = next(_frames(path, self.layout, CHECK_ROWS, 0,
                                      said=_EVERY_ROW if resumed else None,
                                      on_cut=self._tell_cut),
                              (pd.DataFrame(), 0, True))
        if frame.empty:
            raise InputError(f"{path} has no data rows")
        self.path, self.sign = path, sign
        self.names = [str(c) for c in frame.columns]
        wanted = {s: (columns or {}).get(s) for s in ("time", "current", "voltage")}
        self.plan = plan_record(self.names, wanted, units, sign, path)
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always")
            signals, first, used = read_planned(self.plan, frame, sign, path)
            assert first is not None
            if not first.settled:  # dates whose order the first rows do not tell
                like = self._settle_order(path, rows, first, frame)
                if like.settled:
                    said.clear()  # the first rows' notice about the order is void
                    signals, first, used = read_planned(self.plan, frame, sign, path,
                                                        like=like)
                    assert first is not None
        if not resumed:
            for warning in said:
                warnings.warn(warning.message, warning.category, stacklevel=2)
            absolute_notice(first, self.plan.columns["time"], path)
            check_planned(self.plan, signals, self.names, path, units)
        #: the time axis of the file's first rows: every chunk's times count from it
        self.origin: TimeAxis = first
        self.head = Chunk(signals["time"], signals["current"], signals["voltage"], rows, used)

    def _tell_cut(self, message: str) -> None:
        """A last line left out as cut, said once per reader (the first rows and the
        chunks may both reach it)."""
        if not self._cut_told:
            self._cut_told = True
            notice(message)

    def _settle_order(self, path: Path, rows: int, first: TimeAxis,
                      head: pd.DataFrame) -> TimeAxis:
        """The day and month order of the dates from the rows after the first ones
        (``head``; the time column, with the dates it is joined to): the first rows lay
        within one day."""
        column = self.plan.columns["time"]
        last = time_text(self.plan, head)[0].astype(str).str.strip().iloc[-1:]
        for frame, _, _ in _frames(path, self.layout, CHECK_ROWS, rows, said=_EVERY_ROW,
                                   on_cut=self._tell_cut):
            if frame.empty:
                continue
            text = pd.concat([last, time_text(self.plan, frame)[0].astype(str).str.strip()],
                             ignore_index=True)
            order = settle_order(text, f"{path}: column {column!r}")
            if order is not None:
                return replace(first, kind=f"date-time {order}", settled=True)
            last = text.iloc[-1:]
        return first

    def _rows_before(self, skip: int) -> pd.DataFrame | None:
        """The last :data:`TAIL_ROWS` rows of data before table row ``skip`` (a few rows
        more are read: blank lines and repeated headers are no data)."""
        start = max(0, skip - TAIL_ROWS - 8)
        frame = next(_frames(self.path, self.layout, skip - start, start, said=_EVERY_ROW,
                             on_cut=self._tell_cut), (pd.DataFrame(), 0, True))[0]
        return None if frame.empty else frame.iloc[-TAIL_ROWS:]

    def chunks(self, chunk: int, skip: int = 0, samples: int | None = None
               ) -> Iterator[Chunk]:
        """Chunks of at most ``chunk`` rows, from row ``skip`` on; ``samples``: the
        samples in the rows skipped (a resume knows them; default ``skip``), from which
        the messages count."""
        path, plan = self.path, self.plan
        sample, last, pending = skip if samples is None else samples, None, 0
        # the rows before the chunk, read with it: checks across its start (a resumed run's
        # first chunk too)
        tail = self._rows_before(skip) if skip else None
        start = float(self.head.time[0])  # the record's first time (a time going back)
        for frame, rows, complete in _frames(path, self.layout, chunk, skip,
                                             said=self.head.rows, on_cut=self._tell_cut):
            if frame.empty:  # blank lines, a repeated header: consumed all the same, and
                pending += rows  # counted with the next chunk
                continue
            before = 0 if tail is None else len(tail)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", TelemetryWarning)  # said on the first rows
                try:
                    signals, axis, used = read_planned(
                        plan, frame if tail is None else pd.concat([tail, frame],
                                                                   ignore_index=True),
                        self.sign, path, like=self.origin)
                except InputError as exc:  # its sample counts from the chunk's first
                    raise InputError(_from_file_start(str(exc), sample - before)) from None
            assert axis is not None
            signals = {name: values[before:] for name, values in signals.items()}
            tail = frame.iloc[-TAIL_ROWS:]
            time = signals["time"] + _offset(self.origin, axis, plan, path)
            check_increasing(time if last is None else np.r_[last, time], plan.columns["time"],
                             self.names, path, sample - (last is not None), start=start)
            # (samples, not table rows: a dropped header or blank line is no sample)
            sample, last = sample + time.size, float(time[-1])
            yield Chunk(time, signals["current"], signals["voltage"], pending + rows, used,
                        complete)
            pending = 0


def _from_file_start(message: str, first: int) -> str:
    """A chunk's error with its samples counted from the file's first one."""
    return re.sub(r"at sample (\d+)", lambda m: f"at sample {int(m.group(1)) + first}",
                  message)


def read_chunks(
    path: str | Path,
    *,
    chunk: int,
    sign: str | None = None,
    columns: dict[str, str | None] | None = None,
    units: dict[str, str | None] | None = None,
    skip: int = 0,
) -> Iterator[Chunk]:
    """Chunks of at most ``chunk`` rows of ``path``'s time, current and voltage, from row
    ``skip`` on (the import rules of :func:`socbounds.signals.reader.read_record`;
    :class:`ChunkReader`).

    ``sign`` and ``units`` as there; times are seconds since the file's first sample.
    """
    reader = ChunkReader(path, sign=sign, columns=columns, units=units, resumed=skip > 0)
    return reader.chunks(chunk, skip)


def _offset(first: TimeAxis, axis: TimeAxis, plan: ReadPlan, path: Path) -> float:
    """Seconds to add to a chunk's times to count them from the file's first sample."""
    if axis.kind != first.kind:
        raise InputError(
            f"{path}: the time column {plan.columns['time']!r} changes form further down "
            f"({first.kind} at the start, {axis.kind} later)"
        )
    if first.start_time is None or axis.start_time is None:
        return 0.0
    return float(axis.start_time - first.start_time)
