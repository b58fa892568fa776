"""How the recorder packs a tick: the record layout of a robot's channel, fixed by its first
tick, and the converters that turn its fields into float64 bytes with as few calls as possible
(the hot path of :class:`fleet.recording.Recorder`), and the plain-data helpers of the file's
metadata and events."""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from operator import itemgetter
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode

# A message record: opcode, record length, channel id, sequence | log time, publish time | data.
_MSG_PREFIX = struct.Struct("<BQHI")
_MSG_FIXED = 2 + 4 + 8 + 8  # channel id .. publish time, the record bytes before the data
_F64_1 = struct.Struct("<d")
_MSG_TIMES = struct.Struct("<QQ")  # a message record's log and publish times (ns)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"event data of type {type(obj).__name__} is not JSON-able")


def _plain(obj: Any) -> Any:
    """Scenario data as YAML-safe builtins: tuples as lists, numpy values as Python ones."""
    if isinstance(obj, Mapping):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _record(rec: Any) -> bytes:
    builder = RecordBuilder()
    rec.write(builder)
    return builder.end()


def _time_ns(t: float) -> int:
    ns = round(t * 1e9)
    if ns < 0:
        raise ValueError(f"simulation time must be >= 0, got {t!r}")
    return ns


def _packer(value: Any, arr: np.ndarray) -> tuple[str, Callable[[Any], Any]]:
    """How to turn later values of a field whose first value was ``value`` (not a float64
    array) into its float64 bytes: ``("scalar" | "seq" | "numpy", function)``. A precompiled
    struct for Python numbers and flat sequences of them (a wrong count raises
    ``struct.error``), numpy conversion for anything else."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return "scalar", _F64_1.pack
    if (isinstance(value, list | tuple) and arr.ndim == 1
            and all(isinstance(x, int | float) and not isinstance(x, bool) for x in value)):
        return "seq", struct.Struct(f"<{arr.size}d").pack
    return "numpy", lambda v: np.asarray(v, dtype=np.float64)


def _make_getter(keys: tuple[str, ...], convert: Mapping[str, tuple[str, Callable[[Any], Any]]]
                 ) -> Callable[[Mapping[str, Any]], tuple[Any, ...]]:
    """``fields -> (buffer, ...)`` in schema order, generated as one expression so that a tick
    costs one call per field and nothing else (a generator over the keys cost more than the
    packing itself)."""
    ns: dict[str, Any] = {}
    parts = []
    for i, k in enumerate(keys):
        kind, fn = convert.get(k, ("raw", None))
        if kind == "raw":
            parts.append(f"f[{k!r}]")
        else:
            ns[f"p{i}"] = fn
            parts.append(f"p{i}(*f[{k!r}])" if kind == "seq" else f"p{i}(f[{k!r}])")
    src = f"def getter(f):\n    return ({', '.join(parts)},)\n"
    exec(compile(src, "<fleet.recording getter>", "exec"), ns)  # keys are checked field names
    return ns["getter"]


class _RobotChannel:
    """A robot's channel and record layout, fixed by its first tick."""

    __slots__ = ("id", "prefix", "getter", "nkeys", "size", "row_size", "rows", "first_ns",
                 "last_ns")

    def __init__(
        self,
        channel_id: int,
        keys: tuple[str, ...],
        convert: Mapping[str, tuple[str, Callable[[Any], Any]]],
        nkeys: int,
        data_len: int,
    ) -> None:
        self.id = channel_id
        record_len = _MSG_FIXED + data_len
        # Opcode, record length, channel id and sequence (0: unused) are the same every tick.
        self.prefix = _MSG_PREFIX.pack(Opcode.MESSAGE, record_len, channel_id, 0)
        # The values to write, in schema order (zero-size fields left out): float64 arrays as
        # they are, in one C call; the keys whose first value was anything else (Python floats
        # and sequences, other dtypes) through their converter (``_packer``) every tick.
        self.getter: Callable[[Mapping[str, Any]], Any]
        if convert:
            self.getter = _make_getter(keys, convert)
        elif len(keys) == 1:
            key = keys[0]

            def one(fields: Mapping[str, Any]) -> tuple[Any]:
                return (fields[key],)

            self.getter = one
        else:
            self.getter = itemgetter(*keys) if keys else (lambda fields: ())
        self.nkeys = nkeys  # keys every tick has, zero-size ones included
        self.size = 9 + record_len  # bytes of the whole record
        # The column layout (fleet.recording.columns): the open chunk's rows (``t`` and the
        # fields, a row message's data) and the log times of its first and last.
        self.row_size = data_len
        self.rows: list[bytes] = []
        self.first_ns = 0
        self.last_ns = 0
