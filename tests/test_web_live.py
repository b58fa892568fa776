"""The live view against the bus's in-memory double: telemetry in, frames and plots out,
control messages back; a viewer that falls behind draws the newest sample only."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fleet.recording import load
from fleet.runtime.bus import Keys, MemoryBus, MemoryNetwork
from fleet.runtime.messages import Control, ControlAction, Event, RobotTelemetry, Telemetry
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run
from web.live import LiveViewer, Plan
from web.server import start_server, stop_server

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "multi" / "two_robots.yaml"
SCENARIO_SETS = ["name=web-live", "duration=2.0"]


def telemetry_from(rec, k: int, extra: dict | None = None, paused: bool = False) -> Telemetry:
    robots = tuple(
        RobotTelemetry(name=n, q=tuple(rec.robots[n].q[k]), ee=tuple(rec.robots[n].ee[k]),
                       faulted=False)
        for n in rec.robot_names)
    return Telemetry(tick=k, t=float(rec.robots[rec.robot_names[0]].t[k]), rtf=1.0,
                     paused=paused, robots=robots, extra=extra or {})


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    sc = load_scenario(SCENARIO, SCENARIO_SETS)
    out = tmp_path_factory.mktemp("live") / "run"
    run(sc, out, progress=False)
    return sc, load(out)


@pytest.fixture
def net():
    return MemoryNetwork()


@pytest.fixture
def server():
    s = start_server(0)
    yield s
    stop_server(s)


def test_plan_gives_the_recorded_references(recorded):
    sc, rec = recorded
    plan = Plan(sc)
    for k in (0, 700, 1999):
        ee_des, axle_des, pose = plan.at(rec.robots["r1"].t[k])
        assert pose is None
        for i, n in enumerate(rec.robot_names):
            np.testing.assert_allclose(ee_des[i], rec.robots[n].ee_des[k], atol=1e-12)
            np.testing.assert_allclose(axle_des[i], rec.robots[n].axle_des[k], atol=1e-12)


def test_telemetry_becomes_the_drawn_frame_and_the_newest_wins(recorded, net, server):
    sc, rec = recorded
    world = MemoryBus(net)
    viewer = LiveViewer(server, sc, MemoryBus(net), "t1")
    keys = Keys("t1")
    assert viewer.current_frame() is None and not viewer.draw_once(force=True)
    for k in range(0, 1000, 10):  # a burst: the viewer keeps only the newest for drawing
        world.put(keys.telemetry, telemetry_from(rec, k).encode())
    frame = viewer.current_frame()
    assert frame.t == pytest.approx(rec.robots["r1"].t[990])
    np.testing.assert_array_equal(frame.q[1], rec.robots["r2"].q[990])
    assert viewer.samples == 100
    assert viewer.draw_once(force=True)
    np.testing.assert_allclose(viewer.scene.spheres.pos[viewer.scene.s_ee.sl, :2],
                               [rec.robots[n].ee[990] for n in rec.robot_names], atol=1e-6)
    x, ys = viewer.plot_window("ee_error", 5.0)
    assert len(x) >= 2 and len(ys) == 2
    np.testing.assert_allclose(ys[0][-1], np.hypot(*(rec.robots["r1"].ee[990]
                                                     - rec.robots["r1"].ee_des[990])))
    ee, axle, pay = viewer.trace_paths()
    assert pay is None and ee[0].shape == (100, 2)  # all 100 samples: fewer than 200
    np.testing.assert_allclose(axle[0][-1], rec.robots["r1"].axle[990], atol=1e-12)
    # a sample of another scenario on the key is ignored
    other = Telemetry(tick=5, t=9.0, rtf=1.0, paused=False, robots=(), extra={})
    world.put(keys.telemetry, other.encode())
    assert viewer.current_frame() is frame
    viewer.stop()


def test_buttons_publish_control_and_events_mark_faults(recorded, net, server):
    sc, rec = recorded
    world = MemoryBus(net)
    keys = Keys("t2")
    inbox = world.subscribe(keys.control)
    viewer = LiveViewer(server, sc, MemoryBus(net), "t2")
    world.put(keys.telemetry, telemetry_from(rec, 500).encode())
    for action in ("pause", "resume", "stop"):
        viewer.send_control(action)
        _, data = inbox.recv()
        msg = Control.decode(data)
        assert msg.action == ControlAction[action.upper()] and msg.tick == 500
    world.put(keys.events, Event(tick=600, t=0.6, kind="fault",
                                 data='{"robot": "r2", "reason": "deadline"}').encode())
    world.put(keys.telemetry, telemetry_from(rec, 700).encode())
    assert viewer.current_frame().status == ["ok", "fault"]
    viewer.draw_once(force=True)
    assert "r2: deadline" in viewer._status.content
    assert not viewer.finished.is_set()
    world.put(keys.events, Event(tick=2000, t=2.0, kind="finished").encode())
    assert viewer.finished.is_set()
    viewer.stop()
    # after stop the viewer no longer listens
    world.put(keys.telemetry, telemetry_from(rec, 900).encode())
    assert viewer.samples == 2


def test_transport_telemetry_draws_the_payload_and_its_shares(net, server, tmp_path):
    sc = load_scenario(ROOT / "scenarios" / "transport" / "beam_line.yaml",
                       ["duration=1.0", "metrics.settle_time=0.5"])
    out = tmp_path / "beam"
    run(sc, out, progress=False)
    rec = load(out)
    world = MemoryBus(net)
    viewer = LiveViewer(server, sc, MemoryBus(net), "t3")
    assert viewer.has_payload and "share" in viewer._plots
    pay = rec.tracks["payload"]
    k = 800
    extra = {"payload.pose": tuple(pay.pose[k])}
    extra.update({f"pin.{n}": tuple(rec.robots[n].F_pin[k]) for n in rec.robot_names})
    world.put(Keys("t3").telemetry, telemetry_from(rec, k, extra).encode())
    fr = viewer.current_frame()
    np.testing.assert_allclose(fr.payload.anchors, pay.anchors[k].reshape(-1, 2), atol=1e-3)
    np.testing.assert_allclose(fr.payload.forces[1], -rec.robots["right"].F_pin[k])
    assert np.nansum(fr.payload.shares) == pytest.approx(1.0)
    assert viewer.draw_once(force=True)
    np.testing.assert_allclose(viewer.scene._payload.slab.position[:2], pay.pose[k, :2])
    viewer.stop()
