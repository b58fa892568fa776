"""Axis ticks that read at any magnitude: round steps, SI prefixes, enough digits to differ.

uPlot's own tick labels keep a fixed number of decimals, so an end-effector error of a few
micrometres reads "0 / 0" and an internal force of 4 mN "0.004 / 0.004". Here the ticks and
their labels are computed in Python (viser cannot pass a JavaScript formatter), once per change
of the axis range, which is chosen on the ticks so that it changes rarely.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["AxisTicks", "nice_ticks", "format_ticks", "axis_ticks", "keep_range"]

_PREFIXES = {-15: "f", -12: "p", -9: "n", -6: "µ", -3: "m", 0: "", 3: "k", 6: "M", 9: "G"}
# A dimensionless axis has no unit to prefix: plain decimals in this range, else 1.5e-06.
_PLAIN = (1e-3, 1e4)


class AxisTicks(tuple):
    """``(lo, hi, splits, labels)``: the axis range, the tick values and their labels."""

    __slots__ = ()

    def __new__(cls, lo: float, hi: float, splits: Sequence[float], labels: Sequence[str]
                ) -> AxisTicks:
        return super().__new__(cls, (float(lo), float(hi), tuple(float(s) for s in splits),
                                     tuple(labels)))

    @property
    def lo(self) -> float:
        return self[0]

    @property
    def hi(self) -> float:
        return self[1]

    @property
    def splits(self) -> tuple[float, ...]:
        return self[2]

    @property
    def labels(self) -> tuple[str, ...]:
        return self[3]


def _nice_step(span: float, count: int) -> float:
    raw = span / max(count, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * mag >= raw * (1 - 1e-9):
            return m * mag
    return 10.0 * mag


def nice_ticks(lo: float, hi: float, count: int = 4) -> tuple[float, float, list[float]]:
    """A range ``[a, b]`` on round steps (1, 2, 2.5, 5 x 10^k) that holds ``[lo, hi]``, with
    about ``count`` steps, and its ticks. A flat or empty range gets a span around its value."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        lo, hi = 0.0, 1.0
    if hi < lo:
        lo, hi = hi, lo
    if hi - lo <= 1e-12 * max(abs(lo), abs(hi), 1e-300):
        v = lo
        half = abs(v) * 0.1 if v != 0 else 1e-3
        lo, hi = v - half, v + half
        if v >= 0 and lo < 0:  # a flat non-negative series (an error, a force) stays >= 0
            lo, hi = 0.0, 2 * v if v > 0 else 1e-3
    step = _nice_step(hi - lo, count)
    a = math.floor(lo / step + 1e-9) * step
    b = math.ceil(hi / step - 1e-9) * step
    if b <= a:
        b = a + step
    n = int(round((b - a) / step))
    ticks = [a + i * step for i in range(n + 1)]
    # a tick a rounding error inside the data must not clip it
    return min(a, lo), max(b, hi), ticks


def format_ticks(ticks: Sequence[float], unit: str) -> list[str]:
    """Labels of equally spaced ``ticks`` with ``unit`` (``"-"`` or ``""``: none): an SI
    prefix from the largest tick (``2.5 µm``, ``4.0 mN``), or scientific notation for a
    dimensionless axis outside 1e-3..1e4, with just enough decimals for neighbours to differ."""
    t = np.asarray(ticks, float)
    if len(t) == 0:
        return []
    step = float(np.min(np.diff(t))) if len(t) > 1 else abs(float(t[0])) or 1.0
    big = float(np.max(np.abs(t))) or step
    unitless = unit in ("", "-")
    if unitless and not (_PLAIN[0] <= big < _PLAIN[1]):
        e = math.floor(math.log10(big))
        d = max(0, -math.floor(math.log10(step / 10.0**e) + 1e-9))
        return [f"{v:.{d}e}" if v != 0 else "0" for v in t]
    e3 = 0 if unitless else int(np.clip(3 * math.floor(math.log10(big) / 3), -15, 9))
    scale = 10.0**e3
    d = _decimals(step / scale)
    suffix = "" if unitless else f" {_PREFIXES[e3]}{unit}"
    out = []
    for v in t:
        s = f"{v / scale:.{d}f}"
        if float(s) == 0:
            s = f"{0:.{d}f}"  # no "-0.0"
        out.append(s + suffix)
    return out


def _decimals(step: float) -> int:
    """Decimals that show a step of ``step`` exactly (2.5 needs one, 0.25 two)."""
    for d in range(0, 12):
        if abs(round(step, d) - step) <= 1e-9 * max(step, 1e-300):
            return d
    return 12


def axis_ticks(values: Sequence[np.ndarray] | np.ndarray, unit: str, count: int = 4
               ) -> AxisTicks | None:
    """The ticks of an axis that shows ``values`` (arrays; NaN ignored), None without a
    single finite value."""
    parts = [np.asarray(v, float).ravel() for v in (values if isinstance(values, (list, tuple))
                                                     else [values])]
    v = np.concatenate(parts) if parts else np.empty(0)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return None
    a, b, ticks = nice_ticks(float(v.min()), float(v.max()), count)
    return AxisTicks(a, b, ticks, format_ticks(ticks, unit))


def keep_range(current: AxisTicks | None, values: Sequence[np.ndarray], unit: str,
               count: int = 4) -> AxisTicks | None:
    """``current`` while the values' own round range fits in it and is not much narrower (so
    the axis holds still while a plot scrolls), else new ticks."""
    new = axis_ticks(values, unit, count)
    if new is None or current is None:
        return new or current
    inside = current.lo <= new.lo and new.hi <= current.hi
    if inside and (new.hi - new.lo) >= 0.4 * (current.hi - current.lo):
        return current
    return new
