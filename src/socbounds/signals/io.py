"""Reading and writing data files: CSV and Parquet, with clear errors.

(MATLAB ``.mat`` exports are read by :mod:`socbounds.signals.matlab`.)

Everything read from disk passes through here, so that a bad file becomes a
one-line :class:`~socbounds.errors.InputError` naming the file, the column and the
row, never a traceback or a silent NaN.
"""

from __future__ import annotations

import codecs
import csv
import io
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from socbounds.checks import missing_file, plain
from socbounds.errors import InputError, first_line
from socbounds.signals.notices import notice

if TYPE_CHECKING:
    import pandas as pd

#: sign conventions accepted by the importers: what a positive value in the file means
SIGNS = {"discharge": 1.0, "charge": -1.0}
#: the suffixes of Parquet files (any other table is read as text)
PARQUET_SUFFIXES = (".parquet", ".pq")


def sign_factor(sign: str) -> float:
    """+1 if positive values in a file mean discharge, -1 if they mean charge."""
    try:
        return SIGNS[sign]
    except KeyError:
        raise InputError(f"sign must be 'discharge' or 'charge', got {sign!r}") from None


def read_csv(path: str | Path) -> pd.DataFrame:
    """Read a table: CSV/TSV text, Parquet, or a cycler's text export, by suffix and content.

    Every failure is one :class:`InputError`. Text files: leading ``#`` comment lines
    and a preamble of metadata lines are skipped (a ``#`` inside the header, as in
    Maccor's ``Rec#``, is kept); the separator is sniffed from the header (tab,
    semicolon or comma) and a semicolon- or tab-separated file may use decimal
    commas; a BioLogic ``.mpt`` export's header block is skipped; a file whose first
    row is numbers has no header (see :func:`socbounds.signals.cyclers.headerless_names`).
    ``.mpr`` (BioLogic binary) needs the optional ``galvani`` package and ``.xlsx``
    (Arbin, Neware exports) the optional ``openpyxl`` (``pip install socbounds[cyclers]``).
    """
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise InputError(missing_file(path))
    suffix = path.suffix.lower()
    if suffix in PARQUET_SUFFIXES:
        try:
            frame = pd.read_parquet(path)
        except (OSError, ValueError, ImportError) as exc:
            raise InputError(f"cannot read {path} as Parquet: {exc}") from None
        frame = categories_as_values(index_as_columns(frame))
        frame.columns = distinct_names(frame.columns)
    elif suffix == ".mpr":
        from socbounds.signals.cyclers import read_mpr

        frame = read_mpr(path)
    elif suffix in (".xlsx", ".xlsm"):
        from socbounds.signals.cyclers import read_excel

        frame = read_excel(path)
    elif suffix in (".xls", ".res"):
        raise InputError(f"{path}: socbounds reads text, Parquet and .xlsx exports, not "
                         f"{suffix} files: export the data sheet as CSV (or Parquet)")
    else:
        frame = _read_text(path)
    if frame.empty:
        raise InputError(f"{path} has no data rows")
    return frame


def categories_as_values(frame: pd.DataFrame) -> pd.DataFrame:
    """A Parquet file's dictionary-encoded (categorical) columns as the values they hold:
    their text read as text (a date-time's), their numbers as numbers (a categorical
    ``Timestamp`` was "not a number at sample 0")."""
    import pandas as pd

    coded = [k for k, dtype in enumerate(frame.dtypes) if isinstance(dtype, pd.CategoricalDtype)]
    if not coded:
        return frame
    frame = frame.copy()
    for k in coded:
        frame.isetitem(k, frame.iloc[:, k].to_numpy())  # (a missing value as NaN)
    return frame


def index_as_columns(frame: pd.DataFrame) -> pd.DataFrame:
    """A Parquet table's index brought back as columns when it holds data: a named index
    (``df.set_index("Time [s]").to_parquet(p)``) keeps its name, an unnamed date-time index
    is ``Timestamp`` (an unnamed duration index ``Time``); a plain row number, and a named
    integer one beside a time column (a row counter), are dropped."""
    import pandas as pd

    index = frame.index
    levels = list(index.names)
    timed = any("time" in str(c).lower() for c in frame.columns)
    if isinstance(index, pd.MultiIndex):
        names = [str(n) if n is not None else None for n in levels]
    elif index.name is not None:
        # a row counter (Rec#, Data_Point) beside a time column is not data: a named
        # time, or any named index of a table without a time column (``t``), comes back
        counter = pd.api.types.is_integer_dtype(index.dtype) \
            and "time" not in str(index.name).lower() and timed
        names = [None if counter else str(index.name)]
    elif isinstance(index, pd.DatetimeIndex) and not timed:
        names = ["Timestamp"]
    elif isinstance(index, pd.TimedeltaIndex) and not timed:
        names = ["Time"]
    else:
        names = [None]
    keep = [k for k, n in enumerate(names) if n is not None and n not in frame.columns]
    if not keep:
        return frame.reset_index(drop=True)
    front = pd.DataFrame({names[k]: index.get_level_values(k) for k in keep})
    return pd.concat([front, frame.reset_index(drop=True)], axis=1)


#: the name of the column read past the header's last (a separator ending the data rows)
EXTRA = "\x00past the last column"

#: lines looked at to find the header and the separator
_SNIFF_LINES = 200


@dataclass(frozen=True)
class TextLayout:
    """How a text table is laid out: found once from its first lines, used to read it all.

    Attributes
    ----------
    encoding : str
    header : int
        Index of the header line (comment lines, a preamble or a BioLogic header block
        come before it).
    sep, decimal : str
        Field separator (a regular expression for whitespace-aligned tables) and decimal mark.
    units : dict or None
        Column -> unit when the row under the header holds the units (read into the
        names, ``"Time [s]"``).
    names : list of str or None
        A header-less table (its first row is numbers): the names given to its columns.
    columns : list of str
        The names of the columns as read (the header's, or ``names``).
    decimals : dict
        Column position -> its decimal mark, where it is not ``decimal`` (a column of decimal
        commas in a file of decimal points).
    suffixes : dict
        Column -> the unit its numbers carry in each cell (``3.7V``, ``60 s``): stripped
        from the numbers and read into the name (``"Voltage [V]"``).
    """

    encoding: str
    header: int
    sep: str
    decimal: str
    units: dict[str, str] | None
    names: list[str] | None
    columns: list[str]
    decimals: dict[int, str]
    suffixes: dict[str, str] = field(default_factory=dict)

    @property
    def first_data(self) -> int:
        """The row of the first data line counted from the header line (0 when header-less)."""
        return 0 if self.names is not None else 1 + (self.units is not None)

    def read(self, source: Any, **options: Any) -> Any:
        """``pandas.read_csv`` of the table from its header line on (``source`` there): the
        header (and units) rows skipped, ``skiprows`` (a callable) skipping more; one column
        more than the header names, to catch a separator ending the data rows."""
        import pandas as pd

        first, skip = self.first_data, options.pop("skiprows", None)
        options["skiprows"] = list(range(first)) if skip is None \
            else (lambda i: i < first or skip(i))
        return pd.read_csv(source, sep=self.sep, decimal=self.decimal, header=None,
                           names=[*self.columns, EXTRA], dtype={EXTRA: "string"},
                           skipinitialspace=self.sep != WHITESPACE, **options)

    def parser_error(self, exc: Exception, path: Path) -> InputError:
        """The one-line error of a table pandas cannot split (a row with too many fields)."""
        match = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", str(exc))
        if match is None:
            return InputError(f"cannot read {path} as CSV: {first_line(exc)}")
        line, saw = self.header + int(match.group(2)), int(match.group(3))
        return InputError(f"{path}: line {line} has {saw} fields, the header "
                          f"{len(self.columns)}: a value past the last column")

    def tidy(self, frame: pd.DataFrame, path: Path, skipped: int = 0,
             said: int | None = None) -> pd.DataFrame:
        """Names stripped (units read into them); empty columns and rows dropped; numbers
        with grouped thousands read (:mod:`socbounds.signals.decimals`). An empty field past
        the last column (a separator ending the data rows) is dropped; a value there is an
        error naming its line (``skipped``: data rows skipped before ``frame``). A row that
        repeats the header (logs joined) is dropped with a notice (not for the rows before
        ``said``: their notices were given)."""
        import pandas as pd

        first = self.header + self.first_data + skipped + 1  # the line of row 0, from 1
        if not isinstance(frame.index, pd.RangeIndex):  # pandas took column 0 as the index
            raise InputError(f"{path}: line {first} has more fields than the header "
                             f"({len(self.columns)}): a value past the last column")
        extra = frame.pop(EXTRA).to_numpy()
        filled = np.flatnonzero(pd.notna(extra))
        if filled.size:
            k = int(filled[0])
            raise InputError(f"{path}: line {first + int(frame.index[k])} has a value past "
                             f"the last column ({str(extra[k])!r}; the header names "
                             f"{len(self.columns)})")
        if self.names is None and len(frame) and not any(  # a header row: text everywhere
                pd.api.types.is_numeric_dtype(frame[c]) for c in frame.columns):
            names = pd.Series([c.strip() for c in self.columns], index=frame.columns)
            # a joined log's own byte-order mark leads its header line
            text = frame.astype("string").apply(
                lambda col: col.str.lstrip("\ufeff").str.strip().str.strip('"')).fillna("")
            repeats = text.eq(names).all(axis=1).to_numpy()
            if self.units is not None:  # and the units row under it
                units = pd.Series([self.units.get(c, "") for c in distinct_names(self.columns)],
                                  index=frame.columns)
                unit_rows = text.apply(
                    lambda col: col.str.strip("[]()").str.strip()).eq(units).all(axis=1)
                frame = frame.loc[~unit_rows.to_numpy()]
                repeats = repeats[~unit_rows.to_numpy()]
            for row in frame.index[repeats]:
                if said is None or skipped + int(row) >= said:
                    from socbounds.signals.notices import notice

                    notice(f"{path}: line {first + int(row)} repeats the header "
                           "(logs joined?): dropped")
            _check_other_header(frame.loc[~repeats], first, path)
            frame = frame.loc[~repeats]
        frame = _tidy(frame)
        # the names as tidied: ``Temp`` and ``Temp `` are two columns, ``Temp`` and ``Temp.1``
        named = dict(zip(self.columns, distinct_names(self.columns), strict=True))
        for column, unit in self.suffixes.items():  # 3.7V: the unit off, into the name
            if named[column] in frame.columns:
                values = frame[named[column]].astype("string").str.strip()
                frame[named[column]] = values.str.replace(_suffix(unit), "", regex=True)
        from socbounds.signals.decimals import grouped_numbers

        marks = {named[self.columns[j]]: m for j, m in self.decimals.items()
                 if j < len(self.columns)}
        for column in frame.columns:
            if not pd.api.types.is_numeric_dtype(frame[column]):
                numbers = grouped_numbers(frame[column], marks.get(column, self.decimal))
                if numbers is not None:  # thousands grouped: 1.000,5 / 1,000.5 / 1 000
                    frame[column] = numbers
        if self.units is not None:
            frame = frame.rename(columns={c: f"{c} [{u}]" for c, u in self.units.items()})
        if self.suffixes:
            from socbounds.signals.units import UNITS, stated_unit

            frame = frame.rename(columns={  # (a name stating the cells' unit is kept)
                named[c]: f"{named[c]} [{u}]" for c, u in self.suffixes.items()
                if all(stated_unit(c, s)[1] is None for s in UNITS)})
        return frame


#: a number with a unit after it in a cell (``3.7V``, ``60 s``, ``-2,3 mA``)
_SUFFIXED = re.compile(r"^\s*[-+]?[\d.,]*\d(?:[eE][-+]?\d+)?\s*([A-Za-zµμ]+)\s*$")


def _suffix(unit: str) -> str:
    return rf"\s*{re.escape(unit)}$"


def _cell_units(head: pd.DataFrame, path: Path) -> dict[str, str]:
    """Columns whose cells are numbers with one known unit after them (``3.7V``): column ->
    unit (with a notice); a name that states another unit is an error."""
    import pandas as pd

    from socbounds.signals.units import UNITS, stated_unit

    known = set().union(*UNITS.values())
    found: dict[str, str] = {}
    for column in head.columns:
        values = head[column].dropna()
        if column == EXTRA or values.empty or pd.api.types.is_numeric_dtype(values):
            continue
        units = values.astype(str).str.extract(_SUFFIXED)[0]
        if units.isna().any() or units.nunique() != 1 or units.iloc[0].lower() not in known:
            continue
        stated = {stated_unit(str(column), s)[1] for s in UNITS} - {None}
        if stated and str(units.iloc[0]).lower() not in stated:
            raise InputError(f"{path}: column {str(column).strip()!r} states a unit in its "
                             f"name and its cells another ({values.iloc[0]!r}): write one")
        found[str(column)] = str(units.iloc[0])
    if found:
        from socbounds.signals.notices import notice

        notice(f"{path}: the cells of {', '.join(map(repr, (c.strip() for c in found)))} "
               "carry their unit: read as numbers, the unit into the column name")
    return found


#: byte-order marks of the wide Unicode encodings (UTF-32 first: its LE mark starts as UTF-16's)
_WIDE_BOMS = ((codecs.BOM_UTF32_LE, "utf-32", 4), (codecs.BOM_UTF32_BE, "utf-32", 4),
              (codecs.BOM_UTF16_LE, "utf-16", 2), (codecs.BOM_UTF16_BE, "utf-16", 2))


def decode(raw: bytes, path: Path) -> tuple[str, str]:
    """``(text, encoding)`` of a text file's bytes: UTF-16/UTF-32 by their byte-order mark
    (Excel's "Unicode Text"), UTF-8 with or without BOM, else Latin-1. ``raw`` may be the
    file's first lines only: a code unit cut at its end is left out."""
    for bom, encoding, width in _WIDE_BOMS:
        if raw.startswith(bom):
            try:
                text = raw[: len(raw) - len(raw) % width].decode(encoding)
            except UnicodeDecodeError:
                text = ""
            start = text[:4096]
            if "\n" not in start or any(ord(c) < 32 and c not in "\t\r\n" for c in start):
                raise InputError(f"cannot read {path} as CSV: it is a binary file (it starts "
                                 f"as {encoding.upper()} text, but its lines are not text)")
            return text, encoding
    head = raw[:4096]
    if b"\x00" in head:
        half = len(head) / 2
        if len(head) > 8 and max(head[1::2].count(0), head[0::2].count(0)) > 0.4 * half:
            raise InputError(f"cannot read {path}: it looks like UTF-16 text without a "
                             "byte-order mark: save it as UTF-8 (or UTF-16 with its BOM)")
        raise InputError(f"cannot read {path} as CSV: it is a binary file")
    try:
        return raw.decode("utf-8-sig"), "utf-8-sig"
    except UnicodeDecodeError:
        return raw.decode("latin-1"), "latin-1"


def text_layout(lines: list[str], path: Path, encoding: str) -> TextLayout:
    """The layout of a text table from its first lines (all of them, or enough: a few hundred
    past the header); states what it found in a notice (units row, header-less file)."""
    import pandas as pd

    skip = _header_line(lines, path)
    if skip >= len(lines) or not lines[skip].strip():
        raise InputError(f"cannot read {path} as CSV: no header row")
    body = lines[skip + 1: skip + _SNIFF_LINES]
    sep = _consistent_separator(body)[0] if len(body) >= 2 else _separator(lines[skip])
    decimal, decimals = decimal_mark(lines, skip, sep, path)
    head_text = "\n".join(lines[skip: skip + _SNIFF_LINES])
    try:
        columns = [str(c) for c in pd.read_csv(io.StringIO(lines[skip]), sep=sep, nrows=0,
                                               skipinitialspace=sep != WHITESPACE).columns]
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise InputError(f"cannot read {path} as CSV: {first_line(exc)}") from None
    plain = TextLayout(encoding, skip, sep, decimal, None, None, columns, decimals)
    try:
        head = plain.read(io.StringIO(head_text))
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise plain.parser_error(exc, path) from None
    units = _units_row(head.drop(columns=EXTRA))
    from socbounds.signals.notices import notice

    names = None
    if units is not None:
        notice(f"{path}: the row under the header holds units: read into the column names")
    else:
        from socbounds.signals.cyclers import headerless_names

        names = headerless_names(lines[skip], sep, decimal, path)
        if names is not None and len(names) == 3:
            _check_headerless_order(head.drop(columns=EXTRA), path)
    suffixes = {} if names is not None else _cell_units(head.iloc[1:] if units else head, path)
    return TextLayout(encoding, skip, sep, decimal, units, names, names or columns, decimals,
                      suffixes)


#: a cell's voltage [V], to tell a header-less table's columns apart
_CELL_VOLTAGE = (1.0, 5.0)


def _check_headerless_order(head: pd.DataFrame, path: Path) -> None:
    """A header-less table is time, current, voltage (PyBaMM's drive cycles): one whose
    second column reads as a cell's voltage throughout has its columns in another order
    where its third does not (read as it is, the voltage check blamed the cell), and
    cannot tell which is the current where its third does too (a steady current of 1-5 A:
    time, voltage, held current read as it is gave a silently wrong SOC; a held value
    does not tell a current from a voltage logged in 10 mV steps)."""
    import pandas as pd

    def in_range(column: pd.Series) -> float:
        v = pd.to_numeric(column, errors="coerce").to_numpy(dtype=float)
        v = v[np.isfinite(v)]
        if v.size < 3:
            return np.nan
        return float(np.mean((v > _CELL_VOLTAGE[0]) & (v < _CELL_VOLTAGE[1])))

    if not in_range(head.iloc[:, 1]) >= 0.99:  # (NaN: too few numbers to tell)
        return
    volts = f"a cell's voltage ({_CELL_VOLTAGE[0]:g}-{_CELL_VOLTAGE[1]:g} V)"
    # (a voltage's odd drop-out does not make it a current)
    found = (f"its second column reads as {volts} and its third does not"
             if in_range(head.iloc[:, 2]) < 0.9 else
             f"its second and third columns both read as {volts} (which is the current?)")
    raise InputError(
        f"{path} has no header row: a header-less table is read as Time [s], Current [A], "
        f"Voltage [V] (PyBaMM's drive-cycle layout), but {found}: add a header naming the "
        "columns"
    )


#: lines after the header looked at for the decimal mark when the first ones do not tell it
#: (as many as the chunked reader has: the same answer whole and in chunks)
_DECIMAL_LINES = 20_000


def decimal_mark(lines: list[str], header: int, sep: str,
                 path: Path) -> tuple[str, dict[int, str]]:
    """The decimal mark of a table's numbers, from their fields (a quoted ``"3,28"`` in a
    comma-separated file counts; a date-time does not); see
    :func:`socbounds.signals.decimals.sniff_decimal`."""
    from socbounds.signals.decimals import sniff_decimal

    names = [f.strip() for f in fields(lines[header], sep)]
    for stop in (_SNIFF_LINES, _DECIMAL_LINES):
        rows = [fields(line, sep) for line in lines[header + 1: header + stop] if line.strip()]
        if rows and _are_units([f for f in rows[0] if f.strip()]):
            rows = rows[1:]  # a units row: sample 0 is the row under it
        mark = sniff_decimal(names, rows, path, last=stop >= _DECIMAL_LINES
                             or header + stop >= len(lines), separator=sep)
        if mark is not None:
            return mark
    return ".", {}


def _read_text(path: Path) -> pd.DataFrame:
    import pandas as pd

    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read {path} as CSV: {exc}") from None
    text, encoding = decode(raw, path)
    lines = text.splitlines()
    open_end = bool(text) and text[-1] not in "\r\n" and len(lines) > 2
    if open_end and lines[-1].count('"') % 2 and "\x00" not in lines[-1]:
        # a quote left open: no layout reads it
        notice(cut_notice(path, lines[-1]))
        lines, open_end = lines[:-1], False
    layout = text_layout(lines, path, encoding)
    if open_end and len(lines) > layout.header + 2 \
            and looks_cut(lines[-1], lines[-2], layout):
        notice(cut_notice(path, lines[-1]))
        lines = lines[:-1]
    try:
        # blank lines as (empty) rows, dropped by tidy: an error's line number is the file's
        frame = layout.read(io.StringIO("\n".join(lines[layout.header:])),
                            skip_blank_lines=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise layout.parser_error(exc, path) from None
    return layout.tidy(frame, path)


#: a number as a logger writes it, and what a number cut while written may look like
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_NUMBER_START = re.compile(r"[+-]?\d*\.?\d*([eE][+-]?)?")


#: a field that reads as a column's name: it starts with a letter (numbers with a unit
#: after them, ``3.7V``, do not), and is no spelling of NaN or infinity
_NAME = re.compile(r"\s*[\"'\ufeff]?[^\W\d_]")
_NOT_NAME = re.compile(r"\s*[+-]?(nan|inf|infinity)\s*", re.IGNORECASE)


def _check_other_header(rows: pd.DataFrame, first: int, path: str | Path) -> None:
    """Refuse a row of names in the data that is not the header again: a log of another
    layout joined on (its columns reordered, or other units), which would be read as the
    first layout's columns. ``rows``: the data rows as read (before any conversion)."""
    if rows.empty:
        return
    import pandas as pd

    # only rows without a single number are looked at (the rest are data: fast)
    numbers = np.zeros(len(rows), dtype=bool)
    for column in rows.columns:
        numbers |= pd.to_numeric(rows[column], errors="coerce").notna().to_numpy()
    rows = rows.loc[~numbers]
    if rows.empty:
        return

    def name(value: object) -> bool:
        return isinstance(value, str) and bool(_NAME.match(value)) \
            and not _NOT_NAME.fullmatch(value)

    named = rows.map(name)
    empty = rows.isna() | rows.map(lambda v: isinstance(v, str) and not v.strip())
    candidates = np.flatnonzero(((named | empty).all(axis=1) & (named.sum(axis=1) >= 2))
                                .to_numpy())
    if candidates.size:
        k = int(candidates[0])
        fields = ", ".join(str(v).strip() for v in rows.iloc[k].tolist()
                           if isinstance(v, str) and v.strip())[:80]
        raise InputError(
            f"{path}: line {first + int(rows.index[k])} is a header other than the file's "
            f"({fields}): logs of another layout joined on? split the file there, and read "
            "each part with its own columns and units"
        )


def looks_cut(line: str, previous: str, layout: TextLayout) -> bool:
    """Whether a last line without a line end was cut while written, judged against the
    line before it: fewer fields, a quote left open, or a field that stops inside a
    number where the line before holds a number (``3.`` for ``3.28``, ``1e``, ``-``).
    Text fields (``Discharge``) and blank or comment lines are not judged. A row cut
    after a whole digit (``3.2`` for ``3.28``) cannot be told from a complete one."""
    if not line.strip() or line.lstrip().startswith("#") or line.strip() == "\x1a" \
            or "\x00" in line:  # NUL padding is no row being written: its own error
        return False
    if line.count('"') % 2:
        return True

    def split(text: str) -> list[str]:
        parts = text.split() if layout.sep == WHITESPACE else text.split(layout.sep)
        parts = [p.strip() for p in parts]
        while parts and not parts[-1]:  # a separator ending some rows
            parts.pop()
        return [p.replace(",", ".") for p in parts] if layout.decimal == "," else parts

    fields, before = split(line), split(previous)
    if len(fields) < len(before):
        return True
    for value, above in zip(fields, before, strict=False):
        if not value or not _NUMBER.fullmatch(above) or not _NUMBER_START.fullmatch(value):
            continue
        if not _NUMBER.fullmatch(value) or (value.endswith(".") and not above.endswith(".")):
            return True
    return False


def cut_notice(path: str | Path, line: str) -> str:
    """The note on a last line left out as cut."""
    return (f"{path}: its last line has no line end and looks cut (a row still being "
            f"written): {line.strip()[:60]!r} is not read")


def distinct_names(columns: Iterable[object]) -> list[str]:
    """Column names without the spaces around them, each its own: a name that stripping
    makes equal to one before it (``Temp`` and ``Temp ``, a trailing tab) is numbered as
    pandas numbers a repeated header (``Temp.1``), so that no two columns share a name and a
    repeated signal column is refused as one header repeated
    (:func:`socbounds.signals.reader.plan_record`)."""
    stripped = [str(c).strip() for c in columns]
    taken, seen = set(stripped), set()
    names: list[str] = []
    for name in stripped:
        if name in seen:
            k = 1
            while f"{name}.{k}" in taken:
                k += 1
            name = f"{name}.{k}"
            taken.add(name)
        seen.add(name)
        names.append(name)
    return names


def _tidy(frame: pd.DataFrame) -> pd.DataFrame:
    """Names stripped (and kept distinct: :func:`distinct_names`); empty unnamed columns (a
    trailing separator) and empty rows dropped."""
    frame.columns = distinct_names(frame.columns)
    frame = frame.loc[:, [not (c.startswith("Unnamed: ") and frame[c].isna().all())
                          for c in frame.columns]]
    return frame.dropna(how="all").reset_index(drop=True)


def _units_row(frame: pd.DataFrame) -> dict[str, str] | None:
    """Column -> unit when the first data row holds the units (``s``, ``A``, ``V``), else None."""
    import pandas as pd

    if len(frame) < 2:
        return None
    first = {c: str(v).strip().strip("[]()").strip()
             for c, v in zip(distinct_names(frame.columns), frame.iloc[0], strict=True)
             if not pd.isna(v)}
    if not _are_units(list(first.values())):
        return None
    return {c: u for c, u in first.items() if u}


#: units of the other columns a cycler's units row holds (charge, energy, power,
#: temperature, resistance); ``-`` and empty fields (no unit) are not counted
OTHER_UNITS = {"ah", "mah", "as", "mas", "wh", "mwh", "kwh", "j", "kj", "w", "mw", "kw",
               "degc", "°c", "℃", "k", "degf", "°f", "ohm", "mohm", "ω", "mω", "%",
               "v/s", "mv/s", "a/s"}


def _are_units(values: list[str]) -> bool:
    """Whether a row's fields are units (``s``, ``mA``, ``V``, ``h:mm:ss.fff``, ``Ah``,
    ``degC``): none a number, most of those given known."""
    from socbounds.signals.units import UNITS, is_clock_unit

    known = set().union(*UNITS.values(), OTHER_UNITS)
    units = [str(v).strip().strip("[]()").strip() for v in values]
    if not units or any(_is_number(u) for u in units):
        return False
    stated = [u for u in units if u not in ("", "-")]
    return bool(stated) and 2 * sum(u.lower() in known or is_clock_unit(u)
                                    for u in stated) >= len(stated)


def _is_number(text: str) -> bool:
    try:
        float(text.replace(",", "."))
    except ValueError:
        return False
    return True


def _header_line(lines: list[str], path: Path) -> int:
    """Index of the header row: after ``#`` comments, a BioLogic header block, a preamble."""
    if lines and lines[0].strip().upper().startswith("EC-LAB ASCII FILE"):
        return _biologic_header(lines, path)
    k = 0
    while k < len(lines) and (not lines[k].strip() or lines[k].lstrip().startswith("#")):
        k += 1
    window = [line for line in lines[k: k + _SNIFF_LINES] if line.strip()]
    if len(window) < 3:
        return k
    sep = _consistent_separator(window[len(window) // 2:])[0]
    # fields counted without empty ones at the end: a separator ending the data rows only
    widths = [_width(line, sep) for line in window[len(window) // 2:]]
    typical = max(set(widths), key=widths.count)
    while k < len(lines) and (not lines[k].strip() or _width(lines[k], sep) < typical):
        k += 1
    # a preamble's lines may be as wide as the table (``Nominal capacity,2.3,Ah``): the
    # header is the first wide line of names over a row of values (or of units first),
    # looked for up to the first row of values (never past data; a line of values led by
    # a name, ``Serial,12,34``, is a preamble's key and values, not data)
    for j in range(k, min(len(lines), k + _SNIFF_LINES)):
        if _values(lines[j], sep) and _is_value((fields(lines[j], sep) or [""])[0]):
            break
        if _width(lines[j], sep) >= typical and _over_values(lines, j, sep, typical):
            return j
    if k < len(lines) and _values(lines[k], sep):
        _refuse_narrow_header(lines, k, sep, typical, path)
    return k


#: words of a line of column names (of the signals a record must hold)
_SIGNAL_WORDS = ("time", "current", "voltage", "volt", "amp", "zeit", "strom", "spannung")


def _refuse_narrow_header(lines: list[str], k: int, sep: str, typical: int,
                          path: Path) -> None:
    """A line of names right above the first row of values but narrower than the rows
    (a header written with another separator than the data, or short of names) was
    skipped as a preamble: the file would be read as header-less, its units lost."""
    above = next((j for j in range(k - 1, -1, -1) if lines[j].strip()
                  and not lines[j].lstrip().startswith("#")), None)
    if above is None:
        return
    line = lines[above]
    names = [f for f in fields(line, _separator(line)) if f.strip()]
    if len(names) < 2 or any(map(_is_value, names)) \
            or not any(w in line.lower() for w in _SIGNAL_WORDS):
        return
    said = "a tab" if sep == "\t" else "whitespace" if sep == WHITESPACE else repr(sep)
    raise InputError(
        f"{path}: line {above + 1} ({line.strip()[:60]!r}) looks like the column names, but "
        f"split by the data's separator ({said}) it has {_width(line, sep)} field(s) and "
        f"the rows below have {typical}: the header is written with another separator "
        "than the data, or names fewer columns; make them agree"
    )


#: a field of a data row: a number (decimal comma too), a date, a time or a date-time
_VALUE = re.compile(r"[-+]?[\d.,:/ TZ+-]*\d[\d.,:/ TZ+-]*(?:\s*[AaPp][Mm])?")


def _values(line: str, sep: str) -> bool:
    """Whether more than half of a line's non-empty fields are values (a data row)."""
    parts = [f for f in fields(line, sep) if f.strip()]
    return bool(parts) and 2 * sum(map(_is_value, parts)) > len(parts)


def _is_value(field: str) -> bool:
    return bool(_VALUE.fullmatch(field.strip().strip('"')))


def _names_where_values(line: str, below: str, sep: str) -> bool:
    """Whether most of a line's fields above the values of the row ``below`` are names: a
    header (``T1`` or a cell's ``1`` among its names), not a data row whose text columns
    happen to be filled (an event, a step name) over a row like it."""
    under = [_is_value(f) for f in fields(below, sep)]
    above = fields(line, sep) + [""] * max(0, len(under) - len(fields(line, sep)))
    names = [not _is_value(above[c]) for c, value in enumerate(under) if value]
    return 2 * sum(names) > len(names)


def _over_values(lines: list[str], j: int, sep: str, typical: int) -> bool:
    """Whether the next non-blank line after ``j`` (past a row of units) is a data row as
    wide as the table, and ``j`` names its values."""
    after = [k for k in range(j + 1, min(len(lines), j + 4)) if lines[k].strip()]
    if after and _are_units(fields(lines[after[0]], sep)):
        after = after[1:]
    return bool(after) and _width(lines[after[0]], sep) >= typical \
        and _values(lines[after[0]], sep) and _names_where_values(lines[j], lines[after[0]], sep)


def _biologic_header(lines: list[str], path: Path) -> int:
    """The line of a BioLogic export's column names: the one its ``Nb header lines`` points
    at, else (the count is off: an edited file) the first that is names over a row of
    numbers, with a notice."""
    match = re.search(r"header lines\s*:\s*(\d+)", "\n".join(lines[:3]), re.IGNORECASE)
    if match is None:
        raise InputError(f"{path}: a BioLogic text export without its 'Nb header lines'")
    stated = int(match.group(1)) - 1
    found = stated if _names_over_numbers(lines, stated, strict=False) else next(
        (k for k in range(1, min(len(lines) - 1, stated + _SNIFF_LINES))
         if _names_over_numbers(lines, k)), None)
    if found is None:
        raise InputError(f"{path}: a BioLogic text export whose 'Nb header lines' "
                         f"({stated + 1}) does not lead to a row of column names over numbers; "
                         "export it again from EC-Lab")
    if found != stated:
        from socbounds.signals.notices import notice

        notice(f"{path}: its 'Nb header lines' says {stated + 1}, but the column names are "
               f"on line {found + 1}: read from there")
    return found


def _names_over_numbers(lines: list[str], k: int, strict: bool = True) -> bool:
    """Whether line ``k`` holds tab-separated names and the line after it numbers (all of
    them, as many as the names; ``strict=False``: its first field)."""
    if not 0 <= k < len(lines) - 1:
        return False
    names = [f for f in lines[k].split("\t") if f.strip()]
    row = [f for f in lines[k + 1].split("\t") if f.strip()]
    if len(names) < 2 or not row or any(_is_number(f) for f in names):
        return False
    if not strict:
        return _is_number(row[0])
    return len(row) == len(names) and all(_is_number(f) for f in row)


def _width(line: str, sep: str) -> int:
    """The number of fields of a line but for empty ones at its end."""
    parts = fields(line, sep)
    while parts and not parts[-1].strip():
        parts.pop()
    return len(parts)


def _consistent_separator(lines: list[str]) -> tuple[str, int]:
    """The separator that splits (almost) every line into the same number of fields:
    tab, then semicolon, then a pipe, then comma (a decimal comma does not make a comma
    file; a separator inside a quoted field does not count; nor does whitespace ending a
    line that has no tab before it: a trailing tab on a comma file's rows)."""
    lines = [line.rstrip() if "\t" not in line.rstrip() else line for line in lines]
    for sep in SEPARATORS:
        counts = [_count(line, sep) for line in lines]
        typical = max(set(counts), key=counts.count)
        if typical > 0 and counts.count(typical) >= 0.8 * len(counts):
            return sep, typical
    counts = [len(line.split()) - 1 for line in lines]
    typical = max(set(counts), key=counts.count) if counts else 0
    if typical > 0 and counts.count(typical) >= 0.8 * len(counts):
        return WHITESPACE, typical
    return ",", 0


#: the separator of a whitespace-aligned table
WHITESPACE = r"\s+"
#: the separators a text table may use, in the order they are tried (a pipe before a
#: comma: a pipe table may write decimal commas)
SEPARATORS = ("\t", ";", "|", ",")


def fields(line: str, sep: str) -> list[str]:
    """The fields of a line (CSV quoting respected: ``"1,000.0"`` is one field)."""
    if sep == WHITESPACE:
        return line.split()
    if '"' not in line:
        return line.split(sep)
    return next(csv.reader([line], delimiter=sep, skipinitialspace=True), [])


def _count(line: str, sep: str) -> int:
    return len(fields(line, sep)) - 1


def _separator(header: str) -> str:
    counts = {sep: _count(header, sep) for sep in SEPARATORS}
    best = max(counts, key=lambda s: counts[s])
    return best if counts[best] else ","


def find_column(
    frame: pd.DataFrame, path: str | Path, keys: tuple[str, ...], what: str
) -> str:
    """The first column matching one of ``keys`` (exact, then prefix, then substring)."""
    lowered = {str(c).strip().lower(): str(c) for c in frame.columns}
    for match in (
        lambda c, k: c == k,
        lambda c, k: any(c.startswith(k + sep) for sep in " _[/("),
        lambda c, k: len(k) > 2 and k in c,
    ):
        for key in keys:
            for low, original in lowered.items():
                if match(low, key):
                    return original
    raise InputError(
        f"{path}: no {what} column found among {list(frame.columns)}; name it with an option"
    )


def numeric_column(frame: pd.DataFrame, column: str, path: str | Path,
                   missing: bool = False) -> np.ndarray:
    """A column as floats; a non-numeric entry is an :class:`InputError` naming its row
    (``missing``: an empty or missing entry is NaN, not an error)."""
    if column not in frame.columns:
        raise InputError(f"{path}: has no column {column!r} (columns: {list(frame.columns)})")
    import pandas as pd

    if pd.api.types.is_bool_dtype(frame[column]):
        raise InputError(f"{path}: column {column!r} holds booleans (true/false), not "
                         "numbers")
    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(np.isnan(values) & ~(missing & frame[column].isna().to_numpy()))
    if bad.size:
        k = int(bad[0])
        value = frame[column].iloc[k]
        raise InputError(f"{path}: column {column!r} is not a number at sample {k} "
                         f"({shown(value)}){number_hint(value)}")
    return values


def shown(value: object, limit: int = 60) -> str:
    """A cell's value for a message: plain floats, and at most ``limit`` characters (a
    line of NUL padding is not printed whole); a NaN as the missing value it was read
    from."""
    if isinstance(value, float) and math.isnan(value):
        return "a missing value: empty, NaN, NA, null or n/a"
    text = plain(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(str(value))} characters)"


def number_hint(value: object) -> str:
    """What a text that is not a number may be (for the message), or ''."""
    if re.fullmatch(r"\s*[+-]?(\d+\.?\d*|\.\d+)[dD][+-]?\d+\s*", str(value)):
        return " (a Fortran exponent, D for E: write the file with E, 1.5E-03)"
    return ""


def write_frame(frame: pd.DataFrame, path: str | Path) -> Path:
    """Write a DataFrame as CSV, or as Parquet when the name ends in ``.parquet``."""
    path = Path(path)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    try:
        if path.suffix.lower() in PARQUET_SUFFIXES:
            frame.to_parquet(path, index=False)
        else:
            frame.to_csv(path, index=False)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc}") from None
    return path
