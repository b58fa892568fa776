"""Wall time per tick of the world loop, in memory that does not grow with the run.

Every tick's duration goes into a histogram of log-spaced bins (:data:`BINS_PER_DECADE` a
decade, from :data:`LOW` to :data:`HIGH` s); a quantile is the geometric middle of the bin that
holds it, within half a bin of the tick time of that rank (``numpy.quantile(..., method=
"lower")``): a relative error of at most ``10 ** (0.5 / BINS_PER_DECADE) - 1`` (0.58 %). The
count and the largest time are exact.
"""

from __future__ import annotations

import math

__all__ = ["BINS_PER_DECADE", "HIGH", "LOW", "StepTimes"]

BINS_PER_DECADE = 200
LOW = 1e-7  # s; shorter ticks count in the lowest bin
HIGH = 1e3  # s; longer ticks (a pause) count in the highest bin
_LOG_LOW = math.log10(LOW)
_BINS = round((math.log10(HIGH) - _LOG_LOW) * BINS_PER_DECADE)


class StepTimes:
    """Tick durations (s) added one at a time; :meth:`quantile` and :attr:`max` of them."""

    __slots__ = ("counts", "n", "max")

    def __init__(self) -> None:
        self.counts = [0] * _BINS
        self.n = 0
        self.max = 0.0

    def add(self, d: float) -> None:
        """One tick that took ``d`` s."""
        if d > self.max:
            self.max = d
        i = int((math.log10(d) - _LOG_LOW) * BINS_PER_DECADE) if d > LOW else 0
        self.counts[i if i < _BINS else _BINS - 1] += 1
        self.n += 1

    def quantile(self, q: float) -> float | None:
        """The ``q`` quantile (0 to 1) of the durations added (s), within half a bin (see the
        module); None if there are none. Never above :attr:`max`."""
        if not self.n:
            return None
        rank = q * (self.n - 1)  # the durations' index, sorted, of the one wanted
        seen = 0
        for i, c in enumerate(self.counts):
            seen += c
            if seen > rank:
                mid = 10 ** (_LOG_LOW + (i + 0.5) / BINS_PER_DECADE)
                return min(mid, self.max)
        return self.max
