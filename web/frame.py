"""What the view draws at one instant, whether it comes from a recording or from the bus.

A :class:`Frame` holds every robot's state at one simulation time as (N, ...) arrays in the
scene's robot order (SI units, world frame). :class:`RecordingFrames` cuts frames out of a
recorded run at any time, and the time-series windows the plots show.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Frame", "PayloadFrame", "RecordingFrames", "SERIES"]

# The plotted time series: key -> (title, unit).
SERIES: dict[str, tuple[str, str]] = {
    "force": ("wrist force |F|", "N"),
    "ee_error": ("end-effector error", "m"),
    "axle_error": ("base (axle) error", "m"),
}


@dataclass
class PayloadFrame:
    """The payload at one instant: its pose ``(x, y, theta)`` (m, rad), the outline of its
    shape in its own frame (K, 2), the anchors (A, 2) in the world frame, the end-effector each
    anchor is pinned to (A, 2), the pin forces acting on the payload (A, 2, N) and each pin's
    share of the load (A,), in [0, 1]."""

    pose: np.ndarray
    outline: np.ndarray
    anchors: np.ndarray
    pins: np.ndarray
    forces: np.ndarray
    shares: np.ndarray


@dataclass
class Frame:
    """Every robot's state at simulation time ``t`` (s), robots in scene order.

    ``q`` (N, 7) joint states; ``wrist`` (N, 2) the wrist force measured on each robot (N);
    ``wall`` (N, W, 2) each wall's contact force on each end-effector; ``ee_des`` and
    ``axle_des`` (N, 2) the references; ``status`` one word per robot ("ok", "fault",
    "stale", "ended"); ``payload`` when the run has one.
    """

    t: float
    q: np.ndarray
    wrist: np.ndarray | None = None
    wall: np.ndarray | None = None
    ee_des: np.ndarray | None = None
    axle_des: np.ndarray | None = None
    status: list[str] | None = None
    payload: PayloadFrame | None = None
    extra: dict[str, Any] = field(default_factory=dict)


class RecordingFrames:
    """Frames and plot windows of a recorded run (:func:`fleet.recording.load` output).

    Robots are in the recording's order. A robot whose track ends early (a run cut short)
    holds its last recorded state and reads as "ended" after it.
    """

    def __init__(self, recording: Any, names: Sequence[str] | None = None) -> None:
        self.names = list(names if names is not None else recording.robot_names)
        tracks = [recording.robots[n] for n in self.names]
        self._tracks = tracks
        if not tracks or any(len(tr) == 0 for tr in tracks):
            empty = [n for n, tr in zip(self.names, tracks) if len(tr) == 0]
            raise ValueError(f"the recording has no ticks for robot(s) {empty or self.names}")
        self.t_start = min(float(tr.t[0]) for tr in tracks)
        self.t_end = max(float(tr.t[-1]) for tr in tracks)
        self._walls = len(recording.wall_names)
        # The plotted series, computed once: norms over each tick.
        self._series = []
        for tr in tracks:
            s = {
                "force": np.hypot(*tr.F_meas.T) if "F_meas" in tr else np.zeros(len(tr)),
                "ee_error": _dist(tr, "ee", "ee_des"),
                "axle_error": _dist(tr, "axle", "axle_des"),
            }
            self._series.append(s)

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    def _index(self, t: float) -> list[int]:
        return [
            int(np.clip(np.searchsorted(tr.t, t, side="right") - 1, 0, len(tr) - 1))
            for tr in self._tracks
        ]

    def frame(self, t: float) -> Frame:
        """The frame at the last tick at or before ``t`` (s) of each robot."""
        idx = self._index(t)
        tracks = self._tracks

        def stack(key: str, shape: tuple[int, ...]) -> np.ndarray | None:
            if not all(key in tr for tr in tracks):
                return None
            return np.stack([tr[key][i].reshape(shape) for tr, i in zip(tracks, idx)])

        status = ["ok" if t <= tr.t[-1] else "ended" for tr in tracks]
        wall = stack("wall_force", (-1, 2)) if self._walls else None
        return Frame(
            t=float(t),
            q=stack("q", (7,)),
            wrist=stack("F_meas", (2,)),
            wall=wall,
            ee_des=stack("ee_des", (2,)),
            axle_des=stack("axle_des", (2,)),
            status=status,
        )

    def window(self, key: str, t: float, span: float, points: int = 200
               ) -> tuple[np.ndarray, list[np.ndarray]]:
        """The series ``key`` (see :data:`SERIES`) of every robot over ``[t - span, t]`` on a
        common time grid of at most ``points`` samples: ``(times, [values per robot])``."""
        lo = max(self.t_start, t - span)
        grid = np.linspace(lo, max(lo, t), points)
        ys = []
        for tr, s in zip(self._tracks, self._series):
            y = np.interp(grid, tr.t, s[key])
            y[grid > tr.t[-1]] = np.nan  # a track cut short draws nothing after its end
            ys.append(y)
        return grid, ys

    def path(self, key: str, t0: float, t1: float, points: int = 400) -> list[np.ndarray]:
        """Every robot's recorded 2-D field ``key`` (e.g. ``ee``, ``axle_des``) between times
        ``t0`` and ``t1``, at most ``points`` samples each: a list of (K, 2) arrays."""
        out = []
        for tr in self._tracks:
            if key not in tr:
                out.append(np.empty((0, 2)))
                continue
            i0 = int(np.searchsorted(tr.t, t0, side="left"))
            i1 = int(np.searchsorted(tr.t, t1, side="right"))
            xy = tr[key][i0:i1]
            if len(xy) > points:
                step = int(np.ceil(len(xy) / points))
                xy = np.concatenate([xy[::step], xy[-1:]])
            out.append(np.asarray(xy, dtype=float))
        return out


def _dist(tr: Any, a: str, b: str) -> np.ndarray:
    if a in tr and b in tr:
        return np.hypot(*(tr[a] - tr[b]).T)
    return np.zeros(len(tr))
