"""A closed bus: a process without the run's secret can neither read a run's sensors nor
inject commands nor stop it; a malformed message is a fault of its robot, never a crash; a
diverging run is caught in every mode."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from fleet.recording import differences, load
from fleet.runtime.bus import Endpoints, Keys, MemoryBus, MemoryNetwork, ZenohBus, free_tcp_port
from fleet.runtime.messages import Command, Control, ControlAction
from fleet.runtime.supervisor import run_distributed
from fleet.runtime.world_process import BusLink
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run

ROOT = Path(__file__).resolve().parents[1]
TEST1 = ROOT / "scenarios" / "paper" / "test1.yaml"
TEST2 = ROOT / "scenarios" / "paper" / "test2.yaml"
SETS = ["--set", "duration=3", "--set", "metrics.settle_time=1"]

_NAN2 = (float("nan"), float("nan"))


def _command(tick: int, tau=(1.0, 1.0, 1.0, 1.0)) -> bytes:
    return Command(tick, tau, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)).encode()


def test_malformed_commands_are_faults_of_their_robot_never_a_crash():
    net = MemoryNetwork()
    world, robot = MemoryBus(net), MemoryBus(net)
    keys = Keys("t1")
    names = ["a", "b", "c", "d", "e"]
    link = BusLink(world, keys, names, mode="lockstep", deadline=5.0, period=0.001)
    try:
        robot.put(keys.command("a"), b"")  # empty
        robot.put(keys.command("b"), b"\xff" * 3)  # an unknown tag
        robot.put(keys.command("c"), _command(0)[:-5])  # cut short
        robot.put(keys.command("d"), _command(7))  # a tick not sent yet
        robot.put(keys.command("e"), _command(0))
        answers, faults = link.gather(0, names)
        assert faults == {n: "bad_message" for n in "abcd"}
        assert list(answers) == ["e"] and answers["e"].tau == (1.0, 1.0, 1.0, 1.0)
        assert link.bad_by_robot == {n: 1 for n in "abcd"}
    finally:
        link.close()


def test_a_non_finite_command_is_never_applied(tmp_path):
    """A controller that answers NaN torques is faulted (bad_command) and the policy drives
    its robot: the physics stays finite."""
    from fleet.sim import runner

    sc = load_scenario(TEST1, ["duration=1", "metrics.settle_time=0"])
    nodes = runner.build_nodes(sc)
    node = nodes["wmm"]
    real = node.command
    calls = [0]

    def command(*a):
        out = real(*a)
        calls[0] += 1
        if calls[0] == 100:
            out.tau_m = (float("nan"), 0.0, 0.0, 0.0)
        return out

    node.command = command  # type: ignore[method-assign]
    orig = runner.build_nodes
    runner.build_nodes = lambda s: nodes
    try:
        res = run(sc, tmp_path / "run", progress=False)
    finally:
        runner.build_nodes = orig
    assert res.outcome == "finished"
    faults = res.summary["faults"]
    assert [(f["robot"], f["reason"]) for f in faults] == [("wmm", "bad_command")]
    rec = load(tmp_path / "run")
    assert rec.robots["wmm"].cmd_status[99] == 2
    for key in ("q", "zd", "tau"):
        assert (rec.robots["wmm"][key] == rec.robots["wmm"][key]).all()  # no NaN


def test_an_attacker_without_the_secret_cannot_read_inject_or_stop(tmp_path):
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    out = tmp_path / "run"
    env = {**os.environ, "FLEET_SECRET": "the-runs-own-secret"}
    env.pop("FLEET_DEBUG", None)
    p = subprocess.Popen(
        [sys.executable, "-m", "fleet.cli", "run", str(TEST1), "--headless", "-q", "--out",
         str(out), "--run-id", "target", "--listen", ep, *SETS],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    heard: list[str] = []
    stop = threading.Event()
    keys = Keys("target")
    attackers = [ZenohBus(Endpoints(connect=(ep,)), secret=s) for s in ("", "guessed")]
    for bus in attackers:
        # what the run publishes (their own puts come back to their own subscribers)
        bus.subscribe_callback("fleet/**", lambda k, d: None if k.endswith(
            ("/command", "/control")) else heard.append(k))

    def attack() -> None:
        tick = 0
        while not stop.is_set():
            for bus in attackers:
                for data in (_command(tick, (50.0, -50.0, 20.0, 20.0)),
                             _command(tick, (float("nan"),) * 4), b""):
                    bus.put(keys.command("wmm"), data)
                bus.put(keys.control, Control(0, ControlAction.STOP).encode())
            tick += 1
            time.sleep(0.002)

    thread = threading.Thread(target=attack, daemon=True)
    thread.start()
    try:
        _, err = p.communicate(timeout=240)
    finally:
        stop.set()
        thread.join(5)
        for bus in attackers:
            bus.close()
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 0, err
    assert heard == []  # not one sample of the run reached them
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["faults"] == [] and summary["bad_messages"] == {}
    ref = tmp_path / "ref"
    run(load_scenario(TEST1, ["duration=3", "metrics.settle_time=1"]), ref, progress=False)
    assert differences(load(out), load(ref)) == []  # nothing they sent was applied


def test_divergence_is_caught_alike_in_lockstep_and_inprocess(tmp_path):
    sc = load_scenario(TEST2, ["robots.0.controller.gains.kv=1e9", "duration=3",
                               "metrics.settle_time=1"])
    a = run(sc, tmp_path / "inprocess", progress=False)
    b = run_distributed(sc, tmp_path / "lockstep", mode="lockstep", progress=False)
    assert a.outcome == "diverged" and b.outcome == "diverged" and b.exit_code == 4
    assert b.summary["diverged"] == a.summary["diverged"]
    assert differences(load(tmp_path / "inprocess"), load(tmp_path / "lockstep")) == []
