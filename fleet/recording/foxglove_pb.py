"""Protobuf bytes of the few Foxglove messages the scene sends at every sample, written directly.

Building the messages through ``foxglove-sdk`` objects costs about 100 us per message for the
fleet's frames and forces, several times the recording's whole budget; these messages have a
fixed structure from one sample to the next, so their bytes are a few constant pieces around
packed doubles. Field numbers are those of Foxglove's published schemas (``foxglove.*``,
proto3); every double is written, zeros included (valid protobuf, decoded as the same value).
The tests check these bytes against the SDK's and decode them with the published classes.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

__all__ = ["arrow", "color", "entity", "frame_transforms", "line", "point", "pose",
           "scene_update", "timestamp", "transform_head"]

_D = struct.Struct("<d")
_POINT = struct.Struct("<BdBdBd")  # Point3 / Vector3 body: x = 1, y = 2, z = 3
_QUAT = struct.Struct("<BdBdBdBd")
_WT_LEN, _WT_64, _WT_VARINT = 2, 1, 0


def _varint_of(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _small() -> list[bytes]:
    """``_varint_of(i)`` of every ``i < 2**14`` (every length and key a scene needs): one byte
    below 128, then two (the low 7 bits with the continuation bit, then the high 7), built
    from two interleaved byte strings instead of 16384 calls (1-2 ms at import, not 9)."""
    two = bytearray(2 * 127 * 128)
    two[0::2] = bytes(range(0x80, 0x100)) * 127
    two[1::2] = b"".join(bytes((hi,)) * 128 for hi in range(1, 128))
    pairs = bytes(two)
    return [bytes((i,)) for i in range(128)] + [pairs[k:k + 2] for k in range(0, len(pairs), 2)]


_SMALL = _small()


def _varint(n: int) -> bytes:
    return _SMALL[n] if n < 16384 else _varint_of(n)


def _key(field: int, wire: int) -> bytes:
    return _SMALL[field << 3 | wire]


_LD = [_SMALL[f << 3 | _WT_LEN] for f in range(16)]
_DK = [_SMALL[f << 3 | _WT_64] for f in range(16)]


def ld(field: int, body: bytes) -> bytes:
    """Length-delimited field ``field`` (a sub-message or a string)."""
    n = len(body)
    return _LD[field] + (_SMALL[n] if n < 16384 else _varint_of(n)) + body


def double(field: int, x: float) -> bytes:
    return _DK[field] + _D.pack(x)


def timestamp(field: int, ns: int) -> bytes:
    """``google.protobuf.Timestamp`` (seconds = 1, nanos = 2) of ``ns`` nanoseconds."""
    sec, nanos = divmod(int(ns), 1_000_000_000)
    body = b""
    if sec:
        body += b"\x08" + _varint(sec)
    if nanos:
        body += b"\x10" + _varint(nanos)
    return ld(field, body)


def point(field: int, x: float, y: float, z: float) -> bytes:
    """``foxglove.Point3`` or ``foxglove.Vector3`` as field ``field``."""
    return ld(field, _POINT.pack(0x09, x, 0x11, y, 0x19, z))


def quaternion(field: int, x: float, y: float, z: float, w: float) -> bytes:
    return ld(field, _QUAT.pack(0x09, x, 0x11, y, 0x19, z, 0x21, w))


def pose(field: int, x: float, y: float, z: float, qz: float, qw: float) -> bytes:
    """``foxglove.Pose`` at ``(x, y, z)`` turned about z by the quaternion ``(0, 0, qz, qw)``."""
    return ld(field, point(1, x, y, z) + quaternion(2, 0.0, 0.0, qz, qw))


def color(field: int, rgba: Sequence[float]) -> bytes:
    r, g, b, a = rgba
    return ld(field, _QUAT.pack(0x09, r, 0x11, g, 0x19, b, 0x21, a))


def transform_head(parent: str, child: str) -> bytes:
    """The constant part of a ``foxglove.FrameTransform`` after its timestamp."""
    return ld(2, parent.encode()) + ld(3, child.encode())


# A FrameTransform's translation (4) and rotation (5): fixed sizes, so one struct per transform.
_TR = struct.Struct("<3sdBdBd3sdBdBdBd")
_TR_KEYS = (b"\x22\x1b\x09", 0x11, 0x19, b"\x2a\x24\x09", 0x11, 0x19, 0x21)


def frame_transforms(ns: int, heads: Sequence[bytes], values: Sequence[Sequence[float]]
                     ) -> bytes:
    """``foxglove.FrameTransforms`` at ``ns``: transform ``i`` is ``heads[i]`` (parent and
    child, :func:`transform_head`) with ``values[i] = (tx, ty, tz, qx, qy, qz, qw)``."""
    ts = timestamp(1, ns)
    k0, k1, k2, k3, k4, k5, k6 = _TR_KEYS
    pack = _TR.pack
    parts = []
    for head, (tx, ty, tz, qx, qy, qz, qw) in zip(heads, values):
        body = ts + head + pack(k0, tx, k1, ty, k2, tz, k3, qx, k4, qy, k5, qz, k6, qw)
        parts.append(b"\x0a" + _varint(len(body)) + body)
    return b"".join(parts)


def arrow(x: float, y: float, z: float, qz: float, qw: float, shaft_length: float,
          shaft_diameter: float, head_length: float, head_diameter: float,
          rgba: bytes) -> bytes:
    """``foxglove.ArrowPrimitive`` body (pointing along the pose's x axis); ``rgba`` is a
    :func:`color` field 6."""
    return (pose(1, x, y, z, qz, qw) + double(2, shaft_length) + double(3, shaft_diameter)
            + double(4, head_length) + double(5, head_diameter) + rgba)


_IDENTITY_POSE = pose(2, 0.0, 0.0, 0.0, 0.0, 1.0)


def line(kind: int, thickness: float, points: bytes, rgba: bytes) -> bytes:
    """``foxglove.LinePrimitive`` body: ``kind`` 0 strip, 1 loop, 2 list; ``points`` the
    concatenated :func:`point` fields 5; ``rgba`` a :func:`color` field 6."""
    head = (_key(1, _WT_VARINT) + _varint(kind)) if kind else b""
    return head + _IDENTITY_POSE + double(3, thickness) + points + rgba


def entity(ns: int, frame_id: str, eid: str, arrows: Sequence[bytes] = (),
           lines: Sequence[bytes] = ()) -> bytes:
    """``foxglove.SceneEntity`` body with arrow (7) and line (11) primitive bodies."""
    return (timestamp(1, ns) + ld(2, frame_id.encode()) + ld(3, eid.encode())
            + b"".join(ld(7, a) for a in arrows) + b"".join(ld(11, x) for x in lines))


def scene_update(entities: Sequence[bytes]) -> bytes:
    """``foxglove.SceneUpdate`` with ``entities`` (bodies, field 2)."""
    return b"".join(ld(2, e) for e in entities)
