"""Cycler exports: which format a table is, what its current sign means, and the
readers that need more than a text parser.

Recognised by their column names (text or Parquet exports):

========================  ==========================================  =======================
format                    recognised by                               positive current means
========================  ==========================================  =======================
Battery Data Format       ``Test Time / s`` + ``Current / A`` or      charge (converted)
                          ``test_time_second`` + ``current_ampere``
Arbin                     ``Test_Time(s)`` + ``Step_Index``           charge (converted)
Neware                    ``Total Time`` + ``Step Type`` or           charge (converted)
                          ``Realtime``/``Record ID``
BioLogic (``.mpt``/mpr)   ``Ewe/V`` or ``Ecell/V``, ``I/mA``          charge (oxidation of the
                                                                      working electrode)
Maccor                    ``Rec#``/``Cyc#`` or ``Amps`` + ``State``   unsigned: the ``State``
                                                                      column (``C``/``D``/``R``)
PyBaMM drive cycle        no header, two or three numeric columns     discharge
========================  ==========================================  =======================

When the caller gives no ``sign``, the format's convention is used and a
:class:`~socbounds.signals.notices.TelemetryWarning` says so: a conversion is stated,
never silent. A ``sign`` given by the caller wins (the voltage-response check of
:mod:`socbounds.signals.sign` still runs). Any other table is read as positive on
discharge (socbounds' and PyBaMM's convention).

Maccor logs the current's magnitude and the direction in its ``State`` (or ``MD``)
column: ``D`` discharge, ``C`` charge, ``R`` rest; other states (``O``, ``S``, ``E``,
``P``...) must carry no current, else the record is refused naming the state. An
export whose current is already signed (it has negative values) is read as positive
on charge, as Maccor signs it.

``.mpr`` (BioLogic's binary format) is read by the optional ``galvani`` package
(GPL-3, so kept out of the core: ``pip install socbounds[cyclers]``), imported only
when such a file is opened; its text export (``.mpt``) needs nothing extra. Excel
exports (``.xlsx``: Arbin, Neware) are read by pandas with the optional ``openpyxl``
(same extra); the data sheet is the first with a time, a current and a voltage
column.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from socbounds.errors import InputError, first_line
from socbounds.signals.units import stated_unit


@dataclass(frozen=True)
class Format:
    """A table's format and its sign convention.

    Attributes
    ----------
    name : str
        ``"Battery Data Format"``, ``"Arbin"``, ..., or ``"table"``.
    sign : str or None
        What a positive current means in it (``"discharge"``/``"charge"``), None when
        the direction comes from a state column.
    state_column : str or None
        Maccor's state column.
    """

    name: str
    sign: str | None
    state_column: str | None = None


TABLE = Format("table", "discharge")


def _lower(columns: list[str]) -> set[str]:
    return {c.strip().lower() for c in columns}


def detect_format(columns: list[str], path: str | Path) -> Format:
    """The format of a table with these column names (see the module notes)."""
    names = _lower(columns)
    suffix = Path(path).suffix.lower()
    if ({"test time / s", "current / a"} <= names
            or {"test_time_second", "current_ampere"} <= names):
        return Format("Battery Data Format", "charge")
    state = next((c for c in columns if c.strip().lower() in ("state", "md")), None)
    if "rec#" in names or "cyc#" in names or ("amps" in names and state is not None):
        return Format("Maccor", None, state)
    squeezed = {re.sub(r"[^a-z0-9#]", "", n) for n in names}
    if "testtimes" in squeezed and ("stepindex" in squeezed or "cycleindex" in squeezed):
        return Format("Arbin", "charge")
    # Neware may state the clock's unit: ``Total Time(h:min:s.ms)``
    unitless = {re.sub(r"[^a-z0-9#]", "", stated_unit(n, "time")[0]) for n in names}
    if "totaltime" in unitless and unitless & {"steptype", "realtime", "recordid"}:
        return Format("Neware", "charge")
    if suffix in (".mpt", ".mpr") or any(n.startswith(("ewe/", "ecell/")) for n in names):
        return Format("BioLogic", "charge")
    return TABLE


def state_direction(states: pd.Series, current: np.ndarray, path: str | Path) -> np.ndarray | None:
    """+1 on discharge, -1 on charge, per sample, from Maccor's state letters.

    ``current`` is the current [A] as logged; the factors returned sign it positive on
    discharge. A current the export already signed (it has negative values; Maccor's own
    convention is positive on charge, but not every export keeps it) takes its direction
    from the state where it says ``D`` or ``C``, and elsewhere the convention most of
    those rows show (None: no such row carries current). An unsigned current's state
    other than ``C``/``D`` with a current above 1 mA is an :class:`InputError` naming it.
    """
    letters = states.astype(str).str.strip().str.upper().str[:1].to_numpy()
    direction = np.where(letters == "D", 1.0, np.where(letters == "C", -1.0, 0.0))
    if (current < 0).any():
        known = (direction != 0.0) & (np.abs(current) > 1e-3)
        if not known.any():
            return None
        agree = float(np.mean(np.sign(current[known]) == direction[known]))
        elsewhere = 1.0 if agree >= 0.5 else -1.0  # positive on discharge, or on charge
        return np.where(direction == 0.0, elsewhere, direction * np.sign(current))
    moving = (direction == 0.0) & (np.abs(current) > 1e-3)
    if moving.any():
        k = int(np.flatnonzero(moving)[0])
        raise InputError(
            f"{path}: state {states.iloc[k]!r} at sample {k} carries {current[k]:.4g} A but "
            "is neither charge (C) nor discharge (D): its direction is unknown; pass "
            "--current-column with a signed current and --sign"
        )
    return np.where(direction == 0.0, 1.0, direction)


def headerless_names(first_line: str, sep: str, decimal: str,
                     path: str | Path) -> list[str] | None:
    """Names for a table whose "header" is numbers (PyBaMM's drive cycles), else None.

    Two columns are ``Time [s]``, ``Current [A]``; three add ``Voltage [V]``;
    other widths are an error asking for a header row.
    """
    fields = [f.strip() for f in re.split(sep, first_line)] if sep == r"\s+" \
        else [f.strip() for f in first_line.split(sep)]
    try:
        [float(f.replace(",", ".") if decimal == "," else f) for f in fields if f]
    except ValueError:
        return None
    width = len([f for f in fields if f])
    names = ["Time [s]", "Current [A]", "Voltage [V]"]
    if width not in (2, 3):
        raise InputError(
            f"{path} has no header row and {width} columns: a header-less table must be "
            "time and current (and voltage); add a header naming the columns"
        )
    from socbounds.signals.notices import notice

    notice(f"{path}: the first row is numbers, not a header: read as "
           f"{', '.join(names[:width])} (PyBaMM's drive-cycle layout)")
    return names[:width]


def read_mpr(path: Path) -> pd.DataFrame:
    """A BioLogic ``.mpr`` file as a table, via the optional ``galvani`` package."""
    try:
        from galvani import BioLogic
    except ImportError:
        raise InputError(
            f"{path}: reading BioLogic .mpr files needs the optional galvani package "
            "(pip install socbounds[cyclers]); or export the file as text (.mpt) in EC-Lab"
        ) from None
    try:
        data = BioLogic.MPRfile(str(path)).data
    except Exception as exc:  # a third-party parser's failure, reported in one line
        raise InputError(f"cannot read {path} as a BioLogic .mpr file: {first_line(exc)}") from None
    return pd.DataFrame(data)


def read_excel(path: Path) -> pd.DataFrame:
    """The data sheet of an ``.xlsx`` export: the first sheet with time, current and voltage."""
    from socbounds.signals.columns import choose_column

    try:
        import openpyxl  # noqa: F401
    except ImportError:
        raise InputError(
            f"{path}: reading .xlsx files needs the optional openpyxl package "
            "(pip install socbounds[cyclers]); or export the data sheet as CSV"
        ) from None
    try:
        sheets = pd.read_excel(path, sheet_name=None)
    except Exception as exc:  # openpyxl's failures on a foreign file, in one line
        raise InputError(f"cannot read {path} as an Excel file: {first_line(exc)}") from None
    data = {}
    for name, frame in sheets.items():
        columns = [str(c) for c in frame.columns]
        try:
            for signal in ("time", "current", "voltage"):
                choose_column(columns, signal, path)
        except InputError:
            continue
        data[str(name)] = frame
    if not data:
        raise InputError(f"{path}: no sheet has time, current and voltage columns (sheets: "
                         f"{', '.join(map(str, sheets))}); export the data sheet as CSV")
    if len(data) == 1:
        return next(iter(data.values()))
    return _joined_sheets(data, path)


def _joined_sheets(data: dict[str, pd.DataFrame], path: Path) -> pd.DataFrame:
    """Data sheets of one layout, one after the other (Arbin splits a long channel over
    sheets of a million rows): joined in order, with a note (only the first was read: half
    a record, exit 0); of different layouts: an error naming them. Sheets of two channels
    are refused where their times start again."""
    from socbounds.signals.notices import notice

    names = list(data)
    layouts = {tuple(str(c) for c in frame.columns) for frame in data.values()}
    if len(layouts) > 1:
        raise InputError(f"{path}: several sheets hold data in different columns "
                         f"({', '.join(map(repr, names))}): export the one to estimate as CSV")
    notice(f"{path}: {len(names)} sheets hold data in the same columns "
           f"({', '.join(map(repr, names))}): read one after the other as one record")
    return pd.concat(list(data.values()), ignore_index=True)
