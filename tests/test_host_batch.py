"""A controller host's robots computed as one batch (fleet.runtime.host_process.HostBatch)
answer what each robot's own :class:`~fleet.runtime.serving.Answer` would, bit for bit: over
the closed loop of the in-process world (robots on lines, and three carrying a payload), with
a controller that raises inside the batch, and through the host's serve loop, which takes the
batch on a regular tick and each robot's own answer on any other."""

from __future__ import annotations

from pathlib import Path

import pytest

from fleet.runtime import host_process
from fleet.runtime.host_process import BATCH_FROM, HostBatch, serve
from fleet.runtime.messages import Command, Sensors, Shutdown, pack_batch, unpack_batch
from fleet.runtime.serving import Answer
from fleet.scenario import load
from fleet.sim.runner import build_nodes
from fleet.sim.status import CommandStatus
from fleet.sim.world import World

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "scenarios" / "multi" / "three_lines.yaml"
TRIANGLE = ROOT / "scenarios" / "transport" / "triangle_arc.yaml"
TICKS = 300
SHORT = ["duration=0.5", "metrics.settle_time=0.1"]


def sensors(world: World, tick: int) -> list[tuple[int, bytes]]:
    """Every robot's Sensors of the world's current (noiseless) state, as a host gets them."""
    truth = world.true_state()
    return [(i, Sensors.pack(tick, truth.t, truth.q[i], truth.zd[i], f.measured))
            for i, f in enumerate(truth.forces)]


def step(world: World, names: list[str], out: list[tuple[int, bytes]]) -> None:
    taus = {}
    for i, msg in out:
        fields = Command.unpack_fields(msg)
        taus[names[i]] = fields[1]
    world.advance(taus)


def host(sc, batched: bool):
    names = [r.name for r in sc.robots]
    built = build_nodes(sc)
    nodes = [built[n] for n in names]
    answers = [Answer(node, name) for node, name in zip(nodes, names)]
    batch = HostBatch.of(nodes, names, ["wmm"] * len(names), answers, least=1) \
        if batched else None
    return names, answers, batch


@pytest.mark.parametrize("path", [THREE, TRIANGLE])
def test_the_batch_answers_each_robot_s_own_command_bit_for_bit(path):
    sc = load(path, SHORT)
    names, own, _ = host(sc, batched=False)
    _, answers, batch = host(sc, batched=True)
    assert batch is not None
    world = World(sc)
    for k in range(TICKS):
        items = sensors(world, k)
        expected = [(i, own[i](msg)) for i, msg in items]
        got = batch(items)
        assert got == expected, f"tick {k}"
        step(world, names, got)
    assert world.tick == TICKS


def test_a_controller_raising_in_the_batch_answers_error_as_its_own_answer_does(capsys):
    sc = load(THREE, SHORT)
    names, own, _ = host(sc, batched=False)
    _, answers, batch = host(sc, batched=True)
    assert batch is not None
    bad = 1

    class Raising:  # the robot's plan, raising from t = 0.1 s on
        def __init__(self, plan):
            self.plan = plan

        def reference(self, t):
            if t >= 0.1:
                raise ValueError("boom")
            return self.plan.reference(t)

    # the same failure in both
    for node in (own[bad].node, answers[bad].node):
        node.plan = Raising(node.plan)
    batch.link._refs = None  # every reference through the nodes' own (patched) plans
    world = World(sc)
    failed_at = None
    for k in range(TICKS):
        items = sensors(world, k)
        expected = [(i, own[i](msg)) for i, msg in items]
        got = batch(items)
        if got is None:  # a robot failed before: every robot its own answer, as serve does
            got = [(i, answers[i](msg)) for i, msg in items]
        assert got == expected, f"tick {k}"
        status = Command.unpack_fields(got[bad][1])[-1]
        if status == int(CommandStatus.ERROR) and failed_at is None:
            failed_at = k
        step(world, names, [(i, m) if i != bad else (i, expected[i][1]) for i, m in got])
    assert failed_at == round(0.1 / sc.time.control_period)
    assert answers[bad].failed and own[bad].failed
    err = capsys.readouterr().err
    assert err.count("boom") == 2  # once from each, the same line


class _Inbox:
    def __init__(self, messages):
        self._it = iter(messages)

    def recv(self):
        return "sensors", next(self._it)


class _Pub:
    def __init__(self):
        self.sent: list[bytes] = []

    def put(self, data):
        self.sent.append(bytes(data))


def test_serve_takes_the_batch_on_regular_ticks_only(monkeypatch):
    sc = load(THREE, SHORT)
    names, own, _ = host(sc, batched=False)
    built = build_nodes(sc)
    nodes = [built[n] for n in names]
    calls: list[bool] = []
    call = HostBatch.__call__

    def spy(self, items):
        out = call(self, items)
        calls.append(out is not None)
        return out

    monkeypatch.setattr(HostBatch, "__call__", spy)
    monkeypatch.setattr(host_process, "BATCH_FROM", 3)
    world = World(sc)
    first = sensors(world, 0)
    partial = pack_batch(first[:2])  # robot 3 not asked (faulted): each robot's own answer
    messages = [pack_batch(first), partial, Shutdown(1, "finished").encode()]
    pub = _Pub()
    assert serve(nodes, names, _Inbox(messages), pub) == 0
    assert calls == [True, False]
    full = unpack_batch(pub.sent[0], 1, 3)
    assert full == [(i, own[i](m)) for i, m in first]
    assert [i for i, _ in unpack_batch(pub.sent[1], 1, 3)] == [0, 1]


def test_a_mixed_host_or_a_patched_node_is_served_robot_by_robot():
    sc = load(THREE, SHORT)
    names, answers, _ = host(sc, batched=False)
    nodes = [a.node for a in answers]
    assert HostBatch.of(nodes, names, ["wmm"] * 3, answers, least=3) is not None
    assert HostBatch.of(nodes, names, ["wmm"] * 3, answers) is None  # fewer than BATCH_FROM
    assert BATCH_FROM > 3
    assert HostBatch.of(nodes, names, ["wmm", "omni", "wmm"], answers, least=1) is None
    nodes[0].command = nodes[0].command  # an instance's own command: a test's wrapper
    assert HostBatch.of(nodes, names, ["wmm"] * 3, answers, least=1) is None


def sixteen(duration: float):
    """16 robots on parallel lines, each on its own sine (bench/runtime.py's fleet)."""
    from fleet.scenario import from_dict

    gains = {"kv": 10, "kp": 25, "kf": 10, "k2": 5, "xi": 2, "kpv": 4, "kpw": 8, "k5": 0,
             "k6": 0}
    robots = [{"name": f"r{i + 1}", "controller": {"gains": dict(gains)},
               "task": {"ee": {"kind": "sine", "start": [0.0, 2.0 * i], "speed": 1.0,
                               "amplitude": 0.25 - 0.02 * i, "wavenumber": 1.0 + 0.1 * i},
                        "base": {"kind": "line", "start": [0.0, 2.0 * i],
                                 "velocity": [1.0, 0.0]}}} for i in range(16)]
    return from_dict({"name": "sixteen", "duration": duration,
                      "time": {"physics_dt": 0.001, "control_period": 0.001, "deadline": 30,
                               "controllers": "grouped", "hosts": 2},
                      "metrics": {"settle_time": duration / 2}, "robots": robots})


def test_two_hosts_of_eight_batched_record_what_in_process_records(tmp_path):
    """Over Zenoh: the world's host wire and each host's batch (8 robots a host, at
    BATCH_FROM) on every tick, the recording the same bits as in process."""
    import tempfile

    from golden.digests import digest

    from fleet.recording import load as load_recording
    from fleet.runtime.supervisor import run_distributed
    from fleet.sim.runner import run

    assert BATCH_FROM <= 8
    sc = sixteen(0.3)
    res = run_distributed(sc, tmp_path / "lockstep", mode="lockstep", progress=False)
    assert res.exit_code == 0 and not res.summary["faults"]
    with tempfile.TemporaryDirectory() as d:
        run(sc, d, progress=False)
        want = digest(load_recording(d))
    got = digest(load_recording(tmp_path / "lockstep"))
    assert got == want
