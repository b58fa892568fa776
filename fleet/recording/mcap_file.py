"""Recording of a run: every tick of every robot and the run's events, in one MCAP file.

A run folder holds ``recording.mcap`` and ``scenario.yaml`` (the resolved scenario). The
world loop writes through :class:`Recorder`; :func:`fleet.recording.reader.load` reads a folder
back into numpy arrays.

File layout (MCAP, https://mcap.dev; opens in Foxglove):

- one channel per robot, ``/robot/<name>/state`` (and per track, ``/<track>/state``). A tick's
  row is ``float64 t`` followed by the tick's fields in first-tick order, arrays flattened
  row-major: the raw little-endian float64 bytes, bit-exact. The channel metadata key
  ``fleet.fields`` holds the JSON list of ``[key, shape]`` that :func:`load` reshapes with;
  zero-size fields (e.g. ``wall_pen`` with no walls) are listed there but take no bytes.
  ``layout="columns"`` (the default): one message per chunk holds all the chunk's rows of the
  channel as a column block (message encoding ``fleet.columns/1``, its schema record named
  ``fleet.columns/1``, encoding ``fleet.columns``: the specification of docs/recording-format.md;
  lossless, several times smaller: :mod:`fleet.recording.columns`), logged at its first tick's
  time.
  ``layout="rows"``: one message per tick in ROS 1 encoding (schema encoding ``ros1msg``, each
  field a fixed array ``float64[N] <key>``, scalars ``float64 <key>``), which Foxglove plots
  field by field;
- one ``/events`` channel, JSON with a ``jsonschema`` schema: ``{"t", "kind", **data}``;
- a ``fleet`` metadata record at the start of the file: robot and wall names and the scenario,
  so a file cut short before its summary still says what it is.

Log and publish times are simulation time in ns. The exact float ``t`` is in every message,
because ``round(t * 1e9)`` does not round-trip every float.

Chunks are closed every ``chunk_interval`` seconds of simulation time (and when they reach
``chunk_size`` bytes) and handed to the OS at once, so a killed writer loses at most the open
chunk. :func:`load` reads such a file up to its last complete chunk.

The message hot path bypasses ``mcap.writer.Writer`` (about 9 us per message, against a budget
of a few us per robot tick); the rare records (schemas, channels, indexes, summary, footer) are
written with ``mcap.records`` and the files are checked against ``mcap``'s own reader in the
tests.
"""

from __future__ import annotations

import difflib
import errno
import json
import math
import os
import re
import struct
import sys
from collections import defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)

from fleet.recording.column_rows import _ROW_AT, _TRACK, ColumnRows
from fleet.recording.columns import ENCODING, SCHEMA, SCHEMA_ENCODING, SCHEMA_NAME
from fleet.recording.mcap_records import _MAGIC, Appender, write_chunk, write_summary
from fleet.recording.packing import (
    _MSG_FIXED,
    _MSG_PREFIX,
    _MSG_TIMES,
    _json_default,
    _packer,
    _plain,
    _record,
    _RobotChannel,
    _time_ns,
)

__all__ = ["Recorder", "RowSink", "Tap", "RECORDING_FILE", "SCENARIO_FILE"]

RECORDING_FILE = "recording.mcap"
SCENARIO_FILE = "scenario.yaml"
FORMAT = "fleet.recording/1"
EVENTS_TOPIC = "/events"
FLUSH_EVENT_KINDS = frozenset({"fault", "finished"})  # written to the OS at once

# A message record (its head: fleet.recording.packing): opcode, record length, channel id,
# sequence | log time, publish time | data. A robot's data starts with the float64 t, packed
# with the times.
_MSG_TIMES_T = struct.Struct("<QQd")
_REC_HEAD = struct.Struct("<BQ")
_CHANNEL_ID = struct.Struct("<H")  # a message record's channel id, after its opcode and length
_FIELD_NAME = re.compile(r"^[a-zA-Z](?:_?[a-zA-Z0-9]+)*$")  # what Foxglove's ros1msg parser takes
_F64 = np.dtype(np.float64)
_LITTLE = sys.byteorder == "little"

_EVENT_SCHEMA = json.dumps(
    {
        "title": "fleet.Event",
        "description": "A run event; any further keys are the event's data.",
        "type": "object",
        "properties": {
            "t": {"type": "number", "description": "simulation time (s)"},
            "kind": {"type": "string", "description": "started, finished, fault, collision..."},
        },
        "required": ["t", "kind"],
    }
).encode()


class Tap(Protocol):
    """Something the recorder hands a tick of every stream at ``rate`` Hz (simulation time)."""

    rate: float

    def open(self, rec: Recorder) -> None:
        """Called once, as the recorder opens: make channels, write what comes first."""
        ...

    def sample(self, t: float, robots: Mapping[str, Mapping[str, Any]],
               tracks: Mapping[str, Mapping[str, Any]]) -> None:
        """Every robot's and track's fields of the tick at ``t`` (s), as recorded."""
        ...


def write_error(e: OSError, path: str | os.PathLike[str]) -> str:
    """Why the recording ``path`` could not be written, in one line (a full disk said so)."""
    why = (e.strerror or str(e)) + (" (the disk is full)" if e.errno == errno.ENOSPC else "")
    return f"cannot write the recording {os.fspath(path)}: {why}"


class RowSink(Protocol):
    """Something the recorder hands everything it writes of the per-tick channels and the
    events, as it writes them (e.g. :class:`fleet.recording.live.LiveSummary`, the run's summary
    computed on the way)."""

    def open(self, robots: Sequence[str], walls: Sequence[str], view_json: str | None) -> None:
        """Called once, as the recorder opens: the names, and the view as the file holds it."""
        ...

    def rows(self, key: str, layout: Sequence[tuple[str, tuple[int, ...]]],
             rows: np.ndarray) -> None:
        """Channel ``key``'s rows of the chunk being closed (``(n, width)`` float64, ``t`` and
        the fields of ``layout``, flattened; a track's key is ``track:`` and its name)."""
        ...

    def chunk(self) -> None:
        """Every channel's rows of the chunk have been handed over."""
        ...

    def event(self, data: bytes) -> None:
        """An event, its JSON as written."""
        ...

    def close(self, footer: bool) -> None:
        """The file is closed, with its footer (``footer``) or not."""
        ...


def _did_you_mean(name: str, known: Iterable[str]) -> str:
    known = list(known)
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return f"known: {', '.join(map(repr, known)) or '(none)'}{hint}"


class Recorder(ColumnRows):
    """Writes a run's recording to ``out_dir`` as the run goes.

    ``scenario`` is the resolved scenario (plain, YAML-able data), ``robots`` and ``walls`` the
    names in scenario order, ``view`` what a viewer draws besides the ticks (outlines, planned
    paths: :meth:`fleet.scenario.Setup.view`), kept in the file's metadata. Call
    :meth:`robot_tick` at every tick of every robot, :meth:`event` for run events, and
    :meth:`close` at the end, also when the run fails (or use the recorder as a context
    manager). Not thread-safe.

    ``chunk_interval`` (s of simulation time) and ``chunk_size`` (bytes, uncompressed) bound what
    a killed writer loses; ``compression`` is ``"zstd"``, ``"lz4"`` or ``""``; ``fsync`` also
    asks the OS to put every chunk on disk (survives a power cut, costs a disk round-trip).

    ``tap`` (a :class:`Tap`, e.g. :class:`fleet.recording.scene.SceneTap`) is handed the fields
    of every stream at the first tick on or after each multiple of ``1 / tap.rate`` s and may
    write channels of its own (:meth:`channel`, :meth:`message`); the hot path pays nothing for
    it between those ticks.

    ``layout`` is ``"columns"`` (a column block per channel and chunk) or ``"rows"`` (a ROS 1
    message per tick); both load to the same arrays, bit for bit.

    ``keep_every`` (s of simulation time, 0: every tick) keeps only the first tick on or after
    each of its multiples on the robot and track channels: a smaller file, at that rate.

    ``sink`` (a :class:`RowSink`) is handed every chunk's rows of the per-tick channels as the
    chunk closes and every event, what the file holds, without reading it back.
    """

    def __init__(
        self,
        out_dir: str | os.PathLike[str],
        scenario: Mapping[str, Any],
        robots: Sequence[str],
        walls: Sequence[str] = (),
        *,
        tracks: Sequence[str] = (),
        view: Mapping[str, Any] | None = None,
        chunk_interval: float = 0.5,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
        compression_level: int = 1,
        fsync: bool = False,
        tap: Tap | None = None,
        keep_every: float = 0.0,
        layout: str = "columns",
        sink: RowSink | None = None,
    ) -> None:
        if not _LITTLE:
            raise RuntimeError("recording needs a little-endian machine (ROS 1 byte order)")
        robots, walls = [str(r) for r in robots], [str(w) for w in walls]
        for kind, names in (("robot", robots), ("wall", walls)):
            dupes = sorted({n for n in names if names.count(n) > 1})
            if dupes:
                raise ValueError(f"duplicate {kind} names: {dupes}")
        if not chunk_interval > 0:
            raise ValueError(f"chunk_interval must be > 0 s, got {chunk_interval!r}")
        if compression == "zstd":
            import zstandard

            self._compress = zstandard.ZstdCompressor(level=compression_level).compress
        elif compression == "lz4":
            import lz4.frame

            self._compress = lz4.frame.compress
        elif compression == "":
            self._compress = None  # type: ignore[assignment]  # stored uncompressed
        else:
            raise ValueError(f"unknown compression {compression!r}; known: 'zstd', 'lz4', ''")

        if layout not in ("columns", "rows"):
            raise ValueError(f"unknown layout {layout!r}; known: 'columns', 'rows'")
        self.layout = layout
        self._tick = Recorder._row_tick if layout == "rows" else Recorder._column_tick
        if layout == "columns":
            self.robot_tick = self._column_tick  # type: ignore[method-assign]
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.robot_names = tuple(robots)
        self.wall_names = tuple(walls)
        self._compression = compression
        self._interval_ns = max(1, round(chunk_interval * 1e9))
        self._chunk_size = int(chunk_size)
        self._fsync = fsync
        self._closed = False
        self.sink = sink

        scenario_yaml = yaml.safe_dump(_plain(scenario), sort_keys=False, allow_unicode=True)
        (self.out_dir / SCENARIO_FILE).write_text(scenario_yaml, encoding="utf-8")

        # The open chunk: record bytes, their total length, and the time that closes it.
        self._parts: list[bytes | bytearray] = []
        self._pos = 0
        # The first message opens the chunk and sets the real deadline; ``_deadline`` is the
        # earlier of the chunk's and the tap's, so that the hot path tests one number.
        self._deadline: float = 0
        self._chunk_deadline = 0
        self._tap = tap
        self._tap_period = 1e9 / tap.rate if tap is not None else math.inf
        self._tap_due: float = 0 if tap is not None else math.inf
        self._tap_ns = -1
        self._tap_robots: dict[str, Mapping[str, Any]] = {}
        self._tap_tracks: dict[str, Mapping[str, Any]] = {}
        if keep_every < 0:
            raise ValueError(f"keep_every must be >= 0 s, got {keep_every!r}")
        self._keep_period = keep_every * 1e9
        self._keep_due = 0
        self._keep_ns = -1
        if keep_every > 0:
            # Only then: the full-rate hot path stays as it is.
            self.robot_tick = self._sparse_tick  # type: ignore[method-assign]
        self._robots: dict[str, _RobotChannel | None] = dict.fromkeys(robots)
        # robot_rows: every robot's rows of the ticks since they were last handed to the
        # channels (one (n_robots, width) array a tick), their first and last log times, and
        # the row width all robot channels share (0: not every one is open, or they differ)
        self._mats: list[np.ndarray] = []
        self._mats_ns = (0, 0)
        self._rows_width = 0
        # other per-tick streams (e.g. the payload) share the robots' machinery under a key
        # that no robot name can take (names never contain ':')
        self.track_names = tuple(str(n) for n in tracks)
        self._robots.update(dict.fromkeys(_TRACK + n for n in self.track_names))
        self._layouts: dict[str, list[tuple[str, tuple[int, ...]]]] = {}
        self._schemas: dict[int, Schema] = {}
        self._schema_ids: dict[bytes, int] = {}
        self._channels: dict[int, Channel] = {}
        self._channel_counts: dict[int, int] = defaultdict(int)
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._message_count = 0
        self._start_ns: int | None = None
        self._end_ns = 0

        # closed by close(); cut back to its last complete chunk after a write error
        self._file = Appender(self.out_dir / RECORDING_FILE)
        try:
            self._file.write(_MAGIC)
            # No well-known profile: ``ros1`` would require every channel to be ROS 1, and the
            # scene channels are protobuf and JSON in Foxglove's schemas.
            self._file.write(_record(Header(profile="", library="fleet")))
            meta = Metadata(
                name="fleet",
                metadata={
                    "format": FORMAT,
                    "robots": json.dumps(robots),
                    "tracks": json.dumps(list(self.track_names)),
                    "walls": json.dumps(walls),
                    "scenario": scenario_yaml,
                    **({"view": json.dumps(_plain(view))} if view is not None else {}),
                },
            )
            data = _record(meta)
            if sink is not None:
                sink.open(robots, walls, meta.metadata.get("view"))
            self._metadata_indexes.append(
                MetadataIndex(offset=self._file.tell(), length=len(data), name=meta.name)
            )
            self._file.write(data)
            schema_id = self._schema("fleet.Event", "jsonschema", _EVENT_SCHEMA)
            self._events_id = self._channel(EVENTS_TOPIC, "json", schema_id, {})
            if tap is not None:
                tap.open(self)
            self._sync()
        except BaseException:
            self._file.close()
            raise

    # -- the hot path ---------------------------------------------------------------------

    def robot_tick(self, name: str, t: float, fields: Mapping[str, Any]) -> None:
        """Record one tick of robot ``name`` at simulation time ``t`` (s).

        ``fields`` maps names to float64 numpy arrays or Python numbers and flat sequences of
        them; the first tick of a robot fixes its keys and shapes, later ticks must have the
        same (else ``ValueError``). A key whose first value is a Python number or a flat
        list/tuple of them is packed with a precompiled struct at every tick (a fraction of a
        microsecond: the cheapest way to hand over values the caller has as Python floats);
        any other non-float64 value (an int array, nested lists) is converted by numpy, about a
        microsecond. A key whose first value is a float64 array is written as its raw buffer,
        and later values are only checked for byte size: keep them float64.
        """
        ch = self._robots.get(name)
        if ch is None:
            ch = self._open_robot(name, fields)
        t = float(t)
        log_ns = round(t * 1e9)
        if log_ns >= self._deadline or self._pos >= self._chunk_size:
            self._due(log_ns, name, t, fields)
        try:
            rec = ch.prefix + _MSG_TIMES_T.pack(log_ns, log_ns, t) + b"".join(ch.getter(fields))
        except (TypeError, BufferError, KeyError, struct.error):
            rec = self._slow_record(name, ch, t, log_ns, fields)
        # Catches a wrong shape or dtype size, a missing (zero-size) or an extra key.
        if len(rec) != ch.size or len(fields) != ch.nkeys:
            rec = self._slow_record(name, ch, t, log_ns, fields)
        self._parts.append(rec)
        self._pos += ch.size

    def _row_tick(self, name: str, t: float, fields: Mapping[str, Any]) -> None:
        Recorder.robot_tick(self, name, t, fields)

    def _sparse_tick(self, name: str, t: float, fields: Mapping[str, Any]) -> None:
        """:meth:`robot_tick` with ``keep_every``: the ticks in between are left out."""
        log_ns = round(float(t) * 1e9)
        if log_ns != self._keep_ns:
            if log_ns < self._keep_due - 1000:  # 1 us: float noise of tick * period
                return
            self._keep_ns = log_ns
            k = math.floor(log_ns / self._keep_period + 1e-6) + 1
            self._keep_due = round(k * self._keep_period)
        self._tick(self, name, t, fields)

    def _due(self, log_ns: int, name: str, t: float, fields: Mapping[str, Any]) -> None:
        """The chunk to close, or the tap's tick: collect every stream's fields of the tap's
        tick and hand them over once the last stream of that tick has come."""
        if log_ns >= self._chunk_deadline or self._pos >= self._chunk_size:
            self._roll(log_ns)
        if log_ns >= self._tap_due:
            self._tap_take(t, log_ns, {name: dict(fields)})
        self._deadline = min(self._chunk_deadline, self._tap_due)

    def _tap_take(self, t: float, log_ns: int, streams: Mapping[str, Mapping[str, Any]]
                  ) -> None:
        """Some streams' fields of the tap's tick (by channel name); the tap is handed every
        stream's once the last has come."""
        if log_ns != self._tap_ns:
            self._tap_ns = log_ns
            self._tap_robots, self._tap_tracks = {}, {}
        for name, fields in streams.items():
            if name.startswith(_TRACK):
                self._tap_tracks[name[len(_TRACK):]] = fields
            else:
                self._tap_robots[name] = fields
        if len(self._tap_robots) + len(self._tap_tracks) == len(self._robots):
            # the next multiple of the period strictly after this tick
            k = math.floor(log_ns / self._tap_period + 1e-9) + 1
            self._tap_due = round(k * self._tap_period)
            robots, tracks = self._tap_robots, self._tap_tracks
            self._tap_robots, self._tap_tracks = {}, {}
            assert self._tap is not None
            self._tap.sample(t, robots, tracks)

    def track_tick(self, name: str, t: float, fields: Mapping[str, Any]) -> None:
        """Record one tick of the non-robot stream ``name`` (declared in ``tracks``), e.g. the
        payload; same rules as :meth:`robot_tick`. Read back in ``Recording.tracks``."""
        self.robot_tick(_TRACK + name, t, fields)

    def _slow_record(
        self, name: str, ch: _RobotChannel, t: float, log_ns: int, fields: Mapping[str, Any]
    ) -> bytes:
        """Validate and convert a tick the fast path could not take as it is; raise if wrong."""
        if self._closed:
            raise RuntimeError("the recorder is closed")
        _time_ns(t)
        layout = self._layouts[name]
        if set(fields) != {k for k, _ in layout}:
            raise ValueError(
                f"robot {name!r} at t={t}: keys {sorted(fields)} differ from the first tick's "
                f"{sorted(k for k, _ in layout)}"
            )
        parts = [ch.prefix, _MSG_TIMES_T.pack(log_ns, log_ns, t)]
        for key, shape in layout:
            value = np.asarray(fields[key], dtype=np.float64)
            if value.shape != shape:
                raise ValueError(
                    f"robot {name!r} at t={t}: field {key!r} has shape {value.shape}, "
                    f"the first tick's was {shape}"
                )
            if value.size:
                parts.append(np.ascontiguousarray(value).tobytes())
        return b"".join(parts)

    def _open_robot(self, name: str, fields: Mapping[str, Any]) -> _RobotChannel:
        if self._closed:
            raise RuntimeError("the recorder is closed")
        if name not in self._robots:
            raise ValueError(f"unknown robot {name!r}; {_did_you_mean(name, self._robots)}")
        layout: list[tuple[str, tuple[int, ...]]] = []
        convert: dict[str, tuple[str, Callable[[Any], Any]]] = {}
        what = f"{name[len(_TRACK):]} track" if name.startswith(_TRACK) else "robot state"
        lines = [f"# fleet {what}, one message per tick; SI units, world frame", "float64 t"]
        for key, value in fields.items():
            if not isinstance(key, str) or not _FIELD_NAME.match(key) or key == "t":
                raise ValueError(
                    f"robot {name!r}: field name {key!r} must match {_FIELD_NAME.pattern} "
                    "and not be 't'"
                )
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(
                    f"robot {name!r}: field {key!r} is not numeric: {value!r:.80}"
                ) from None
            layout.append((key, arr.shape))
            if arr.size == 0:
                continue
            if not (isinstance(value, np.ndarray | np.generic) and value.dtype == _F64):
                convert[key] = _packer(value, arr)
            lines.append(f"float64 {key}" if arr.ndim == 0 else f"float64[{arr.size}] {key}")
        schema_text = ("\n".join(lines) + "\n").encode()
        rows = self.layout == "rows"
        columns = 0 if rows else self._schema(SCHEMA_NAME, SCHEMA_ENCODING, SCHEMA)
        if name.startswith(_TRACK):
            track = name[len(_TRACK):]
            schema_id = (self._schema(f"fleet/{track.capitalize()}State", "ros1msg", schema_text)
                         if rows else columns)
            meta = {"fleet.track": track,
                    "fleet.fields": json.dumps([[k, list(s)] for k, s in layout])}
            topic = f"/{track}/state"
        else:
            schema_id = (self._schema("fleet/RobotState", "ros1msg", schema_text) if rows
                         else columns)
            meta = {"fleet.robot": name,
                    "fleet.fields": json.dumps([[k, list(s)] for k, s in layout])}
            topic = f"/robot/{name}/state"
        channel_id = self._channel(topic, "ros1" if self.layout == "rows" else ENCODING,
                                   schema_id, meta)
        keys = tuple(k for k, s in layout if math.prod(s) > 0)
        data_len = 8 * (1 + sum(math.prod(s) for _, s in layout))
        ch = _RobotChannel(channel_id, keys, convert, len(layout), data_len)
        self._robots[name] = ch
        self._layouts[name] = layout
        robots = [self._robots[n] for n in self.robot_names]
        if self.layout == "columns" and self._keep_period == 0 and all(robots):
            widths = {r.row_size for r in robots if r is not None}
            self._rows_width = widths.pop() // 8 if len(widths) == 1 else 0
        return ch

    # -- events ---------------------------------------------------------------------------

    def event(self, t: float, kind: str, **data: Any) -> None:
        """Record a run event at simulation time ``t`` (s); ``data`` must be JSON-able.

        ``fault`` and ``finished`` events close the open chunk, so they reach the OS at once.
        """
        if self._closed:
            raise RuntimeError("the recorder is closed")
        t = float(t)
        log_ns = _time_ns(t)
        payload = json.dumps({"t": t, "kind": str(kind), **data}, default=_json_default).encode()
        if log_ns >= self._chunk_deadline or self._pos >= self._chunk_size:
            self._roll(log_ns)
        prefix = _MSG_PREFIX.pack(Opcode.MESSAGE, _MSG_FIXED + len(payload), self._events_id, 0)
        self._add(prefix + _MSG_TIMES.pack(log_ns, log_ns) + payload)
        if self.sink is not None:
            self.sink.event(payload)
        if kind in FLUSH_EVENT_KINDS:
            self.flush()

    # -- channels of others (the tap's) ----------------------------------------------------

    def channel(self, topic: str, schema_name: str, schema_encoding: str, schema_data: bytes,
                message_encoding: str, metadata: Mapping[str, str] | None = None) -> int:
        """A new channel with its schema; returns its id for :meth:`message`. :func:`load`
        ignores such channels."""
        if self._closed:
            raise RuntimeError("the recorder is closed")
        schema_id = self._schema(schema_name, schema_encoding, schema_data)
        return self._channel(topic, message_encoding, schema_id, dict(metadata or {}))

    def message(self, channel_id: int, t: float, data: bytes) -> None:
        """Write one message of a channel made by :meth:`channel` at simulation time ``t``."""
        if self._closed:
            raise RuntimeError("the recorder is closed")
        log_ns = _time_ns(float(t))
        if log_ns >= self._chunk_deadline or self._pos >= self._chunk_size:
            self._roll(log_ns)
        prefix = _MSG_PREFIX.pack(Opcode.MESSAGE, _MSG_FIXED + len(data), channel_id, 0)
        self._add(prefix + _MSG_TIMES.pack(log_ns, log_ns) + data)

    # -- chunks ---------------------------------------------------------------------------

    def _schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = self._schema_ids.get(data)
        if schema_id is None:
            schema_id = len(self._schemas) + 1
            schema = Schema(id=schema_id, name=name, encoding=encoding, data=data)
            self._schemas[schema_id] = schema
            self._schema_ids[data] = schema_id
            self._add(_record(schema))
        return schema_id

    def _channel(self, topic: str, encoding: str, schema_id: int, meta: dict[str, str]) -> int:
        channel_id = len(self._channels) + 1
        channel = Channel(
            id=channel_id,
            topic=topic,
            message_encoding=encoding,
            schema_id=schema_id,
            metadata=meta,
        )
        self._channels[channel_id] = channel
        self._add(_record(channel))
        return channel_id

    def _add(self, rec: bytes) -> None:
        self._parts.append(rec)
        self._pos += len(rec)

    def _roll(self, log_ns: int) -> None:
        """Close the open chunk if it has messages; the next one closes ``interval`` later."""
        if self._closed:
            raise RuntimeError("the recorder is closed")
        self._finish_chunk()
        self._chunk_deadline = log_ns + self._interval_ns
        self._deadline = min(self._chunk_deadline, self._tap_due)

    def _finish_chunk(self) -> None:
        last_row_ns = self._blocks() if self.layout == "columns" else -1
        if self.sink is not None and self.layout == "rows":
            self._sink_rows()
        try:
            written = write_chunk(self._file, self._parts, self._compress, self._compression,
                                  last_row_ns)
        except OSError:
            self._file.cut()  # the file ends at its last complete chunk
            raise
        if written is None:
            return  # schema and channel records wait for the first message
        index, counts = written
        self._chunk_indexes.append(index)
        for channel_id, count in counts.items():
            self._channel_counts[channel_id] += count
            self._message_count += count
        start, end = index.message_start_time, index.message_end_time
        self._start_ns = start if self._start_ns is None else min(self._start_ns, start)
        self._end_ns = max(self._end_ns, end)
        self._parts = []
        self._pos = 0
        self._sync()

    def _sink_rows(self) -> None:
        """The open chunk's row messages of every per-tick channel, to the sink (``layout=
        "rows"``; the column layout hands its blocks' rows over as it makes them)."""
        sink = self.sink
        assert sink is not None
        by_id = {ch.id: (key, ch) for key, ch in self._robots.items() if ch is not None}
        found: dict[int, list[bytes | bytearray]] = {}
        for rec in self._parts:
            if len(rec) > _ROW_AT and rec[0] == Opcode.MESSAGE:
                (cid,) = _CHANNEL_ID.unpack_from(rec, 9)
                got = by_id.get(cid)
                if got is not None and len(rec) == got[1].size:
                    found.setdefault(cid, []).append(rec[_ROW_AT:])
        for cid, rows in found.items():
            key, ch = by_id[cid]
            flat = np.frombuffer(b"".join(rows), dtype=_F64).reshape(len(rows), -1)
            sink.rows(key, self._layouts[key], flat)
        sink.chunk()

    def _sync(self) -> None:
        if self._fsync:
            os.fsync(self._file.fileno())
        self._file.mark()

    def flush(self) -> None:
        """Close the open chunk and hand the file to the OS now."""
        if self._closed:
            return
        self._finish_chunk()
        self._deadline = self._chunk_deadline = 0
        self._sync()

    # -- the end --------------------------------------------------------------------------

    def close(self) -> None:
        """Write the last chunk, the summary and the footer; safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        self._deadline = self._chunk_deadline = -1  # later ticks reach _roll, which refuses
        try:
            try:
                self._finish_chunk()
            finally:
                # after a write error too: its space is free again, and a file with its
                # summary opens at once in every MCAP reader
                try:
                    self._write_summary()
                    self._sync()
                except OSError:
                    self._file.cut()
                    raise
        finally:
            self._file.close()
        if self.sink is not None:  # not after a failed write: its summary is not the file's
            self.sink.close(True)

    def _write_summary(self) -> None:
        stats = Statistics(
            message_count=self._message_count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._start_ns or 0,
            message_end_time=self._end_ns,
            channel_message_counts=dict(self._channel_counts),
        )
        write_summary(self._file, self._schemas.values(), self._channels.values(), stats,
                      self._chunk_indexes, self._metadata_indexes)

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        self.close()
