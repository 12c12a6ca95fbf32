"""A cell in a file: ``cell.json`` (versioned, validated on load, round-trip exact).

Layout of version 1::

    {
      "format": "socbounds-cell",
      "version": 1,
      "cell": {
        "name": "...",
        "parameters": {"L_n": 7e-05, ..., "E_R_f": 0.0},
        "ocp_n": {"kind": "builtin", "name": "graphite_Chen2020"},
        "ocp_p": {"kind": "table", "name": "...", "stoichiometry": [...], "potential": [...]}
      },
      "...": {}
    }

Every numerical attribute of :class:`~socbounds.cell.parameters.CellParameters` is
stored under its attribute name, in SI units. An OCP is a built-in curve by name
(:data:`socbounds.cell.ocp.BUILTIN_OCPS`) or a table; any other analytic curve is
an error on writing (tabulate it with :func:`socbounds.cell.ocp.tabulate`). Floats
are written with Python's shortest round-trip representation, so a cell read back
equals the one written, bit for bit. Other top-level keys are *sections* written
beside the cell (a fit report, the uncertainty model of the fit): any JSON value,
returned untouched by :func:`read_cell_file`; JSON has no infinity, so a non-finite
number in a section is written as ``null`` (an interval unbounded above reads
``[0.0, null]``).

Reading checks the format name, the version, that every parameter is present, a
number and nothing unknown is there, the OCP entries, and then the cell's own
validation; each failure is one :class:`~socbounds.errors.InputError` line naming
the file and the entry.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Integral, Real
from pathlib import Path
from typing import Any

import numpy as np

from socbounds.cell.ocp import BUILTIN_OCPS, OCP, TabulatedOCP
from socbounds.cell.parameters import CellParameters
from socbounds.errors import InputError, ParameterError, SocboundsError

#: the value of the ``"format"`` key
FORMAT = "socbounds-cell"
#: the version written; files of a newer version are refused
VERSION = 1

#: numerical attributes of a cell, in file order
NUMERIC_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(CellParameters) if f.name not in ("ocp_n", "ocp_p", "name")
)
_RESERVED = ("format", "version", "cell")


@dataclass(frozen=True)
class CellFile:
    """What a ``cell.json`` holds: the cell and the sections written beside it."""

    cell: CellParameters
    sections: dict[str, Any]


def _ocp_entry(curve: OCP, label: str) -> dict[str, Any]:
    if isinstance(curve, TabulatedOCP):
        return {
            "kind": "table",
            "name": curve.name,
            "stoichiometry": [float(v) for v in curve.stoichiometry],
            "potential": [float(v) for v in curve.potential],
        }
    if BUILTIN_OCPS.get(curve.name) is curve:
        return {"kind": "builtin", "name": curve.name}
    raise ParameterError(
        f"the {label} OCP {curve!r} is neither a built-in curve nor a table, so it cannot be "
        "written to a cell file: tabulate it (socbounds.cell.ocp.tabulate)"
    )


def cell_to_dict(cell: CellParameters) -> dict[str, Any]:
    """The ``"cell"`` entry of a cell file (JSON-able)."""
    return {
        "name": cell.name,
        "parameters": {attr: float(getattr(cell, attr)) for attr in NUMERIC_FIELDS},
        "ocp_n": _ocp_entry(cell.ocp_n, "negative"),
        "ocp_p": _ocp_entry(cell.ocp_p, "positive"),
    }


def _finite(value: Any) -> Any:
    """A section's value with every non-finite number as None (JSON's null)."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, Integral):
        return int(value)
    if isinstance(value, Real):
        number = float(value)
        return number if math.isfinite(number) else None
    if isinstance(value, Mapping):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(item) for item in value]
    if hasattr(value, "tolist") and hasattr(value, "dtype"):  # a NumPy array or scalar
        return _finite(value.tolist())
    return value


def write_cell(cell: CellParameters, path: str | Path, /, **sections: Any) -> Path:
    """Write ``cell`` (and JSON-able ``sections``) to ``path`` as a cell file.

    A non-finite number in a section is written as ``null``.

    Raises
    ------
    ParameterError
        If an OCP cannot be written or a section name is reserved.
    InputError
        If a section is not JSON-able or the file cannot be written.
    """
    if not isinstance(cell, CellParameters):
        raise ParameterError(f"cell must be CellParameters, got {type(cell).__name__}")
    reserved = sorted(set(sections) & set(_RESERVED))
    if reserved:
        raise ParameterError(f"section name(s) {', '.join(reserved)} are reserved in a cell file")
    document = {"format": FORMAT, "version": VERSION, "cell": cell_to_dict(cell),
                **{name: _finite(value) for name, value in sections.items()}}
    try:
        text = json.dumps(document, indent=1, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise InputError(f"cannot write the cell file {path}: {exc}") from None
    path = Path(path)
    try:
        if path.parent and not path.parent.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text + "\n")
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc}") from None
    return path


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not np.isfinite(float(value)):
        raise InputError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _ocp_from(entry: object, where: str) -> OCP:
    if not isinstance(entry, dict):
        raise InputError(f"{where} must be an object, got {type(entry).__name__}")
    kind = entry.get("kind")
    if kind == "builtin":
        name = entry.get("name")
        if name not in BUILTIN_OCPS:
            raise InputError(
                f"{where}: unknown built-in OCP {name!r} (known: {', '.join(BUILTIN_OCPS)})"
            )
        return BUILTIN_OCPS[name]
    if kind == "table":
        missing = {"name", "stoichiometry", "potential"} - set(entry)
        if missing:
            raise InputError(f"{where}: table without {', '.join(sorted(missing))}")
        columns = []
        for key in ("stoichiometry", "potential"):
            values = entry[key]
            if not isinstance(values, list):
                raise InputError(f"{where}.{key} must be a list of numbers")
            columns.append([_number(v, f"{where}.{key}[{k}]") for k, v in enumerate(values)])
        try:
            return TabulatedOCP(np.array(columns[0]), np.array(columns[1]), name=str(entry["name"]))
        except SocboundsError as exc:
            raise InputError(f"{where}: {exc}") from None
    raise InputError(f"{where}.kind must be 'builtin' or 'table', got {kind!r}")


def cell_from_dict(entry: object, where: str = "cell") -> CellParameters:
    """Inverse of :func:`cell_to_dict`, validated (``where`` names it in messages)."""
    if not isinstance(entry, dict):
        raise InputError(f"{where} must be an object, got {type(entry).__name__}")
    unknown = sorted(set(entry) - {"name", "parameters", "ocp_n", "ocp_p"})
    missing = sorted({"name", "parameters", "ocp_n", "ocp_p"} - set(entry))
    if unknown or missing:
        what = "; ".join(p for p in (
            f"missing {', '.join(missing)}" if missing else "",
            f"unknown {', '.join(unknown)}" if unknown else "") if p)
        raise InputError(f"{where}: {what}")
    params = entry["parameters"]
    if not isinstance(params, dict):
        raise InputError(f"{where}.parameters must be an object")
    unknown = sorted(set(params) - set(NUMERIC_FIELDS))
    missing = sorted(set(NUMERIC_FIELDS) - set(params))
    if unknown:
        raise InputError(f"{where}.parameters: unknown parameter(s) {', '.join(unknown)}")
    if missing:
        raise InputError(f"{where}.parameters: missing parameter(s) {', '.join(missing)}")
    values = {k: _number(v, f"{where}.parameters.{k}") for k, v in params.items()}
    try:
        return CellParameters(
            **values,
            ocp_n=_ocp_from(entry["ocp_n"], f"{where}.ocp_n"),
            ocp_p=_ocp_from(entry["ocp_p"], f"{where}.ocp_p"),
            name=str(entry["name"]),
        )
    except ParameterError as exc:
        raise InputError(f"{where}: {exc}") from None


def read_cell_file(path: str | Path) -> CellFile:
    """Read and validate a cell file: the cell and the sections beside it."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such cell file: {path}")
    try:
        document = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path}: {exc}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path} is not JSON: {exc}") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise InputError(f"{path} is not a socbounds cell file (no \"format\": \"{FORMAT}\")")
    version = document.get("version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise InputError(f"{path}: version must be a whole number >= 1, got {version!r}")
    if version > VERSION:
        raise InputError(
            f"{path} is a version {version} cell file; this socbounds reads up to version "
            f"{VERSION}: upgrade socbounds"
        )
    if "cell" not in document:
        raise InputError(f"{path} has no \"cell\" entry")
    cell = cell_from_dict(document["cell"], where=f"{path}: cell")
    sections = {k: v for k, v in document.items() if k not in _RESERVED}
    return CellFile(cell, sections)


def read_cell(path: str | Path) -> CellParameters:
    """The cell of a cell file (see :func:`read_cell_file`)."""
    return read_cell_file(path).cell
