"""Butler-Volmer kinetics and the SPM terminal voltage (docs/model.md §4).

With the current ``I > 0`` on discharge::

    V = U_p(x_p) - U_n(x_n) + eta_p - eta_n - R_f I
    eta_p = (RT/(alpha F)) asinh(-I / (2 a_p A L_p i0_p))
    eta_n = (RT/(alpha F)) asinh(+I / (2 a_n A L_n i0_n))
    i0 = k sqrt(c_e c_ss (c_max - c_ss))

where ``x = c_ss/c_max`` is the surface stoichiometry. On discharge ``V`` is below the
open-circuit voltage, on charge above it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from socbounds.cell.parameters import CellParameters


def _kinetic_scale(
    k: float, c_e: float, c_max: float, a: float, area: float, thickness: float
) -> float:
    """Factor s with I/(2 a A L i0) = I / (s sqrt(x (1 - x)))."""
    return 2.0 * a * area * thickness * k * math.sqrt(c_e) * c_max


def kinetic_scales(cell: CellParameters) -> tuple[float, float]:
    """The factors ``s_n, s_p`` [A] with ``I/(2 a A L i0) = I/(s sqrt(x(1-x)))``."""
    s_n = _kinetic_scale(cell.k_n, cell.c_e, cell.c_max_n, cell.a_n, cell.A, cell.L_n)
    s_p = _kinetic_scale(cell.k_p, cell.c_e, cell.c_max_p, cell.a_p, cell.A, cell.L_p)
    return s_n, s_p


def overpotentials(
    cell: CellParameters, x_n: np.ndarray, x_p: np.ndarray, current: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Reaction overpotentials ``eta_n, eta_p`` [V] at surface stoichiometries ``x``."""
    s_n, s_p = kinetic_scales(cell)
    vt = cell.thermal_voltage
    eta_n = vt * np.arcsinh(current / (s_n * np.sqrt(x_n * (1.0 - x_n))))
    eta_p = vt * np.arcsinh(-current / (s_p * np.sqrt(x_p * (1.0 - x_p))))
    return eta_n, eta_p


def terminal_voltage(
    cell: CellParameters, x_n: np.ndarray, x_p: np.ndarray, current: float | np.ndarray
) -> np.ndarray:
    """Terminal voltage [V] of the SPM at surface stoichiometries ``x_n, x_p``."""
    eta_n, eta_p = overpotentials(cell, x_n, x_p, current)
    return cell.ocp_p(x_p) - cell.ocp_n(x_n) + eta_p - eta_n - cell.R_f * current


def _overpotential_and_slope(
    vt: float, scale: float, sign: float, x: np.ndarray, current: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    g2 = x * (1.0 - x)
    z = sign * current / (scale * np.sqrt(g2))
    slope = vt * (-z * (1.0 - 2.0 * x) / (2.0 * g2)) / np.sqrt(1.0 + z * z)
    return vt * np.arcsinh(z), slope


def voltage_and_slope(
    cell: CellParameters,
    x_n: np.ndarray,
    x_p: np.ndarray,
    current: float | np.ndarray,
    dxp_dxn: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Terminal voltage and its derivative in ``x_n`` along ``x_p = x_p(x_n)``.

    One pass with shared intermediates, for Newton iterations on the output map.
    """
    s_n, s_p = kinetic_scales(cell)
    vt = cell.thermal_voltage
    eta_n, deta_n = _overpotential_and_slope(vt, s_n, 1.0, x_n, current)
    eta_p, deta_p = _overpotential_and_slope(vt, s_p, -1.0, x_p, current)
    return _voltage_and_slope_from(
        cell.ocp_p(x_p), cell.ocp_p.derivative(x_p), cell.ocp_n(x_n),
        cell.ocp_n.derivative(x_n), eta_n, deta_n, eta_p, deta_p, cell.R_f, current, dxp_dxn)


def _voltage_and_slope_from(u_p: Any, du_p: Any, u_n: Any, du_n: Any, eta_n: Any, deta_n: Any,
                            eta_p: Any, deta_p: Any, r_f: float, current: Any,
                            dxp_dxn: float) -> tuple[Any, Any]:
    """The terminal voltage and its slope from the curves' and the overpotentials' values
    (one formula for numpy and the compiled inversion, :mod:`socbounds.cell.compiled`)."""
    v = u_p - u_n + eta_p - eta_n - r_f * current
    return v, (du_p + deta_p) * dxp_dxn - du_n - deta_n
