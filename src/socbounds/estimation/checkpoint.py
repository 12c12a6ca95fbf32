"""Checkpoints of the interval observer: its state as small, versioned, plain values.

A checkpoint holds the settings, a fingerprint of the cell and the state carried from
sample to sample (:class:`~socbounds.estimation.core.RunState`): the stacked
sensitivity states, the screening's memory and, in certified mode, the engine's
filters on shared rates. Never the discretisation caches (they are rebuilt from the
settings). Arrays are stored as the exact bytes of their float64 values (base64), so that
a resumed run equals the uninterrupted one bit for bit. Loading validates the format, the
version, the cell and every shape, each failure a one-line :class:`ParameterError`.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from socbounds.cell.parameters import CellParameters
from socbounds.errors import ParameterError
from socbounds.estimation.anchoring import AnchorState
from socbounds.estimation.bounds import Bounds
from socbounds.estimation.certified import CertifiedState
from socbounds.estimation.core import ObserverCore, RunState
from socbounds.estimation.observer import THETA_NAMES
from socbounds.estimation.screening import WHOLE_ARRAYS, Screening, ScreenState
from socbounds.estimation.uncertainty import UncertaintyModel

FORMAT = "socbounds.IntervalObserver"
VERSION = 11
#: stoichiometries at which the OCPs enter the cell's fingerprint
_PROBE = np.array([0.05, 0.2, 0.4, 0.6, 0.8, 0.95])


def _array(a: np.ndarray) -> list[Any]:
    """``[dtype, shape, data]``: the array's exact bytes as base64 (a list, not a mapping:
    the keys of a few dozen small arrays were a tenth of a certified state)."""
    a = np.ascontiguousarray(a)
    return [str(a.dtype), list(a.shape), base64.b64encode(a.tobytes()).decode("ascii")]


#: arrays of the state stored as integers (every other one is float64)
_INTEGER_ARRAYS = (*WHOLE_ARRAYS, "count")


def _pack(state: Any, names: tuple[str, ...]) -> dict[str, list[Any]]:
    """Per-cell arrays of one shape, stacked by dtype: ``{"float64": ..., "int64": ...}``
    (rows in the order of ``names``, a fixed order of this version)."""
    out = {}
    for kind in ("float64", "int64"):
        rows = [getattr(state, name) for name in names if _kind(name) == kind]
        if rows:
            out[kind] = _array(np.stack([np.asarray(r, dtype=kind) for r in rows]))
    return out


def _unpack(d: Any, names: tuple[str, ...], width: tuple[int, ...] | None, what: str, *,
            finite: bool = True) -> dict[str, np.ndarray]:
    """The arrays :func:`_pack` stored, each of shape ``width`` if given."""
    out = {}
    for kind in ("float64", "int64"):
        own = [name for name in names if _kind(name) == kind]
        if not own:
            continue
        if not isinstance(d, Mapping) or kind not in d:
            raise ParameterError(f"checkpoint: {what} has no {kind} arrays")
        a = _unarray(d[kind], None, f"{what} {kind} arrays", expected=kind, finite=finite)
        if a.ndim < 1 or a.shape[0] != len(own) or (width is not None and a.shape[1:] != width):
            raise ParameterError(
                f"checkpoint: {what} {kind} arrays have shape {a.shape}, this observer needs "
                f"({len(own)}, {', '.join(map(str, width)) if width else 'cells'})")
        out.update({name: a[k].copy() for k, name in enumerate(own)})
    return out


def _kind(name: str) -> str:
    return "int64" if name in _INTEGER_ARRAYS else "float64"


def _unarray(d: Any, shape: tuple[int, ...] | None, what: str, *,
             finite: bool = True, expected: str = "float64") -> np.ndarray:
    """The array stored in ``d``: its dtype the one written (an edited dtype would
    reinterpret the bytes), its ``shape`` if given, finite unless ``finite`` is False
    (the screening's memory holds NaN and inf as markers)."""
    try:
        if not isinstance(d, list) or len(d) != 3:
            raise ValueError("not [dtype, shape, data]")
        dtype, stored_shape, data = d
        if dtype != expected:
            raise ValueError(f"dtype {dtype!r}, written as {expected}")
        a = np.frombuffer(base64.b64decode(data, validate=True),
                          dtype=expected).reshape(stored_shape).copy()
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"checkpoint: {what} is not a stored array ({exc})") from None
    if shape is not None and a.shape != shape:
        raise ParameterError(
            f"checkpoint: {what} has shape {a.shape}, this observer needs {shape}"
        )
    if finite and not np.isfinite(a).all():
        raise ParameterError(f"checkpoint: {what} holds NaN or inf")
    return a


def _number(value: Any, what: str, *, whole: bool = False) -> Any:
    """A stored finite number (a whole one >= 0 if ``whole``); never a string or bool."""
    kinds = (int,) if whole else (int, float)
    if isinstance(value, bool) or not isinstance(value, kinds) or not np.isfinite(value) \
            or (whole and value < 0):
        raise ParameterError(f"checkpoint: {what} must be a "
                             f"{'whole number >= 0' if whole else 'finite number'}, "
                             f"got {value!r}")
    return value


def _nonnegative(value: Any, what: str) -> float:
    """A stored finite number >= 0."""
    number = float(_number(value, what))
    if number < 0:
        raise ParameterError(f"checkpoint: {what} must be >= 0, got {value!r}")
    return number


def _pair(value: Any, what: str) -> tuple[float, float] | None:
    """A stored ``[low, high]`` pair of finite numbers, or None."""
    if value is None:
        return None
    if not isinstance(value, list) or len(value) != 2:
        raise ParameterError(f"checkpoint: {what} must be two numbers or null, got {value!r}")
    low, high = float(_number(value[0], what)), float(_number(value[1], what))
    if low > high:
        raise ParameterError(f"checkpoint: {what} must be low then high, got {value!r}")
    return low, high


def cell_fingerprint(cell: CellParameters) -> dict[str, Any]:
    """The cell's parameters and its OCPs at a few points (to recognise it on load)."""
    return {
        "name": cell.name,
        "parameters": cell.to_dict(),
        "ocp_n": [float(v) for v in np.atleast_1d(cell.ocp_n(_PROBE))],
        "ocp_p": [float(v) for v in np.atleast_1d(cell.ocp_p(_PROBE))],
    }


def to_state_dict(core: ObserverCore, run: RunState) -> dict[str, Any]:
    """Settings, the cell's fingerprint and ``run`` as plain (JSON-ready) values."""
    screen = run.screen
    state: dict[str, Any] = {
        "x": None if run.x is None else _array(run.x),
        "time": float(run.time),
        "samples": int(run.samples),
        "anchor": _pack(run.anchor, AnchorState.names()),
        "screen": {"started": bool(screen.started), **_pack(screen, ScreenState.arrays())},
        "certified": None,
    }
    c = run.certified
    if c is not None:
        state["certified"] = {
            "samples": int(c.samples), "last_current": float(c.last_current),
            "peak": [float(p) for p in c.peak],
            "band": None if c.band is None else [float(b) for b in c.band],
            "doubt": None if c.doubt is None else [float(b) for b in c.doubt],
            "gap": _array(c.gap), "z": _array(c.z), "z_bias": _array(c.z_bias),
            "noise": _array(c.noise), "clock": float(c.clock),
            "largest_current": float(c.largest_current), "tail": _array(c.tail),
        }
    return {
        "format": FORMAT,
        "version": VERSION,
        "cell": cell_fingerprint(core.cell),
        "settings": {
            "soc0": None if core.from_readings else core.soc0, "lam": core.lam,
            "mode": core.mode,
            "n_radial": int(core.model.n_radial),
            "theta": dict(zip(THETA_NAMES, map(float, core.theta), strict=True)),
            "bounds": core.bounds.to_dict(),
            "uncertainty": None if core.unc is None else core.unc.to_dict(),
            "screening": core.settings.to_dict(),
        },
        "state": state,
    }


def settings_from_state(state: Mapping[str, Any], cell: CellParameters) -> dict[str, Any]:
    """The observer's keyword arguments stored in ``state``, after checking it is ours."""
    if not isinstance(cell, CellParameters):
        raise ParameterError(f"checkpoint: the cell must be a CellParameters, got "
                             f"{type(cell).__name__}")
    if not isinstance(state, Mapping) or state.get("format") != FORMAT:
        raise ParameterError("checkpoint: not an IntervalObserver state")
    if state.get("version") != VERSION:
        raise ParameterError(
            f"checkpoint: version {state.get('version')!r} is not supported (this is "
            f"version {VERSION}); remove it to start afresh"
        )
    if state.get("cell") != json.loads(json.dumps(cell_fingerprint(cell))):
        stored = state.get("cell", {})
        raise ParameterError(
            f"checkpoint: it was written for cell {stored.get('name')!r} with other "
            f"parameters than cell {cell.name!r}"
        )
    try:
        s = state["settings"]
        pairs = np.array([s["bounds"][name] for name in THETA_NAMES], dtype=float)
        bounds = Bounds(pairs[:, 0], pairs[:, 1])
        options: dict[str, Any] = {
            "soc0": None if s["soc0"] is None else float(_number(s["soc0"], "soc0")),
            "lam": float(_number(s["lam"], "lam")),
            "mode": s["mode"], "n_radial": _number(s["n_radial"], "n_radial", whole=True),
            "theta": dict(s["theta"]),
            "screening": Screening(**s["screening"]),
        }
        if s["uncertainty"] is None:
            options["bounds"] = bounds
        else:
            fields = dict(s["uncertainty"])
            fields["bounds"] = bounds
            options["uncertainty"] = UncertaintyModel(**fields)
    except ParameterError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise ParameterError(f"checkpoint: its settings are incomplete ({exc})") from None
    return options


def run_from_state(core: ObserverCore, state: Mapping[str, Any]) -> RunState:
    """The :class:`RunState` stored in ``state``, every shape checked against ``core``."""
    try:
        s = state["state"]
        n4 = 4 * core.model.n_radial
        x = None
        cells = None
        if s["x"] is not None:
            x = _unarray(s["x"], None, "the observer state")
            if x.ndim != 2 or x.shape[0] != n4:
                raise ParameterError(
                    f"checkpoint: the observer state has shape {x.shape}, needs ({n4}, cells)"
                )
            cells = x.shape[1]
            _check_concentrations(core, x)
        sc = s["screen"]
        if not isinstance(sc["started"], bool):
            raise ParameterError(f"checkpoint: screening started must be true or false, "
                                 f"got {sc['started']!r}")
        width = (cells or 0,) if sc["started"] else None
        arrays = _unpack(sc, ScreenState.arrays(), width, "screening", finite=False)
        _check_screening(arrays)
        screen = ScreenState(started=sc["started"], **arrays)
        certified = None
        if core.engine is not None:
            c = s["certified"]
            if c is None:
                raise ParameterError("checkpoint: certified mode without a certified state")
            ref = core.engine.initial_state()
            certified = CertifiedState(
                samples=_number(c["samples"], "certified samples", whole=True),
                last_current=float(_number(c["last_current"], "certified last current")),
                peak=(float(_number(c["peak"][0], "certified peak")),
                      float(_number(c["peak"][1], "certified peak"))),
                band=_pair(c["band"], "certified band"),
                doubt=_pair(c["doubt"], "certified doubted band"),
                gap=_unarray(c["gap"], ref.gap.shape, "certified gap"),
                z=_unarray(c["z"], ref.z.shape, "certified modal states"),
                z_bias=_unarray(c["z_bias"], ref.z_bias.shape, "certified bias states"),
                noise=_unarray(c["noise"], ref.noise.shape, "certified noise covariances"),
                clock=_nonnegative(c["clock"], "certified clock"),
                largest_current=_nonnegative(c["largest_current"], "certified largest current"),
                tail=_unarray(c["tail"], ref.tail.shape, "certified gap tails"),
            )
        anchor_arrays = _unpack(s["anchor"], AnchorState.names(), (cells or 0,),
                                "re-anchoring")
        _check_anchor(anchor_arrays)
        anchor = AnchorState(**anchor_arrays)
        time = float(_number(s["time"], "time"))
        if time < 0:
            raise ParameterError(f"checkpoint: time must be >= 0, got {s['time']!r}")
        return RunState(x=x, time=time,
                        samples=_number(s["samples"], "samples", whole=True),
                        screen=screen, certified=certified, anchor=anchor)
    except ParameterError:
        raise
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise ParameterError(f"checkpoint: its state is incomplete ({exc})") from None


#: the screening's arrays whose markers are not finite: the interval before the last
#: sample (NaN before the second sample) and the time since the last gap (inf: none yet)
_SCREENING_MARKERS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "last_dt": np.isnan, "since_gap": np.isposinf}
#: the screening's counts, and its durations and shares (never negative)
_SCREENING_COUNTS = ("run_length", "run_loaded", "loaded", "repeats", "step_count", "rested",
                     "rest_repeats", "run_rested", "run_time", "elapsed", "start_missed")


def _check_screening(arrays: Mapping[str, np.ndarray]) -> None:
    """Refuse a screening memory with NaN or inf but for its markers, or a negative count
    (a held NaN current would turn every later estimate into NaN)."""
    for name, a in arrays.items():
        marker = _SCREENING_MARKERS.get(name)
        values = a if marker is None else a[~marker(a)]
        if not np.isfinite(values).all():
            raise ParameterError(f"checkpoint: the screening's {name} holds NaN or inf")
        if name in _SCREENING_COUNTS and (values < 0).any():
            raise ParameterError(f"checkpoint: the screening's {name} holds a negative count")


#: the re-anchoring's weights and sums (never negative)
_ANCHOR_WEIGHTS = ("prior", "scatter", "weight")


def _check_anchor(arrays: Mapping[str, np.ndarray]) -> None:
    """Refuse a re-anchoring with a negative weight or sum, or a count below its closed
    marker -1 (a negative prior weight divided by zero: NaN estimates)."""
    if (arrays["count"] < -1).any():
        raise ParameterError("checkpoint: the re-anchoring's count is below -1 (closed)")
    for name in _ANCHOR_WEIGHTS:
        if (arrays[name] < 0).any():
            raise ParameterError(f"checkpoint: the re-anchoring's {name} is negative")


#: how far outside [0, c_max] the observer's stored concentrations may lie, as a fraction
#: of c_max: a run can overshoot a little (a current beyond the counted charge); more is
#: a damaged or hand-made state
_CONCENTRATION_SLACK = 0.5


def _check_concentrations(core: ObserverCore, x: np.ndarray) -> None:
    """Refuse an observer profile far outside the electrode's range (the profile is
    ``q S2 + gamma S3 + delta S4`` of the stacked sensitivity states)."""
    model, n = core.model, core.model.n_radial
    q, gamma, delta = (float(v) for v in core.theta[1:])
    chat = q * x[n:2 * n] + gamma * x[2 * n:3 * n] + delta * x[3 * n:]
    stoich = chat / model.r[:, None] / core.cell.c_max_n
    low, high = float(stoich.min()), float(stoich.max())
    if low < -_CONCENTRATION_SLACK or high > 1.0 + _CONCENTRATION_SLACK:
        raise ParameterError(
            f"checkpoint: the observer's anode stoichiometry spans [{low:.3g}, {high:.3g}], "
            f"which no run of this cell reaches; remove it to start afresh"
        )


def _file_name(path: object) -> Path:
    """A checkpoint's path, or a one-line error where it is none (``None``, ``""``)."""
    if not isinstance(path, str | os.PathLike) or not str(path):
        raise ParameterError(f"a checkpoint's path must be a file name, got {path!r}")
    return Path(path)


def write_json(data: Mapping[str, Any], path: str | Path) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (a temporary file, then a rename);
    a write that fails leaves no temporary file behind."""
    path = _file_name(path)
    if path.is_dir():
        raise ParameterError(f"cannot write checkpoint {path}: it is a folder; name a file "
                             f"(e.g. {path / 'observer.json'})")
    tmp = path.with_name(path.name + ".tmp")
    created = False
    try:
        with open(tmp, "w") as fh:
            created = True
            json.dump(data, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise ParameterError(f"cannot write checkpoint {path}: {exc}") from None
    finally:
        if created:  # gone after the rename; a failed write's own temporary file goes too
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
    return path


def read_json(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint written by :func:`write_json`."""
    path = _file_name(path)
    try:
        with open(path) as fh:
            data = json.load(fh)
    except (OSError, ValueError) as exc:
        raise ParameterError(f"cannot read checkpoint {path}: {exc}") from None
    if not isinstance(data, dict):
        raise ParameterError(f"checkpoint {path}: not an IntervalObserver state")
    return data
