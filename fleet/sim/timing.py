"""Wall time per tick of the world loop, in memory that does not grow with the run.

Every tick's duration goes into a histogram of log-spaced bins (:data:`BINS_PER_DECADE` a
decade, from :data:`LOW` to :data:`HIGH` s); a quantile is the geometric middle of the bin that
holds it, within half a bin of the tick time of that rank (``numpy.quantile(..., method=
"lower")``): a relative error of at most ``10 ** (0.5 / BINS_PER_DECADE) - 1`` (0.58 %). The
count and the largest time are exact.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["BINS_PER_DECADE", "HIGH", "LOW", "StepTimes"]

BINS_PER_DECADE = 200
LOW = 1e-7  # s; shorter ticks count in the lowest bin
HIGH = 1e3  # s; longer ticks (a pause) count in the highest bin
_LOG_LOW = math.log10(LOW)
_BINS = round((math.log10(HIGH) - _LOG_LOW) * BINS_PER_DECADE)
_BLOCK = 4096  # ticks held before they are binned


class StepTimes:
    """Tick durations (s) added one at a time; :meth:`quantile` and :attr:`max` of them.

    :meth:`add` only appends to a list (the loop's hot path); every :data:`_BLOCK` ticks the
    list is folded into the histogram at once."""

    __slots__ = ("counts", "_n", "_max", "_new")

    def __init__(self) -> None:
        self.counts = np.zeros(_BINS, dtype=np.int64)
        self._n = 0
        self._max = 0.0
        self._new: list[float] = []

    def add(self, d: float) -> None:
        """One tick that took ``d`` s."""
        new = self._new
        new.append(d)
        if len(new) >= _BLOCK:
            self._fold()

    def _fold(self) -> None:
        if not self._new:
            return
        d = np.array(self._new)
        self._new = []
        self._n += len(d)
        self._max = max(self._max, float(d.max()))
        i = ((np.log10(np.maximum(d, LOW)) - _LOG_LOW) * BINS_PER_DECADE).astype(np.int64)
        self.counts += np.bincount(np.minimum(i, _BINS - 1), minlength=_BINS)

    @property
    def n(self) -> int:
        """How many ticks were added."""
        self._fold()
        return self._n

    @property
    def max(self) -> float:
        """The longest tick (s), exact; 0 before any."""
        self._fold()
        return self._max

    def quantile(self, q: float) -> float | None:
        """The ``q`` quantile (0 to 1) of the durations added (s), within half a bin (see the
        module); None if there are none. Never above :attr:`max`."""
        if not self.n:
            return None
        rank = q * (self.n - 1)  # the durations' index, sorted, of the one wanted
        i = int(np.searchsorted(np.cumsum(self.counts), rank, side="right"))
        mid = 10 ** (_LOG_LOW + (i + 0.5) / BINS_PER_DECADE)
        return min(mid, self._max)
