"""Every wire message round-trips bit for bit; malformed bytes are refused."""

from __future__ import annotations

import dataclasses
import enum
import struct
import typing

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.runtime import messages as m

# Every float bit pattern a struct float64 can carry, NaN payloads and -0.0 included.
any_float = st.integers(0, 2**64 - 1).map(lambda b: struct.unpack("<d", b.to_bytes(8, "little"))[0])
text = st.text(max_size=20)


def _strategy(tp: typing.Any) -> st.SearchStrategy:
    """Values of a message field type, read from its type hint (as the codec does)."""
    if typing.get_origin(tp) is typing.Annotated:
        base, *meta = typing.get_args(tp)
        n = next(x.n for x in meta if hasattr(x, "n"))
        return st.tuples(*[any_float] * n)
    if tp is int:
        return st.integers(-(2**63), 2**63 - 1)
    if tp is float:
        return any_float
    if tp is bool:
        return st.booleans()
    if tp is str:
        return text
    if isinstance(tp, type) and issubclass(tp, enum.IntEnum):
        return st.sampled_from(list(tp))
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is dict:
        return st.dictionaries(text, st.lists(any_float, max_size=5).map(tuple), max_size=3)
    if origin is tuple and args == (float, ...):  # a float array of any length (a kind's q)
        return st.lists(any_float, max_size=9).map(tuple)
    if origin is tuple and args[1] is ...:
        return st.lists(_instances(args[0]), max_size=3).map(tuple)
    raise AssertionError(f"no strategy for {tp!r}: add one with the new field type")


def _instances(cls: type) -> st.SearchStrategy:
    hints = typing.get_type_hints(cls, include_extras=True)
    fields = {f.name: _strategy(hints[f.name]) for f in dataclasses.fields(cls)}
    return st.builds(cls, **fields)


def _bits(obj: typing.Any) -> typing.Any:
    """``obj`` with floats as their bit patterns, so NaN == NaN and -0.0 != 0.0."""
    if isinstance(obj, float):
        return struct.pack("<d", obj)
    if dataclasses.is_dataclass(obj):
        return (type(obj), tuple(_bits(getattr(obj, f.name)) for f in dataclasses.fields(obj)))
    if isinstance(obj, tuple | list):
        return tuple(_bits(x) for x in obj)
    if isinstance(obj, dict):
        return {k: _bits(v) for k, v in obj.items()}
    return obj


@pytest.mark.parametrize("cls", list(m.MESSAGES.values()), ids=lambda c: c.__name__)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_every_message_round_trips_bit_for_bit(cls, data):
    msg = data.draw(_instances(cls))
    wire = msg.encode()
    assert wire[0] == cls.TAG
    back = m.decode(wire)
    assert type(back) is cls
    assert _bits(back) == _bits(msg)
    assert cls.decode(wire) is not None
    assert back.encode() == wire


def test_tags_are_unique_and_every_message_has_a_tick():
    tags = [c.TAG for c in m.MESSAGES.values()]
    assert len(tags) == len(set(tags))
    for cls in m.MESSAGES.values():
        assert dataclasses.fields(cls)[0].name == "tick", cls


FIXED = [c for c in m.MESSAGES.values() if hasattr(c, "unpack_fields")]


def _flat_fields(msg) -> tuple:
    """A message's fields as the fast codec takes and gives them (enums as ints)."""
    return tuple(int(v) if isinstance(v, enum.IntEnum) else v
                 for v in (getattr(msg, f.name) for f in dataclasses.fields(msg)))


def test_every_fixed_size_message_has_a_fast_codec():
    assert {c.__name__ for c in FIXED} >= {"Sensors", "Command", "Control", "Wake", "Join"}
    for cls in FIXED:  # pack takes the dataclass's fields, in their order
        code = cls.pack.__code__
        names = code.co_varnames[: code.co_argcount]
        assert names == tuple(f.name for f in dataclasses.fields(cls)), cls


@pytest.mark.parametrize("cls", FIXED, ids=lambda c: c.__name__)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_fast_paths_are_the_same_codec_bit_for_bit(cls, data):
    msg = data.draw(_instances(cls))
    fields = _flat_fields(msg)
    wire = cls.pack(*fields)
    assert wire == msg.encode()
    back = cls.unpack_fields(wire)
    assert _bits(back) == _bits(fields)
    assert _bits(cls(*back)) == _bits(msg)  # the fields rebuild the message


def test_the_fast_codec_is_derived_from_the_declared_fields():
    """A field added to a message moves every field after it in the hot paths: the codec of a
    Sensors with two more fields in the middle packs and slices them where they are."""
    base = dataclasses.fields(m.Sensors)
    hints = typing.get_type_hints(m.Sensors, include_extras=True)
    spec = [(f.name, hints[f.name]) for f in base]
    spec[3:3] = [("temp", m.Floats[3]), ("mode", m.ControlAction)]
    cls = dataclasses.make_dataclass("SensorsPlus", spec, frozen=True)
    pack, unpack = m.fast_codec(cls, 200)
    q, zd, F = tuple(range(7)), (10.0, 11.0, 12.0, 13.0), (20.0, 21.0)
    values = (5, 0.5, tuple(map(float, q)), (7.0, 8.0, 9.0), 2, zd, F)
    wire = pack(*values)
    # the layout written out by hand, from the declared sizes
    assert wire == struct.pack("<Bqd7d3dB4d2d", 200, 5, 0.5, *q, 7.0, 8.0, 9.0, 2, *zd, *F)
    assert unpack(wire) == values
    with pytest.raises(m.MessageError, match="not a ControlAction"):
        unpack(struct.pack("<Bqd7d3dB4d2d", 200, 5, 0.5, *q, 7.0, 8.0, 9.0, 9, *zd, *F))
    with pytest.raises(m.MessageError, match="wrong length"):
        pack(5, 0.5, q[:6], (7.0, 8.0, 9.0), 2, zd, F)
    with pytest.raises(m.MessageError, match="SensorsPlus"):
        unpack(wire[:-1])


def test_vector_sizes_are_the_robots():
    from robot.model import N_Q, N_X, N_Z

    tick, t, q, zd, F = m.Sensors.unpack_fields(m.Sensors(1, 0.0, (0.0,) * N_Q, (0.0,) * N_Z,
                                                          (0.0,) * N_X).encode())
    assert (len(q), len(zd), len(F)) == (N_Q, N_Z, N_X)
    tick, tau, *refs, status = m.Command.unpack_fields(_command(1))
    assert len(tau) == N_Z and [len(r) for r in refs] == [N_X] * 4


def test_protocol_version_is_read_from_join_and_ready_alike():
    assert m.protocol_of(m.Join(0, m.PROTOCOL).encode()) == m.PROTOCOL
    assert m.protocol_of(m.Join(0, 77).encode()) == 77
    # a Ready whose later fields are laid out otherwise (another version) still gives it
    other = m.Ready(0, 78, "r1", 1, "h", "d").encode() + b"more fields"
    assert m.protocol_of(other) == 78
    assert m.protocol_of(b"") is None and m.protocol_of(_command(1)) is None


def _command(tick, status=m.CommandStatus.OK):
    z = (0.0, 0.0)
    return m.Command(tick, (0.0,) * 4, z, z, z, z, status).encode()


@pytest.mark.parametrize("wire, what", [
    (b"", "empty"),
    (b"\xff", "unknown message tag"),
    (_command(1)[:-1], "expected 106 bytes"),
    (_command(1)[:-1] + b"\x09", "Command"),  # status 9 is no status
    (m.Event(1, 0.0, "x").encode() + b"\x00", "trailing"),
    (m.Event(1, 0.0, "abc").encode()[:-3], "Event"),
])
def test_malformed_messages_are_refused(wire, what):
    with pytest.raises(m.MessageError, match=what):
        m.decode(wire)


def test_decode_checks_the_type():
    with pytest.raises(m.MessageError, match="expected Sensors, got Command"):
        m.Sensors.decode(_command(1))


def test_wrong_vector_length_is_refused_on_encode():
    with pytest.raises(m.MessageError, match="expected 4 floats"):
        m.Command(1, (0.0, 1.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)).encode()


def test_telemetry_extras_grow_without_a_format_change():
    t = m.Telemetry(3, 0.003, 1.5, False,
                    (m.RobotTelemetry("r1", (0.0,) * 7, (1.0, 2.0), False),),
                    {"payload.pose": (1.0, 2.0, 0.5), "pin.r1": (3.0, -4.0)})
    back = m.Telemetry.decode(t.encode())
    assert back.extra["payload.pose"] == (1.0, 2.0, 0.5) and back.robots[0].name == "r1"
    assert m.Event(1, 0.5, "fault", '{"robot": "r1"}').fields == {"robot": "r1"}
