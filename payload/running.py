"""Exact running statistics: sums, root mean squares, means and maxima that come out the same,
bit for bit, however the values are split into batches and in whatever order the batches come.

A run's summary is computed from its recording a time window at a time
(:mod:`fleet.recording.summary`), so that memory does not grow with the run, and must equal
the summary of the whole recording at once. A float sum depends on its order; :class:`ExactSum`
keeps the exact sum of every value added (as an integer multiple of the smallest float step)
and rounds once, when asked, so its value is that of ``math.fsum`` over all the values.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

__all__ = ["ExactSum", "Peak", "RmsMax", "Mean", "batched"]

# Every finite float64 is an integer times 2**-_SCALE: frexp gives the smallest subnormal,
# 2**-1074, as 0.5 * 2**-1073, whose 53-bit integer mantissa 2**52 is at 2**-1126.
_SCALE = 1126
_PIECE = 18  # the 53-bit mantissas summed in three 18-bit pieces: exact in float64 bincount
_MASK = (1 << _PIECE) - 1
_BATCH = 1 << 30  # values per bincount, so a piece's sum stays below 2**53
# exponents whose piece sums are folded into one int64 before the Python integer adds them:
# a piece's sum is below 2**(18 + 30), shifted by at most 7 bits it stays below 2**63
_FOLD = 8
_BINS = 1 << 20  # a batched flush's table of sums (groups x exponents) at most, in bins
_VALUES = 1 << 18  # and its values at once (more only for one sum's values)
_FOLD_SHIFTS = np.arange(_FOLD, dtype=np.int64)
# the adds that wait for the end of a batched() block, per thread (None: outside one)
_DEFERRED = threading.local()


@contextmanager
def batched() -> Iterator[None]:
    """Within the block, :meth:`ExactSum.add` keeps its values (not copied: unchanged until
    the block ends), and at its end every sum's values are added at once, in a few numpy
    calls for all of them rather than per add: the same totals (every sum is exact). A
    :meth:`ExactSum.value` within the block adds what waits first. Nested blocks end with the
    outermost."""
    if getattr(_DEFERRED, "adds", None) is not None:
        yield
        return
    _DEFERRED.adds = []
    try:
        yield
    finally:
        try:
            _flush()
        finally:  # whatever the flush raised, this thread's sums add at once again
            _DEFERRED.adds = None


def _flush() -> None:
    """Add the values that wait in this thread's batched() block to their sums."""
    adds: list[tuple[ExactSum, np.ndarray]] | None = getattr(_DEFERRED, "adds", None)
    if not adds:
        return
    _DEFERRED.adds = []
    sums = [s for s, _ in adds]
    lens = np.fromiter((len(x) for _, x in adds), dtype=np.int64, count=len(adds))
    x = np.concatenate([x for _, x in adds])
    group = np.repeat(np.arange(len(adds)), lens)
    finite = np.isfinite(x)
    if not finite.all():
        bad, where = x[~finite], group[~finite]
        for g in np.unique(where[np.isnan(bad)]).tolist():
            sums[g]._nan = True
        for g in np.unique(where[bad == np.inf]).tolist():
            sums[g]._pinf = True
        for g in np.unique(where[bad == -np.inf]).tolist():
            sums[g]._ninf = True
        x, group = x[finite], group[finite]
    if not len(x):
        return
    e = np.frexp(x)[1]
    # the groups (consecutive: the values were concatenated sum after sum) in runs whose
    # table of sums (groups x exponents) stays under _BINS and whose values under _VALUES:
    # one wide exponent range (a subnormal among normal values) widens its run's table only,
    # and the temporaries stay bounded whatever the part's size
    starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
    lo = np.minimum.reduceat(e, starts).tolist()
    hi = np.maximum.reduceat(e, starts).tolist()
    del e
    at = starts.tolist()
    ends = [*at[1:], len(x)]
    first = 0
    while first < len(lo):
        e_lo, e_hi, last = lo[first], hi[first], first + 1
        while last < len(lo) and ends[last] - at[first] <= _VALUES and (
                (last - first + 1) * (max(e_hi, hi[last]) - min(e_lo, lo[last]) + _FOLD)
                <= _BINS):
            e_lo, e_hi = min(e_lo, lo[last]), max(e_hi, hi[last])
            last += 1
        a, b = at[first], ends[last - 1]
        g0 = int(group[a])
        for c in range(a, b, _BATCH):
            d = min(b, c + _BATCH)
            m, ee = np.frexp(x[c:d])
            mant = np.ldexp(m, 53).astype(np.int64)
            gs = group[c:d] - g0
            for g, total in _exact_totals(mant, ee - e_lo, e_lo, gs, int(gs[-1]) + 1):
                sums[g0 + g]._total += total
        first = last


class ExactSum:
    """The exact sum of float64 values added in batches; :meth:`value` is its correctly
    rounded float (``math.fsum`` over all the values, whatever the batches and their order).
    A NaN, or both infinities, make it NaN; an infinity, that infinity."""

    __slots__ = ("_total", "_nan", "_pinf", "_ninf")

    def __init__(self) -> None:
        self._total = 0  # the sum, in units of 2**-_SCALE
        self._nan = self._pinf = self._ninf = False

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        adds = getattr(_DEFERRED, "adds", None)
        if adds is not None:  # in a batched() block: added at its end
            if len(x):
                adds.append((self, x))
            return
        finite = np.isfinite(x)
        if not finite.all():
            bad = x[~finite]
            self._nan |= bool(np.isnan(bad).any())
            self._pinf |= bool((bad == np.inf).any())
            self._ninf |= bool((bad == -np.inf).any())
            x = x[finite]
        for at in range(0, len(x), _BATCH):
            self._add_finite(x[at:at + _BATCH])

    def _add_finite(self, x: np.ndarray) -> None:
        if not len(x):
            return
        m, e = np.frexp(x)
        mant = np.ldexp(m, 53).astype(np.int64)  # exact: |mant| < 2**53, x = mant * 2**(e-53)
        e0 = int(e.min())
        k = e - e0
        self._total += _exact_total(mant, k, e0)

    def value(self) -> float:
        _flush()
        if self._nan or (self._pinf and self._ninf):
            return math.nan
        if self._pinf:
            return math.inf
        if self._ninf:
            return -math.inf
        try:
            return self._total / (1 << _SCALE)  # int / int: correctly rounded
        except OverflowError:
            return math.inf if self._total > 0 else -math.inf


def _exact_total(mant: np.ndarray, k: np.ndarray, e0: int) -> int:
    """The exact sum, in units of 2**-_SCALE, of the integers ``mant * 2**(e0 + k - 53)``
    (``mant`` int64 below 2**53 in size, ``k`` >= 0 their exponents' offsets).

    Each mantissa is cut in three 18-bit pieces (two's complement: the top one carries the
    sign), each piece summed per exponent by one float64 bincount (exact: below 2**53), and
    the sums of :data:`_FOLD` neighbouring exponents folded into one int64 (exact: below
    2**63) before the Python integers take them: a few arbitrary-precision additions per
    batch rather than one per exponent."""
    nb = int(k.max()) + 1
    nb += -nb % _FOLD
    total = 0
    pieces = ((mant & _MASK, 0), ((mant >> _PIECE) & _MASK, _PIECE), (mant >> 2 * _PIECE,
                                                                      2 * _PIECE))
    for piece, shift in pieces:
        sums = np.bincount(k, weights=piece.astype(np.float64), minlength=nb)
        folded = (sums.astype(np.int64).reshape(-1, _FOLD) << _FOLD_SHIFTS).sum(axis=1)
        for i in np.flatnonzero(folded).tolist():
            total += int(folded[i]) << (e0 + _FOLD * i - 53 + shift + _SCALE)
    return total


def _exact_totals(mant: np.ndarray, k: np.ndarray, e0: int, group: np.ndarray, n: int
                  ) -> Iterator[tuple[int, int]]:
    """:func:`_exact_total` of each of ``n`` groups of the values (``group`` their group):
    ``(group, total)`` for the groups with a nonzero total, by the same pieces, bincounts
    (one for all the groups, a row of exponents each) and folds."""
    nb = int(k.max()) + 1
    nb += -nb % _FOLD
    at = group * nb + k
    totals = [0] * n
    pieces = ((mant & _MASK, 0), ((mant >> _PIECE) & _MASK, _PIECE), (mant >> 2 * _PIECE,
                                                                      2 * _PIECE))
    for piece, shift in pieces:
        sums = np.bincount(at, weights=piece.astype(np.float64), minlength=n * nb)
        folded = (sums.astype(np.int64).reshape(n, -1, _FOLD) << _FOLD_SHIFTS).sum(axis=2)
        gs, fs = np.nonzero(folded)
        base = e0 - 53 + shift + _SCALE
        for g, i, v in zip(gs.tolist(), fs.tolist(), folded[gs, fs].tolist(), strict=True):
            totals[g] += v << (base + _FOLD * i)
    return ((g, t) for g, t in enumerate(totals) if t)


class Peak:
    """The largest value added (NaN if any was NaN, as ``numpy.max``), elementwise over the
    trailing shape; None before any value."""

    __slots__ = ("value",)

    def __init__(self) -> None:
        self.value: np.ndarray | None = None

    def add(self, x: np.ndarray) -> None:
        """``x`` (n, *shape): n more values."""
        if len(x) == 0:
            return
        m = np.max(x, axis=0)
        self.value = m if self.value is None else np.maximum(self.value, m)


class RmsMax:
    """Root mean square and maximum of the values added: ``sqrt(fsum(x*x) / n)`` and
    ``max(x)`` over all of them (None while there are none)."""

    __slots__ = ("n", "_sq", "_max")

    def __init__(self) -> None:
        self.n = 0
        self._sq = ExactSum()
        self._max = Peak()

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        self.n += len(x)
        self._sq.add(x * x)
        self._max.add(x)

    def rms(self) -> float | None:
        return math.sqrt(self._sq.value() / self.n) if self.n else None

    def max(self) -> float | None:
        return None if self._max.value is None else float(self._max.value)


class Mean:
    """Mean ``fsum(x) / n`` of the finite values added (None while there are none)."""

    __slots__ = ("n", "_sum")

    def __init__(self) -> None:
        self.n = 0
        self._sum = ExactSum()

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        x = x[np.isfinite(x)]
        self.n += len(x)
        self._sum.add(x)

    def value(self) -> float | None:
        return self._sum.value() / self.n if self.n else None
