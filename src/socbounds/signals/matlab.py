"""MATLAB ``.mat`` files of cycler tests (read with :func:`scipy.io.loadmat`).

Such an export holds either one struct whose fields are the logged signals (as in
Kollmeyer's Panasonic 18650PF data: a struct ``meas`` with ``Time``, ``Voltage``,
``Current``, ``Ah``, ``Battery_Temp_degC``, ``TimeStamp``, ...), or the signals as
top-level variables. Signals are found by name (case-insensitive):

- time: ``Time``, ``t``, ``time_s`` ... [s]
- current: ``Current``, ``I`` ... [A] (the ``sign`` option says what positive means)
- voltage: ``Voltage``, ``V`` ... [V]
- temperature (optional): a field naming a battery or cell temperature, in degC when
  the name says ``degC``/``C`` or its values are below :data:`CELSIUS_BELOW` (with a
  notice), else K -> "Temperature [K]"
- charge counter (optional): ``Ah`` -> "Discharge capacity [A.h]" (signed like the
  current: positive when discharging)
- timestamps (optional): ``TimeStamp`` strings such as ``1/2/2020 3:04:05 PM``: the
  wall-clock start of the record, used to join records of one test split across
  files (:func:`socbounds.signals.join.join_records`)

Rows with the same time as the row before (a tester logging a step twice) are
dropped, keeping the last of them; time going backwards is an error. MATLAB v7.3
files (HDF5) are not read by scipy: re-save them with ``save -v7``.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from socbounds.checks import missing_file
from socbounds.errors import InputError, first_line

#: an unlabelled temperature field below this is in degC (no cell works near 0 K)
CELSIUS_BELOW = 150.0

#: field names per signal, lower case, in order of preference
FIELD_KEYS: dict[str, tuple[str, ...]] = {
    "time": ("time", "time_s", "t", "test_time", "testtime"),
    "current": ("current", "current_a", "i", "i_a"),
    "voltage": ("voltage", "voltage_v", "v", "v_v"),
    "temperature": ("battery_temp_degc", "cell_temp_degc", "battery_temperature",
                    "cell_temperature", "temperature"),
    "capacity": ("ah", "amp_hours", "capacity_ah"),
    "timestamp": ("timestamp", "time_stamp", "datetime"),
}
#: formats tried for timestamp strings (MATLAB's datestr, ``01-May-2024 10:00:00``,
#: among them), each also with fractional seconds
_STAMPS = ("%m/%d/%Y %I:%M:%S %p", "%Y-%m-%d %H:%M:%S", "%d/%m/%Y %H:%M:%S",
           "%Y-%m-%dT%H:%M:%S", "%d-%b-%Y %H:%M:%S")
TIMESTAMP_FORMATS = _STAMPS + tuple(f.replace("%S", "%S.%f") for f in _STAMPS)


def _load(path: Path) -> dict[str, Any]:
    from scipy.io import loadmat

    if not path.is_file():
        raise InputError(missing_file(path))
    try:
        return loadmat(path, squeeze_me=True, struct_as_record=False)
    except NotImplementedError:
        raise InputError(
            f"{path} is a MATLAB v7.3 (HDF5) file, which scipy cannot read: re-save it in "
            "MATLAB with save(..., '-v7')"
        ) from None
    except Exception as exc:  # scipy's reader fails in many ways on a foreign file
        raise InputError(f"cannot read {path} as a MATLAB file: {first_line(exc)}") from None


def _signals(contents: dict[str, Any], path: Path) -> dict[str, Any]:
    """Field name -> value, from the single struct or from the top-level variables."""
    from scipy.io.matlab import mat_struct

    variables = {k: v for k, v in contents.items() if not k.startswith("__")}
    structs = {k: v for k, v in variables.items() if isinstance(v, mat_struct)}
    if len(structs) == 1:
        (struct,) = structs.values()
        names: list[str] = struct._fieldnames  # type: ignore[attr-defined]
        return {field: getattr(struct, field) for field in names}
    if len(structs) > 1:
        raise InputError(
            f"{path} holds several structs ({', '.join(sorted(structs))}): pass the one "
            "with the signals as struct=..."
        )
    if not variables:
        raise InputError(f"{path} holds no variables")
    return variables


def _find(fields: dict[str, Any], signal: str) -> str | None:
    lowered = {k.lower(): k for k in fields}
    for key in FIELD_KEYS[signal]:
        if key in lowered:
            return lowered[key]
    return None


def _column(value: Any, name: str, path: Path, size: int | None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{path}: field {name!r} is not numeric") from None
    if size is not None and arr.size != size:
        raise InputError(f"{path}: field {name!r} has {arr.size} samples, time has {size}")
    return arr


def _start_time(value: Any, path: Path) -> float | None:
    """POSIX seconds (read as UTC) of the first timestamp string, or None (with a note
    where it is in no format known: the start time is optional, the signals are whole)."""
    first = np.asarray(value).ravel()
    if first.size == 0 or not isinstance(first[0], str):
        return None
    text = first[0].strip()
    for fmt in TIMESTAMP_FORMATS:
        try:
            moment = _dt.datetime.strptime(text, fmt)
        except ValueError:
            continue
        return moment.replace(tzinfo=_dt.UTC).timestamp()
    from socbounds.signals.notices import notice

    notice(f"{path}: the timestamp {text!r} is in no format known: read without a start "
           "time (records of one test cannot be joined by it)")
    return None


def read_mat(
    path: str | Path, *, sign: str = "discharge", struct: str | None = None
) -> tuple[pd.DataFrame, float | None]:
    """A cycler test in a ``.mat`` file as a table in SI units.

    Parameters
    ----------
    path : str or Path
        The file.
    sign : {"discharge", "charge"}
        What a positive current in the file means; the table's current is positive
        on discharge.
    struct : str, optional
        The variable holding the signals, when the file has several structs.

    Returns
    -------
    frame : pandas.DataFrame
        ``Time [s]``, ``Current [A]``, ``Voltage [V]`` and, when present,
        ``Temperature [K]`` and ``Discharge capacity [A.h]``.
    start_time : float or None
        Wall-clock time of the first sample (POSIX seconds, timestamps read as UTC),
        when the file has timestamps.
    """
    from socbounds.signals.io import sign_factor

    factor = sign_factor(sign)
    path = Path(path)
    contents = _load(path)
    if struct is not None:
        if struct not in contents:
            raise InputError(f"{path} has no variable {struct!r}")
        contents = {struct: contents[struct]}
    fields = _signals(contents, path)
    names = {signal: _find(fields, signal) for signal in FIELD_KEYS}
    required = {}
    for signal in ("time", "current", "voltage"):
        found = names[signal]
        if found is None:
            raise InputError(f"{path}: no {signal} field among {sorted(fields)}")
        required[signal] = found
    time = _column(fields[required["time"]], required["time"], path, None)
    data = {
        "Time [s]": time,
        "Current [A]": factor * _column(fields[required["current"]], required["current"], path,
                                        time.size),
        "Voltage [V]": _column(fields[required["voltage"]], required["voltage"], path,
                               time.size),
    }
    if names["temperature"] is not None:
        name = names["temperature"]
        temp = _column(fields[name], name, path, time.size)
        celsius = "degc" in name.lower() or name.lower().endswith("_c")
        if not celsius and float(np.nanmedian(temp)) < CELSIUS_BELOW:
            from socbounds.signals.notices import notice

            celsius = True  # no cell works near 0 K: the field is in degC
            notice(f"{path}: the field {name!r} is around {float(np.nanmedian(temp)):.4g}, "
                   "read as degC (a temperature in K would be above 150)")
        data["Temperature [K]"] = temp + 273.15 if celsius else temp
    if names["capacity"] is not None:
        name = names["capacity"]
        data["Discharge capacity [A.h]"] = factor * _column(fields[name], name, path, time.size)
    start = None
    if names["timestamp"] is not None:
        start = _start_time(fields[names["timestamp"]], path)
    frame = pd.DataFrame(data)
    # a tester may log one instant twice: keep the last row of each repeated time
    repeated = np.r_[np.diff(time) == 0, False]
    if repeated.any():
        from socbounds.signals.notices import notice

        count = int(repeated.sum())
        notice(f"{path}: {count} row{'s' if count > 1 else ''} logged at a time logged again "
               "on the next row (a tester's step boundary): the later row of each is kept")
        frame = frame[~repeated].reset_index(drop=True)
    frame.attrs["time field"] = required["time"]  # (for messages about it)
    return frame, start
