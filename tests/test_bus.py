"""The bus: the in-memory double behaves like Zenoh where the runtime relies on it, and Zenoh
itself on loopback (scouting off, a free port)."""

from __future__ import annotations

import threading

import pytest

from fleet.runtime.bus import (
    Endpoints,
    Keys,
    MemoryBus,
    MemoryNetwork,
    ZenohBus,
    free_tcp_port,
    key_matches,
    loopback_endpoints,
)


@pytest.mark.parametrize("expr, key, ok", [
    ("fleet/a/robot/*/command", "fleet/a/robot/r1/command", True),
    ("fleet/a/robot/*/command", "fleet/b/robot/r1/command", False),
    ("fleet/a/robot/*/command", "fleet/a/robot/r1/sensors", False),
    ("fleet/a/**", "fleet/a/robot/r1/sensors", True),
    ("fleet/a/**", "fleet/a", True),
    ("fleet/*/alive/*", "fleet/a/alive/r1", True),
    ("fleet/*/alive/*", "fleet/a/alive", False),
])
def test_key_matching(expr, key, ok):
    assert key_matches(expr, key) is ok


def test_keys_of_a_run():
    k = Keys("run-1")
    assert k.sensors("r1") == "fleet/run-1/robot/r1/sensors"
    assert key_matches(k.commands, k.command("r2"))
    assert key_matches(k.alive_all, k.alive("r2")) and not key_matches(k.alive_all,
                                                                        k.world_alive)
    assert k.robot_of(k.command("r7")) == "r7"
    with pytest.raises(ValueError, match="run id"):
        Keys("a/b")


def test_memory_bus_pub_sub_tokens_queries():
    net = MemoryNetwork()
    a, b = MemoryBus(net), MemoryBus(net)
    inbox = a.subscribe("x/*")
    pub = b.publisher("x/y")
    assert pub.wait_matching(0.1)
    assert not b.publisher("z/y").wait_matching(0.01)
    pub.put(b"1")
    assert inbox.recv() == ("x/y", b"1") and inbox.try_recv() is None
    b.put("x/z", b"2", local=True)  # local: only b's own subscribers
    assert inbox.try_recv() is None

    seen = []
    a.watch_tokens("alive/*", lambda k, alive: seen.append((k, alive)))
    b.declare_token("alive/b")
    b.queryable("ready/b", lambda p: b"ready:" + p)
    assert a.query("ready/b", b"?") == [b"ready:?"]
    b.close()  # as if its process died: its token goes away, its queryable too
    assert seen == [("alive/b", True), ("alive/b", False)]
    assert a.query("ready/b") == []


def test_memory_bus_history_reports_tokens_already_there():
    net = MemoryNetwork()
    a, b = MemoryBus(net), MemoryBus(net)
    tok = b.declare_token("alive/b")
    seen = []
    a.watch_tokens("alive/*", lambda k, alive: seen.append((k, alive)))
    tok.undeclare()
    assert seen == [("alive/b", True), ("alive/b", False)]


def test_zenoh_on_loopback_pub_sub_liveliness_query():
    listen = f"tcp/127.0.0.1:{free_tcp_port()}"
    world = ZenohBus(Endpoints(listen=(listen,)))
    robot = ZenohBus(Endpoints(connect=loopback_endpoints([listen])))
    try:
        inbox = world.subscribe("t/*/cmd")
        alive = threading.Event()
        gone = threading.Event()
        world.watch_tokens("t/alive/*",
                           lambda k, up: (alive if up else gone).set())
        robot.queryable("t/r1/ready", lambda p: b"yes")
        pub = robot.publisher("t/r1/cmd")
        assert pub.wait_matching(10)
        tok = robot.declare_token("t/alive/r1")
        assert alive.wait(10)
        assert world.query("t/r1/ready", timeout=5) == [b"yes"]
        pub.put(b"\x01\x02")
        assert inbox.recv() == ("t/r1/cmd", b"\x01\x02")
        world.put("t/r1/cmd", b"wake", local=True)
        assert inbox.recv() == ("t/r1/cmd", b"wake")
        tok.undeclare()
        assert gone.wait(10)
    finally:
        robot.close()
        world.close()


def test_a_transport_controller_s_digest_covers_what_it_knows_of_the_others():
    from pathlib import Path

    from fleet.runtime.bus import robot_digest
    from fleet.scenario import load

    beam = Path(__file__).resolve().parents[1] / "scenarios" / "transport" / "beam_line.yaml"
    base = robot_digest(load(beam), "left")
    assert robot_digest(load(beam), "left") == base
    # the other robot's anchor, the payload and the plan all enter this robot's controller
    for change in ("robots.1.anchor_belief=[0.69, 0.0]", "payload.mass=11.0",
                   "plan.velocity=[0.25, 0.0]"):
        assert robot_digest(load(beam, [change]), "left") != base, change


def test_a_robots_digest_is_the_same_of_the_loaded_and_the_reloaded_scenario():
    """The supervisor (and ``fleet robot``) digest the scenario they loaded, the world the one
    it reloads from its resolved form: a transport's slots, unset in the file, are written in
    that form, and the digests must still agree (they did not: every controller of a lockstep
    beam_three run was refused)."""
    from pathlib import Path

    from fleet.runtime.bus import robot_digests
    from fleet.scenario import from_dict, load

    beam = Path(__file__).resolve().parents[1] / "scenarios" / "transport" / "beam_three.yaml"
    sc = load(beam)
    names = [r.name for r in sc.robots]
    assert robot_digests(sc, names) == robot_digests(from_dict(sc.to_dict()), names)
