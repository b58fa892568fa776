"""Access control on a run's bus: every process authenticates as its own Zenoh user, and the
listener lets each put and declare only on its own keys. A peer holding robot r1's credential
cannot command robot r2, stop the run, pose as r2 or hear r2's sensors; everything on
loopback (127.0.0.1), every process of a run in its own session and none left behind."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest
from test_distributed import procs, same_bits, sets, wait_line  # noqa: F401

from fleet.recording import load as load_recording
from fleet.runtime.access import (
    BRIDGE,
    CONTROL,
    CREDENTIAL_ENV,
    SECRET_ENV,
    WORLD,
    Credential,
    Roster,
    credential,
    host_user,
    password,
    robot_user,
)
from fleet.runtime.bus import Endpoints, Keys, ZenohBus, free_tcp_port
from fleet.runtime.messages import Command, Control, ControlAction, Sensors

ROOT = Path(__file__).resolve().parents[1]
TEST4 = str(ROOT / "scenarios" / "paper" / "test4.yaml")
THREE = str(ROOT / "scenarios" / "multi" / "three_lines.yaml")
SECRET = "0123456789abcdef0123456789abcdef"


def _command(tick: int, tau=(40.0, -40.0, 20.0, 20.0)) -> bytes:
    return Command(tick, tau, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)).encode()


def test_each_user_has_its_own_password_from_the_secret(monkeypatch):
    users = [WORLD, CONTROL, BRIDGE, robot_user("r1"), robot_user("r2"), host_user("host0")]
    pws = [password(SECRET, u) for u in users]
    assert len(set(pws)) == len(users)  # knowing one user's tells nothing of another's
    assert all(len(p) == 64 and SECRET not in p for p in pws)
    assert password(SECRET, "control") == password(SECRET, "control")
    assert password(SECRET + "0", "control") != password(SECRET, "control")
    monkeypatch.delenv(CREDENTIAL_ENV, raising=False)
    monkeypatch.setenv(SECRET_ENV, SECRET)
    assert credential("robot.r1") == Credential("robot.r1", password(SECRET, "robot.r1"))
    assert credential("robot.r1", secret="") is None
    # a process given its own credential, not the secret, uses it; another user's is refused
    monkeypatch.delenv(SECRET_ENV)
    assert credential("robot.r1") is None
    monkeypatch.setenv(CREDENTIAL_ENV, Credential.of(SECRET, "robot.r1").env())
    assert credential("robot.r1") == Credential.of(SECRET, "robot.r1")
    with pytest.raises(ValueError, match="credential of Zenoh user 'robot.r1'.*'robot.r2'"):
        credential("robot.r2")
    monkeypatch.setenv(CREDENTIAL_ENV, "robot.r1")
    with pytest.raises(ValueError, match="USER:PASSWORD"):
        credential("robot.r1")


def test_the_supervisor_gives_a_controller_its_credential_and_the_world_the_secret(
        monkeypatch, tmp_path):
    from fleet.runtime.supervisor import Supervisor
    from fleet.scenario import load

    monkeypatch.setenv(SECRET_ENV, SECRET)
    sup = Supervisor(load(THREE), tmp_path, mode="lockstep")
    world = sup._env(None)
    assert world[SECRET_ENV] == SECRET and CREDENTIAL_ENV not in world
    robot = sup._env(robot_user("r2"))
    assert SECRET_ENV not in robot
    assert robot[CREDENTIAL_ENV] == f"robot.r2:{password(SECRET, 'robot.r2')}"


class _Heard:
    """The keys of the samples a subscription got; ``wait_for`` blocks on one key."""

    def __init__(self) -> None:
        self.keys: list[str] = []
        self.samples: list[tuple[str, bytes]] = []
        self.cond = threading.Condition()

    def __call__(self, key: str, data: bytes) -> None:
        with self.cond:
            self.keys.append(key)
            self.samples.append((key, data))
            self.cond.notify_all()

    def wait_for(self, key: str, timeout: float = 20.0) -> bool:
        with self.cond:
            return self.cond.wait_for(lambda: key in self.keys, timeout)


def test_the_listener_drops_what_a_user_may_not_send():
    """At the bus: a world listening on TCP with run ``acl``'s roster (robots r1, r2) and a
    peer authenticated as robot r1. Each check ends with an allowed sample sent after the
    refused ones on the same link (in order): when it has arrived, the refused ones would
    have too."""
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    keys = Keys("acl")
    world = ZenohBus(Endpoints(listen=(ep,)), secret=SECRET, user=WORLD,
                     roster=Roster("acl", ("r1", "r2")))
    buses = [world]
    try:
        at_world = _Heard()
        world.subscribe_callback("fleet/**", at_world)
        tokens: list[tuple[str, bool]] = []
        world.watch_tokens(keys.alive_all, lambda k, up: tokens.append((k, up)))
        r1 = ZenohBus(Endpoints(connect=(ep,)), secret=SECRET, user=robot_user("r1"))
        buses.append(r1)
        # what r1 may do, and what it may not
        at_r1 = _Heard()
        r1.subscribe_callback(keys.sensors("r1"), at_r1)
        r1.subscribe_callback(keys.sensors("r2"), at_r1)
        r1.subscribe_callback("fleet/**", at_r1)
        r1.queryable(keys.ready("r1"), lambda p: b"r1 ready")
        r1.queryable(keys.ready("r2"), lambda p: b"r2 ready (forged)")
        pub = r1.publisher(keys.command("r1"))
        assert pub.wait_matching(20)  # authenticated: the world's subscription reached it
        for key in (keys.command("r2"), keys.control, keys.sensors("r2"), keys.telemetry,
                    keys.host_command("host0"), "fleet/other-run/robot/r1/command"):
            r1.put(key, _command(0))
        r1.put(keys.control, Control(0, ControlAction.STOP).encode())
        handles = [r1.declare_token(keys.alive("r2")), r1.declare_token(keys.alive("r1"))]
        pub.put(_command(0))
        assert at_world.wait_for(keys.command("r1"))
        assert at_world.keys == [keys.command("r1")]
        assert world.query(keys.ready("r1"), timeout=5) == [b"r1 ready"]
        assert world.query(keys.ready("r2"), timeout=2) == []
        # the forged token was declared before r1's own: when r1's is there, it would be too
        # (the token callbacks run apart from the samples': wait for it, however loaded)
        deadline = time.monotonic() + 20
        while (keys.alive("r1"), True) not in tokens and time.monotonic() < deadline:
            time.sleep(0.01)
        assert tokens == [(keys.alive("r1"), True)]
        # r1 hears its own sensors and nothing else of the run
        sensors = Sensors(0, 0.0, (0.0,) * 7, (0.0,) * 4, (0.0,) * 2).encode()
        for key in (keys.sensors("r2"), keys.telemetry, keys.events):
            world.put(key, sensors)
        world.put(keys.sensors("r1"), sensors)
        assert at_r1.wait_for(keys.sensors("r1"))
        # (its own puts come back to its own subscribers: only the world's samples count)
        assert {k for k, d in at_r1.samples if d == sensors} == {keys.sensors("r1")}
        # the operator may stop the run; the bridge only listens
        handles.append(world.declare_token(keys.world_alive))
        control = ZenohBus(Endpoints(connect=(ep,)), secret=SECRET, user=CONTROL)
        bridge = ZenohBus(Endpoints(connect=(ep,)), secret=SECRET, user=BRIDGE)
        buses += [control, bridge]
        at_bridge = _Heard()
        bridge.subscribe_callback(keys.telemetry, at_bridge)
        bridge.put(keys.control, b"bridge")
        bridge.put(keys.command("r1"), b"bridge")
        world_seen = threading.Event()  # the world answered what the bridge sent after those
        bridge.watch_tokens(keys.world_alive, lambda k, up: world_seen.set())
        assert world_seen.wait(20)
        assert control.publisher(keys.control).wait_matching(20)
        control.put(keys.control, b"control")
        assert at_world.wait_for(keys.control)
        peers = [k for k, d in at_world.samples if d != sensors]
        assert peers == [keys.command("r1"), keys.control]
        world.put(keys.telemetry, b"t")
        assert at_bridge.wait_for(keys.telemetry)
        # a user the roster does not name, and r1 with a wrong password, are refused
        strangers = [ZenohBus(Endpoints(connect=(ep,)), secret=SECRET, user=robot_user("r3")),
                     ZenohBus(Endpoints(connect=(ep,)), secret="guessed",
                              user=robot_user("r1"))]
        buses += strangers
        assert not any(s.publisher(keys.command("r1")).wait_matching(1.5) for s in strangers)
    finally:
        for bus in reversed(buses):
            bus.close()


def test_a_peer_with_r1_s_credential_cannot_command_r2_or_stop_the_run(procs, tmp_path):  # noqa: F811
    """A whole lockstep run of three robots listening on TCP, and a rogue peer that
    authenticates as robot r1's controller: it follows the run on r1's sensors and, at every
    tick, sends r2 a valid command of that tick (large torques), stops the run and declares
    r2's liveliness token. None of it reaches the world: the run finishes without a fault or
    a bad message and records what the in-process run records, bit for bit."""
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    run_id = "aclrun"
    keys = Keys(run_id)
    ref = procs.run("run", THREE, "--headless", "-q", "--mode", "inprocess", "--out",
                    str(tmp_path / "ref"), *sets(0.5))
    assert ref.returncode == 0, ref.stderr
    secret = procs.env[SECRET_ENV]
    rogue: ZenohBus | None = None
    sent = [0]

    def on_sensors(key: str, data: bytes) -> None:
        if data[:1] != bytes([Sensors.TAG]):
            return
        tick = Sensors.decode(data).tick
        assert rogue is not None
        rogue.put(keys.command("r2"), _command(tick))
        rogue.put(keys.control, Control(tick, ControlAction.STOP).encode())
        sent[0] += 1

    try:
        # r3 is started by hand once the rogue is in, so the run starts with the rogue there
        p = procs.start("run", THREE, "--headless", "-q", "--mode", "lockstep", "--out",
                        str(tmp_path / "run"), "--run-id", run_id, "--listen", ep,
                        "--external", "r3", *sets(0.5))
        wait_line(p.stderr, "waiting for robot r3")
        rogue = ZenohBus(Endpoints(connect=(ep,)), secret=secret, user=robot_user("r1"))
        rogue.subscribe_callback(keys.sensors("r1"), on_sensors)
        token = rogue.declare_token(keys.alive("r2"))
        assert rogue.publisher(keys.command("r1")).wait_matching(60)  # in, authenticated
        r3 = procs.start("robot", THREE, "--name", "r3", "--run-id", run_id, "--connect", ep,
                         *sets(0.5))
        _, err = p.communicate(timeout=120)
        token.undeclare()
        assert r3.wait(30) == 0
    finally:
        if rogue is not None:
            rogue.close()
    assert p.returncode == 0, err
    assert sent[0] > 100  # it was in the run, hearing r1's sensors, all along
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["complete"] and summary["faults"] == [] and summary["bad_messages"] == {}
    assert sorted(summary["robots_joined"]) == ["r1", "r2", "r3"]
    same_bits(load_recording(tmp_path / "run"), load_recording(tmp_path / "ref"))


def test_a_separate_controller_joins_with_only_the_printed_credential(procs, tmp_path):  # noqa: F811
    """``fleet run --external`` prints the robot's own credential; a controller given only
    that (no run secret) joins, one given another robot's is refused before it connects."""
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    world = procs.start("run", TEST4, "--headless", "-q", "--mode", "lockstep", "--out",
                        str(tmp_path / "run"), "--external", "wmm", "--run-id", "aclext",
                        "--listen", ep, *sets(0.5))
    hint = wait_line(world.stderr, "waiting for robot wmm")
    line = wait_line(world.stderr, "fleet robot")
    assert hint and SECRET_ENV not in line and procs.env[SECRET_ENV] not in line
    cred = line.split()[0].split("=", 1)[1]
    assert cred.startswith("robot.wmm:")
    env = {k: v for k, v in procs.env.items() if k != SECRET_ENV}
    robot_args = ("robot", TEST4, "--name", "wmm", "--run-id", "aclext", "--connect", ep,
                  *sets(0.5))
    procs.env = {**env, CREDENTIAL_ENV: "robot.other:" + cred.split(":", 1)[1]}
    wrong = procs.run(*robot_args, timeout=60)
    assert wrong.returncode == 2 and "credential of Zenoh user 'robot.other'" in wrong.stderr
    procs.env = {**env, CREDENTIAL_ENV: cred}
    robot = procs.start(*robot_args)
    _, err = world.communicate(timeout=120)
    assert world.returncode == 0, err
    _, rerr = robot.communicate(timeout=30)
    assert robot.returncode == 0, rerr
