"""A controller host's batches as arrays (fleet.runtime.host_wire.HostWire): the sensors
batch is the bytes pack_batch makes of each robot's Sensors, bit for bit, for any doubles
(NaN, infinities, signed zeros, subnormals); the commands batch is read into the arrays
exactly when it is a regular answer, and refused (nothing written) otherwise."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from fleet.runtime.host_wire import COMMAND_ITEM, SENSORS_ITEM, HostWire
from fleet.runtime.messages import Command, Sensors, pack_batch
from fleet.runtime.world_process import _REF_AT, _answer_fields
from fleet.sim.guard import RUNAWAY
from fleet.sim.status import CommandStatus

ODD = [math.nan, math.inf, -math.inf, -0.0, 5e-324, 2.2250738585072014e-308, 1e300, -1.5]
OK, SAT, ERROR = (int(CommandStatus.OK), int(CommandStatus.SATURATED),
                  int(CommandStatus.ERROR))


def fleet_state(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q, zd, F = rng.standard_normal((n, 7)), rng.standard_normal((n, 4)), rng.standard_normal((n, 2))
    flat = np.concatenate([q.ravel(), zd.ravel(), F.ravel()])
    flat[rng.choice(flat.size, len(ODD), replace=False)] = ODD
    return flat[:7 * n].reshape(n, 7), flat[7 * n:11 * n].reshape(n, 4), flat[11 * n:].reshape(n, 2)


@pytest.mark.parametrize("rows", [[0, 1, 2], [3, 4, 5, 6, 7], [5, 1, 6], [2]])
def test_the_sensors_batch_is_pack_batch_of_each_robot_s_sensors(rows):
    q, zd, F = fleet_state(8, len(rows))
    wire = HostWire(rows)
    for tick, t in [(0, 0.0), (17, 0.017), (2**40, 1e9)]:
        want = pack_batch([(i, Sensors.pack(tick, t, q[r].tolist(), zd[r].tolist(),
                                            tuple(F[r].tolist()))) for i, r in enumerate(rows)])
        assert wire.sensors(tick, t, q, zd, F) == want
        zero = pack_batch([(i, Sensors.pack(tick, t, q[r].tolist(), zd[r].tolist(), (0.0, 0.0)))
                           for i, r in enumerate(rows)])
        assert wire.sensors(tick, t, q, zd, None) == zero


def commands(tick, tau, refs, status, rows=None):
    n = len(tau)
    return pack_batch([(i, Command.pack(tick, tuple(tau[i]), *refs[i], status[i]))
                       for i in (rows if rows is not None else range(n))])


def arrays(n):
    return np.zeros((n, 4)), np.full((n, 13), np.nan), np.zeros(n)


@pytest.mark.parametrize("rows", [[0, 1, 2], [4, 2, 0]])
def test_a_regular_commands_batch_is_read_into_the_host_s_rows(rows):
    rng = np.random.default_rng(3)
    n = len(rows)
    tau = rng.standard_normal((n, 4)) * 50
    refs = [tuple(tuple(p) for p in rng.standard_normal((4, 2))) for _ in range(n)]
    status = [OK, SAT, OK][:n]
    data = commands(9, tau, refs, status)
    T, R, S = arrays(5)
    assert HostWire(rows).commands(data, 9, T, R, S)
    for i, r in enumerate(rows):
        fields = _answer_fields(data[1 + i * 111 + 5: 1 + (i + 1) * 111])
        assert T[r].tolist() == list(fields[1])
        assert R[r, _REF_AT].tolist() == [x for pair in fields[2:6] for x in pair]
        assert bool(S[r]) == (fields[6] == SAT)
    others = sorted(set(range(5)) - set(rows))
    assert not T[others].any() and np.isnan(R[others]).all() and not S[others].any()
    assert np.isnan(R[:, [4, 5, 10, 11, 12]]).all()  # not a command's: left as they were


def test_anything_but_the_regular_answer_is_refused_and_nothing_written():
    n = 3
    tau = np.ones((n, 4))
    refs = [((0.0, 1.0), (2.0, 3.0), (4.0, 5.0), (6.0, 7.0))] * n
    good = commands(4, tau, refs, [OK] * n)
    wire = HostWire([0, 1, 2])
    bad_tau = tau.copy()
    bad_tau[1, 2] = RUNAWAY * 2
    nan_tau = tau.copy()
    nan_tau[2, 0] = math.nan
    refused = {
        "another tick": commands(3, tau, refs, [OK] * n),
        "an error": commands(4, tau, refs, [OK, ERROR, OK]),
        "out of order": commands(4, tau, refs, [OK] * n, rows=[1, 0, 2]),
        "a robot missing": commands(4, tau[:2], refs[:2], [OK] * 2),
        "a torque beyond the bound": commands(4, bad_tau, refs, [OK] * n),
        "a torque not finite": commands(4, nan_tau, refs, [OK] * n),
        "more than the command": pack_batch([(i, Command.pack(4, (1.0,) * 4, *refs[i], OK)
                                              + b"x") for i in range(n)]),
        "not a batch": good[1:],
        "a sensors batch": HostWire([0, 1, 2]).sensors(4, 0.0, np.zeros((3, 7)),
                                                       np.zeros((3, 4)), None),
        "a length byte changed": good[:2] + bytes([good[2] ^ 1]) + good[3:],
    }
    for why, data in refused.items():
        T, R, S = arrays(n)
        assert not wire.commands(data, 4, T, R, S), why
        assert not T.any() and np.isnan(R).all() and not S.any(), why
    T, R, S = arrays(n)
    assert wire.commands(good, 4, T, R, S) and (T == 1.0).all()


def test_the_layout_is_the_messages_and_a_host_has_1_to_255_robots():
    assert SENSORS_ITEM.itemsize == struct.calcsize("<BI") + struct.calcsize(Sensors._struct.format)
    assert COMMAND_ITEM.itemsize == struct.calcsize("<BI") + struct.calcsize(Command._struct.format)
    with pytest.raises(ValueError, match="1..255"):
        HostWire([])
    with pytest.raises(ValueError, match="1..255"):
        HostWire(list(range(256)))
