"""Interval SOC estimates of a whole fleet (batch): :func:`estimate_fleet`.

Each cell is estimated by :func:`~socbounds.estimation.estimate.estimate` on its own
measurement with its own initial state, so a fleet's results are the single-cell
results, number for number and flag for flag, whatever the cells' sample times. The
results come back per cell (:class:`FleetEstimate`) and as one long-format table
(:meth:`FleetEstimate.to_frame`, a ``cell_id`` column before the single-cell
columns of :meth:`Estimate.to_frame`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from socbounds import defaults
from socbounds.cell.parameters import CellParameters
from socbounds.checks import real_number
from socbounds.errors import ParameterError
from socbounds.estimation.estimate import Estimate, estimate
from socbounds.signals.fleet import CELL_COLUMN, FleetMeasurement

if TYPE_CHECKING:
    import pandas as pd


@dataclass(frozen=True)
class FleetEstimate:
    """The estimates of a fleet, one :class:`~socbounds.Estimate` per cell, by cell id."""

    cell_ids: tuple[str, ...]
    estimates: tuple[Estimate, ...]
    soc0: tuple[float | None, ...]

    def __len__(self) -> int:
        return len(self.estimates)

    def __iter__(self) -> Iterator[tuple[str, Estimate]]:
        return iter(zip(self.cell_ids, self.estimates, strict=True))

    def __getitem__(self, cell_id: str) -> Estimate:
        try:
            return self.estimates[self.cell_ids.index(str(cell_id))]
        except ValueError:
            raise ParameterError(f"no cell {cell_id!r} in the fleet estimate") from None

    def to_frame(self) -> pd.DataFrame:
        """One row per cell and sample: ``cell_id`` and the columns of :meth:`Estimate.to_frame`."""
        import pandas as pd

        frames = []
        for cid, est in self:
            frame = est.to_frame()
            frame.insert(0, CELL_COLUMN, cid)
            frames.append(frame)
        return pd.concat(frames, ignore_index=True)


def fleet_soc0(
    soc0: float | Sequence[float] | Mapping[str, float] | np.ndarray | None,
    cell_ids: Sequence[str],
) -> tuple[float | None, ...]:
    """Per-cell initial paper SOC from one number, a sequence in fleet order or a mapping
    (None, for all cells: each starts from its readings)."""
    if soc0 is None:
        return (None,) * len(cell_ids)
    if isinstance(soc0, Mapping):
        missing = [c for c in cell_ids if c not in soc0]
        if missing:
            raise ParameterError(f"soc0 has no value for cell(s) {missing[:5]}")
        values = [soc0[c] for c in cell_ids]
    elif np.ndim(soc0) == 0:
        values = [soc0] * len(cell_ids)  # type: ignore[list-item]
    else:
        values = list(np.asarray(soc0, dtype=object).ravel())
        if len(values) != len(cell_ids):
            raise ParameterError(f"soc0 has {len(values)} values for {len(cell_ids)} cells")
    if any(v is None for v in values):
        raise ParameterError("soc0: None (start from the readings) is for all cells or none; "
                             "give every cell a number, or soc0=None")
    unknown = sorted(set(soc0) - set(cell_ids)) if isinstance(soc0, Mapping) else []
    if unknown:  # a misspelt cell id would otherwise start the right cell elsewhere
        raise ParameterError(f"soc0 names cell(s) not in the fleet: {unknown[:5]}")
    return tuple(real_number(v, f"soc0 of cell {c!r}")
                 for c, v in zip(cell_ids, values, strict=True))


def estimate_fleet(
    cell: CellParameters,
    fleet: FleetMeasurement,
    *,
    soc0: float | Sequence[float] | Mapping[str, float] | np.ndarray | None = (
        defaults.OBSERVER_SOC0),
    **settings: Any,
) -> FleetEstimate:
    """Interval SOC estimates of every cell of a fleet (batch).

    Parameters
    ----------
    cell : CellParameters
        The observer's (nominal) cell model, shared by the fleet.
    fleet : FleetMeasurement
        The cells' telemetry (shared or per-cell sample times).
    soc0 : float, None, sequence or mapping
        The observers' initial paper SOC: one for all, one per cell in fleet order, or
        by cell id; None: every cell starts from its readings
        (:func:`~socbounds.estimation.estimate.estimate`).
    **settings
        Any keyword of :func:`~socbounds.estimation.estimate.estimate` (``mode``,
        ``bounds``, ``lam``, ``theta``, ``n_radial``, the certified keywords...).

    Returns
    -------
    FleetEstimate
        Per cell exactly what :func:`~socbounds.estimate` returns for it.
    """
    if not isinstance(fleet, FleetMeasurement):
        raise ParameterError(f"fleet must be a FleetMeasurement, got {type(fleet).__name__}")
    starts = fleet_soc0(soc0, fleet.cell_ids)
    estimates = tuple(estimate(cell, meas, soc0=s, **settings)
                      for (_, meas), s in zip(fleet, starts, strict=True))
    return FleetEstimate(fleet.cell_ids, estimates, starts)
