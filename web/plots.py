"""One time-series plot of the panel: a uPlot chart whose y axis reads at any magnitude.

The chart stays hidden until it has data over a time span (no placeholder 0-100 axis at t = 0).
Its y range sits on round ticks with SI-prefixed labels (:mod:`web.ticks`) and is sent only
when it changes; every robot (or run and robot) is a named line in the legend; the settled
window of the run's metrics (``metrics.settle_time`` onwards) is shaded.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from web.ticks import AxisTicks, keep_range

__all__ = ["Line", "Plot", "SETTLED_FILL"]

SETTLED_FILL = "rgba(40, 160, 90, 0.13)"
_CHAR_PX = 8.5  # width (px) of a wide tick-label character at uPlot's default 12 px font


@dataclass(frozen=True)
class Line:
    """One line of a plot: its legend label, colour (RGB 0..255) and dash pattern (px;
    empty: solid)."""

    label: str
    color: tuple[int, int, int]
    dash: tuple[float, ...] = ()


def _hex(c: Sequence[int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*(int(v) for v in c))


class Plot:
    """A chart ``title`` (``unit`` of its values, ``"-"`` dimensionless) with ``lines`` on
    the viser ``gui``; ``settle_time`` (s) starts the shaded settled window (None: none)."""

    def __init__(self, gui: Any, title: str, unit: str, lines: Sequence[Line],
                 settle_time: float | None = None, height: int = 150) -> None:
        self.gui = gui
        self.title = title
        self.unit = unit
        self.lines = list(lines)
        self.settle_time = settle_time
        n = len(self.lines)
        self.ticks: AxisTicks | None = None
        self._data: tuple[np.ndarray, ...] | None = None
        from viser import uplot

        self._uplot = uplot
        self.handle = gui.add_uplot(
            self._placeholder(), self._series(None), title=title, height=height,
            scales={"x": uplot.Scale(time=False, auto=True)},
            axes=self._axes(None),
            legend=uplot.Legend(show=n <= 12, live=False),
            padding=(12, 16, 0, 0),  # the top tick's label inside the chart
            visible=False,
        )

    def _placeholder(self) -> tuple[np.ndarray, ...]:
        """The data of a hidden chart. Its x span is exactly [0, 1]: the viser client keeps a
        chart's x zoom relative to its data's span and falls back to 0 and 1 for a chart
        not laid out (hidden), so the zoom is whole again when data comes."""
        n = len(self.lines) + self._has_band
        return (np.array([0.0, 1.0]), *(np.full(2, np.nan) for _ in range(n)))

    @property
    def _has_band(self) -> bool:
        return self.settle_time is not None

    @property
    def visible(self) -> bool:
        return bool(self.handle.visible)

    def _series(self, ticks: AxisTicks | None) -> tuple[Any, ...]:
        uplot = self._uplot
        out = [uplot.Series(label="t (s)")]
        for ln in self.lines:
            s = uplot.Series(label=ln.label, stroke=_hex(ln.color), width=1.5)
            if ln.dash:
                s["dash"] = tuple(float(d) for d in ln.dash)
            out.append(s)
        if self._has_band:
            lo = ticks.lo if ticks is not None else 0.0
            out.append(uplot.Series(label=f"settled (t ≥ {self.settle_time:g} s)",
                                    stroke="rgba(0,0,0,0)", fill=SETTLED_FILL, width=0,
                                    fillTo=lo, points={"show": False}))
        return tuple(out)

    def _axes(self, ticks: AxisTicks | None) -> tuple[Any, ...]:
        uplot = self._uplot
        x = uplot.Axis(label="t (s)", labelSize=16, size=28)
        if ticks is None:
            return (x, uplot.Axis())
        width = 22 + _CHAR_PX * max(len(s) for s in ticks.labels)  # + ticks and gap
        return (x, uplot.Axis(splits=ticks.splits, values=ticks.labels, size=width))

    def set(self, t: np.ndarray, ys: Sequence[np.ndarray]) -> bool:
        """Show lines ``ys`` over times ``t`` (s); True if anything was sent. A window without
        a time span or without a finite value hides the chart."""
        t = np.asarray(t, float)
        ys = [np.asarray(y, float) for y in ys]
        finite = [y[np.isfinite(y)] for y in ys]
        if len(t) < 2 or not t[-1] > t[0] or not any(len(f) for f in finite):
            if self.handle.visible:
                self.handle.data = self._placeholder()
                self._data = None
                self.handle.visible = False
                return True
            return False
        ticks = keep_range(self.ticks, ys, self.unit)
        assert ticks is not None
        data: tuple[np.ndarray, ...] = (t, *ys)
        if self._has_band:
            assert self.settle_time is not None
            data = (*data, np.where(t >= self.settle_time, ticks.hi, ticks.lo))
        sent = False
        if ticks != self.ticks:
            self.ticks = ticks
            uplot = self._uplot
            self.handle.series = self._series(ticks)
            self.handle.axes = self._axes(ticks)
            self.handle.scales = {"x": uplot.Scale(time=False, auto=True),
                                  "y": uplot.Scale(auto=False, range=(ticks.lo, ticks.hi))}
            sent = True
        last = self._data
        # viser cannot compare tuples of arrays, so it would send an unchanged plot again
        if sent or last is None or len(last) != len(data) or not all(
                np.array_equal(a, b, equal_nan=True) for a, b in zip(last, data)):
            self.handle.data = data
            self._data = data
            sent = True
        if not self.handle.visible:
            self.handle.visible = True
            sent = True
        return sent
