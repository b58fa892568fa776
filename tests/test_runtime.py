"""The distributed runtime without a network: the world process's main and the controllers'
mains on an in-memory bus, in threads. Lockstep records exactly what inprocess records; faults
(death, deadline, error) are detected, recorded and handled by the policy; realtime paces to
the wall clock; telemetry goes out and control comes in."""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from fleet.recording import differences
from fleet.recording import load as load_recording
from fleet.recording.summary import SUMMARY_FILE, _finite, compute_summary
from fleet.runtime.bus import Keys, MemoryBus, MemoryNetwork
from fleet.runtime.messages import PROTOCOL, Control, ControlAction, Telemetry
from fleet.runtime.robot_process import RobotConfig, build_node
from fleet.runtime.robot_process import main as robot_main
from fleet.runtime.world_process import WorldConfig
from fleet.runtime.world_process import main as world_main
from fleet.scenario import load
from fleet.sim.faults import motor_rates, policy_torques
from fleet.sim.loop import STATUS_FAULT, STATUS_NONE, STATUS_OK
from fleet.sim.runner import run
from robot.model import WMMParams

ROOT = Path(__file__).resolve().parents[1]
TEST4 = ROOT / "scenarios" / "paper" / "test4.yaml"
THREE = ROOT / "scenarios" / "multi" / "three_lines.yaml"
TRIANGLE = ROOT / "scenarios" / "transport" / "triangle_arc.yaml"
SHORT = ["duration=0.3", "metrics.settle_time=0.1", "time.deadline=30"]  # none by accident
RUN = "t"


def scenario(path=TEST4, *sets):
    return load(path, [*SHORT, *sets])


def same_bits(a, b) -> None:
    """Two recordings hold the same ticks, bit for bit, and the same events."""
    assert not differences(a, b)


class Misbehaving:
    """A controller node that does ``action`` when asked for tick ``at``."""

    def __init__(self, inner, period, at, action):
        self.inner, self.period, self.at, self.action = inner, period, at, action

    def command(self, t, q, zd, F):
        if round(t / self.period) == self.at:
            self.action()
        return self.inner.command(t, q, zd, F)


class Capturing:
    """A controller node that keeps, by tick, what it was asked and what it answered."""

    def __init__(self, inner, period):
        self.inner, self.period, self.seen = inner, period, {}

    def command(self, t, q, zd, F):
        out = self.inner.command(t, q, zd, F)
        self.seen[round(t / self.period)] = ((t, q, zd, F), out)
        return out


def run_inprocess(sc, out, nodes):
    """The in-process loop with these controller nodes (as fleet.sim.runner.run builds it)."""
    from fleet.sim.loop import InProcessLink, WorldLoop
    from fleet.sim.world import World

    world = World(sc)
    with world.open_recorder(out) as rec:
        return WorldLoop(world, rec, InProcessLink(nodes), sc).run()


def run_memory(sc, out, mode="lockstep", nodes=None, buses=None, status=None, net=None):
    """World and controllers on one in-memory network; returns (exit code, controller exit
    codes, network). ``nodes``/``buses`` replace some robots' controller node or session
    (``buses`` on ``net``)."""
    net = net or MemoryNetwork()
    nodes, buses = nodes or {}, buses or {}
    codes: dict[str, int] = {}
    threads = []
    for spec in sc.robots:
        bus = buses.get(spec.name) or MemoryBus(net)
        buses[spec.name] = bus
        cfg = RobotConfig(sc.to_dict(), spec.name, RUN, join_timeout=10)

        def serve(cfg=cfg, bus=bus, name=spec.name):
            codes[name] = robot_main(cfg, bus, nodes.get(name))

        threads.append(threading.Thread(target=serve, daemon=True))
    for th in threads:
        th.start()
    wcfg = WorldConfig(sc.to_dict(), str(out), RUN, mode=mode, join_timeout=10, progress=False)
    rc = world_main(wcfg, MemoryBus(net), status=status or (lambda _: None))
    for th in threads:
        th.join(10)
        assert not th.is_alive(), "a controller did not stop at the end of the run"
    return rc, codes, net


@pytest.mark.parametrize("path, sets", [
    (TEST4, ()),
    (TEST4, ("time.actuation_delay=1",)),
    (THREE, ("time.physics_dt=0.0005",)),  # two physics steps per control period
    (TRIANGLE, ()),  # three robots carrying a payload
])
def test_lockstep_records_exactly_what_inprocess_records(tmp_path, path, sets):
    sc = scenario(path, *sets)
    rc, codes, _ = run_memory(sc, tmp_path / "lock")
    assert rc == 0 and set(codes.values()) == {0}
    assert run(sc, tmp_path / "inp", progress=False).complete
    a, b = load_recording(tmp_path / "lock"), load_recording(tmp_path / "inp")
    assert a.complete
    same_bits(a, b)
    tr = a.robots[a.robot_names[0]]
    assert len(tr) == round(0.3 / sc.time.control_period)
    # the world process's summary (from its recording streamed) is the loaded recording's
    written = json.loads((tmp_path / "lock" / SUMMARY_FILE).read_text())
    whole = json.loads(json.dumps(_finite(compute_summary(a, sc.metrics.settle_time))))
    assert {k: written[k] for k in whole} == whole


def _bits(x) -> bytes:
    return np.asarray(x, dtype=np.float64).tobytes()


REFERENCES = {"ee_des": "x_d", "ee_vel_des": "xd_d", "F_des": "F_d", "axle_des": "axle_d"}


@pytest.mark.parametrize("mode", ["inprocess", "lockstep"])
@pytest.mark.parametrize("path, sets", [
    (TEST4, ()),
    (TEST4, ("time.actuation_delay=1",)),
    (TRIANGLE, ()),
    (TRIANGLE, ("time.actuation_delay=1",)),
])
def test_the_recorded_reference_is_the_one_each_controller_tracked(tmp_path, mode, path, sets):
    """Row k holds the reference the controller computed from the reading of tick k, and the
    state it was given then (with an actuation delay too, where the row waits for it)."""
    sc = scenario(path, *sets)
    period = sc.time.control_period
    nodes = {s.name: Capturing(build_node(sc, s.name), period) for s in sc.robots}
    if mode == "inprocess":
        assert run_inprocess(sc, tmp_path, nodes) == "finished"
    else:
        rc, _, _ = run_memory(sc, tmp_path, nodes=dict(nodes))
        assert rc == 0
    rec = load_recording(tmp_path)
    delay = sc.time.actuation_delay
    for name, node in nodes.items():
        tr = rec.robots[name]
        assert sorted(node.seen) == list(range(len(tr)))
        for k in range(len(tr)):
            (t, q, zd, F), out = node.seen[k]
            assert _bits(tr.t[k]) == _bits(t)
            assert [_bits(tr[f][k]) for f in ("q", "zd", "F_meas")] == [
                _bits(q), _bits(zd), _bits(F)]
            if delay and k == 0:  # no controller command applied yet
                assert all(np.isnan(tr[f][0]).all() for f in REFERENCES)
                continue
            for field, attr in REFERENCES.items():
                assert _bits(tr[field][k]) == _bits(getattr(out, attr)), (name, k, field)


def test_the_follower_records_the_reference_its_controller_used(tmp_path):
    """leader_follower's follower makes its reference from its end-effector as its own model
    places it (here a wrong link length) and from its state (the heading it keeps): what is
    recorded is that reference, not one recomputed from the plant."""
    path = ROOT / "scenarios" / "transport" / "strategies" / "leader_follower.yaml"
    sc = load(path, ["duration=0.4", "metrics.settle_time=0.1",
                     "robots.0.controller.model.L2=0.37"])
    assert sc.robots[0].name == "rear" and sc.robots[0].strategy.role == "follower"
    node = Capturing(build_node(sc, "rear"), sc.time.control_period)
    nodes = {"rear": node, "front": build_node(sc, "front")}
    assert run_inprocess(sc, tmp_path, nodes) == "finished"
    tr = load_recording(tmp_path).robots["rear"]
    for k in range(len(tr)):
        out = node.seen[k][1]
        assert _bits(tr.ee_des[k]) == _bits(out.x_d)
        assert _bits(tr.axle_des[k]) == _bits(out.axle_d)
    # the model's end-effector, not the plant's: at the same joint angles, 8 mm further out
    # along link 2
    err = np.linalg.norm(tr.ee_des - tr.ee, axis=1)
    np.testing.assert_allclose(err, 0.37 - 0.362, rtol=0, atol=1e-12)


@pytest.mark.parametrize("world_v, robot_v", [(PROTOCOL, PROTOCOL + 1), (PROTOCOL + 1, PROTOCOL)])
def test_a_protocol_version_mismatch_is_refused_on_both_sides(tmp_path, monkeypatch, capsys,
                                                              world_v, robot_v):
    from fleet.runtime import robot_process, serving, world_process

    monkeypatch.setattr(world_process, "PROTOCOL", world_v)
    monkeypatch.setattr(serving, "PROTOCOL", robot_v)  # the controllers' join and refusal
    statuses: list[dict] = []
    rc, codes, _ = run_memory(scenario(TEST4), tmp_path, status=statuses.append)
    assert rc == world_process.EXIT_JOIN
    assert codes == {"wmm": robot_process.EXIT_PROTOCOL}
    (error,) = [s for s in statuses if s["event"] == "error"]
    assert error["what"] == "join" and (
        f"robot wmm's controller speaks wire protocol version {robot_v}, this world speaks "
        f"version {world_v}") in error["message"]
    assert "started" not in [s["event"] for s in statuses]
    assert not any(tmp_path.iterdir())  # the run did not start: nothing recorded
    err = capsys.readouterr().err
    assert (f"the world of run {RUN} speaks wire protocol version {world_v}, this controller "
            f"speaks version {robot_v}") in err


def test_actuation_delay_applies_each_command_one_tick_later(tmp_path):
    sc = scenario(TEST4, "time.actuation_delay=1")
    run(sc, tmp_path, progress=False)
    tr = load_recording(tmp_path).robots["wmm"]
    assert tr.cmd_status[0] == STATUS_NONE and np.all(tr.tau[0] == 0.0)
    assert math.isnan(tr.cmd_age[0])
    assert np.all(tr.cmd_status[1:] == STATUS_OK)
    assert np.all(tr.cmd_age[1:] == sc.time.control_period)
    # the command applied at tick k is the one computed from the reading of tick k - 1
    node = build_node(sc, "wmm")
    k = 57
    out = node.command(tr.t[k - 1], tuple(tr.q[k - 1]), tuple(tr.zd[k - 1]),
                       tuple(tr.F_meas[k - 1]))
    assert tuple(tr.tau[k]) == tuple(out.tau_m)


def test_a_controller_that_dies_is_faulted_at_once_and_the_policy_applied(tmp_path):
    sc = scenario(THREE, "time.deadline=30")  # a deadline would take 30 s: liveliness it is
    net_bus: dict = {}
    period = sc.time.control_period

    def die():
        net_bus["r2"].close()  # its session goes, and with it its liveliness token
        raise KeyboardInterrupt

    net = MemoryNetwork()
    net_bus["r2"] = MemoryBus(net)
    inner = build_node(sc, "r2")
    t0 = time.monotonic()
    rc, codes, _ = run_memory(sc, tmp_path, nodes={"r2": Misbehaving(inner, period, 100, die)},
                              buses=dict(net_bus), net=net)
    assert time.monotonic() - t0 < 20
    assert rc == 0 and codes["r2"] == 130 and codes["r1"] == codes["r3"] == 0
    rec = load_recording(tmp_path)
    assert rec.complete
    faults = [e for e in rec.events if e["kind"] == "fault"]
    assert [(f["robot"], f["reason"], f["policy"]) for f in faults] == [
        ("r2", "liveliness", "zero_torque")]
    r2 = rec.robots["r2"]
    k = faults[0]["tick"]
    assert 100 <= k <= 101
    assert np.all(r2.tau[k:] == 0.0) and np.all(r2.cmd_status[k:] == STATUS_FAULT)
    assert np.all(r2.cmd_status[:100] == STATUS_OK)
    assert np.all(rec.robots["r1"].cmd_status == STATUS_OK)
    summary = (tmp_path / "summary.json").read_text()
    assert '"liveliness"' in summary


def test_a_missed_deadline_is_a_fault_and_hold_last_holds(tmp_path):
    sc = scenario(TEST4, "time.deadline=0.2", "faults.policy=hold_last")
    release = threading.Event()
    node = Misbehaving(build_node(sc, "wmm"), sc.time.control_period, 150,
                       lambda: release.wait(10))
    t0 = time.monotonic()
    try:  # the stalled controller goes on when the world is done
        rc, codes, _ = run_memory(sc, tmp_path, nodes={"wmm": node}, status=lambda r: (
            release.set() if r["event"] == "done" else None))
    finally:
        release.set()
    assert rc == 0 and time.monotonic() - t0 < 8
    rec = load_recording(tmp_path)
    (fault,) = [e for e in rec.events if e["kind"] == "fault"]
    assert fault["reason"] == "deadline" and fault["tick"] == 150
    tr = rec.robots["wmm"]
    assert np.all(tr.tau[150:] == tr.tau[149])  # the last command received, held
    assert np.allclose(tr.cmd_age[150:], (np.arange(150, len(tr)) - 149) * 0.001)


def test_a_controller_error_is_the_same_fault_in_every_mode(tmp_path):
    sc = scenario(TEST4, "faults.policy=brake")

    def fail():
        raise ValueError("boom")

    def node():
        return Misbehaving(build_node(sc, "wmm"), sc.time.control_period, 80, fail)

    rc, _, _ = run_memory(sc, tmp_path / "lock", nodes={"wmm": node()})
    assert rc == 0
    from fleet.sim.loop import InProcessLink, WorldLoop
    from fleet.sim.world import World

    world = World(sc)
    with world.open_recorder(tmp_path / "inp") as rec:
        WorldLoop(world, rec, InProcessLink({"wmm": node()}), sc).run()
    a, b = load_recording(tmp_path / "lock"), load_recording(tmp_path / "inp")
    same_bits(a, b)
    tr = a.robots["wmm"]
    (fault,) = [e for e in a.events if e["kind"] == "fault"]
    assert fault["reason"] == "error" and fault["tick"] == 80
    p = sc.robots[0].plant_params()
    for k in (80, 200):
        assert tuple(tr.tau[k]) == policy_torques("brake", (0,) * 4, tr.zd[k], p, 2.0)
    # no controller command, no reference: NaN from the fault on
    for field in REFERENCES:
        assert np.isfinite(tr[field][:80]).all() and np.isnan(tr[field][80:]).all()


def test_on_fault_stop_ends_the_run(tmp_path):
    sc = scenario(TEST4, "faults.on_fault=stop")

    def fail():
        raise RuntimeError("stop me")

    rc, _, _ = run_memory(sc, tmp_path, nodes={"wmm": Misbehaving(
        build_node(sc, "wmm"), sc.time.control_period, 50, fail)})
    assert rc == 1
    rec = load_recording(tmp_path)
    assert not rec.complete and len(rec.robots["wmm"]) == 51
    assert [e["kind"] for e in rec.events][-2:] == ["fault", "stopped"]


def test_realtime_is_paced_to_the_wall_clock_and_records_command_age(tmp_path):
    sc = scenario(TEST4, "duration=0.4")
    t0 = time.monotonic()
    rc, _, _ = run_memory(sc, tmp_path, mode="realtime")
    wall = time.monotonic() - t0
    assert rc == 0 and wall >= 0.4
    tr = load_recording(tmp_path).robots["wmm"]
    ages = tr.cmd_age[~np.isnan(tr.cmd_age)]
    assert len(tr) == 400 and ages.size > 300
    assert np.all(ages >= 0) and np.all(np.round(ages / 0.001) == ages / 0.001)


def test_telemetry_out_and_pause_resume_stop_in(tmp_path):
    sc = load(TEST4, ["duration=5", "metrics.settle_time=0.1", "telemetry.rate=60"])
    net = MemoryNetwork()
    viewer = MemoryBus(net)
    keys = Keys(RUN)
    seen: list[Telemetry] = []
    state = [0]

    def on_telemetry(_key, data):
        msg = Telemetry.decode(data)
        seen.append(msg)
        # pause once telemetry flows, resume once it says paused, then stop
        action = None
        if state[0] == 0 and len(seen) >= 2:
            action = ControlAction.PAUSE
        elif state[0] == 1 and msg.paused:
            action = ControlAction.RESUME
        elif state[0] == 2 and not msg.paused:
            action = ControlAction.STOP
        if action is not None:
            state[0] += 1
            threading.Thread(target=viewer.put, args=(
                keys.control, Control(msg.tick, action).encode())).start()

    viewer.subscribe_callback(keys.telemetry, on_telemetry)
    events = []
    viewer.subscribe_callback(keys.events, lambda k, d: events.append(d))
    bus = MemoryBus(net)
    cfg = RobotConfig(sc.to_dict(), "wmm", RUN, join_timeout=10)
    th = threading.Thread(target=robot_main, args=(cfg, bus), daemon=True)
    th.start()
    wcfg = WorldConfig(sc.to_dict(), str(tmp_path), RUN, join_timeout=10, progress=False)
    rc = world_main(wcfg, MemoryBus(net), status=lambda _: None)
    th.join(10)
    assert rc == 1  # stopped on request
    kinds = [e["kind"] for e in load_recording(tmp_path).events]
    assert kinds[:3] == ["started", "paused", "resumed"] and kinds[-1] == "stopped"
    assert any(t.paused for t in seen) and seen[0].robots[0].name == "wmm"
    assert len(events) == len(kinds)


def test_fault_policies():
    p = WMMParams()
    zd = (1.0, -2.0, 0.5, 0.25)
    assert policy_torques("zero_torque", (1, 2, 3, 4), zd, p, 2.0) == (0.0,) * 4
    assert policy_torques("hold_last", (1, 2, 3, 4), zd, p, 2.0) == (1, 2, 3, 4)
    tau = policy_torques("brake", (1, 2, 3, 4), zd, p, 2.0)
    rates = motor_rates(zd, p)
    assert sum(t * r for t, r in zip(tau, rates)) < 0  # braking only takes energy out
    with pytest.raises(KeyError, match="did you mean 'brake'"):
        policy_torques("brak", (0,) * 4, zd, p, 2.0)
