"""Mixed fleets (issue 27, step 4): two WMMs and one omnidirectional robot (``kind: omni``)
carry one box (``scenarios/transport/mixed_team.yaml``). In process it reaches its goal with
small errors; lockstep over Zenoh, one process per robot or every robot in one host, records
the same bits; every built-in strategy runs the team (they see the end-effector, not the kind);
the recording reads back with each robot's own sizes and labels and draws the omni base with
its four wheels; a robot kind that is not registered is a clear error of the scenario; its WMMs
stepped and their laws computed as one batch record the general path's bits."""

from __future__ import annotations

import subprocess
import sys
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fleet.recording import differences
from fleet.recording import load as load_recording
from fleet.recording.export import columns, robot_kinds
from fleet.recording.scene import Sample, SceneEncoder
from fleet.runtime import messages as m
from fleet.runtime.serving import Answer
from fleet.runtime.supervisor import run_distributed
from fleet.scenario import ScenarioError, from_dict, load, loads
from fleet.sim.runner import build_nodes, run
from fleet.sim.scene_setup import scene_setup
from robot.body import BodyParams, poses
from robot.kind import KINDS
from robot.sharing import STRATEGIES

ROOT = Path(__file__).resolve().parents[1]
MIXED = str(ROOT / "scenarios" / "transport" / "mixed_team.yaml")
SHORT = ["duration=1.0", "metrics.settle_time=0.5", "time.deadline=30"]

# every built-in strategy on the mixed team, with the settings its kind needs
STRATEGY_SETS = {
    "adaptive": ["robots.*.strategy={kind: adaptive}"],
    "amplify": ["payload.friction={mu: 0.0, viscous: 60.0}",
                "robots.front.strategy={kind: amplify, role: leader}",
                "robots.omni.strategy={kind: amplify, role: leader}",
                "robots.rear.strategy={kind: amplify, role: follower, law: viscous, "
                "gain: 10.0}"],
    "equal_share": ["robots.*.strategy={kind: equal_share}"],
    "estimate": ["comms={graph: all}", "robots.*.strategy={kind: estimate}"],
    "leader_follower": ["robots.front.strategy={kind: leader_follower, role: leader}",
                        "robots.rear.strategy={kind: leader_follower, role: follower, "
                        "mass: 2.0, damping: 2.0}",
                        "robots.omni.strategy={kind: leader_follower, role: follower, "
                        "mass: 2.0, damping: 2.0}"],
    "motion": ["robots.*.strategy={kind: motion}"],
    "squeeze": ["robots.*.strategy={kind: squeeze}"],
}


@pytest.fixture(scope="module")
def inproc(tmp_path_factory):
    """The mixed team in process, 3 s: its scenario, recording and run folder."""
    d = tmp_path_factory.mktemp("mixed")
    sc = load(MIXED, ["duration=3.0", "metrics.settle_time=1.5"])
    res = run(sc, d, progress=False)
    assert res.outcome == "finished" and res.summary["faults"] == []
    return sc, load_recording(d), d


def _pin_gaps(rec) -> dict[str, float]:
    """Every robot's largest distance (m) between its end-effector and its anchor."""
    pay = rec.tracks["payload"]
    anchors = pay.anchors.reshape(len(pay), -1, 2)
    return {n: float(np.hypot(*(rec.robots[n].ee - anchors[:, i]).T).max())
            for i, n in enumerate(rec.robot_names)}


def test_the_mixed_team_carries_its_box_to_the_plan_in_process(inproc):
    sc, rec, _ = inproc
    assert [r.kind for r in sc.robots] == ["wmm", "wmm", "omni"]
    pay = rec.tracks["payload"]
    # the box follows its planned pose (0.9 m along x in 3 s), held at every anchor
    err = np.hypot(*(pay.pose[:, :2] - pay.pose_des[:, :2]).T)
    assert err.max() < 1e-3 and pay.pose[-1, 0] > 0.6
    assert np.abs(pay.pose[:, 2] - pay.pose_des[:, 2]).max() < 1e-3
    assert max(_pin_gaps(rec).values()) < 5e-3
    for n in rec.robot_names:
        tr = rec.robots[n]
        assert np.hypot(*(tr.ee - tr.ee_des).T).max() < 1e-3  # the impedance task
        assert np.hypot(*(tr.axle - tr.axle_des).T)[-1] < 0.05  # the base on its slot
    # each robot carries about a third of the load, the omni robot too
    F = {n: np.hypot(*rec.robots[n].F_pin[-1]) for n in rec.robot_names}
    total = sum(F.values())
    assert all(0.25 < f / total < 0.42 for f in F.values()), F


def test_a_recording_of_a_mixed_fleet_reads_back_with_each_robot_s_kind(inproc):
    sc, rec, _ = inproc
    for n, kind in (("rear", KINDS["wmm"]), ("omni", KINDS["omni"])):
        tr = rec.robots[n]
        assert tr.q.shape[1:] == (kind.n_q,) and tr.zd.shape[1:] == (kind.n_z,)
        assert tr.tau.shape[1:] == (kind.n_u,)
    kinds = robot_kinds(rec.scenario)
    assert kinds == {"rear": KINDS["wmm"], "front": KINDS["wmm"], "omni": KINDS["omni"]}
    cols = columns(rec.robots["omni"], kind=kinds["omni"])
    assert "q.theta_2[rad]" in cols and "zd.x_cdot[m/s]" in cols and "tau.rr[N m]" in cols
    assert "q.theta_R[rad]" in columns(rec.robots["rear"], kind=kinds["rear"])
    # the resolved scenario names the kind only where it is not the default, and reloads
    robots = rec.scenario["robots"]
    assert [r.get("kind") for r in robots] == [None, None, "omni"]
    assert "kind" not in load(ROOT / "scenarios/transport/beam_tow.yaml").to_dict()["robots"][0]


def test_the_views_draw_each_robot_from_its_kind(inproc):
    sc, rec, _ = inproc
    setup = scene_setup(sc)
    enc = SceneEncoder(setup)
    assert enc._frames[0] == ("rear/base", "rear/wheel_right", "rear/wheel_left",
                              "rear/link1", "rear/link2", "rear/ee")
    assert enc._frames[2][1:5] == ("omni/wheel_fl", "omni/wheel_fr", "omni/wheel_rl",
                                   "omni/wheel_rr")
    static = dict(enc.static())["/scene/robots"]
    assert b"omni/wheel_rr" in static and b"rear/wheel_left" in static
    # the drawing's end-effector and base reference point are the plant's, for every kind
    k = len(rec.robots["omni"]) // 2
    rows = [rec.robots[n].q[k] for n in rec.robot_names]
    for body in (setup.body, BodyParams.from_params(
            [dict(r.get("params") or {}, **({"kind": r["kind"]} if "kind" in r else {}))
             for r in rec.scenario["robots"]])):
        p = poses(rows, body)
        for i, n in enumerate(rec.robot_names):
            np.testing.assert_allclose(p.ee[i], rec.robots[n].ee[k], atol=1e-12)
            np.testing.assert_allclose(p.axle[i], rec.robots[n].axle[k], atol=1e-12)
        omni = p.wheels[p.wheel_robot == 2]
        a, b = KINDS["omni"].params_class().a, KINDS["omni"].params_class().b
        assert omni.shape == (4, 2)
        np.testing.assert_allclose(np.hypot(*(omni - p.centre[2]).T), np.hypot(a, b))
    # /tf: a transform for every frame of every robot (the omni's four wheels), none short
    tf = enc.frames(Sample(t=0.0, q=rows, force=np.zeros((3, 2))))
    assert tf.count(b"omni/wheel_") == 4 and tf.count(b"rear/wheel_") == 2


def test_each_kind_has_its_codec_and_the_join_says_the_kind():
    omni, wmm = m.codec("omni"), m.codec("wmm")
    assert wmm.sensors is m.Sensors and wmm.command is m.Command  # the WMM's bytes unchanged
    assert omni.sensors_size == wmm.sensors_size - 8 * (7 + 4 - 5 - 5)
    assert omni.command_size == wmm.command_size + 8 * 2
    data = omni.sensors.pack(3, 0.5, (1.0, 2.0, 3.0, 4.0, 5.0), (0.1,) * 5, (0.0, -1.0))
    assert omni.sensors.unpack_fields(data) == (3, 0.5, (1.0, 2.0, 3.0, 4.0, 5.0),
                                                (0.1,) * 5, (0.0, -1.0))

    class Node:  # answers with the omni's six torques
        def command(self, t, q, zd, F, extra=b""):
            from fleet.sim.node import NodeOutput

            assert len(q) == 5 and len(zd) == 5
            return NodeOutput((1.0, 2.0, 3.0, 4.0, 5.0, 6.0), False, (0.0, 0.0), (0.0, 0.0),
                              (0.0, 0.0), (0.0, 0.0))

    out = Answer(Node(), "omni", "omni")(data)
    assert out is not None and omni.command.unpack_fields(out)[1] == (1.0, 2.0, 3.0, 4.0,
                                                                      5.0, 6.0)
    assert Answer(Node(), "omni", "wmm")(data) is None  # a WMM's codec refuses it
    ready = m.Ready(0, m.PROTOCOL, "omni", 1, "h", "d", "", "omni")
    assert m.Ready.decode(ready.encode()).kind == "omni"
    tel = m.Telemetry(1, 0.1, 1.0, False, (m.RobotTelemetry("a", (0.0,) * 7, (0.0, 0.0), False),
                                           m.RobotTelemetry("b", (1.0,) * 5, (1.0, 1.0), True)))
    assert m.Telemetry.decode(tel.encode()) == tel


def lockstep_equals_in_process(sc: Any, tmp_path: Path) -> Any:
    """Run ``sc`` in lockstep (over Zenoh) and in process, neither with a fault, and check
    the two recordings are the same bit for bit; returns the lockstep one."""
    res = run_distributed(sc, tmp_path / "lockstep", mode="lockstep", progress=False)
    assert res.exit_code == 0 and res.summary["faults"] == []
    ref = run(sc, tmp_path / "inproc", progress=False)
    assert ref.summary["faults"] == []
    a, b = load_recording(tmp_path / "lockstep"), load_recording(tmp_path / "inproc")
    assert not differences(a, b)
    return a


@pytest.mark.parametrize("hosts", [None, 1])
def test_lockstep_of_the_mixed_team_equals_in_process_bit_for_bit(tmp_path, hosts):
    """One process per robot, or all three robots (two kinds) in one controller host."""
    more = [] if hosts is None else ["time.controllers=grouped", f"time.hosts={hosts}"]
    a = lockstep_equals_in_process(load(MIXED, SHORT + more), tmp_path)
    assert len(a.robots["omni"]) == 1000 and a.robots["omni"].tau.shape[1] == 6


def test_every_built_in_strategy_has_its_mixed_team_settings():
    assert sorted(STRATEGY_SETS) == sorted(STRATEGIES.names())


@pytest.mark.parametrize("strategy", sorted(STRATEGY_SETS))
def test_every_strategy_carries_the_box_with_the_mixed_team(tmp_path, strategy):
    sc = load(MIXED, ["duration=1.5", "metrics.settle_time=0.5", *STRATEGY_SETS[strategy]])
    res = run(sc, tmp_path, progress=False)
    assert res.outcome == "finished" and res.summary["faults"] == []
    rec = load_recording(tmp_path)
    pay = rec.tracks["payload"]
    assert np.isfinite(pay.pose).all()
    # held: every end-effector stays at its anchor, and the box near its plan (followers
    # that know no plan lag it)
    assert max(_pin_gaps(rec).values()) < 0.01
    err = np.hypot(*(pay.pose[:, :2] - pay.pose_des[:, :2]).T).max()
    assert err < (0.1 if strategy in ("leader_follower", "amplify") else 2e-3), err
    assert pay.pose[-1, 0] > 0.15  # it moved with the plan (0.26 m in 1.5 s)


def test_an_unknown_robot_kind_is_an_error_of_the_file_naming_the_known_kinds(tmp_path):
    text = Path(MIXED).read_text().replace("kind: omni", "kind: tank")
    with pytest.raises(ScenarioError) as e:
        loads(text, source="team.yaml")
    msg = str(e.value)
    assert "team.yaml:" in msg and "robots[2].kind" in msg
    assert "unknown robot kind 'tank'" in msg and "omni, wmm" in msg
    with pytest.raises(ScenarioError, match="did you mean 'omni'"):
        loads(text.replace("kind: tank", "kind: omnii"), source="team.yaml")
    # before any process starts: fleet run refuses the file in lockstep too
    refused_before_any_process(tmp_path, text, "robots[2].kind: unknown robot kind 'tank'")


def refused_before_any_process(tmp_path: Path, text: str, said: str) -> None:
    """``fleet run`` of the scenario ``text`` in lockstep exits with an error that says
    ``said``, and no run started (no recording)."""
    bad = tmp_path / "team.yaml"
    bad.write_text(text)
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "run", str(bad), "--headless", "-q",
                        "--mode", "lockstep", "--out", str(tmp_path / "out")], cwd=ROOT,
                       capture_output=True, text=True, timeout=120, start_new_session=True)
    assert r.returncode != 0 and said in r.stderr, r.stderr
    assert not (tmp_path / "out" / "recording.mcap").exists()


def test_a_robot_of_another_kind_refuses_the_wmm_s_own_keys():
    for override, key in (("robots.omni.controller.model={m_c: 30.0}",
                           "robots[2].controller.model"),
                          ("robots.omni.params={d: 0.1}", "robots[2].params.d"),
                          ("robots.omni.controller.torque_limits=[1, 1, 1, 1]",
                           "robots[2].controller.torque_limits"),
                          ("robots.omni.slot=auto", "robots[2].slot"),
                          ("faults.policy=brake", "faults.policy")):
        with pytest.raises(ScenarioError) as e:
            load(MIXED, [override])
        assert key in str(e.value), (override, str(e.value))
    # an override of a robot's kind keeps the rest of its block (slot, anchor, strategy)
    sc = load(MIXED, ["robots.omni.kind=wmm"])
    assert sc.robot("omni").kind == "wmm" and sc.robot("omni").slot == (-0.1, 0.75, 0.0)


def test_a_kind_that_is_not_wired_is_refused_by_the_scenario():
    from robot.kind import RobotKind

    KINDS.register("unwired")(type("Unwired", (RobotKind,), {"wired": False}))
    try:
        with pytest.raises(ScenarioError, match="robot kind 'unwired' cannot run in a "
                                                "scenario yet"):
            load(MIXED, ["robots.omni.kind=unwired"])
    finally:
        KINDS.unregister("unwired")


def test_the_browser_view_replays_a_mixed_recording_with_the_omni_s_four_wheels(inproc):
    from web.replay import ReplayViewer
    from web.server import start_server, stop_server

    _, rec, _ = inproc
    server = start_server(0)
    try:
        v = ReplayViewer(server, rec)
        v.seek(1.5)
        assert v.draw_once(force=True)
        scene = v.scene
        assert len(scene._wheel_r) == 2 + 2 + 4  # two WMMs' wheels and the omni's four
        k = int(np.searchsorted(rec.robots["omni"].t, 1.5, side="right")) - 1
        # the end-effector spheres and the omni's wheels where the recording puts them
        ee = scene.spheres.pos[scene.s_ee.sl, :2]
        np.testing.assert_allclose(ee, np.stack([rec.robots[n].ee[k] for n in rec.robot_names]),
                                   atol=1e-6)
        wheels = scene.wheels.pos[scene.s_wheel.sl, :2][4:]
        x, y, phi = rec.robots["omni"].q[k, :3]
        p = KINDS["omni"].params_class()
        c, s = np.cos(phi), np.sin(phi)
        want = [(x + c * dx - s * dy, y + s * dx + c * dy)
                for dx, dy in ((p.a, p.b), (p.a, -p.b), (-p.a, p.b), (-p.a, -p.b))]
        np.testing.assert_allclose(wheels, want, atol=1e-6)
    finally:
        stop_server(server)


def test_the_world_refuses_a_controller_of_another_kind_at_the_join(tmp_path):
    """The world's omni robot, a controller built as a WMM (``Ready.kind``): refused, named."""
    import threading

    from fleet.runtime.bus import MemoryBus, MemoryNetwork
    from fleet.runtime.robot_process import RobotConfig
    from fleet.runtime.robot_process import main as robot_main
    from fleet.runtime.world_process import EXIT_JOIN, WorldConfig
    from fleet.runtime.world_process import main as world_main

    sc = load(MIXED, SHORT)
    other = load(MIXED, [*SHORT, "robots.omni.kind=wmm"])
    net = MemoryNetwork()
    codes: dict[str, int] = {}
    threads = []
    for spec in sc.robots:
        cfg = RobotConfig((other if spec.name == "omni" else sc).to_dict(), spec.name, "kinds",
                          join_timeout=10)
        bus = MemoryBus(net)
        threads.append(threading.Thread(
            target=lambda cfg=cfg, bus=bus, n=spec.name: codes.__setitem__(
                n, robot_main(cfg, bus)), daemon=True))
    for th in threads:
        th.start()
    statuses: list[dict] = []
    rc = world_main(WorldConfig(sc.to_dict(), str(tmp_path / "out"), "kinds", mode="lockstep",
                                join_timeout=10, progress=False), MemoryBus(net),
                    status=statuses.append)
    for th in threads:
        th.join(10)
        assert not th.is_alive()
    assert rc == EXIT_JOIN
    (error,) = [s for s in statuses if s["event"] == "error"]
    assert "robot omni's controller" in error["message"]
    assert "runs a robot of kind wmm, this world's omni is of kind omni" in error["message"]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_the_ros2_export_names_each_robot_s_own_joints(inproc, tmp_path):
    pytest.importorskip("rosbags")
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from fleet.recording.ros2 import export as export_ros2

    _, rec, run_dir = inproc
    path = export_ros2(run_dir, tmp_path)
    got: dict[str, list] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, _, raw in r.messages():
            if conn.topic.endswith("joint_states"):
                got.setdefault(conn.topic, []).append(r.deserialize(raw, conn.msgtype))
    omni, rear = got["/robot/omni/joint_states"][7], got["/robot/rear/joint_states"][7]
    assert list(omni.name) == ["theta_1", "theta_2"]
    assert list(rear.name) == ["theta_R", "theta_L", "theta_1", "theta_2"]
    tr = rec.robots["omni"]
    k = int(np.searchsorted(tr.t, omni.header.stamp.sec + omni.header.stamp.nanosec * 1e-9
                            - 1e-9))
    np.testing.assert_array_equal(omni.position, tr.q[k, 3:5])
    np.testing.assert_array_equal(omni.velocity, tr.zd[k, 3:5])
    np.testing.assert_array_equal(omni.effort, tr.tau[k, 4:6])  # the arm's motors
    from fleet.recording.ros2 import JOINTS

    assert tuple(j[0] for j in KINDS["wmm"].joints) == JOINTS  # the WMM's, as before
    for _, kind in KINDS.items():
        for label, iq, iz, iu in kind.joints:
            assert kind.q_labels[iq] == label and iz < kind.n_z and iu < kind.n_u



# ------------------------------------------------------------------ the WMMs of a mixed fleet
# each case's settings and how many ticks the WMMs' laws are one batch (of 1000)
MIXED_RUNS = {
    "plain": ([], 1000),
    "omni_params": (["robots.omni.params={m_c: 35.0, L1: 0.6}"], 1000),
    # from the crash on, one WMM of two asked: its node alone
    "crash": (["faults={policy: hold_last, inject: [{robot: front, t: 0.5, kind: crash}]}"],
              500),
    # nodes that talk are called one by one, the WMMs' too
    "estimate": (["comms={graph: all}", "robots.*.strategy={kind: estimate}"], 0),
}


@pytest.mark.parametrize("case", sorted(MIXED_RUNS))
def test_a_mixed_fleet_batches_its_wmms_with_the_general_path_s_bits(tmp_path, monkeypatch,
                                                                     case):
    """The WMMs of the mixed team stepped in one kernel call (``RobotBank.group``) and their
    laws in one batch (``KindsLink``; both forced from two WMMs), the omni robot on its own,
    record what every robot on
    its own records (the bank robot by robot, the nodes one by one), bit for bit: with the
    omni's own params, a WMM crashing (the batch asked for one robot of two), and a strategy
    that talks (its nodes one by one)."""
    import fleet.sim.bank as bank_module
    import fleet.sim.world as world_module
    from fleet.sim.batch import BatchLink, KindsLink
    from fleet.sim.parts import build_parts
    from robot.kernel import PlantArrays

    counts = {"plants": 0, "laws": 0}
    step, laws = PlantArrays.step, BatchLink._laws

    def counted_step(self, *args):
        counts["plants"] += 1
        return step(self, *args)

    def counted_laws(self, *args):
        counts["laws"] += 1
        return laws(self, *args)

    # a batch of the team's two WMMs costs more than it saves: by default only from 16
    assert not KindsLink.takes(build_nodes(load(MIXED)))
    monkeypatch.setattr(bank_module, "GROUP_FROM", 2)
    monkeypatch.setattr(KindsLink, "FROM", 2)
    monkeypatch.setattr(PlantArrays, "step", counted_step)
    monkeypatch.setattr(BatchLink, "_laws", counted_laws)
    sets, batch_ticks = MIXED_RUNS[case]
    sc = load(MIXED, ["duration=1.0", "metrics.settle_time=0.5", *sets])
    assert KindsLink.takes(build_nodes(sc)) == (batch_ticks > 0)
    monkeypatch.setattr(world_module, "build_parts", partial(build_parts, batch=True))
    res = run(sc, tmp_path / "batched", progress=False, batched=True)
    assert res.complete or case == "crash"
    assert counts["plants"] >= 1000  # every physics step of the two WMMs in one call
    assert counts["laws"] == batch_ticks
    monkeypatch.setattr(world_module, "build_parts", partial(build_parts, batch=False))
    counts.update(plants=0, laws=0)
    ref = run(sc, tmp_path / "general", progress=False, batched=False)
    assert counts == {"plants": 0, "laws": 0}
    a, b = load_recording(tmp_path / "batched"), load_recording(tmp_path / "general")
    assert not differences(a, b)
    assert a.events == b.events and res.summary["faults"] == ref.summary["faults"]
    if case == "crash":
        assert [f["robot"] for f in res.summary["faults"]] == ["front"]


def test_a_mixed_fleet_batches_its_wmms_by_default_from_16():
    from fleet.sim.bank import GROUP_FROM, RobotBank
    from fleet.sim.batch import KindsLink

    assert GROUP_FROM == KindsLink.FROM == 16
    sc = load(MIXED)
    nodes = build_nodes(sc)
    setup = sc.setup.robots
    for n, grouped in ((15, False), (16, True)):
        fleet = {f"w{i}": nodes["rear"] for i in range(n)} | {"omni": nodes["omni"]}
        assert KindsLink.takes(fleet) == grouped
        wmm, omni = setup[0], setup[2]
        bank = RobotBank([wmm.plant(()) for _ in range(n)] + [omni.plant(())],
                         [wmm.q0] * n + [omni.q0], batch=True,
                         kinds=[wmm.robot_kind] * n + [omni.robot_kind])
        assert (bank.group is not None) == grouped and bank.arrays is None
    # a fleet of one kind: a BatchLink for all, or every node on its own
    assert not KindsLink.takes({f"w{i}": nodes["rear"] for i in range(20)})


def test_a_motor_failure_names_a_motor_of_the_robot_s_kind(tmp_path):
    """The omni robot's arm motor 1 is its fifth torque (after four wheels): the injection
    silences that one; a WMM's wheel motor R is not the omni's, refused at load naming its
    motors."""
    fail = "faults.inject=[{robot: omni, kind: motor_failure, t: 0.2, duration: 0.2, motor: '1'}]"
    sc = load(MIXED, ["duration=0.6", "metrics.settle_time=0.3", fail])
    assert run(sc, tmp_path, progress=False).complete
    rec = load_recording(tmp_path)
    omni = rec.robots["omni"]
    on = (omni.t >= 0.2 - 1e-9) & (omni.t < 0.4 - 1e-9)
    assert KINDS["omni"].u_labels[4] == "tau_1"
    assert (omni.tau[on, 4] == 0.0).all() and np.abs(omni.tau[~on, 4]).max() > 0
    assert (np.abs(omni.tau[on][:, :4]) > 0).any()  # the wheels still drive
    (ev,) = [e for e in rec.events if e["kind"] == "injected"]
    assert ev["motor"] == "1"
    with pytest.raises(ScenarioError, match=r"faults\.inject\[0\]\.motor: robot omni: a robot "
                       r"of kind omni has no motor R; its motors: fl, fr, rl, rr, 1, 2"):
        load(MIXED, [fail.replace("'1'", "R")])


def test_a_mistyped_kind_is_one_error_not_one_per_param():
    text = Path(MIXED).read_text().replace("    kind: omni\n",
                                           "    kind: omin\n    params: {a: 0.25}\n")
    with pytest.raises(ScenarioError) as e:
        loads(text, source="team.yaml")
    msg = str(e.value)
    assert "kind" in msg and "omin" in msg
    assert "params.a" not in msg and "unknown key" not in msg


def test_the_omni_s_joint_encoders_draw_one_noise_value_a_joint():
    from robot.sensors import JointEncoders

    q = (1.0, 2.0, 0.3, 0.4, -0.5)  # an omni robot's: the base pose and its two arm angles
    enc = JointEncoders(std=0.01)
    got = enc.apply(q, 0.0, np.random.default_rng(4))
    n = np.random.default_rng(4).standard_normal(2)
    assert got == (1.0, 2.0, 0.3, 0.4 + 0.01 * float(n[0]), -0.5 + 0.01 * float(n[1]))
    rng = np.random.default_rng(4)
    enc.apply(q, 0.0, rng)
    assert rng.standard_normal() == np.random.default_rng(4).standard_normal(3)[2]


def test_the_omni_s_collision_outline_is_its_params_unless_given():
    """Its footprint is the box it is drawn with (its params' length and width), written into
    the resolved scenario so that it reloads the same; a footprint given stays as given, and
    the WMMs keep theirs."""
    sc = load(MIXED, ["robots.omni.params={length: 0.9, a: 0.3, width: 0.7}"])
    omni = next(r for r in sc.setup.robots if r.name == "omni")
    assert (omni.footprint.length, omni.footprint.width) == (0.9, 0.7)
    assert KINDS["omni"].drawing(sc.robot("omni").kind_params()).box[:2] == (-0.45, 0.45)
    again = from_dict(sc.to_dict())
    assert again.robot("omni").footprint == sc.robot("omni").footprint and again == sc
    given = load(MIXED, ["robots.omni.footprint={length: 0.6, width: 0.55}"])
    assert (given.robot("omni").footprint.length, given.robot("omni").footprint.width) == \
        (0.6, 0.55)
    wmm = next(r for r in sc.robots if r.kind == "wmm")
    assert (wmm.footprint.length, wmm.footprint.width) == (0.5, 0.44)
