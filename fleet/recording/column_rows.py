"""The column layout's side of :class:`fleet.recording.mcap_file.Recorder`: a tick's row kept
with its channel's others of the open chunk, every robot's rows of a tick at once
(:meth:`ColumnRows.robot_rows`), and the chunk's rows of each channel turned into one column
block (:mod:`fleet.recording.columns`) when the chunk closes."""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from mcap.opcode import Opcode

from fleet.recording.columns import encode_block_after
from fleet.recording.packing import _F64_1, _MSG_FIXED, _MSG_PREFIX, _MSG_TIMES, _RobotChannel

__all__ = ["ColumnRows"]

_TRACK = "track:"  # key prefix of non-robot streams in the recorder's channel table
_ROW_AT = 9 + _MSG_FIXED  # where a row message's data (its row) starts in its record
_F64 = np.dtype(np.float64)
_PREFIX_SIZE = _MSG_PREFIX.size  # then the log and publish times, then the data


class ColumnRows:
    """The column layout's methods of the recorder (its state is the recorder's)."""

    robot_names: tuple[str, ...]
    _robots: dict[str, _RobotChannel | None]
    _parts: list[bytes | bytearray]
    _pos: int
    _deadline: float
    _chunk_deadline: int
    _chunk_size: int
    _tap_due: float
    _closed: bool
    _mats: list[np.ndarray]
    _mats_ns: tuple[int, int]
    _rows_width: int

    _layouts: dict[str, list[tuple[str, tuple[int, ...]]]]
    sink: Any  # a fleet.recording.mcap_file.RowSink, or None

    if TYPE_CHECKING:
        def _tap_take(self, t: float, log_ns: int,
                      streams: Mapping[str, Mapping[str, Any]]) -> None: ...
        def _open_robot(self, name: str, fields: Mapping[str, Any]) -> _RobotChannel: ...
        def _due(self, log_ns: int, name: str, t: float, fields: Mapping[str, Any]) -> None: ...
        def _slow_record(self, name: str, ch: _RobotChannel, t: float, log_ns: int,
                         fields: Mapping[str, Any]) -> bytes: ...
        def _roll(self, log_ns: int) -> None: ...

    def _column_tick(self, name: str, t: float, fields: Mapping[str, Any]) -> None:
        """:meth:`robot_tick` with ``layout="columns"``: the row is kept with its channel's
        others of the open chunk, written as one block when the chunk closes."""
        ch = self._robots.get(name)
        if ch is None:
            ch = self._open_robot(name, fields)
        if self._mats and not name.startswith(_TRACK):
            self._settle()  # the rows robot_rows kept go first: a channel's rows in tick order
        t = float(t)
        log_ns = round(t * 1e9)
        if log_ns >= self._deadline or self._pos >= self._chunk_size:
            self._due(log_ns, name, t, fields)
        try:
            row = _F64_1.pack(t) + b"".join(ch.getter(fields))
        except (TypeError, BufferError, KeyError, struct.error):
            row = self._slow_record(name, ch, t, log_ns, fields)[_ROW_AT:]
        if len(row) != ch.row_size or len(fields) != ch.nkeys or log_ns < 0:
            row = self._slow_record(name, ch, t, log_ns, fields)[_ROW_AT:]
        rows = ch.rows
        if not rows:
            ch.first_ns = log_ns
        ch.last_ns = log_ns
        rows.append(row)
        self._pos += ch.row_size

    def takes_rows(self, t: float) -> int:
        """The row width (values, ``t`` included) :meth:`robot_rows` takes for the tick at ``t``
        (s), or 0 when it takes none: not the column layout, not every robot's channel open
        yet (their first tick goes through :meth:`robot_tick`), or ``keep_every`` set."""
        if self._rows_width and not self._closed:
            return self._rows_width
        return 0

    def robot_rows(self, t: float, rows: np.ndarray) -> None:
        """Record one tick of every robot at once: ``rows`` (n_robots, width) float64, robot
        order, each row what :meth:`robot_tick` writes for the same fields (``t`` first, then
        the fields in the channel's order, flattened): the same recording, bit for bit,
        without a dict and a pack per field and robot. Only where :meth:`takes_rows` says so;
        ``rows`` is kept (not copied) until its chunk closes."""
        log_ns = round(float(t) * 1e9)
        if log_ns >= self._chunk_deadline or self._pos >= self._chunk_size:
            self._settle()
            self._roll(log_ns)
        if rows.shape != (len(self.robot_names), self._rows_width) or rows.dtype != _F64:
            raise ValueError(f"robot rows of shape {rows.shape} and type {rows.dtype}, not "
                             f"({len(self.robot_names)}, {self._rows_width}) float64")
        if not self._mats:
            self._mats_ns = (log_ns, log_ns)
        else:
            self._mats_ns = (self._mats_ns[0], log_ns)
        self._mats.append(rows)
        self._pos += rows.nbytes
        if log_ns >= self._tap_due:  # the tap's tick: every robot's fields, from its row
            self._tap_take(float(t), log_ns, self._rows_fields(rows))

    def _rows_fields(self, rows: np.ndarray) -> dict[str, dict[str, Any]]:
        """Every robot's fields of its record from ``rows`` (robot order; ``t`` first, then each
        field's values in its channel's layout), as Python floats and lists: each field cut
        from the rows of all robots of one layout at once, one ``tolist`` a field rather than
        one a field and robot (at 256 robots about 10 ms a tap's tick less)."""
        names = self.robot_names
        groups: dict[tuple[tuple[str, tuple[int, ...]], ...], list[int]] = {}
        for i, name in enumerate(names):
            groups.setdefault(tuple(self._layouts[name]), []).append(i)
        per: dict[str, dict[str, Any]] = {}
        for layout, idx in groups.items():
            m = len(idx)
            sub = rows if m == len(names) else rows[idx]
            keys, cols = [], []
            at = 1
            for key, shape in layout:
                size = math.prod(shape)
                keys.append(key)
                cols.append(sub[:, at:at + size].reshape((m, *shape)).tolist())
                at += size
            for j, i in enumerate(idx):
                per[names[i]] = {k: c[j] for k, c in zip(keys, cols)}
        return {name: per[name] for name in names}

    def _settle(self) -> None:
        """Hand the rows kept by :meth:`robot_rows` to their channels."""
        if not self._mats:
            return
        stacked = np.stack(self._mats)  # (ticks, robots, width)
        first, last = self._mats_ns
        for i, name in enumerate(self.robot_names):
            ch = self._robots[name]
            assert ch is not None
            if not ch.rows:
                ch.first_ns = first
            ch.last_ns = last
            ch.rows.append(stacked[:, i, :].tobytes())
        self._mats = []

    def _blocks(self) -> int:
        """The open chunk's rows of every channel as one column block each, appended to the
        chunk; returns the log time (ns) of the last row, -1 if none."""
        self._settle()
        last = -1
        sink = self.sink
        parts = self._parts
        pack_prefix, pack_times = _MSG_PREFIX.pack_into, _MSG_TIMES.pack_into
        for key, ch in self._robots.items():
            if ch is None or not ch.rows:
                continue
            data = b"".join(ch.rows)
            rows = np.frombuffer(data, dtype=_F64).reshape(len(data) // ch.row_size,
                                                           ch.row_size // 8)
            # the record's header written in front of the block, in the block's buffer
            rec = encode_block_after(rows, _ROW_AT)
            if sink is not None:
                sink.rows(key, self._layouts[key], rows)
            pack_prefix(rec, 0, Opcode.MESSAGE, len(rec) - 9, ch.id, 0)
            pack_times(rec, _PREFIX_SIZE, ch.first_ns, ch.first_ns)
            parts.append(rec)
            last = max(last, ch.last_ns)
            ch.rows = []
        if sink is not None:
            sink.chunk()
        return last
