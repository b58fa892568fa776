"""Every message on the bus: one typed dataclass each, one binary codec for all.

A message is a dataclass registered with :func:`message` under a one-byte tag. Its encoding is
the tag followed by its fields in declaration order, little-endian:

- ``int``: int64; ``float``: float64 (IEEE 754, so values round-trip bit for bit); ``bool``: one
  byte; an :class:`enum.IntEnum`: one byte;
- ``Floats[n]`` (a fixed-length tuple of floats, e.g. a joint state): ``n`` float64;
- ``tuple[float, ...]`` (a float array of any length, e.g. a robot's ``q`` in telemetry, sized
  by its kind): uint32 count, then that many float64;
- ``str``: uint32 byte length, then UTF-8;
- ``tuple[M, ...]`` of a nested message-like dataclass ``M``: uint32 count, then each ``M``'s
  fields (without a tag);
- ``dict[str, tuple[float, ...]]`` (named float arrays, how :class:`Telemetry` grows): uint32
  count, then per entry the name (as ``str``), a uint32 length and that many float64.

Messages made only of fixed-size fields (:class:`Sensors`, :class:`Command`, ...) are one
``struct`` format, packed and unpacked in one C call. For them :func:`fast_codec` generates,
from the dataclass's fields, the hot loops' entry points ``pack(*fields)`` and
``unpack_fields(data)`` (plain tuples instead of the dataclass; the same bytes as
:meth:`encode` and :func:`decode`): every field's place in the struct is computed from the
declared field sizes, so a field added to a message moves the hot paths with it.

The vector sizes come from the robot's kind (:class:`robot.kind.RobotKind`: ``n_q``, ``n_z``,
``n_u``; the floor plane's ``N_X`` of :mod:`robot.model`): :class:`Sensors`, :class:`Command` and
:class:`RobotTelemetry` are the WMM's, and :func:`codec` gives every kind its own pair, of the
same tags and fields with its own sizes (the WMM's the classes themselves), which the world and
each controller pick by the robot's kind (:class:`Ready` says it at the join).

Every message carries a tick number: the control tick it belongs to (for run-level messages
such as :class:`Control`, the newest tick the sender knows of, or 0).

**Protocol version.** :data:`PROTOCOL` names this set of messages; bump it with any change of
a message's layout or meaning. The world's ready query (:class:`Join`) carries its version and
the controller's reply (:class:`Ready`) its own; each side refuses the other on a mismatch.
:class:`Join` and :class:`Ready` keep their tags and begin with ``tick`` and ``protocol`` in
every version, so :func:`protocol_of` reads a peer's version even when the rest of its layout
is another version's.

Units are SI, world frame: see each message.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import struct
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any, ClassVar, TypeVar

from fleet.sim.status import CommandStatus
from robot.kinds.wmm import WMMKind
from robot.model import N_X

N_Q, N_Z, N_U = WMMKind.n_q, WMMKind.n_z, WMMKind.n_u  # the WMM's (another kind: codec())

__all__ = [
    "BATCH_TAG",
    "MESSAGES",
    "PROTOCOL",
    "Command",
    "CommandStatus",
    "Control",
    "ControlAction",
    "Event",
    "Floats",
    "Len",
    "Join",
    "REFUSED",
    "MessageError",
    "Ready",
    "RobotTelemetry",
    "Sensors",
    "Shutdown",
    "Telemetry",
    "Wake",
    "KindCodec",
    "codec",
    "decode",
    "fast_codec",
    "message",
    "pack_batch",
    "protocol_of",
    "split",
    "unpack_batch",
]

PROTOCOL = 5  # 2: host batches; 3: Ready.plugins; 4: Sensors/Command additions; 5: Ready.kind
"""The wire protocol version (see the module docstring); bump it when a message changes."""


class MessageError(ValueError):
    """Bytes that are not a valid message (unknown tag, wrong length, bad field)."""


class _FloatsMeta(type):
    def __getitem__(cls, n: int) -> Any:
        return typing.Annotated[tuple[float, ...], Len(n)]


@dataclass(frozen=True)
class Len:
    """In ``Annotated[tuple[float, ...], Len(n)]``: a field of exactly ``n`` float64 values."""

    n: int


class Floats(metaclass=_FloatsMeta):
    """``Floats[n]``: the type of a field holding exactly ``n`` float64 values (a tuple)."""


class ControlAction(enum.IntEnum):
    """What a viewer or the CLI asks of the world."""

    PAUSE = 1
    RESUME = 2
    STOP = 3


MESSAGES: dict[int, Any] = {}
"""Every message type by its tag (the meta-test round-trips each of them)."""

_M = TypeVar("_M")
_U32 = struct.Struct("<I")
_TAG = struct.Struct("<B")


# ----------------------------------------------------------------------------- field codecs
class _Codec:
    """Encodes and decodes one field; ``fmt`` is its struct format when of fixed size."""

    fmt: str | None = None
    width = 1  # values it takes in a fixed struct
    enum_type: type[enum.IntEnum] | None = None  # the enum of a one-byte enum field

    def to_flat(self, value: Any) -> tuple[Any, ...]:
        return (value,)

    def from_flat(self, values: tuple[Any, ...], i: int) -> Any:
        return values[i]

    def write(self, out: list[bytes], value: Any) -> None:  # variable-size fields
        raise NotImplementedError

    def read(self, buf: memoryview, pos: int) -> tuple[Any, int]:
        raise NotImplementedError


class _Scalar(_Codec):
    def __init__(self, fmt: str, enum_type: type[enum.IntEnum] | None = None) -> None:
        self.fmt = fmt
        self._s = struct.Struct("<" + fmt)
        self._convert = self.enum_type = enum_type

    def from_flat(self, values: tuple[Any, ...], i: int) -> Any:
        v = values[i]
        return self._convert(v) if self._convert else v

    def write(self, out: list[bytes], value: Any) -> None:
        out.append(self._s.pack(value))

    def read(self, buf: memoryview, pos: int) -> tuple[Any, int]:
        (v,) = self._s.unpack_from(buf, pos)
        return self.from_flat((v,), 0), pos + self._s.size


class _FixedFloats(_Codec):
    def __init__(self, n: int) -> None:
        self.fmt = f"{n}d"
        self.width = n
        self._s = struct.Struct("<" + self.fmt)

    def to_flat(self, value: Any) -> tuple[Any, ...]:
        value = tuple(value)
        if len(value) != self.width:
            raise MessageError(f"expected {self.width} floats, got {len(value)}")
        return value

    def from_flat(self, values: tuple[Any, ...], i: int) -> Any:
        return values[i : i + self.width]

    def write(self, out: list[bytes], value: Any) -> None:
        out.append(self._s.pack(*self.to_flat(value)))

    def read(self, buf: memoryview, pos: int) -> tuple[Any, int]:
        return self._s.unpack_from(buf, pos), pos + self._s.size


class _Str(_Codec):
    def write(self, out: list[bytes], value: Any) -> None:
        data = str(value).encode("utf-8")
        out.append(_U32.pack(len(data)))
        out.append(data)

    def read(self, buf: memoryview, pos: int) -> tuple[Any, int]:
        (n,) = _U32.unpack_from(buf, pos)
        pos += 4
        if pos + n > len(buf):
            raise MessageError("string runs past the end of the message")
        try:
            return bytes(buf[pos : pos + n]).decode("utf-8"), pos + n
        except UnicodeDecodeError as e:
            raise MessageError(f"bad UTF-8 in a string field: {e}") from None


class _NamedArrays(_Codec):
    def write(self, out: list[bytes], value: Any) -> None:
        out.append(_U32.pack(len(value)))
        for name, arr in value.items():
            _STR.write(out, name)
            arr = tuple(float(x) for x in arr)
            out.append(_U32.pack(len(arr)))
            out.append(struct.pack(f"<{len(arr)}d", *arr))

    def read(self, buf: memoryview, pos: int) -> tuple[Any, int]:
        (count,) = _U32.unpack_from(buf, pos)
        pos += 4
        out = {}
        for _ in range(count):
            name, pos = _STR.read(buf, pos)
            (n,) = _U32.unpack_from(buf, pos)
            pos += 4
            out[name] = struct.unpack_from(f"<{n}d", buf, pos)
            pos += 8 * n
        return out, pos


class _Floats(_Codec):
    """``tuple[float, ...]``: uint32 count, then that many float64."""

    def write(self, out: list[bytes], value: Any) -> None:
        arr = tuple(float(x) for x in value)
        out.append(_U32.pack(len(arr)))
        out.append(struct.pack(f"<{len(arr)}d", *arr))

    def read(self, buf: memoryview, pos: int) -> tuple[Any, int]:
        (n,) = _U32.unpack_from(buf, pos)
        pos += 4
        if pos + 8 * n > len(buf):
            raise MessageError("a float array runs past the end of the message")
        return struct.unpack_from(f"<{n}d", buf, pos), pos + 8 * n


class _Nested(_Codec):
    def __init__(self, cls: Any) -> None:
        self.cls = cls  # a dataclass made by _nested (it has _layout)

    def write(self, out: list[bytes], value: Any) -> None:
        out.append(_U32.pack(len(value)))
        layout: _Layout = self.cls._layout
        for item in value:
            layout.write_fields(out, item)

    def read(self, buf: memoryview, pos: int) -> tuple[Any, int]:
        (count,) = _U32.unpack_from(buf, pos)
        pos += 4
        layout: _Layout = self.cls._layout
        items = []
        for _ in range(count):
            values, pos = layout.read_fields(buf, pos)
            items.append(self.cls(*values))
        return tuple(items), pos


_STR = _Str()


def _codec_for(tp: Any) -> _Codec:
    if typing.get_origin(tp) is typing.Annotated:
        base, *meta = typing.get_args(tp)
        for m in meta:
            if isinstance(m, Len):
                return _FixedFloats(m.n)
        return _codec_for(base)
    if tp is int:
        return _Scalar("q")
    if tp is float:
        return _Scalar("d")
    if tp is bool:
        return _Scalar("?")
    if tp is str:
        return _STR
    if isinstance(tp, type) and issubclass(tp, enum.IntEnum):
        return _Scalar("B", tp)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is dict and args[0] is str:
        return _NamedArrays()
    if origin is tuple and args == (float, ...):
        return _Floats()
    if origin is tuple and len(args) == 2 and args[1] is ... and dataclasses.is_dataclass(args[0]):
        return _Nested(args[0])
    raise TypeError(f"no wire codec for field type {tp!r}")


class _Layout:
    """The codecs of a dataclass's fields, and one struct when they all have a fixed size."""

    def __init__(self, cls: type) -> None:
        hints = typing.get_type_hints(cls, include_extras=True)
        self.names = [f.name for f in dataclasses.fields(cls)]
        self.codecs = [_codec_for(hints[n]) for n in self.names]
        fmts = [c.fmt for c in self.codecs]
        self.struct = (struct.Struct("<" + "".join(f for f in fmts if f is not None))
                       if all(f is not None for f in fmts) else None)

    def write_fields(self, out: list[bytes], obj: Any) -> None:
        for name, codec in zip(self.names, self.codecs):
            codec.write(out, getattr(obj, name))

    def read_fields(self, buf: memoryview, pos: int) -> tuple[list[Any], int]:
        values = []
        for codec in self.codecs:
            v, pos = codec.read(buf, pos)
            values.append(v)
        return values, pos


def fast_codec(cls: type, tag: int) -> tuple[Callable[..., bytes], Callable[[Any], tuple]]:
    """``(pack, unpack_fields)`` of the fixed-size dataclass ``cls`` under ``tag``, generated
    from its fields (what :func:`message` gives every fixed-size message).

    ``pack(*fields)`` takes the fields in declaration order (vectors as sequences of the
    declared length) and returns the encoded message, tag first. ``unpack_fields(data)`` returns
    the fields of an encoded message as a tuple in the same order: vectors as tuples of floats,
    enums as their ``int`` values (checked); the caller has looked at the tag already.
    Both raise :class:`MessageError` on malformed input. Each is one precompiled ``struct`` call
    and the slices of its flat values, computed here from the declared field sizes."""
    layout = _Layout(cls)
    if layout.struct is None:
        raise TypeError(f"{cls.__name__} has fields of variable size: no fast codec")
    s = struct.Struct("<B" + layout.struct.format[1:])
    env: dict[str, Any] = {"_pack": s.pack, "_unpack": s.unpack, "_TAG": tag,
                           "_struct_error": struct.error, "MessageError": MessageError}
    flat: list[str] = []
    out: list[str] = []
    checks: list[str] = []
    lengths: list[str] = []
    i = 1  # after the tag
    for name, codec in zip(layout.names, layout.codecs):
        if isinstance(codec, _FixedFloats):
            # written out element by element: faster than *name, and with the length checked
            # (a vector of the wrong length is refused, as encode() refuses it)
            flat.extend(f"{name}[{j}]" for j in range(codec.width))
            lengths.append(f"len({name}) != {codec.width}")
            out.append(f"v[{i}:{i + codec.width}]")
        else:
            flat.append(name)
            out.append(f"v[{i}]")
            if codec.enum_type is not None:
                env[f"_{name}_values"] = frozenset(int(x) for x in codec.enum_type)
                checks.append(f"    if v[{i}] not in _{name}_values:\n"
                              f"        raise MessageError(f'{cls.__name__}: {{v[{i}]}} is not "
                              f"a {codec.enum_type.__name__}')\n")
        i += codec.width
    args = ", ".join(layout.names)
    length_check = (f"    if {' or '.join(lengths)}:\n"
                    f"        raise MessageError('{cls.__name__}: a vector of the wrong length')\n"
                    if lengths else "")
    src = (
        f"def pack({args}):\n"
        + length_check
        + f"    try:\n"
        f"        return _pack(_TAG, {', '.join(flat)})\n"
        f"    except _struct_error as e:\n"
        f"        raise MessageError(f'{cls.__name__}: {{e}}') from None\n"
        f"def unpack_fields(data):\n"
        f"    try:\n"
        f"        v = _unpack(data)\n"
        f"    except _struct_error as e:\n"
        f"        raise MessageError(f'{cls.__name__}: {{e}}') from None\n"
        + "".join(checks)
        + f"    return {', '.join(out)}{',' if len(out) == 1 else ''}\n"
    )
    exec(compile(src, f"<fast codec of {cls.__name__}>", "exec"), env)
    pack, unpack = env["pack"], env["unpack_fields"]
    for fn, what in ((pack, "pack"), (unpack, "unpack_fields")):
        fn.__qualname__ = f"{cls.__name__}.{what}"
        fn.__doc__ = f"{cls.__name__}'s fast {what} (generated by fast_codec): see fast_codec."
    return pack, unpack


@typing.dataclass_transform(frozen_default=True)
def message(tag: int) -> Callable[[type[_M]], type[_M]]:
    """Class decorator: make ``cls`` a frozen dataclass and a wire message with ``tag``; a
    fixed-size one also gets ``cls.pack`` and ``cls.unpack_fields`` (see :func:`fast_codec`)."""

    def deco(cls: type[_M]) -> type[_M]:
        if tag in MESSAGES:
            raise ValueError(f"message tag {tag} is already {MESSAGES[tag].__name__}")
        if not 0 < tag < 256:
            raise ValueError(f"message tag must be 1..255, got {tag}")
        cls = dataclass(frozen=True)(cls)
        layout = _Layout(cls)
        cls.TAG = tag  # type: ignore[attr-defined]
        cls._layout = layout  # type: ignore[attr-defined]
        if layout.struct is not None:
            cls._struct = struct.Struct("<B" + layout.struct.format[1:])  # type: ignore[attr-defined]
            pack, unpack = fast_codec(cls, tag)
            cls.pack = staticmethod(pack)  # type: ignore[attr-defined]
            cls.unpack_fields = staticmethod(unpack)  # type: ignore[attr-defined]
        MESSAGES[tag] = cls
        return cls

    return deco


@typing.dataclass_transform(frozen_default=True)
def _nested(cls: type[_M]) -> type[_M]:
    """A dataclass used inside messages (no tag of its own)."""
    cls = dataclass(frozen=True)(cls)
    cls._layout = _Layout(cls)  # type: ignore[attr-defined]
    return cls


class _Message:
    """Methods of every message (mixed in by subclassing)."""

    TAG: ClassVar[int]
    _layout: ClassVar[_Layout]
    _struct: ClassVar[struct.Struct]

    def encode(self) -> bytes:
        layout = self._layout
        if layout.struct is not None:
            flat: list[Any] = []
            for name, codec in zip(layout.names, layout.codecs):
                flat.extend(codec.to_flat(getattr(self, name)))
            return self._struct.pack(self.TAG, *flat)
        out = [_TAG.pack(self.TAG)]
        layout.write_fields(out, self)
        return b"".join(out)

    @classmethod
    def decode(cls: type[_M], data: bytes | bytearray | memoryview) -> _M:
        """The message in ``data``; :class:`MessageError` if it is not one of this type."""
        msg = decode(data)
        if not isinstance(msg, cls):
            raise MessageError(f"expected {cls.__name__}, got {type(msg).__name__}")
        return msg


def decode(data: bytes | bytearray | memoryview) -> Any:
    """The message in ``data``, whatever its type; :class:`MessageError` if invalid."""
    buf = memoryview(data)
    if len(buf) < 1:
        raise MessageError("empty message")
    cls = MESSAGES.get(buf[0])
    if cls is None:
        raise MessageError(f"unknown message tag {buf[0]}")
    layout: _Layout = cls._layout
    try:
        if layout.struct is not None:
            s: struct.Struct = cls._struct
            if len(buf) != s.size:
                raise MessageError(f"{cls.__name__}: expected {s.size} bytes, got {len(buf)}")
            flat = s.unpack(buf)
            values = []
            i = 1
            for codec in layout.codecs:
                values.append(codec.from_flat(flat, i))
                i += codec.width
            return cls(*values)
        values, pos = layout.read_fields(buf, 1)
    except (struct.error, ValueError) as e:  # ValueError: a bad enum value
        if isinstance(e, MessageError):
            raise
        raise MessageError(f"{cls.__name__}: {e}") from None
    if pos != len(buf):
        raise MessageError(f"{cls.__name__}: {len(buf) - pos} trailing bytes")
    return cls(*values)


# ----------------------------------------------------------------------------- the messages
@message(1)
class Sensors(_Message):
    """World -> robot ``name`` on ``fleet/<run>/robot/<name>/sensors``, every control tick: what
    the robot's own sensors read at sim time ``t`` (s): joint state ``q`` =
    ``[x_c, y_c, phi, theta_R, theta_L, theta_1, theta_2]`` (m, rad; base pose included),
    ``zd`` = ``[thetadot_R, thetadot_L, thetadot_1, thetadot_2]`` (rad/s), and the wrist force
    ``F`` (N, acting on the robot). What the robot's exchange adds (the messages delivered to
    it over comms, the common payload measurement: :func:`robot.comms.encode_down`) follows
    the fixed fields (:func:`split`)."""

    tick: int
    t: float
    q: Annotated[tuple[float, ...], Len(N_Q)]
    zd: Annotated[tuple[float, ...], Len(N_Z)]
    F: Annotated[tuple[float, ...], Len(N_X)]

    pack: ClassVar[Callable[..., bytes]]
    unpack_fields: ClassVar[Callable[[Any], tuple]]


@message(2)
class Command(_Message):
    """Robot -> world on ``fleet/<run>/robot/<name>/command``: computed from the sensors of
    ``tick``, the motor torques ``tau = [tau_R, tau_L, tau_1, tau_2]`` (N m) and the reference
    the controller tracked for them: end-effector position ``x_d`` (m) and velocity ``xd_d``
    (m/s), the force ``F_d`` (N) it is to exert on the environment, and the axle midpoint
    ``axle_d`` (m) of its base reference (world frame; the recording's ``ee_des``,
    ``ee_vel_des``, ``F_des``, ``axle_des``). A controller that failed sends ``status`` ERROR
    (its other fields are then not to be used). Its strategy's estimates and message
    (:func:`robot.comms.encode_up`) follow the fixed fields (:func:`split`)."""

    tick: int
    tau: Annotated[tuple[float, ...], Len(N_U)]
    x_d: Annotated[tuple[float, ...], Len(N_X)]
    xd_d: Annotated[tuple[float, ...], Len(N_X)]
    F_d: Annotated[tuple[float, ...], Len(N_X)]
    axle_d: Annotated[tuple[float, ...], Len(N_X)]
    status: CommandStatus = CommandStatus.OK

    pack: ClassVar[Callable[..., bytes]]
    unpack_fields: ClassVar[Callable[[Any], tuple]]


@message(3)
class Ready(_Message):
    """Robot -> world, the reply to the world's query (:class:`Join`) on
    ``fleet/<run>/robot/<name>/ready``: the controller speaks wire protocol ``protocol``, is
    subscribed to its sensors and can answer from ``tick`` on. ``digest`` identifies the
    scenario it was built from (see :func:`fleet.runtime.bus.robot_digest`), so a controller
    started with another file is refused; ``plugins`` the plugins it loaded, by name and source
    hash (:func:`fleet.scenario.plugins.fingerprint`), so one started with another version of a
    plugin file is refused too; ``kind`` its robot's kind (:data:`robot.kind.KINDS`), whose
    codec its sensors and commands use (:func:`codec`). ``tick`` and ``protocol`` stay first in
    every version (see :func:`protocol_of`)."""

    tick: int
    protocol: int
    name: str
    pid: int
    host: str
    digest: str
    plugins: str = ""
    kind: str = "wmm"


REFUSED = "refused: "
"""How a :class:`Shutdown`'s ``reason`` begins when the world refused that controller at the
join (the rest says why: another scenario, other plugins)."""


@message(4)
class Shutdown(_Message):
    """World -> robot on its sensors key: the run is over at ``tick`` (``reason``: finished,
    interrupted, stopped, fault, error; :data:`REFUSED` and why, to a controller the world
    turned away at the join); the controller exits. Also delivered locally when the world's
    liveliness token goes away."""

    tick: int
    reason: str


@_nested
class RobotTelemetry:
    """One robot in :class:`Telemetry`: joint state ``q`` (its kind's ``n_q``), end-effector
    position ``ee`` (m), and whether its controller is ``faulted``."""

    name: str
    q: tuple[float, ...]
    ee: Annotated[tuple[float, ...], Len(N_X)]
    faulted: bool


@message(5)
class Telemetry(_Message):
    """World -> anyone on ``fleet/<run>/telemetry``, at most ``telemetry.rate`` times per
    second of wall time: the newest tick, its sim time ``t`` (s), the real-time factor so far
    (sim s per wall s), whether the run is paused, every robot, and ``extra`` named float
    arrays (e.g. ``payload.pose`` = ``[x, y, theta]``, ``pin.<robot>`` = ``[Fx, Fy]``) that
    parts of the world add without a change of format."""

    tick: int
    t: float
    rtf: float
    paused: bool
    robots: tuple[RobotTelemetry, ...]
    extra: dict[str, tuple[float, ...]] = field(default_factory=dict)


@message(6)
class Event(_Message):
    """World -> anyone on ``fleet/<run>/events``: a run event (``started``, ``fault``,
    ``paused``, ``finished``, ...) at ``tick`` / sim time ``t`` (s), with its data as a JSON
    object (the same as recorded in the recording's ``/events`` channel)."""

    tick: int
    t: float
    kind: str
    data: str = "{}"

    @property
    def fields(self) -> dict[str, Any]:
        """The event's data, parsed."""
        return json.loads(self.data)


@message(7)
class Control(_Message):
    """Viewer or CLI -> world on ``fleet/<run>/control``: pause, resume or stop the run."""

    tick: int
    action: ControlAction


@message(8)
class Wake(_Message):
    """Delivered inside the world's own session (never on the network) to wake its loop when a
    deadline passes or a controller's liveliness token goes away; carries no decision."""

    tick: int


@message(9)
class Join(_Message):
    """World -> robot, the payload of the world's ready query on
    ``fleet/<run>/robot/<name>/ready``: the world speaks wire protocol ``protocol``. A
    controller of another version answers (its :class:`Ready` names its own version, so the
    world refuses it with both) and exits. ``tick`` and ``protocol`` stay first in every
    version (see :func:`protocol_of`)."""

    tick: int
    protocol: int


_HEAD = struct.Struct("<Bqq")  # tag, tick, protocol: how Join and Ready begin in every version


def protocol_of(data: bytes | bytearray | memoryview) -> int | None:
    """The protocol version in an encoded :class:`Join` or :class:`Ready` of any version, read
    from where every version puts it; None if ``data`` is not one of them (e.g. the empty query
    of a world from before versions)."""
    if len(data) < _HEAD.size or data[0] not in (Join.TAG, Ready.TAG):
        return None
    return int(_HEAD.unpack_from(data)[2])


# ------------------------------------------------------------------ a controller host's batch
BATCH_TAG = 10
"""The tag of a batch: several robots' messages of one type in one payload, between the world
and a controller host (``fleet/<run>/host/<host>/sensors`` and ``.../command``)."""

if BATCH_TAG in MESSAGES:  # pragma: no cover - a message registered under the batch's tag
    raise ValueError(f"message tag {BATCH_TAG} is the batch's, not {MESSAGES[BATCH_TAG].__name__}")


_ITEM = struct.Struct("<BI")


def pack_batch(items: Sequence[tuple[int, bytes]]) -> bytes:
    """One payload for ``items``: ``(index, message)`` pairs, ``index`` (0..255) the robot's
    place among its host's robots, ``message`` an encoded message (all of one type, each its
    fixed part and what the robot's exchange adds: :func:`split`). Layout: the batch tag, then
    per item one byte of index, a uint32 length and the message's bytes."""
    pack = _ITEM.pack
    return bytes([BATCH_TAG]) + b"".join(pack(i, len(m)) + m for i, m in items)


def unpack_batch(data: bytes | memoryview, size: int, count: int) -> list[tuple[int, bytes]]:
    """The ``(index, message)`` pairs of a :func:`pack_batch` payload of messages of at least
    ``size`` bytes for a host of ``count`` robots; :class:`MessageError` if it is not one
    (wrong tag or length, a message shorter than ``size``, an index out of range or repeated).
    The messages are checked by their own codecs."""
    if len(data) < 1 or data[0] != BATCH_TAG:
        raise MessageError(f"not a batch ({len(data)} bytes)")
    data = bytes(data)
    out = []
    seen = set()
    at, end = 1, len(data)
    while at < end:
        if at + _ITEM.size > end:
            raise MessageError("a batch item's header runs past the end")
        i, n = _ITEM.unpack_from(data, at)
        at += _ITEM.size
        if n < size or at + n > end:
            raise MessageError(f"a batch item of {n} bytes (at least {size}, {end - at} left)")
        if i >= count or i in seen:
            raise MessageError(f"batch item index {i} out of range or repeated (host of {count})")
        seen.add(i)
        out.append((i, data[at: at + n]))
        at += n
    return out


def split(data: bytes | memoryview, size: int) -> tuple[bytes | memoryview, bytes]:
    """A :class:`Sensors` or :class:`Command` message's fixed part (its first ``size`` bytes,
    for its fast codec) and what follows: the robot's exchange (:mod:`robot.comms`: the
    messages delivered to it and the payload measurement, or its estimates and its message;
    empty without)."""
    if len(data) <= size:
        return data, b""
    return data[:size], bytes(data[size:])


# ------------------------------------------------------------------------- codecs per kind
@dataclass(frozen=True)
class KindCodec:
    """The :class:`Sensors` and :class:`Command` of robots of one kind: ``sensors`` and
    ``command`` are message classes with the WMM's tags and fields, sized by the kind (each
    with its ``pack``, ``unpack_fields`` and ``_struct``); ``failed`` the fields of an ERROR
    command after its tick (zero torques, NaN references)."""

    kind: str
    sensors: Any
    command: Any
    failed: tuple[Any, ...]

    @property
    def sensors_size(self) -> int:
        return int(self.sensors._struct.size)

    @property
    def command_size(self) -> int:
        return int(self.command._struct.size)


_CODECS: dict[str, KindCodec] = {}


def _kind_message(base: type, kind: Any, sizes: dict[str, int]) -> type:
    """``base`` (a fixed-size message) with the vector fields ``sizes`` resized: a message class
    of the same tag and field order, not registered in :data:`MESSAGES` (its receiver knows the
    sender's kind and decodes it with this class's ``unpack_fields``)."""
    hints = typing.get_type_hints(base, include_extras=True)
    fields = []
    for f in dataclasses.fields(base):
        t = Floats[sizes[f.name]] if f.name in sizes else hints[f.name]
        fields.append((f.name, t) if f.default is dataclasses.MISSING
                      else (f.name, t, field(default=f.default)))
    cls = dataclasses.make_dataclass(f"{base.__name__}_{kind.kind}", fields, bases=(_Message,),
                                     frozen=True)
    tag = base.TAG  # type: ignore[attr-defined]
    layout = _Layout(cls)
    cls.TAG = tag  # type: ignore[attr-defined]
    cls._layout = layout  # type: ignore[attr-defined]
    cls._struct = struct.Struct("<B" + layout.struct.format[1:])  # type: ignore[attr-defined,union-attr]
    pack, unpack = fast_codec(cls, tag)
    cls.pack = staticmethod(pack)  # type: ignore[attr-defined]
    cls.unpack_fields = staticmethod(unpack)  # type: ignore[attr-defined]
    return cls


def codec(kind: Any) -> KindCodec:
    """The codec of robots of ``kind`` (a :class:`robot.kind.RobotKind` or its registered
    name): the WMM's is :class:`Sensors` and :class:`Command` themselves (their bytes
    unchanged); another kind's is made once from them with its ``n_q``, ``n_z``, ``n_u``."""
    if isinstance(kind, str):
        from robot.kind import KINDS

        kind = KINDS[kind]
    got = _CODECS.get(kind.kind)
    if got is not None:
        return got
    nan2 = (float("nan"), float("nan"))
    sensors: Any
    command: Any
    if kind is WMMKind:
        sensors, command = Sensors, Command
    else:
        sensors = _kind_message(Sensors, kind, {"q": kind.n_q, "zd": kind.n_z})
        command = _kind_message(Command, kind, {"tau": kind.n_u})
    got = _CODECS[kind.kind] = KindCodec(kind.kind, sensors, command,
                                         ((0.0,) * kind.n_u, nan2, nan2, nan2, nan2))
    return got
