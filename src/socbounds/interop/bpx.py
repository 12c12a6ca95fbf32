"""BPX (Battery Parameter eXchange) files as socbounds cells, through PyBaMM.

PyBaMM's :meth:`pybamm.ParameterValues.create_from_bpx` reads and validates the file
(with the ``bpx`` package); :func:`socbounds.interop.pybamm.cell_from_pybamm` turns
the values into a :class:`~socbounds.cell.parameters.CellParameters`, refusing
what the SPM cannot represent. BPX's Butler-Volmer kinetics are symmetric, so a
charge-transfer coefficient of 0.5 is filled in when the values lack one.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from socbounds.checks import missing_file
from socbounds.errors import InputError, ParameterError

#: BPX's (symmetric) charge-transfer coefficient
BPX_ALPHA = 0.5


def is_bpx_file(path: str | Path) -> bool:
    """Whether a JSON file is a BPX file (it has BPX's ``Header`` and ``Parameterisation``)."""
    try:
        with Path(path).open(encoding="utf-8") as handle:
            data = json.load(handle)
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and "Header" in data and "Parameterisation" in data


def parameter_values_from_bpx(path: str | Path, *, target_soc: float = 1.0) -> Any:
    """PyBaMM parameter values of a BPX file (needs PyBaMM and bpx)."""
    from socbounds.interop.pybamm import _import_pybamm

    pybamm = _import_pybamm()
    path = Path(path)
    if not path.is_file():
        raise InputError(missing_file(path))
    try:
        with path.open(encoding="utf-8") as handle:
            data = json.load(handle)
        header = data.get("Header", {})
    except (OSError, ValueError, AttributeError):
        data, header = {}, {}
    _check_windows(data, path)
    _check_ocp_tables(data, path)
    _check_no_booleans(data, path)
    if isinstance(header, dict) and str(header.get("Model", "")).upper() == "SPM":
        raise ParameterError(
            f"{path} is an SPM-form BPX file (no electrolyte section), which PyBaMM's "
            "create_from_bpx cannot read: use the file's full (DFN) form"
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # bpx's note on legacy v0.x files
            # PyBaMM >= 26 sets 100 % by default and deprecates the argument
            extra = {} if target_soc == 1.0 else {"target_soc": target_soc}
            values = pybamm.ParameterValues.create_from_bpx(str(path), **extra)
    except ImportError:
        raise ParameterError("reading BPX files needs the bpx package: pip install "
                             "'socbounds[pybamm]'") from None
    except Exception as exc:  # bpx's validation and PyBaMM's conversion, in one line
        reason = " ".join(str(exc).split())[:300] or type(exc).__name__
        raise ParameterError(f"cannot read {path} as a BPX file: {reason}") from None
    for electrode in ("Negative", "Positive"):
        key = f"{electrode} electrode charge transfer coefficient"
        if key not in values.keys():
            values.update({key: BPX_ALPHA}, check_already_exists=False)
    return values


def _electrode_sections(data: Any) -> Iterator[tuple[str, dict[str, Any]]]:
    """The electrode sections of a BPX file's parameterisation that are mappings (a
    missing or malformed one is left to bpx's validation)."""
    sections = data.get("Parameterisation") if isinstance(data, dict) else None
    for electrode in ("Negative electrode", "Positive electrode"):
        section = sections.get(electrode) if isinstance(sections, dict) else None
        if isinstance(section, dict):
            yield electrode, section


def _check_windows(data: Any, path: Path) -> None:
    """Refuse an electrode's stoichiometry window outside ``0 <= min < max <= 1``: the
    initial concentrations (and so the cell's lithium inventory) are read from it, and
    neither bpx nor PyBaMM checks it."""
    for electrode, section in _electrode_sections(data):
        low: Any = section.get("Minimum stoichiometry")
        high: Any = section.get("Maximum stoichiometry")
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (low, high)):
            continue  # missing or not a number: bpx's validation names it
        if not 0.0 <= low < high <= 1.0:
            raise ParameterError(
                f"{path}: the {electrode.lower()}'s stoichiometry window [{low:g}, {high:g}] "
                "must satisfy 0 <= minimum < maximum <= 1"
            )


#: the largest open-circuit potential [V] an electrode's table may hold (lithium metal is
#: 0 V; no intercalation electrode is above about 5 V)
_OCP_MAX = 10.0


def _check_ocp_tables(data: Any, path: Path) -> None:
    """Refuse an electrode's tabulated ``OCP [V]`` in millivolts (PyBaMM reads it, and
    the first message is then about the other electrode's exchange current)."""
    for electrode, section in _electrode_sections(data):
        table = section.get("OCP [V]")
        values = table.get("y") if isinstance(table, dict) else None
        if not isinstance(values, list) or not all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            continue  # an expression, or not numbers: bpx's validation names it
        largest = max((abs(v) for v in values), default=0.0)
        if largest > _OCP_MAX:
            raise ParameterError(
                f"{path}: the {electrode.lower()}'s 'OCP [V]' table reaches {largest:g} V, "
                f"beyond any electrode's potential: millivolts? give it in volts"
            )


def _check_no_booleans(data: Any, path: Path) -> None:
    """Refuse a true or false where BPX wants a number: bpx's validation would read it
    as 1 or 0 (a diffusivity of ``true`` is 1 m2/s) without a word."""
    def walk(node: Any, where: str) -> None:
        if isinstance(node, bool):
            raise ParameterError(f"{path}: {where} is {str(node).lower()}, not a number")
        if isinstance(node, dict):
            for key, value in node.items():
                walk(value, f"{where} / {key}" if where else str(key))
        elif isinstance(node, list):
            for index, value in enumerate(node):
                walk(value, f"{where} [{index}]")

    if isinstance(data, dict):
        walk(data.get("Parameterisation"), "")


def cell_from_bpx(path: str | Path, *, name: str | None = None) -> Any:
    """A :class:`~socbounds.cell.parameters.CellParameters` from a BPX file."""
    import numpy as np

    from socbounds.interop.pybamm import cell_from_pybamm

    values = parameter_values_from_bpx(path)
    try:  # (numpy's warnings at a curve's singular points: the values are judged)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return cell_from_pybamm(values, name=name or Path(path).stem)
    except ParameterError as exc:  # the file's name in front: which of the user's files
        raise ParameterError(f"{path}: {exc}") from None
