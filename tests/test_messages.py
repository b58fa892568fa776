"""Every wire message round-trips bit for bit; malformed bytes are refused."""

from __future__ import annotations

import dataclasses
import enum
import math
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


def test_fast_paths_are_the_same_codec():
    q, zd, F = tuple(float(i) / 7 for i in range(7)), (1.0, -0.0, math.inf, 2.5), (0.1, 0.2)
    wire = m.Sensors.pack(12, 0.012, q, zd, F)
    assert wire == m.Sensors(12, 0.012, q, zd, F).encode()
    assert m.Sensors.unpack_fields(wire) == (12, 0.012, q, zd, F)
    wire = m.Command.pack(5, (1.0, 2.0, 3.0, 4.0), m.CommandStatus.SATURATED)
    assert m.decode(wire) == m.Command(5, (1.0, 2.0, 3.0, 4.0), m.CommandStatus.SATURATED)
    assert m.Command.unpack_fields(wire) == (5, (1.0, 2.0, 3.0, 4.0), 1)


@pytest.mark.parametrize("wire, what", [
    (b"", "empty"),
    (b"\xff", "unknown message tag"),
    (m.Command(1, (0.0,) * 4).encode()[:-1], "expected 42 bytes"),
    (m.Command(1, (0.0,) * 4).encode()[:-1] + b"\x09", "Command"),  # status 9 is no status
    (m.Event(1, 0.0, "x").encode() + b"\x00", "trailing"),
    (m.Event(1, 0.0, "abc").encode()[:-3], "Event"),
])
def test_malformed_messages_are_refused(wire, what):
    with pytest.raises(m.MessageError, match=what):
        m.decode(wire)


def test_decode_checks_the_type():
    with pytest.raises(m.MessageError, match="expected Sensors, got Command"):
        m.Sensors.decode(m.Command(1, (0.0,) * 4).encode())


def test_wrong_vector_length_is_refused_on_encode():
    with pytest.raises(m.MessageError, match="expected 4 floats"):
        m.Command(1, (0.0, 1.0)).encode()


def test_telemetry_extras_grow_without_a_format_change():
    t = m.Telemetry(3, 0.003, 1.5, False,
                    (m.RobotTelemetry("r1", (0.0,) * 7, (1.0, 2.0), False),),
                    {"payload.pose": (1.0, 2.0, 0.5), "pin.r1": (3.0, -4.0)})
    back = m.Telemetry.decode(t.encode())
    assert back.extra["payload.pose"] == (1.0, 2.0, 0.5) and back.robots[0].name == "r1"
    assert m.Event(1, 0.5, "fault", '{"robot": "r1"}').fields == {"robot": "r1"}
