"""Open-circuit potentials (OCPs) of the electrode materials.

An :class:`OCP` maps stoichiometry ``x`` (0..1) to volts and gives the derivative
``dU/dx``. Two analytic fits ship as defaults, the pair PyBaMM's ``Prada2013`` set
uses for the A123 LiFePO4/graphite cell:

- graphite, Chen et al. (2020): :func:`graphite_chen2020`
- LiFePO4, Afshar et al. (2017): :func:`lfp_afshar2017`

and one for a nickel-rich cathode, the starting point of a fitted NCA cell:

- NCA, Kim et al. (2011), as in PyBaMM's ``NCA_Kim2011`` set: :func:`nca_kim2011`

Every built-in curve has a name (:data:`BUILTIN_OCPS`), which is how a cell file
(``cell.json``) refers to it. Any curve can be turned into a table with
:func:`tabulate`.

Tabulated curves (CSV of stoichiometry and volts, linear interpolation, as the
paper's authors used) load with :meth:`TabulatedOCP.from_csv`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from socbounds.errors import InputError

ArrayFn = Callable[..., Any]


class OCP:
    """Open-circuit potential U(x) [V] of one electrode, with its derivative.

    Subclasses implement :meth:`__call__` and :meth:`derivative` on arrays and set
    ``domain``, the stoichiometry interval where the curve is defined.
    """

    name: str = "ocp"
    domain: tuple[float, float] = (0.0, 1.0)

    def __call__(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def derivative(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def covers(self, x_min: float, x_max: float) -> bool:
        """Whether ``[x_min, x_max]`` lies inside the curve's domain."""
        lo, hi = self.domain
        return lo <= x_min and x_max <= hi

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"


@dataclass(frozen=True, repr=False, eq=False)
class AnalyticOCP(OCP):
    """An OCP given by a closed-form function and its derivative."""

    function: ArrayFn
    derivative_function: ArrayFn
    name: str = "analytic"
    domain: tuple[float, float] = (0.0, 1.0)
    #: ``function(x, math)`` evaluates with ``math.exp``/``math.tanh`` of another
    #: library (PyBaMM's symbols): one formula serves numpy and PyBaMM
    symbolic: bool = False

    def expression(self, x: Any, math: Any) -> Any:
        """The curve in another library's functions (``math`` = ``pybamm``)."""
        if not self.symbolic:
            raise InputError(f"the OCP {self.name!r} is a numpy function only")
        return self.function(x, math)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.function(np.asarray(x, dtype=float))

    def derivative(self, x: np.ndarray) -> np.ndarray:
        return self.derivative_function(np.asarray(x, dtype=float))


# graphite, Chen 2020: (amplitude, slope, centre) of the three tanh steps
_GRAPHITE_TANH = ((0.0909, 29.8538, 0.1234), (0.04478, 14.9159, 0.2769), (0.0205, 30.4444, 0.6103))


def _graphite(x: Any, math: Any = np) -> Any:
    u = 1.9793 * math.exp(-39.3631 * x) + 0.2482
    for amp, slope, centre in _GRAPHITE_TANH:
        u = u - amp * math.tanh(slope * (x - centre))
    return u


def _graphite_slope(x: np.ndarray) -> np.ndarray:
    du = -39.3631 * 1.9793 * np.exp(-39.3631 * x)
    for amp, slope, centre in _GRAPHITE_TANH:
        du = du - amp * slope / np.cosh(slope * (x - centre)) ** 2
    return du


def _lfp(y: Any, math: Any = np) -> Any:
    return 3.4077 - 0.020269 * y + 0.5 * math.exp(-150.0 * y) - 0.9 * math.exp(-30.0 * (1.0 - y))


def _lfp_slope(y: np.ndarray) -> np.ndarray:
    return -0.020269 - 75.0 * np.exp(-150.0 * y) - 27.0 * np.exp(-30.0 * (1.0 - y))


_GRAPHITE = AnalyticOCP(_graphite, _graphite_slope, name="graphite_Chen2020", symbolic=True)
_LFP = AnalyticOCP(_lfp, _lfp_slope, name="LFP_Afshar2017", symbolic=True)


def graphite_chen2020() -> AnalyticOCP:
    """Graphite OCP of Chen et al. (2020), strictly decreasing on [0, 1].

    One shared instance, so that cells built with the defaults compare equal.
    """
    return _GRAPHITE


def lfp_afshar2017() -> AnalyticOCP:
    """LiFePO4 OCP of Afshar et al. (2017), strictly decreasing on [0, 1]."""
    return _LFP


@dataclass(frozen=True, repr=False, eq=False)
class TabulatedOCP(OCP):
    """An OCP interpolated linearly in a table of (stoichiometry, volts).

    The table must have strictly increasing stoichiometry and a non-increasing
    potential (flat plateaus, as on LiFePO4, are allowed). Outside the table the
    curve is undefined; :meth:`covers` tells whether a range is inside it.
    """

    stoichiometry: np.ndarray
    potential: np.ndarray
    name: str = "table"
    domain: tuple[float, float] = field(init=False)
    _slopes: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        x = np.asarray(self.stoichiometry, dtype=float)
        u = np.asarray(self.potential, dtype=float)
        where = f"OCP table {self.name!r}"
        if x.ndim != 1 or x.shape != u.shape or x.size < 2:
            raise InputError(f"{where}: needs two equally long columns of at least 2 rows")
        if not (np.isfinite(x).all() and np.isfinite(u).all()):
            row = int(np.flatnonzero(~(np.isfinite(x) & np.isfinite(u)))[0])
            raise InputError(f"{where}: row {row} is not a finite number")
        bad = np.flatnonzero(np.diff(x) <= 0)
        if bad.size:
            raise InputError(
                f"{where}: stoichiometry must increase strictly; row {bad[0] + 1} "
                f"({float(x[bad[0] + 1])!r}) does not exceed row {bad[0]} "
                f"({float(x[bad[0]])!r})"
            )
        bad = np.flatnonzero(np.diff(u) > 0)
        if bad.size:
            raise InputError(
                f"{where}: potential must not increase with stoichiometry (not monotone); "
                f"row {bad[0] + 1} ({float(u[bad[0] + 1])!r} V) is above row {bad[0]} "
                f"({float(u[bad[0]])!r} V)"
            )
        object.__setattr__(self, "stoichiometry", x)
        object.__setattr__(self, "potential", u)
        object.__setattr__(self, "domain", (float(x[0]), float(x[-1])))
        object.__setattr__(self, "_slopes", np.diff(u) / np.diff(x))

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        stoichiometry_column: str | int = 0,
        potential_column: str | int = 1,
        name: str | None = None,
    ) -> TabulatedOCP:
        """Load a table from a CSV file with a header row.

        Parameters
        ----------
        path : str or Path
            The CSV file.
        stoichiometry_column, potential_column : str or int
            Column names or positions (default: first and second column).
        name : str, optional
            Label; defaults to the file name.
        """
        import pandas as pd

        path = Path(path)
        try:
            frame = pd.read_csv(path)
        except (
            OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError
        ) as exc:
            raise InputError(f"cannot read OCP table {path}: {exc}") from None
        columns = []
        for col in (stoichiometry_column, potential_column):
            if isinstance(col, int):
                if col >= frame.shape[1]:
                    raise InputError(f"OCP table {path}: has no column number {col}")
                columns.append(frame.iloc[:, col])
            elif col in frame.columns:
                columns.append(frame[col])
            else:
                raise InputError(f"OCP table {path}: has no column {col!r}")
        values = [pd.to_numeric(c, errors="coerce").to_numpy(dtype=float) for c in columns]
        return cls(values[0], values[1], name=name or path.stem)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TabulatedOCP):
            return NotImplemented
        return (
            self.name == other.name
            and np.array_equal(self.stoichiometry, other.stoichiometry)
            and np.array_equal(self.potential, other.potential)
        )

    def __hash__(self) -> int:
        return hash((self.name, self.stoichiometry.tobytes(), self.potential.tobytes()))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.interp(x, self.stoichiometry, self.potential)

    def derivative(self, x: np.ndarray) -> np.ndarray:
        idx = np.searchsorted(self.stoichiometry, x, side="right") - 1
        return self._slopes[np.clip(idx, 0, self._slopes.size - 1)]


# -- NCA, Kim et al. (2011) ------------------------------------------------------------

#: polynomial coefficients of the NCA curve, highest power first (degree 10)
_NCA_POLY = (1.638, -2.222, 15.056, -23.488, 81.246, -344.566, 621.3475, -554.774, 264.427,
             -66.3691, 11.8058)
_NCA_STEP = (0.61386, 5.8201, 136.4)  # amplitude, scale, power of the full-lithiation drop


def _nca(y: Any, math: Any = np) -> Any:
    amp, scale, power = _NCA_STEP
    u = 0.0 * y
    for c in _NCA_POLY:  # Horner's rule: the same formula for numpy and PyBaMM
        u = u * y + c
    return u - amp * math.exp(scale * y**power)


#: the polynomial's derivative, highest power first
_NCA_DPOLY = tuple(float(c) for c in np.polyder(_NCA_POLY))


def _nca_slope(y: Any) -> Any:
    amp, scale, power = _NCA_STEP
    du = 0.0 * y
    for c in _NCA_DPOLY:  # Horner's rule (np.polyval's), in a form numba compiles too
        du = du * y + c
    return du - amp * scale * power * y ** (power - 1.0) * np.exp(scale * y**power)


_NCA = AnalyticOCP(_nca, _nca_slope, name="NCA_Kim2011", symbolic=True)


def nca_kim2011() -> AnalyticOCP:
    """NCA cathode OCP of Kim et al. (2011) (PyBaMM's ``nca_ocp_Kim2011``).

    A degree-10 polynomial with a steep drop at full lithiation, strictly decreasing
    on [0, 1]. Kim, Smith, Lee, Santhanagopalan, Pesaran, J. Electrochem. Soc. 158
    (2011) A955.
    """
    return _NCA


#: built-in curves by name, the names ``cell.json`` uses
BUILTIN_OCPS: dict[str, AnalyticOCP] = {c.name: c for c in (_GRAPHITE, _LFP, _NCA)}


def builtin_ocp(name: str) -> AnalyticOCP:
    """A built-in OCP by its name (``"graphite_Chen2020"``, ``"LFP_Afshar2017"``, ...)."""
    try:
        return BUILTIN_OCPS[name]
    except KeyError:
        raise InputError(
            f"unknown built-in OCP {name!r}; known: {', '.join(BUILTIN_OCPS)}"
        ) from None


def tabulate(
    curve: OCP | Callable[[np.ndarray], np.ndarray],
    stoichiometry: np.ndarray,
    name: str | None = None,
) -> TabulatedOCP:
    """A :class:`TabulatedOCP` through ``curve`` at the given stoichiometries.

    Parameters
    ----------
    curve : OCP or callable
        Anything that maps an array of stoichiometries to volts.
    stoichiometry : array_like
        Strictly increasing table points.
    name : str, optional
        Label; default the curve's name.

    Raises
    ------
    InputError
        If the curve is not finite or increases somewhere on the points.
    """
    x = np.asarray(stoichiometry, dtype=float)
    label = name or getattr(curve, "name", None) or "table"
    return TabulatedOCP(x, np.asarray(curve(x), dtype=float), name=label)
