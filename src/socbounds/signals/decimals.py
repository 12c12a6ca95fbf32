"""Decimal marks and thousands separators in text tables.

A number in a text table may group its thousands: ``1.000`` (a thousand, in a file
whose decimal mark is the comma), ``1,000.5`` (in a file with a decimal point: in a
quoted field of a comma-separated file, or in a semicolon- or tab-separated one),
``1 000`` (a space, a no-break or a thin space). The decimal mark is found from the
file's numbers, column by column (:func:`sniff_decimal`); a grouping that could
also be a decimal mark (``1,000`` and nothing else telling) is an error naming the
column, the sample and the value, never a guess. :func:`grouped_numbers` then reads
the grouped numbers of a column.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

from socbounds.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

#: characters that group thousands besides the mark that is not the decimal one
SPACES = " \u00a0\u2009\u202f"
_MANTISSA = re.compile(rf"[+-]?(?P<m>[\d.,{SPACES}]*\d[\d.,{SPACES}]*)(?:[eE][+-]?\d+)?")


def _grouped(integer: str, group: str) -> bool:
    """Whether ``integer`` is digits grouped in threes by ``group`` (``1.000.000``)."""
    parts = integer.split(group)
    return (len(parts) > 1 and 1 <= len(parts[0]) <= 3 and parts[0][0] != "0"
            and all(len(p) == 3 for p in parts[1:]) and all(p.isdigit() for p in parts))


def evidence(token: str) -> str | None:
    """What a field says of the decimal mark: ``","`` or ``"."`` (it can only be read with
    that mark), ``"?"`` (``1,000``: a decimal comma or a grouping comma), ``"?."``
    (``1.000``: likewise with a dot), or None (no mark, or not a number)."""
    match = _MANTISSA.fullmatch(token.strip())
    if match is None:
        return None
    m = match.group("m")
    if m[0] in SPACES or m[-1] in SPACES:
        return None
    spaced = next((c for c in SPACES if c in m), None)
    marks = [c for c in ".," if c in m]
    if not marks:
        return None
    if len(marks) == 2:  # the last mark is the decimal one, the other groups
        decimal = "." if m.rfind(".") > m.rfind(",") else ","
        group = "," if decimal == "." else "."
        integer_part, _, frac = m.rpartition(decimal)
        if not frac.isdigit() or not _grouped(integer_part, group):
            return None
        return decimal
    mark = marks[0]
    other = "," if mark == "." else "."
    if m.count(mark) > 1:  # several: grouping, so the decimal mark is the other
        return other if _grouped(m, mark) else None
    integer_part, _, frac = m.partition(mark)
    if spaced is not None:  # 1 000,5: the spaces group, the mark is the decimal one
        return mark if frac.isdigit() and _grouped(integer_part, spaced) else None
    if not frac.isdigit() and frac:
        return None
    if len(frac) == 3 and integer_part and _grouped(f"{integer_part}{mark}{frac}", mark):
        return "?" if mark == "," else "?."  # either; a dot alone is a point by default
    return mark


def sniff_decimal(names: list[str], rows: list[list[str]], path: str | Path,
                  last: bool = True, separator: str = ",") -> tuple[str, dict[int, str]] | None:
    """The decimal mark of a text table from the fields of its first rows: the file's, and
    the columns' (by position) that differ from it.

    A field that can only be read with one mark decides its column's; both marks in one
    column is an error. A column with only a ``1,000`` follows the others; when they do
    not tell (none decided, or they disagree) it is an error naming its column, sample and
    value (``last``: no more rows to look at; else None, to look further), except in a
    table not separated by commas (``separator``), where a lone ``1,000`` is a decimal
    comma unless other columns have points: a semicolon or a tab separates the fields
    where the comma is the decimal mark. Without any mark the decimal mark is the point.
    """
    seen: dict[int, dict[str, tuple[int, str]]] = {}
    for k, row in enumerate(rows):
        for j, token in enumerate(row):
            kind = evidence(token)
            if kind is not None:
                seen.setdefault(j, {}).setdefault(kind, (k, token.strip()))

    def where(j: int, kind: str, named: bool = True) -> str:
        k, token = seen[j][kind]
        name = names[j] if j < len(names) else f"field {j + 1}"
        return (f"column {name!r}, " if named else "") + f"sample {k} ({token!r})"

    marks: dict[int, str] = {}
    for j, kinds in seen.items():
        if "," in kinds and "." in kinds:
            raise InputError(
                f"{path}: {where(j, ',')} has a decimal comma, {where(j, '.', False)} a "
                "decimal point: the column mixes decimal marks; write it with one")
        if "," in kinds or "." in kinds:
            marks[j] = "," if "," in kinds else "."
    found = set(marks.values())
    for j, kinds in seen.items():
        if j in marks:
            continue
        if "?." in kinds and "?" not in kinds and found != {",", "."}:
            marks[j] = "," if found == {","} else "."  # a dot groups only in a comma file
        elif "?" in kinds and separator != "," and found <= {","}:
            marks[j] = ","  # a semicolon or tab table: the comma is the decimal mark
        elif "?" in kinds or "?." in kinds:
            if len(found) != 1:
                if not last:
                    return None
                kind = "?" if "?" in kinds else "?."
                raise InputError(
                    f"{path}: {where(j, kind)} could be a decimal mark or a thousands "
                    "separator, and no other number tells which: write the numbers with "
                    "one decimal mark (or more decimals)")
            marks[j] = next(iter(found))
    commas = sum(m == "," for m in marks.values())
    mark = "," if 2 * commas > len(marks) else "."
    return mark, {j: m for j, m in marks.items() if m != mark}


def _pattern(decimal: str) -> re.Pattern[str]:
    group = "." if decimal == "," else ","
    g = f"[{re.escape(group)}{SPACES}]"
    d = re.escape(decimal)
    # ASCII digits only (re.ASCII): a full-width or Arabic-Indic digit is no number here
    return re.compile(rf"[+-]?(?:\d{{1,3}}(?P<g>{g})\d{{3}}(?:(?P=g)\d{{3}})*|\d+)"
                      rf"(?:{d}\d*)?(?:[eE][+-]?\d+)?", re.ASCII)


_PATTERNS = {mark: _pattern(mark) for mark in ".,"}


def grouped_numbers(values: pd.Series, decimal: str) -> pd.Series | None:
    """A text column of numbers as floats when every entry is a number under the file's
    ``decimal`` mark, its thousands grouped or not (``1.000,5`` with a decimal comma,
    ``1,000.5`` or ``1 000.5`` with a point); None otherwise (text, dates: left as they are)."""
    import pandas as pd

    text = values.dropna().astype(str).str.strip()
    pattern = _PATTERNS[decimal]
    if text.empty or pattern.fullmatch(text.iloc[0]) is None \
            or not text.map(lambda v: pattern.fullmatch(v) is not None).all():
        return None
    group = "." if decimal == "," else ","
    cleaned = values.astype("string").str.strip().str.replace(f"[{re.escape(group)}{SPACES}]",
                                                              "", regex=True)
    if decimal == ",":
        cleaned = cleaned.str.replace(",", ".", regex=False)
    return pd.to_numeric(cleaned).astype(float)
