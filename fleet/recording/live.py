"""The summary of a run computed while it is recorded, so that the end of the run re-reads
nothing.

:class:`LiveSummary` is a :class:`fleet.recording.mcap_file.RowSink`: the recorder hands it
every channel's rows of a chunk as the chunk closes (the float64 rows it writes, ``t`` first,
the very values :func:`fleet.recording.load` reads back) and every event as it writes it. The
rows wait until about :data:`PART_BYTES` of them (or :data:`fleet.recording.stream.DEFAULT_WINDOW`
s of simulation time) have come, then the rows of every stream up to the earliest stream's
newest tick go to a :class:`fleet.recording.summary.SummaryStats` as one
:class:`fleet.recording.Recording` part (all the rows of a tick, every robot's and the
payload's, in the same part, as :class:`fleet.recording.stream.RecordingStream` cuts them).
Its exact sums make the result independent of where the parts are cut, so :meth:`result` is,
bit for bit, :func:`fleet.recording.summary.stream_summary` of the finished file: the same
metrics without reading it back, in memory bounded by the part size whatever the run's length
and fleet size.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from fleet.recording.reader import Recording, RobotTrack
from fleet.recording.stream import DEFAULT_WINDOW
from fleet.recording.summary import SummaryStats

__all__ = ["PART_BYTES", "LiveSummary"]

# Rows (bytes) held before they are summarised: large enough that a part's fixed cost per
# robot (a few dozen numpy calls, the exact sums' exponent bins) is spread over many ticks,
# small enough that memory stays flat (a 256-robot tick is about 120 kB).
PART_BYTES = 16 << 20
_TRACK = "track:"  # the recorder's key prefix of a non-robot stream


class _Stream:
    """One channel's rows not summarised yet."""

    __slots__ = ("layout", "blocks", "last")

    def __init__(self, layout: Sequence[tuple[str, tuple[int, ...]]]) -> None:
        self.layout = list(layout)
        self.blocks: list[np.ndarray] = []
        self.last = -math.inf  # the newest t (s) handed over

    def take(self, end: float) -> RobotTrack:
        """The rows with ``t < end`` (s) as a track; the others stay."""
        flat = (self.blocks[0] if len(self.blocks) == 1 else np.concatenate(self.blocks)
                if self.blocks else np.empty((0, 1 + sum(math.prod(s) for _, s in self.layout))))
        n = int(np.searchsorted(flat[:, 0], end, side="left"))
        self.blocks = [flat[n:]] if n < len(flat) else []
        part = flat[:n]
        fields: dict[str, np.ndarray] = {}
        col = 1
        for key, shape in self.layout:
            size = math.prod(shape)
            fields[key] = part[:, col:col + size].reshape((n, *shape))
            col += size
        return RobotTrack(t=part[:, 0], fields=fields)


class LiveSummary:
    """The run's summary, accumulated from the rows and events the recorder writes (see the
    module docstring); ``settle_time`` in s, ``part_bytes`` the rows held before they are
    summarised.

    After the recorder has closed: ``events`` (all, in time order), ``complete`` (the file
    closed with its footer and the run has its ``finished`` event), ``lost`` and ``problems``
    (always empty: nothing was read back), as :class:`fleet.recording.stream.RecordingStream`
    has them, and :meth:`result`.
    """

    def __init__(self, settle_time: float, part_bytes: int | None = None,
                 window: float = DEFAULT_WINDOW) -> None:
        self.stats = SummaryStats(settle_time)
        self.part_bytes = int(PART_BYTES if part_bytes is None else part_bytes)
        self.window = float(window)
        self.events: list[dict[str, Any]] = []
        self.complete = False
        self.lost: list[tuple[float, float | None]] = []
        self.problems: list[str] = []
        self.closed = False
        self._robot_names: list[str] = []
        self._wall_names: list[str] = []
        self._view: Any = None
        self._streams: dict[str, _Stream] = {}
        self._held = 0  # bytes of rows held
        self._start = -math.inf  # where the next part begins (s)

    # ------------------------------------------------------------------ the recorder's calls
    def open(self, robots: Sequence[str], walls: Sequence[str], view_json: str | None) -> None:
        """The recording's robots and walls, and its view as the file's metadata has it."""
        self._robot_names = list(robots)
        self._wall_names = list(walls)
        self._view = json.loads(view_json) if view_json is not None else None

    def rows(self, key: str, layout: Sequence[tuple[str, tuple[int, ...]]],
             rows: np.ndarray) -> None:
        """Channel ``key``'s rows of a chunk (``(n, width)`` float64, ``t`` first, in tick
        order; kept, not copied: the caller does not change them), ``layout`` its fields."""
        if not len(rows):
            return
        st = self._streams.get(key)
        if st is None:
            st = self._streams[key] = _Stream(layout)
        st.blocks.append(rows)
        st.last = max(st.last, float(rows[-1, 0]))
        self._held += rows.nbytes
        if self._start == -math.inf:
            self._start = float(rows[0, 0])

    def chunk(self) -> None:
        """A chunk's rows are all handed over: a part is summarised once enough are held."""
        if not self._streams or not (self._held >= self.part_bytes or self._until - self._start
                                     >= self.window):
            return
        self._part(self._until)

    def event(self, data: bytes) -> None:
        """An event as written (its JSON)."""
        self.events.append(json.loads(data))

    def close(self, footer: bool) -> None:
        """The recording is closed (``footer``: its summary and footer written): the rows held
        go into a last part."""
        if self.closed:
            return
        self.closed = True
        self._part(math.inf)
        events = self.events
        events.sort(key=lambda e: e.get("t", 0.0) if isinstance(e.get("t"), float | int)
                    else 0.0)
        self.complete = footer and any(e.get("kind") == "finished" for e in events)

    # ---------------------------------------------------------------------------- the end
    def result(self) -> dict[str, Any]:
        """The summary (:meth:`fleet.recording.summary.SummaryStats.result`), once closed."""
        if not self.closed:
            raise RuntimeError("the summary of a recording still open")
        return self.stats.result(self.events, self.complete, self._wall_names)

    # ---------------------------------------------------------------------------- parts
    @property
    def _until(self) -> float:
        """Where every stream has its rows (s): the earliest stream's newest tick."""
        return min(s.last for s in self._streams.values())

    def _part(self, end: float) -> None:
        """Every stream's held rows with ``t < end`` (s), summarised as one part."""
        if not any(s.blocks for s in self._streams.values()):
            return
        self._start = end
        taken = {key: st.take(end) for key, st in self._streams.items()}
        self._held = sum(b.nbytes for s in self._streams.values() for b in s.blocks)
        robots = {name: taken.get(name, RobotTrack(t=np.empty(0)))
                  for name in self._robot_names}
        tracks = {key[len(_TRACK):]: tr for key, tr in taken.items() if key.startswith(_TRACK)}
        self.stats.add(Recording(scenario={}, robots=robots, events=[], complete=False,
                                 robot_names=list(self._robot_names),
                                 wall_names=list(self._wall_names), tracks=tracks,
                                 view=self._view))
