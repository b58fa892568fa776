"""The channel between the world and the controllers (fleet.sim.channel): a latency of k ticks
delays what is applied by exactly k ticks, a lost command holds the last one and is counted,
jitter never reorders, and it all records the same bits in lockstep as in process."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_runtime import Capturing, run_inprocess, run_memory, same_bits

from fleet.recording import load as load_recording
from fleet.runtime.robot_process import build_node
from fleet.scenario import load
from fleet.scenario.settings import LinkSpec
from fleet.sim.channel import Channel
from fleet.sim.loop import STATUS_NONE, STATUS_OK, Answer
from fleet.sim.runner import run
from fleet.sim.sensors import Reading

ROOT = Path(__file__).resolve().parents[1]
TEST4 = ROOT / "scenarios" / "paper" / "test4.yaml"
TRIANGLE = ROOT / "scenarios" / "transport" / "triangle_arc.yaml"
SHORT = ["duration=0.3", "metrics.settle_time=0.1", "time.deadline=30"]


def captured(tmp_path, path, *sets):
    """An in-process run with every controller captured: (scenario, recording, nodes)."""
    sc = load(path, [*SHORT, *sets])
    nodes = {s.name: Capturing(build_node(sc, s.name), sc.time.control_period)
             for s in sc.robots}
    assert run_inprocess(sc, tmp_path, nodes) == "finished"
    return sc, load_recording(tmp_path), nodes


@pytest.mark.parametrize("up, down, delay", [(0, 3, 0), (2, 0, 0), (2, 3, 0), (1, 2, 1)])
def test_a_latency_of_k_ticks_applies_each_command_exactly_k_ticks_later(tmp_path, up, down,
                                                                        delay):
    sc, rec, nodes = captured(tmp_path, TEST4, f"channel.sensors.latency={up}",
                              f"channel.commands.latency={down}",
                              f"time.actuation_delay={delay}")
    tr, node, period = rec.robots["wmm"], nodes["wmm"], sc.time.control_period
    lag = up + down + delay
    n = len(tr)
    # the controller saw every reading, each `up` ticks late, so the last `up` never
    assert sorted(node.seen) == list(range(n - up))
    for k in range(lag):
        assert tr.cmd_status[k] == STATUS_NONE and np.all(tr.tau[k] == 0.0)
    for k in range(lag, n):
        assert tuple(tr.tau[k]) == tuple(node.seen[k - lag][1].tau_m), k
    assert np.all(tr.cmd_status[lag:] == STATUS_OK)
    assert np.all(tr.cmd_age[lag:] == lag * period)
    assert math.isnan(tr.sensor_age[up - 1]) if up else tr.sensor_age[0] == 0.0
    assert np.all(tr.sensor_age[up:] == up * period)
    # row j holds the reference computed from the reading of tick j, as without a channel
    for k in range(max(lag, 1), n - up):
        assert tuple(tr.ee_des[k]) == tuple(node.seen[k][1].x_d), k
    assert rec.robots["wmm"].q.shape[0] == round(0.3 / period)


def test_a_lost_command_holds_the_last_one_and_is_counted(tmp_path):
    sc, rec, nodes = captured(tmp_path, TEST4, "channel.commands.loss=0.3")
    tr, node, period = rec.robots["wmm"], nodes["wmm"], sc.time.control_period
    n = len(tr)
    lost = tr.cmd_lost.astype(bool)
    assert sorted(node.seen) == list(range(n))  # every reading arrived
    # about 30 % lost (a binomial count within 5 of its standard deviations)
    assert abs(lost.sum() - 0.3 * n) < 5 * math.sqrt(n * 0.3 * 0.7)
    last = None
    for k in range(n):
        if not lost[k]:
            last = k
        if last is None:
            assert tr.cmd_status[k] == STATUS_NONE and np.all(tr.tau[k] == 0.0)
            continue
        assert tuple(tr.tau[k]) == tuple(node.seen[last][1].tau_m), k
        assert tr.cmd_age[k] == (k - last) * period
    summary = run(sc, tmp_path / "again", progress=False).summary
    assert summary["robots"]["wmm"]["command_lost"] == int(lost.sum())
    assert summary["robots"]["wmm"]["sensor_lost"] == 0


def test_a_lost_reading_is_not_computed_on_and_the_command_holds(tmp_path):
    sc, rec, nodes = captured(tmp_path, TEST4, "channel.sensors.loss=0.25")
    tr, node = rec.robots["wmm"], nodes["wmm"]
    got = ~tr.sensor_lost.astype(bool)
    assert sorted(node.seen) == list(np.flatnonzero(got))
    for k in range(len(tr)):
        newest = max((j for j in node.seen if j <= k), default=None)
        if newest is not None:
            assert tuple(tr.tau[k]) == tuple(node.seen[newest][1].tau_m)
            assert tr.sensor_age[k] == (k - newest) * sc.time.control_period


def test_jitter_delays_within_its_range_and_never_goes_back_in_time(tmp_path):
    sc, rec, nodes = captured(tmp_path, TEST4, "channel.sensors.latency=1",
                              "channel.sensors.jitter=3", "channel.commands.jitter=2")
    tr, period = rec.robots["wmm"], sc.time.control_period
    ages = np.round(tr.cmd_age / period)
    ok = np.isfinite(ages)
    applied = (np.arange(len(tr)) - ages)[ok]  # the reading each applied command is of
    assert np.all(np.diff(applied) >= 0)
    assert ages[ok].min() >= 1 and len(set(ages[ok].tolist())) > 2
    sensor = np.round(tr.sensor_age / period)
    assert np.nanmin(sensor) >= 1


@pytest.mark.parametrize("path", [TEST4, TRIANGLE])
def test_lockstep_with_a_channel_records_exactly_what_inprocess_records(tmp_path, path):
    sc = load(path, [*SHORT, "seed=5", "channel.sensors.latency=1", "channel.sensors.jitter=2",
                     "channel.sensors.loss=0.1", "channel.commands.latency=1",
                     "channel.commands.loss=0.2"])
    rc, codes, _ = run_memory(sc, tmp_path / "lock")
    assert rc == 0 and set(codes.values()) == {0}
    assert run(sc, tmp_path / "inp", progress=False).complete
    a = load_recording(tmp_path / "lock")
    same_bits(a, load_recording(tmp_path / "inp"))
    assert a.complete and all(a.robots[n].cmd_lost.sum() > 0 for n in a.robot_names)


def test_the_channel_state_is_its_snapshot():
    def reading(k):
        return Reading(k, k * 1e-3, (float(k),) * 7, (0.0,) * 4, (0.0, 0.0))

    def drive(ch, ticks):
        out = []
        for k in ticks:
            got, active = ch.deliver(k, {"a": reading(k)}, ["a"])
            answers = {n: Answer(k, (float(got[n].tick),) * 4, (0, 0), (0, 0), (0, 0), (0, 0))
                       for n in active}
            out.append((sorted(active), ch.commands(k, k, answers)[1]))
        return out

    spec = LinkSpec(latency=1, jitter=3, loss=0.3)
    ch = Channel(["a"], spec, spec, seed=4, period=1e-3)
    drive(ch, range(40))
    snap = ch.snapshot()
    ahead = drive(ch, range(40, 80))
    ch.restore(snap)
    assert drive(ch, range(40, 80)) == ahead
    other = Channel(["a"], spec, spec, seed=5, period=1e-3)
    assert drive(other, range(40)) != drive(Channel(["a"], spec, spec, 4, 1e-3), range(40))
