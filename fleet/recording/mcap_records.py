"""The MCAP records around a recording's messages: a chunk with its message indexes, and the
summary section and footer at the end of the file (https://mcap.dev/spec). Written by
:class:`fleet.recording.mcap_file.Recorder`, which keeps the file's running totals."""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Callable, Iterable
from typing import Any, Protocol

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import ChunkIndex, DataEnd, Footer, MetadataIndex, Statistics, SummaryOffset

from fleet.recording.packing import _record

__all__ = ["Appender", "write_chunk", "write_summary"]

_MAGIC = b"\x89MCAP0\r\n"
_CHUNK_HEAD = struct.Struct("<BQQQQI")  # opcode, length, start, end, uncompressed size, crc
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel id, entries' length


class Sink(Protocol):
    """Where records are written: a binary file, or an :class:`Appender`."""

    def write(self, data: bytes, /) -> int: ...

    def tell(self) -> int: ...


class Appender:
    """A recording file written straight to the operating system, with no buffer of its own,
    that knows where its last complete group of records ends (:meth:`mark`). After a write
    error (a full disk, an I/O error, a file size limit) :meth:`cut` takes the file back to
    that point: what is left is whole records, readable, and the space of the broken write is
    free again for the summary."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.fspath(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC,
                           0o666)
        self._pos = 0
        self._good = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data).cast("B")
        n = len(view)
        while view:  # a short write is followed by the error that cut it short
            view = view[os.write(self._fd, view):]
        self._pos += n
        return n

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing waits here: every write went to the operating system."""

    def fileno(self) -> int:
        return self._fd

    def mark(self) -> None:
        """What is written so far is complete."""
        self._good = self._pos

    def cut(self) -> None:
        """Drop what was written since the last :meth:`mark`."""
        try:
            os.ftruncate(self._fd, self._good)
            os.lseek(self._fd, self._good, os.SEEK_SET)
        except OSError:
            pass  # not a file that can be cut (a device): the write's own error is what counts
        self._pos = self._good

    @property
    def closed(self) -> bool:
        return self._fd < 0

    def close(self) -> None:
        if self._fd >= 0:
            fd, self._fd = self._fd, -1
            os.close(fd)


def write_chunk(file: Sink, parts: list[bytes | bytearray],
                compress: Callable[[bytes], bytes] | None, compression: str,
                end_at_least: int = -1
                ) -> tuple[ChunkIndex, dict[int, int]] | None:
    """Write the records ``parts`` as one chunk and its message indexes at the file's position;
    returns the chunk's index and its message count per channel id, or None (nothing written)
    when ``parts`` holds no message. The chunk's end time is its last message's log time, or
    ``end_at_least`` (ns) if later (a column block's rows run past its log time)."""
    lengths = np.fromiter(map(len, parts), dtype=np.int64, count=len(parts))
    offsets = np.zeros(len(parts), dtype=np.int64)
    np.cumsum(lengths[:-1], out=offsets[1:])
    data = b"".join(parts)
    # The message index, read back from the record headers at once rather than kept tick by
    # tick: the hot path only appends bytes.
    raw = np.frombuffer(data, dtype=np.uint8)
    offsets = offsets[raw[offsets] == Opcode.MESSAGE]
    if not len(offsets):
        return None
    channel_ids = raw[(offsets + 9)[:, None] + np.arange(2)].view("<u2")[:, 0]
    times = raw[(offsets + 15)[:, None] + np.arange(8)].view("<u8")[:, 0]
    start, end = int(times.min()), max(int(times.max()), end_at_least)
    compressed = data if compress is None else compress(data)
    comp = compression.encode()
    body_len = 8 + 8 + 8 + 4 + 4 + len(comp) + 8 + len(compressed)
    head = (
        _CHUNK_HEAD.pack(Opcode.CHUNK, body_len, start, end, len(data), zlib.crc32(data))
        + struct.pack("<I", len(comp))
        + comp
        + struct.pack("<Q", len(compressed))
    )
    chunk_offset = file.tell()
    file.write(head)
    file.write(compressed)
    index_start = chunk_offset + 9 + body_len
    # Every channel's message index at once: the messages sorted by channel (stably: in
    # their order within a channel), each channel's entries a slice of one array, the records
    # joined into one write.
    order = np.argsort(channel_ids, kind="stable")
    ids, firsts, sizes = np.unique(channel_ids[order], return_index=True, return_counts=True)
    entries = np.empty((len(order), 2), dtype="<u8")
    entries[:, 0] = times[order]
    entries[:, 1] = offsets[order]
    body = memoryview(entries.tobytes())
    records: list[bytes | memoryview] = []
    index_offsets: dict[int, int] = {}
    counts: dict[int, int] = {}
    pos = index_start
    pack = _INDEX_HEAD.pack
    for channel_id, first, size in zip(ids.tolist(), firsts.tolist(), sizes.tolist(),
                                       strict=True):
        nbytes = 16 * size
        records.append(pack(Opcode.MESSAGE_INDEX, 6 + nbytes, channel_id, nbytes))
        records.append(body[16 * first : 16 * first + nbytes])
        index_offsets[channel_id] = pos
        pos += _INDEX_HEAD.size + nbytes
        counts[channel_id] = size
    file.write(b"".join(records))
    index = ChunkIndex(
        message_start_time=start,
        message_end_time=end,
        chunk_start_offset=chunk_offset,
        chunk_length=9 + body_len,
        message_index_offsets=index_offsets,
        message_index_length=pos - index_start,
        compression=compression,
        compressed_size=len(compressed),
        uncompressed_size=len(data),
    )
    return index, counts


def write_summary(file: Sink, schemas: Iterable[Any], channels: Iterable[Any],
                  stats: Statistics, chunk_indexes: Iterable[ChunkIndex],
                  metadata_indexes: Iterable[MetadataIndex]) -> None:
    """Write the data end, the summary section (schemas, channels, statistics, chunk and
    metadata indexes, their offsets), the footer and the closing magic."""
    file.write(_record(DataEnd(data_section_crc=0)))
    summary_start = file.tell()
    builder = RecordBuilder()
    offsets: list[SummaryOffset] = []

    def group(opcode: int, records: Iterable[Any]) -> None:
        start = builder.count
        for rec in records:
            rec.write(builder)
        if builder.count > start:
            offsets.append(SummaryOffset(opcode, summary_start + start, builder.count - start))

    group(Opcode.SCHEMA, schemas)
    group(Opcode.CHANNEL, channels)
    group(Opcode.STATISTICS, [stats])
    group(Opcode.CHUNK_INDEX, chunk_indexes)
    group(Opcode.METADATA_INDEX, metadata_indexes)
    offset_start = summary_start + builder.count
    for off in offsets:
        off.write(builder)
    summary = builder.end()
    crc = zlib.crc32(summary)
    crc = zlib.crc32(
        struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start), crc
    )
    file.write(summary)
    file.write(_record(Footer(summary_start, offset_start, crc)))
    file.write(_MAGIC)
