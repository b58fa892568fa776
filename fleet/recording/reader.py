"""Reading a run's recording back: :func:`load` turns ``recording.mcap`` into numpy arrays and
says what it could not read.

Every chunk of the file carries the CRC-32 of its uncompressed records (written by
:class:`fleet.recording.mcap_file.Recorder`). :func:`load` checks it; a chunk that fails (a
flipped bit, a zeroed block, a cut) is skipped and the reader goes on with the next record, or,
when the damage hit a record length so that the walk lost its place, finds the next chunk by its
header (its compression name at its fixed place, then its CRC). The time ranges that no good
chunk covers are :attr:`Recording.lost`, in seconds of simulation time; anything else the
reader had to pass over is in :attr:`Recording.problems`. A file cut short (a killed writer)
reads up to its last complete chunk and is not damaged.

The summary section at the end of the file (schemas, channels, indexes) has no CRC of its own:
a channel described both in a chunk (checked) and in the summary keeps the chunk's
description.

:func:`load` raises :class:`RecordingError` (a ``ValueError``) for a file that is not a
recording at all, and ``FileNotFoundError`` when there is none.
"""

from __future__ import annotations

import json
import math
import mmap
import os
import struct
import zlib
from collections import defaultdict
from collections.abc import Generator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Metadata

from fleet.recording.columns import ENCODING as COLUMNS
from fleet.recording.columns import decode_blocks
from fleet.recording.mcap_file import (
    _MAGIC,
    _MSG_FIXED,
    _REC_HEAD,
    EVENTS_TOPIC,
    RECORDING_FILE,
    SCENARIO_FILE,
    _did_you_mean,
)
from robot.files import UnreadableFileError, read_regular

__all__ = ["Recording", "RecordingError", "RobotTrack", "differences", "load"]

_COMPRESSIONS = ("zstd", "lz4", "")
_T = TypeVar("_T")
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4  # start, end, uncompressed size, crc, compression length


class RecordingError(ValueError):
    """A file that is not a readable recording (not MCAP, no channel description left)."""


@dataclass(eq=False)
class RobotTrack:
    """One robot's recorded ticks: ``t`` (n,) s and every field as an (n, *shape) array.

    Fields read as attributes (``track.q``) or items (``track["q"]``).
    """

    t: np.ndarray
    fields: dict[str, np.ndarray] = field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        fields = self.__dict__.get("fields")
        if fields is not None and name in fields:
            return fields[name]
        raise AttributeError(f"{type(self).__name__} has no field {name!r}")

    def __getitem__(self, key: str) -> np.ndarray:
        if key == "t":
            return self.t
        try:
            return self.fields[key]
        except KeyError:
            raise KeyError(f"no field {key!r}; {_did_you_mean(key, self.fields)}") from None

    def __contains__(self, key: object) -> bool:
        return key == "t" or key in self.fields

    def __len__(self) -> int:
        return len(self.t)

    def keys(self) -> list[str]:
        return list(self.fields)

    def to_frame(self) -> Any:
        """A pandas DataFrame, one row per tick, columns ``field.component[unit]`` (see
        :mod:`fleet.recording.export`; needs the ``export`` extra)."""
        from fleet.recording.export import columns, to_frame

        return to_frame(columns(self))

    def __repr__(self) -> str:
        shapes = ", ".join(f"{k}{v.shape[1:]}" for k, v in self.fields.items())
        return f"RobotTrack(n={len(self.t)}, fields: {shapes or 'none'})"


@dataclass(eq=False)
class Recording:
    """A run read back by :func:`load`.

    ``complete`` is true when the file has its footer and the run a ``finished`` event, and
    nothing was lost; a recording cut short holds everything up to its last complete chunk.
    ``lost``: the ``(start, end)`` times (s) of damaged chunks that were skipped (``end`` None:
    up to the end of the file); ``problems``: what the reader passed over, in words.
    """

    scenario: dict[str, Any]
    robots: dict[str, RobotTrack]
    events: list[dict[str, Any]]
    complete: bool
    robot_names: list[str]
    wall_names: list[str]
    tracks: dict[str, RobotTrack] = field(default_factory=dict)
    view: dict[str, Any] | None = None
    lost: list[tuple[float, float | None]] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def ticks(self) -> int:
        """The most ticks any robot has."""
        return max((len(t) for t in self.robots.values()), default=0)

    def damage_report(self) -> list[str]:
        """One line per lost time range and problem, for the user."""
        out = []
        for a, b in self.lost:
            end = f"{b:.6g} s" if b is not None else "the end"
            out.append(f"lost: t = {a:.6g} s to {end} (a damaged chunk, skipped)")
        return out + self.problems

    def to_frame(self, stream: str) -> Any:
        """Robot ``stream``'s ticks, or those of track ``stream`` (``"payload"``), as a pandas
        DataFrame with the walls' and robots' names in the per-wall and per-robot columns."""
        from fleet.recording.export import columns, to_frame

        track = self.robots.get(stream) or self.tracks.get(stream)
        if track is None:
            raise KeyError(f"no robot or track {stream!r}; "
                           f"{_did_you_mean(stream, [*self.robots, *self.tracks])}")
        return to_frame(columns(track, self.wall_names, self.robot_names))


class _CorruptError(Exception):
    pass


class _Sink:
    """What the walk found: messages by channel id (of good chunks), channels (those from
    chunks first), metadata, the time ranges of good and bad chunks and the problems."""

    def __init__(self) -> None:
        self.messages: dict[int, list[memoryview]] = defaultdict(list)
        self.channels: dict[int, Channel] = {}
        self.summary_channels: dict[int, Channel] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.good: list[tuple[int, int]] = []  # (start, end) ns of every chunk read
        self.bad: list[tuple[int, int]] = []  # file offsets (start, end) of damaged stretches
        self.problems: list[str] = []
        # per damaged stretch: the end (ns) of the last good chunk before it, the start of the
        # first good one after it (None: none)
        self.gaps: list[tuple[int | None, int | None]] = []
        self._open: list[int | None] = []

    def add_good(self, start_ns: int, end_ns: int) -> None:
        self.good.append((start_ns, end_ns))
        self.gaps += [(before, start_ns) for before in self._open]
        self._open.clear()

    def add_bad(self, a: int, b: int, what: str) -> None:
        self.bad.append((a, b))
        self.problems.append(what)
        self._open.append(self.good[-1][1] if self.good else None)

    def close(self) -> None:
        self.gaps += [(before, None) for before in self._open]
        self._open.clear()

    def chunk(self, body: memoryview) -> None:
        """One chunk record's body, checked (CRC) before anything of it is kept."""
        if len(body) < _CHUNK_FIXED:
            raise _CorruptError("chunk header cut short")
        start_ns, end_ns, size, crc, comp_len = struct.unpack_from("<QQQII", body, 0)
        if comp_len > 16 or len(body) < _CHUNK_FIXED + comp_len + 8:
            raise _CorruptError("chunk header damaged")
        try:
            comp = bytes(body[32 : 32 + comp_len]).decode()
        except UnicodeDecodeError:
            raise _CorruptError("chunk compression name damaged") from None
        (data_len,) = struct.unpack_from("<Q", body, 32 + comp_len)
        at = 32 + comp_len + 8
        raw = body[at : at + data_len]
        if len(raw) != data_len or size > 1 << 34:
            raise _CorruptError("chunk data runs past its record")
        try:
            if comp == "zstd":
                import zstandard

                data = zstandard.ZstdDecompressor().decompress(raw, max_output_size=size)
            elif comp == "lz4":
                import lz4.frame

                data = lz4.frame.decompress(raw)
            elif comp == "":
                data = bytes(raw)
            else:
                raise _CorruptError(f"unknown chunk compression {comp!r}")
        except _CorruptError:
            raise
        except Exception as e:  # the decompressor's own error on damaged data
            raise _CorruptError(f"chunk does not decompress ({e})") from None
        if len(data) != size or zlib.crc32(data) != crc:
            raise _CorruptError("chunk size or CRC mismatch")
        scratch = _Sink()  # parse into a scratch sink first so a bad chunk adds nothing
        view = memoryview(data)
        try:
            stop, _ = _drain(_parse_records(view, 0, len(view), scratch, top=False))
        except Exception as e:
            raise _CorruptError(f"chunk records unreadable ({e})") from None
        if stop != len(view):
            raise _CorruptError("chunk records cut short")
        for cid, ch in scratch.channels.items():
            self.channels.setdefault(cid, ch)
        for channel_id, msgs in scratch.messages.items():
            self.messages[channel_id].extend(msgs)
        self.add_good(start_ns, end_ns)


_Walk = Generator[int, None, _T]


def _drain(walk: _Walk[_T]) -> _T:
    """Run a walk to its end (nothing done between its chunks); its result."""
    while True:
        try:
            next(walk)
        except StopIteration as stop:
            return stop.value


def _parse_records(buf: memoryview, pos: int, end: int, sink: _Sink, top: bool
                   ) -> _Walk[tuple[int, bool]]:
    """Walk the records in ``buf[pos:end]``; return where it stopped and whether a footer ended
    it. Stops before the first record that is cut short. At the top level a damaged chunk is
    noted in ``sink`` and skipped; a record whose length runs past the end of the file (the
    walk lost its place, or the file is cut short) stops the walk. A generator: after each
    top-level chunk it yields the offset the walk has reached, so that the reader can take
    what the chunk added to ``sink`` before the walk goes on."""
    while pos + 9 <= end:
        opcode, length = _REC_HEAD.unpack_from(buf, pos)
        body, nxt = pos + 9, pos + 9 + length
        if nxt > end:
            break
        if opcode == Opcode.MESSAGE:
            (channel_id,) = struct.unpack_from("<H", buf, body)
            sink.messages[channel_id].append(buf[body + _MSG_FIXED : nxt])
        elif opcode == Opcode.CHUNK and top:
            try:
                sink.chunk(buf[body:nxt])
            except _CorruptError as e:
                sink.add_bad(pos, nxt, f"a damaged chunk at byte {pos} skipped ({e})")
            yield nxt
        elif opcode == Opcode.CHANNEL:
            ch = Channel.read(ReadDataStream(BytesIO(buf[body:nxt])))
            if top:
                sink.summary_channels[ch.id] = ch
            else:
                sink.channels[ch.id] = ch
        elif opcode == Opcode.METADATA and top:
            meta = Metadata.read(ReadDataStream(BytesIO(buf[body:nxt])))
            sink.metadata.setdefault(meta.name, meta.metadata)
        elif opcode == Opcode.FOOTER and top:
            return nxt, bytes(buf[nxt : nxt + 8]) == _MAGIC
        elif top and opcode not in _KNOWN_OPCODES:
            raise _CorruptError(f"unknown record opcode {opcode} at byte {pos}")
        pos = nxt
    return pos, False


_KNOWN_OPCODES = frozenset(int(o) for o in Opcode)


def _next_chunk(buf: memoryview, pos: int) -> int | None:
    """The offset of the first plausible chunk record after ``pos`` (its compression name
    where a chunk header has it, a length that stays within the file), or None."""
    raw = buf.obj if isinstance(buf.obj, bytes | mmap.mmap) else bytes(buf)
    best: int | None = None
    for comp in ("zstd", "lz4"):
        marker = struct.pack("<I", len(comp)) + comp.encode()
        at = pos
        while True:
            k = raw.find(marker, at)
            if k < 0:
                break
            cand = k - 9 - 28  # the marker starts at body offset 28 (its length field)
            at = k + 1
            if cand <= pos or raw[cand] != Opcode.CHUNK:
                continue
            (length,) = struct.unpack_from("<Q", raw, cand + 1)
            if cand + 9 + length > len(raw):
                continue
            if best is None or cand < best:
                best = cand
            break
    return best


def _walk(buf: memoryview, sink: _Sink) -> _Walk[bool]:
    """Walk the whole file from after its magic, resynchronising on the next chunk after a
    stretch the walk cannot read; returns whether it ended at a valid footer. Yields after
    each chunk, as :func:`_parse_records`."""
    pos, end = 8, len(buf)
    while True:
        try:
            stop, footer = yield from _parse_records(buf, pos, end, sink, top=True)
        except Exception:  # a damaged record the walk cannot step over: find where it is
            stop, footer = _last_good(buf, pos, end), False
        if footer:
            return True
        if stop + 9 > end:
            return False  # the file ends there: cut short, or damaged at its very end
        nxt = _next_chunk(buf, stop)
        if nxt is None:
            if stop < end:
                sink.add_bad(stop, end, f"bytes {stop} to {end} unreadable (no chunk after "
                             "them)")
            return False
        sink.add_bad(stop, nxt, f"bytes {stop} to {nxt} unreadable, skipped to the next chunk")
        pos = nxt


def _last_good(buf: memoryview, pos: int, end: int) -> int:
    """The offset of the record at which a top-level walk from ``pos`` raises."""
    while pos + 9 <= end:
        opcode, length = _REC_HEAD.unpack_from(buf, pos)
        nxt = pos + 9 + length
        if nxt > end or opcode not in _KNOWN_OPCODES:
            return pos
        if opcode in (Opcode.CHANNEL, Opcode.METADATA):
            try:
                (Channel if opcode == Opcode.CHANNEL else Metadata).read(
                    ReadDataStream(BytesIO(buf[pos + 9 : nxt])))
            except Exception:
                return pos
        pos = nxt
    return pos


def _robot_track(ch: Channel, msgs: list[memoryview]) -> RobotTrack:
    layout = [(k, tuple(s)) for k, s in json.loads(ch.metadata["fleet.fields"])]
    sizes = [math.prod(s) for _, s in layout]
    width = 1 + sum(sizes)
    if ch.message_encoding == COLUMNS:
        flat = decode_blocks(msgs, width)
    else:
        msgs = [m for m in msgs if len(m) == 8 * width]  # a foreign layout would not reshape
        flat = np.frombuffer(b"".join(msgs), dtype="<f8").reshape(len(msgs), width)
    n = len(flat)
    order = np.argsort(flat[:, 0], kind="stable")  # chunks found out of order after a resync
    if n and not np.all(order == np.arange(n)):
        flat = flat[order]
    fields: dict[str, np.ndarray] = {}
    col = 1
    for (key, shape), size in zip(layout, sizes, strict=True):
        fields[key] = flat[:, col : col + size].copy().reshape((n, *shape))  # own, writable
        col += size
    return RobotTrack(t=flat[:, 0].copy(), fields=fields)


def _lost_ranges(sink: _Sink) -> list[tuple[float, float | None]]:
    """The time ranges (s) that the damaged stretches took out: from the end of the last good
    chunk before each to the start of the first good one after it."""
    out: list[tuple[float, float | None]] = []
    for before, after in sink.gaps:
        a = before / 1e9 if before is not None else 0.0
        b = after / 1e9 if after is not None else None
        if not out or out[-1] != (a, b):
            out.append((a, b))
    return out


# libyaml's parser where PyYAML was built with it (the same data, about ten times faster: a
# 64-robot scenario's file took most of a second in the pure-Python one)
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _yaml_load(text: str) -> Any:
    return yaml.load(text, Loader=_YAML_LOADER)  # noqa: S506 - a safe loader


def _scenario(out_dir: Path, meta: dict[str, str], problems: list[str]) -> dict[str, Any]:
    path = out_dir / SCENARIO_FILE
    if path.exists():
        try:
            data = _yaml_load(read_regular(path, what="scenario").decode("utf-8"))
            if isinstance(data, dict):
                return data
            problems.append(f"{path} is not a scenario mapping; the recording's copy is used")
        except UnreadableFileError as e:
            problems.append(f"{e}; the recording's copy is used")
        except (yaml.YAMLError, UnicodeDecodeError, OSError) as e:
            problems.append(f"{path} is unreadable ({type(e).__name__}); the recording's copy "
                            "is used")
    try:
        data = _yaml_load(meta.get("scenario", "")) or {}
    except yaml.YAMLError:
        problems.append("the recording's copy of the scenario is unreadable")
        return {}
    return data if isinstance(data, dict) else {}


def _header(out_dir: Path, sink: _Sink, problems: list[str]
            ) -> tuple[dict[str, Any], list[str], list[str], Any]:
    """The scenario, robot and wall names and view of the ``fleet`` metadata the walk found."""
    meta = sink.metadata.get("fleet", {})
    scenario = _scenario(out_dir, meta, problems)
    robot_names: list[str] = []
    wall_names: list[str] = []
    view = None
    try:
        robot_names = [str(n) for n in json.loads(meta["robots"])] if "robots" in meta else []
        wall_names = [str(n) for n in json.loads(meta["walls"])] if "walls" in meta else []
        view = json.loads(meta["view"]) if "view" in meta else None
    except (ValueError, TypeError):
        problems.append("the recording's metadata is unreadable")
    return scenario, robot_names, wall_names, view


def load(out_dir: str | os.PathLike[str]) -> Recording:
    """Read the recording in ``out_dir``: every chunk that passes its CRC, the damaged ones
    skipped and named in :attr:`Recording.lost` and :attr:`Recording.problems`; up to its last
    complete chunk if it was cut short.

    Raises ``FileNotFoundError`` if there is no recording, :class:`RecordingError` if the file
    is not MCAP; never for a truncated or damaged one.
    """
    out_dir = Path(out_dir)
    path = out_dir / RECORDING_FILE
    if out_dir.exists() and not out_dir.is_dir():
        raise RecordingError(f"{out_dir} is a file, not a run folder")
    try:  # a regular file, read to its size on disk (not a link to a device that never ends)
        raw = read_regular(path, None, "recording")
    except UnreadableFileError as e:
        if e.missing:
            raise FileNotFoundError(f"no recording {path}") from None
        raise RecordingError(str(e)) from None
    buf = memoryview(raw)
    sink = _Sink()
    footer = False
    if len(raw) >= len(_MAGIC):
        if bytes(buf[:8]) != _MAGIC:
            raise RecordingError(f"{path} is not an MCAP file (no MCAP magic at its start)")
        footer = _drain(_walk(buf, sink))
        sink.close()
    elif not _MAGIC.startswith(raw):  # a writer killed within its magic leaves a prefix of it
        raise RecordingError(f"{path} is not an MCAP file ({len(raw)} bytes)")
    problems = list(sink.problems)
    scenario, robot_names, wall_names, view = _header(out_dir, sink, problems)

    robots: dict[str, RobotTrack] = {}
    tracks: dict[str, RobotTrack] = {}
    events: list[dict[str, Any]] = []
    channels = {**sink.summary_channels, **sink.channels}  # checked chunks' descriptions win
    for channel_id, msgs in sink.messages.items():
        ch = channels.get(channel_id)
        if ch is None:
            problems.append(f"{len(msgs)} message(s) of channel {channel_id}, whose description "
                            "was lost, skipped")
            continue
        try:
            if ch.topic == EVENTS_TOPIC:
                events = [json.loads(bytes(m)) for m in msgs]
            elif "fleet.robot" in ch.metadata:
                name = ch.metadata["fleet.robot"]
                robots[name] = _robot_track(ch, msgs)
                if name not in robot_names:
                    robot_names.append(name)
            elif "fleet.track" in ch.metadata:
                tracks[ch.metadata["fleet.track"]] = _robot_track(ch, msgs)
        except (KeyError, ValueError, TypeError) as e:
            problems.append(f"channel {ch.topic!r} unreadable ({type(e).__name__}: {e}); skipped")
    for name in robot_names:
        robots.setdefault(name, RobotTrack(t=np.empty(0)))
    robots = {name: robots[name] for name in robot_names}
    events = [e for e in events if isinstance(e, dict)]
    events.sort(key=lambda e: e.get("t", 0.0) if isinstance(e.get("t"), float | int) else 0.0)
    finished = any(e.get("kind") == "finished" for e in events)
    lost = _lost_ranges(sink)
    return Recording(
        scenario=scenario,
        robots=robots,
        events=events,
        complete=footer and finished and not sink.bad,
        robot_names=robot_names,
        wall_names=wall_names,
        tracks=tracks,
        view=view,
        lost=lost,
        problems=problems,
    )


def differences(a: Recording, b: Recording) -> list[str]:
    """What differs between two recordings, bit for bit: robot and track names, every tick's
    time and fields, and the events (empty when they are the same run). For determinism
    checks: the same scenario in two modes, or twice."""
    out: list[str] = []
    if a.robot_names != b.robot_names:
        out.append(f"robots {a.robot_names} != {b.robot_names}")
    if list(a.tracks) != list(b.tracks):
        out.append(f"tracks {list(a.tracks)} != {list(b.tracks)}")
    pairs = [(f"robot {n}", a.robots[n], b.robots[n]) for n in a.robot_names if n in b.robots]
    pairs += [(f"track {n}", a.tracks[n], b.tracks[n]) for n in a.tracks if n in b.tracks]
    for what, ta, tb in pairs:
        if ta.keys() != tb.keys():
            out.append(f"{what}: fields {ta.keys()} != {tb.keys()}")
            continue
        if ta.t.tobytes() != tb.t.tobytes():
            out.append(f"{what}: tick times differ")
        out += [f"{what}: field {k!r} differs" for k in ta.keys()
                if ta[k].tobytes() != tb[k].tobytes()]
    if a.events != b.events:
        out.append("events differ")
    return out
