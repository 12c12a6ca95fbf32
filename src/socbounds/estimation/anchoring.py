r"""Re-anchoring after a gap: the estimate re-made from the readings that follow it.

Over a gap the current, and so the charge moved, is not in the record. The backstepping
observer would forget the estimate it held only at its own rate ``rate`` (89 s time
constant at ``lambda = -5`` on the paper's cell). How much the held estimate is still
worth depends on how much charge the gap may have moved, against how much one reading
says. Both are measured, per cell:

* **a reading's scatter** ``R``: the observer's own residuals ``r = y - chat(1)`` (the
  inverted surface concentration minus the observer's, after each sample), their mean
  square over the observer's memory (an exponentially weighted average with time
  constant ``1/rate``, normalised by its weight). It holds the voltage noise through the
  inversion (large where the OCV is flat) and the model's error;
* **the gap's charge** ``sigma``: the current at the gap's edges (the larger of the
  last one before it and the first one after it) over the gap's length, as a uniform
  surface concentration ``sigma = |I| dt dc/dQ``. A rest on both sides moves none.

The held estimate then weighs as ``w0 = R / sigma^2`` readings (a Kalman filter's prior
for an offset of variance ``sigma^2`` measured with noise ``R``). Where ``1/(1 + w0)``
is no more than the observer's own correction per interval ``g = 1 - exp(-rate
min(dt, h))`` the observer simply goes on. Otherwise the estimate re-anchors: the
observer runs open loop (driven by the current alone) and its particle is shifted
uniformly, the k-th reading after the gap by ``1/(k + w0)`` of its residual. A uniform
shift of the concentration is the conserved mode of the open-loop diffusion, so this is
the recursive least-squares offset of the open-loop run from the readings and the held
estimate. When ``1/(k + 1 + w0)`` falls to ``g`` (about one time constant of fine
samples after a long gap) the observer takes over from the re-anchored state.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from socbounds.cell.reduced import ReducedModel


@dataclass
class AnchorState:
    """What the re-anchoring carries from one sample to the next, arrays per cell."""

    #: readings taken since the gap, or -1 when the observer runs as usual
    count: np.ndarray
    #: the held estimate's weight in readings (``w0``) while re-anchoring
    prior: np.ndarray
    #: weighted sum of the squared residuals, and the weights' sum [mol^2/m^6; 1]
    scatter: np.ndarray
    weight: np.ndarray
    #: the current of the last sample (what the sample's voltage answered) [A]
    last_current: np.ndarray

    @classmethod
    def initial(cls, cells: int) -> AnchorState:
        z = np.zeros(cells)
        return cls(np.full(cells, -1, dtype=np.int64), z.copy(), z.copy(), z.copy(), z.copy())

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @property
    def open(self) -> np.ndarray:
        return self.count >= 0


class Anchoring:
    """The re-anchoring's rules for one cell model and observer (module docstring).

    Parameters
    ----------
    reduced : ReducedModel
    rate : float
        The observer's slowest error decay rate [1/s].
    hold : float
        The finest coarse interval ``h`` [s] (a longer one corrects as one of ``h``).
    enabled : bool
        False: never re-anchor (the observer goes on from the held estimate).
    """

    def __init__(self, reduced: ReducedModel, rate: float, hold: float, *,
                 enabled: bool = True) -> None:
        self.rate, self.hold, self.enabled = rate, hold, enabled
        x0, x100 = reduced.soc_window
        # uniform anode concentration per coulomb moved [mol/m^3/C]
        self.per_coulomb = abs(x100 - x0) * reduced.cell.c_max_n \
            / (reduced.capacity_window() * 3600.0)

    def correction(self, dt: float) -> float:
        """The observer's own correction per interval ``dt``: ``1 - exp(-rate min(dt, h))``."""
        return float(-np.expm1(-self.rate * min(dt, self.hold)))

    def observe(self, state: AnchorState, residual: np.ndarray, used: np.ndarray,
                dts: np.ndarray) -> None:
        """Take residuals of shape (T, cells) into the scatter (``used`` where a voltage
        corrected the observer as usual); ``dts`` (T,) the intervals before them."""
        from socbounds.estimation.kernels import scatter_averages

        state.scatter, state.weight = scatter_averages(
            np.ascontiguousarray(residual, dtype=float), np.ascontiguousarray(used),
            np.ascontiguousarray(dts, dtype=float), self.rate,
            np.array(state.scatter, dtype=float), np.array(state.weight, dtype=float))

    def start(self, state: AnchorState, current: np.ndarray, dt: float,
              at: np.ndarray) -> None:
        """A gap ends at this sample for the cells ``at``: open a re-anchoring where the
        held estimate weighs less than the observer's own correction would leave it."""
        moved = np.maximum(np.abs(state.last_current), np.abs(current)) * dt \
            * self.per_coulomb
        scatter = np.divide(state.scatter, state.weight, out=np.zeros_like(state.scatter),
                            where=state.weight > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            prior = np.where(moved > 0, scatter / moved**2, np.inf)
        weak = (1.0 / (1.0 + prior) > self.correction(dt)) & self.enabled
        state.count = np.where(at & weak, 0, np.where(at, -1, state.count))
        state.prior = np.where(at & weak, prior, state.prior)

    def gains(self, state: AnchorState, used: np.ndarray, dt: float) -> np.ndarray:
        """This reading's share of its residual per cell (0 where it takes none); the
        counts advance and close where the observer takes over."""
        taken = used & state.open
        count = state.count + taken
        gain = np.divide(1.0, count + state.prior, out=np.zeros(count.shape),
                         where=taken)
        # 1/(k + 1 + w0) <= g, multiplied out (a closed cell's count -1 with no prior
        # would divide by zero)
        done = taken & ((count + 1 + state.prior) * self.correction(dt) >= 1.0)
        state.count = np.where(done, -1, count).astype(np.int64)
        return gain
