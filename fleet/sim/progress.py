"""fleet's one progress display: a run's simulation time (with its real-time factor), a sweep's
runs, a render's frames.

On a terminal, and in a notebook (``tqdm.auto``: a widget in Jupyter), it is a tqdm bar,
redrawn at most ``rate`` times a second. To a pipe or a file it prints plain lines (tqdm's own
format, in ASCII) instead of redrawing one: one per tenth of the total, or one per step
(``every_step``, for a sweep's runs), so a log stays readable and a reader of the stream gets
whole lines."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

__all__ = ["Progress", "RunProgress"]


def _in_notebook() -> bool:
    """Whether tqdm.auto draws a notebook widget here (an IPython kernel with ipywidgets)."""
    if "IPython" not in sys.modules:  # no kernel without IPython imported: skip tqdm.auto
        return False
    import tqdm.auto
    import tqdm.std

    return tqdm.auto.tqdm is not tqdm.std.tqdm


class Progress:
    """Progress of ``total`` (in ``unit``) labelled ``label``; ``update(done)`` with the amount
    done so far (not an increment). ``postfix(done, elapsed)`` adds words after the bar.
    ``initial``: the amount done before (a resumed sweep), not counted in the rate."""

    def __init__(self, total: float, label: str = "", unit: str = "", *,
                 enabled: bool = True, stream: TextIO | None = None, rate: float = 10.0,
                 initial: float = 0.0, every_step: bool = False,
                 postfix: Callable[[float, float], str] | None = None) -> None:
        self.total, self.label, self.unit = total, label, unit
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.period = 1.0 / rate
        self.initial = initial
        self.every_step = every_step
        self.postfix = postfix
        self.start = time.perf_counter()
        self._next = 0.0
        self._next_tenth = 1
        self._done = initial
        self._bar: Any = None
        # amounts in seconds with three decimals, counts as counts
        self.bar_format = ("{l_bar}{bar}| {n:.3f}/{total:.3f} {unit} "
                           "[{elapsed}<{remaining}{postfix}]") if isinstance(total, float) else None
        if not enabled:
            return
        notebook = _in_notebook()
        if notebook or (hasattr(self.stream, "isatty") and self.stream.isatty()):
            import tqdm.auto

            self._bar = tqdm.auto.tqdm(
                total=total, desc=label, unit=unit, initial=initial,
                file=None if notebook else self.stream, leave=True, dynamic_ncols=True,
                mininterval=self.period, bar_format=self.bar_format)

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def update(self, done: float) -> None:
        """``done`` of the total is done (called often: cheap until it draws)."""
        if not self.enabled:
            return
        self._done = done
        if self._bar is not None:
            now = time.perf_counter()
            if now < self._next and not self.every_step:
                return
            self._next = now + self.period
            self._bar.n = done
            if self.postfix is not None:
                self._bar.set_postfix_str(self.postfix(done, now - self.start), refresh=False)
            self._bar.refresh()
        elif self.every_step:
            self._line(done)
        else:
            tenth = 10.0 * done / self.total if self.total > 0 else 10.0
            if tenth >= self._next_tenth:
                self._next_tenth = int(tenth) + 1
                self._line(done)

    def _line(self, done: float) -> None:
        from tqdm.std import tqdm

        elapsed = self.elapsed()
        rate = (done - self.initial) / elapsed if elapsed > 0 and done > self.initial else None
        text = tqdm.format_meter(done, self.total, elapsed, ncols=100, prefix=self.label,
                                 ascii=True, unit=self.unit, rate=rate, initial=self.initial,
                                 bar_format=self.bar_format,
                                 postfix=self.postfix(done, elapsed) if self.postfix else None)
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self, done: float | None = None) -> None:
        if not self.enabled:
            return
        if done is not None:
            self._done = done
        if self._bar is not None:
            self._bar.n = self._done
            if self.postfix is not None:
                self._bar.set_postfix_str(self.postfix(self._done, self.elapsed()),
                                          refresh=False)
            self._bar.close()
            self._bar = None
        self.stream.flush()


class RunProgress(Progress):
    """A run's progress: simulation time of ``total_s`` and the real-time factor."""

    def __init__(self, total_s: float, label: str = "", stream: TextIO | None = None,
                 enabled: bool = True, rate: float = 10.0) -> None:
        super().__init__(float(total_s), label, "s sim", enabled=enabled, stream=stream,
                         rate=rate, postfix=self._rtf)

    @staticmethod
    def _rtf(sim_t: float, wall: float) -> str:
        return f"{sim_t / wall if wall > 0 else 0.0:.2f}x real time"
