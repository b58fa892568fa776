"""A controller host's batches as arrays: the lockstep world's batched tick with
``time.controllers: grouped``.

The world sends each host one batch of :class:`~fleet.runtime.messages.Sensors` a tick and gets
one batch of :class:`~fleet.runtime.messages.Command` back (:func:`~fleet.runtime.messages.
pack_batch`). Packed and decoded one message at a time, that is a few microseconds a robot of
Python, and the world's thread does it for every robot. :class:`HostWire` does it for all of
a host's robots at once, straight from and into the bank's and the batched tick's arrays: the
sensors batch is a buffer laid out once (its indices, lengths and tags written at the start),
whose state fields are filled from the arrays each tick; the commands batch is read in place as
an array and taken only when it is exactly the regular answer (every robot of the host in order,
this tick, the fixed size, no error, every torque within the guard's bound). Anything else is
left to the general decode (:meth:`~fleet.runtime.world_process.BusLink.gather`), which sees
the same bytes. The bytes are the ones :func:`~fleet.runtime.messages.pack_batch` makes, bit
for bit (numpy writes the same IEEE 754 doubles as ``struct``, little-endian).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

from fleet.runtime.messages import _ITEM, BATCH_TAG, Command, Sensors
from fleet.sim.guard import RUNAWAY
from fleet.sim.status import CommandStatus
from robot.kernel import REFERENCE
from robot.kinds.wmm import WMMKind

__all__ = ["COMMAND_ITEM", "SENSORS_ITEM", "HostWire"]

# one batch item: its index among the host's robots, the message's length, the message
_HEAD = [("index", "u1"), ("length", "<u4")]
_NQ, _NZ, _NU = WMMKind.n_q, WMMKind.n_z, WMMKind.n_u
SENSORS_ITEM = np.dtype(_HEAD + [("tag", "u1"), ("tick", "<i8"), ("t", "<f8"),
                                 ("q", "<f8", (_NQ,)), ("zd", "<f8", (_NZ,)), ("F", "<f8", (2,))])
COMMAND_ITEM = np.dtype(_HEAD + [("tag", "u1"), ("tick", "<i8"), ("tau", "<f8", (_NU,)),
                                 ("x_d", "<f8", (2,)), ("xd_d", "<f8", (2,)),
                                 ("F_d", "<f8", (2,)), ("axle_d", "<f8", (2,)),
                                 ("status", "u1")])
_SENSORS_SIZE, _COMMAND_SIZE = Sensors._struct.size, Command._struct.size
if (SENSORS_ITEM.itemsize != _ITEM.size + _SENSORS_SIZE
        or COMMAND_ITEM.itemsize != _ITEM.size + _COMMAND_SIZE
        or (COMMAND_ITEM.names or ("",))[-1] != "status"):  # pragma: no cover
    raise ImportError("the host wire's layout is not the messages' (fleet.runtime.messages)")
_HEADER = _ITEM.size + 1 + 8  # index, length, tag, tick: the bytes a regular item fixes
_STATUS = COMMAND_ITEM.itemsize - 1  # the status byte's place in an item: its last
_TICK = struct.Struct("<q")
# where a command's fields go in a reference row (robot.kernel.pack_reference's layout)
_REF_SLOTS = [(key, REFERENCE.offset(name)) for key, name in
              (("x_d", "x_d"), ("xd_d", "xd_d"), ("F_d", "F_d"), ("axle_d", "base_xy"))]
_MAX_OK = max(int(CommandStatus.OK), int(CommandStatus.SATURATED))
if {int(CommandStatus.OK), int(CommandStatus.SATURATED)} != {0, 1}:  # pragma: no cover
    raise ImportError("the host wire takes statuses 0 and 1 as the regular ones")


class HostWire:
    """Robots ``rows`` (their places in the world's robot order; ``rows[i]`` is the host's
    robot ``i``) of one controller host, as arrays on the wire."""

    __slots__ = ("_cmd_len", "_expect", "_sensors", "buffer", "n", "rows")

    def __init__(self, rows: Sequence[int]) -> None:
        n = self.n = len(rows)
        if not 0 < n <= 255:
            raise ValueError(f"a host serves 1..255 robots, got {n}")
        r = list(rows)
        lo = r[0]
        # a contiguous block (what host_groups deals) is a slice, else an index array
        self.rows: Any = slice(lo, lo + n) if r == list(range(lo, lo + n)) else np.array(r)
        self.buffer = bytearray(1 + n * SENSORS_ITEM.itemsize)
        self.buffer[0] = BATCH_TAG
        s = self._sensors = np.frombuffer(self.buffer, dtype=SENSORS_ITEM, offset=1)
        s["index"] = np.arange(n)
        s["length"] = _SENSORS_SIZE
        s["tag"] = Sensors.TAG
        # what a regular command item's first bytes are (the tick's written each tick)
        expect = np.zeros(n, dtype=COMMAND_ITEM)
        expect["index"] = np.arange(n)
        expect["length"] = _COMMAND_SIZE
        expect["tag"] = Command.TAG
        self._expect = expect.view(np.uint8).reshape(n, COMMAND_ITEM.itemsize)[:, :_HEADER].copy()
        self._cmd_len = 1 + n * COMMAND_ITEM.itemsize

    def sensors(self, tick: int, t: float, q: np.ndarray, zd: np.ndarray,
                F: np.ndarray | None) -> bytes:
        """The host's sensors batch of ``tick`` (time ``t``, s) from the whole fleet's ``q``
        (robots x 7), ``zd`` (x 4) and wrist forces ``F`` (x 2; None: all zero)."""
        s, r = self._sensors, self.rows
        s["tick"] = tick
        s["t"] = t
        s["q"] = q[r]
        s["zd"] = zd[r]
        if F is None:
            s["F"] = 0.0
        else:
            s["F"] = F[r]
        return bytes(self.buffer)

    def commands(self, data: bytes, tick: int, tau: np.ndarray, ref: np.ndarray,
                 sat: np.ndarray) -> bool:
        """Whether ``data`` is the host's regular commands batch of ``tick``; then its
        torques, references (``x_d``, ``xd_d``, ``F_d``, ``axle_d`` at their places in
        :func:`robot.kernel.pack_reference`'s layout) and saturation flags are written into
        the host's rows of ``tau``, ``ref`` and ``sat``. Else nothing is written."""
        n = self.n
        if len(data) != self._cmd_len or data[0] != BATCH_TAG:
            return False
        raw = np.frombuffer(data, dtype=np.uint8, offset=1).reshape(n, COMMAND_ITEM.itemsize)
        expect = self._expect
        expect[:, _ITEM.size + 1:] = np.frombuffer(_TICK.pack(tick), dtype=np.uint8)
        if not (np.array_equal(raw[:, :_HEADER], expect) and raw[:, _STATUS].max() <= _MAX_OK):
            return False
        c = raw.view(COMMAND_ITEM)[:, 0]
        torques = c["tau"]
        if not np.abs(torques).max() <= RUNAWAY:  # beyond it, or not finite: the general way
            return False
        r = self.rows
        tau[r] = torques
        block = ref[r]
        for key, at in _REF_SLOTS:
            block[:, at:at + 2] = c[key]
        ref[r] = block
        sat[r] = raw[:, _STATUS]
        return True
