"""A small progress bar for headless runs: simulation time and real-time factor."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Redraws one status line at most ``rate`` times per second (on a terminal) or prints a
    line every 10 % (to a pipe or file)."""

    def __init__(self, total_s: float, label: str = "", stream: TextIO | None = None,
                 enabled: bool = True, rate: float = 10.0) -> None:
        self.total = total_s
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.period = 1.0 / rate
        self.start = time.perf_counter()
        self._next = 0.0
        self._next_pct = 10

    def rtf(self, sim_t: float) -> float:
        wall = time.perf_counter() - self.start
        return sim_t / wall if wall > 0 else 0.0

    def update(self, sim_t: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter() - self.start
        if self.tty:
            if now < self._next:
                return
            self._next = now + self.period
            self._draw(sim_t, now, "\r")
        else:
            pct = 100.0 * sim_t / self.total if self.total > 0 else 100.0
            if pct >= self._next_pct:
                self._next_pct = int(pct // 10) * 10 + 10
                self._draw(sim_t, now, "")
                self.stream.write("\n")

    def _draw(self, sim_t: float, wall: float, prefix: str) -> None:
        frac = min(1.0, sim_t / self.total) if self.total > 0 else 1.0
        width = 30
        full = int(frac * width)
        bar = "#" * full + "-" * (width - full)
        rtf = sim_t / wall if wall > 0 else 0.0
        self.stream.write(
            f"{prefix}{self.label} [{bar}] {sim_t:7.3f}/{self.total:.3f} s sim"
            f"  {rtf:6.2f}x real time"
        )
        self.stream.flush()

    def close(self, sim_t: float) -> None:
        if not self.enabled:
            return
        if self.tty:
            self._draw(sim_t, time.perf_counter() - self.start, "\r")
            self.stream.write("\n")
        self.stream.flush()
