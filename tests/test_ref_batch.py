"""The references in array form (robot.ref_batch) against each robot's own: every row bit for
bit the node's packed reference, for every end-effector and base path kind of a task plan and
every built-in strategy with an array form over every payload plan kind, before, during and
after the plans' ramps and ends; the others (a follower, a strategy that talks, a plugin's)
left to the per-robot function, chosen automatically."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from fleet.sim.batch import BatchLink
from fleet.sim.node import RobotNode, TransportNode
from robot.kernel import REF_SIZE
from robot.plan import TaskPlan
from robot.pose_path import ArcPose, HoldPose, LinePose, PosePath, WaypointsPose
from robot.ref_batch import ReferenceBatch, batchable
from robot.sharing import PayloadBelief, SharingContext, Strategy
from robot.strategies.equal_share import EqualShare
from robot.strategies.leader_follower import LeaderFollower
from robot.strategies.motion import Motion
from robot.strategies.squeeze import Squeeze
from robot.trajectory import Circle, Hold, Line, Sine

TIMES = [-0.25, -0.0, 0.0, 1e-9, 0.001, 0.137, 0.5, 0.999, 1.0, 1.5, 2.0, 3.3, 7.77, 31.0,
         123.456]


def _bits(row) -> bytes:
    return struct.pack(f"<{REF_SIZE}d", *row)


def _paths(i: int) -> list:
    """A path of every kind, varied with ``i`` (negative speeds, zero velocity, a vertical
    line, ints where a scenario may give ints)."""
    return [
        Hold(point=(0.3 * i, -1), heading=0.1 * i),
        Line(start=(0.0, 2.0 * i), velocity=(1.0 - 0.3 * i, 0.0)),
        Line(start=(1, -2), velocity=(0.0, -0.4 - 0.1 * i)),
        Line(start=(0.5, 0.5), velocity=(0, 0)),
        Line(start=(0.5, 0.5), velocity=(-0.7, 0)),
        Sine(start=(0.1 * i, 1.0), speed=1.0 - 0.15 * i, amplitude=0.25 + 0.01 * i,
             wavenumber=1.3 + 0.2 * i, phase=0.3 * i),
        Sine(start=(0.0, 0.0), speed=0.0, amplitude=0.2),
        Circle(center=(1.0, -0.5 * i), radius=0.5 + 0.1 * i, angular_velocity=0.7 - 0.5 * i,
               phase=0.2 * i),
    ]


def _plan_fleet() -> list[TaskPlan]:
    plans = []
    for i in range(3):
        ps = _paths(i)
        for ee in ps:
            for base in ps:
                plans.append(TaskPlan(ee, base, (0.5 * i - 1.0, 2)))
    return plans


# every group over arrays, or over lists (as a few robots are)
FORMS = {"arrays": {"plans_from": 1, "arrays_from": 1},
         "lists": {"plans_from": 1, "arrays_from": 10**9}}


def _compare(sources, packers, state=None, form="arrays") -> ReferenceBatch:
    n = len(sources)
    batch = ReferenceBatch(sources, **FORMS[form])
    ref = np.full((n, REF_SIZE), np.nan)
    for t in TIMES:
        batch.fill(t, ref)
        for i in range(n):
            if i in batch.generic:
                continue
            args = state[i] if state is not None else (None, None, None)
            want = packers[i](t, *args)
            assert _bits(ref[i].tolist()) == _bits(want), (i, t, ref[i].tolist(), want)
    return batch


def test_every_task_plan_kind_gives_the_per_robot_reference_bits():
    plans = _plan_fleet()
    nodes = [RobotNode(f"r{i}", None, p) for i, p in enumerate(plans)]  # type: ignore[arg-type]
    batch = _compare(plans, [n.packed_reference for n in nodes])
    assert batch.generic == [] and batch.batched == len(plans)
    assert len(batch.groups) > 1  # several kinds: rows picked out of the array


def test_one_plan_alone_and_a_plugin_path_left_to_the_robot():
    class Custom(Line):  # a plugin's kind: its own sample
        def sample(self, t):
            return (t, 0.0), (1.0, 0.0), (0.0, 0.0)

    plans = [TaskPlan(Sine(start=(0.0, 0.0)), Line(start=(0.0, 0.0), velocity=(1.0, 0.0))),
             TaskPlan(Custom(start=(0.0, 0.0), velocity=(1.0, 0.0)), Hold(point=(0.0, 0.0))),
             TaskPlan(Hold(point=(1.0, 1.0)), Custom(start=(0.0, 0.0), velocity=(1.0, 0.0)))]
    assert [batchable(p) for p in plans] == [True, False, False]
    nodes = [RobotNode(f"r{i}", None, p) for i, p in enumerate(plans)]  # type: ignore[arg-type]
    batch = _compare(plans, [n.packed_reference for n in nodes])
    assert batch.generic == [1, 2]
    assert ReferenceBatch(plans).generic == [0, 1, 2]  # one plan of its kind: its own call


BELIEFS = [PayloadBelief(mass=12.0, inertia=1.5),
           PayloadBelief(mass=20.0, inertia=2.0, com=(0.05, -0.02), mu=0.15,
                         support=(((0.6, 0.4), (-0.6, 0.4), (-0.6, -0.4), (0.6, -0.4)),
                                  (0.25, 0.25, 0.25, 0.25))),
           PayloadBelief(mass=8.0, inertia=0.7, viscous=3.0, mu=0.1,
                         support=(((0.0, 0.0),), (1.0,)))]

PLANS: list[PosePath] = [
    HoldPose(pose=(1.0, -2.0, 0.6)),
    LinePose(start=(0.0, 0.0, 0.2), velocity=(0.3, -0.1), angular_velocity=0.05, ramp=1.0),
    LinePose(start=(0.0, 0.0, 0.0), velocity=(0.0, 0.0), ramp=0.0),
    ArcPose(center=(0.0, 1.5), radius=1.5, start_angle=-math.pi / 2, angular_speed=0.2),
    ArcPose(center=(0.0, 1.5), radius=1.5, start_angle=0.3, angular_speed=-0.25,
            heading=0.4, rotate=False, ramp=2.0),
    WaypointsPose(poses=((0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (4.0, 0.8, 0.3), (6.0, 1.2, 0.0)),
                  max_speed=0.3, max_turn_rate=0.2),
]

ANCHORS = ((0.5, 0.35), (0.5, -0.35), (-0.5, 0.35), (-0.5, -0.35), (0.0, 0.6))
SLOTS = ((0.284, 0.8, 0.0), (0.284, -0.8, 0.0), (-0.716, 0.8, math.pi), (-0.716, -0.8, 0.1),
         (0.0, 1.3, -math.pi / 2))


def _strategies(plan: PosePath, belief: PayloadBelief, kinds) -> list[Strategy]:
    out = []
    for i, kind in enumerate(kinds):
        ctx = SharingContext(i, plan, belief, ANCHORS, SLOTS[i])
        out.append(kind.bind(ctx))
    return out


def _transport_nodes(strategies):
    class _Ctl:  # the end-effector as the controller's model places it (not read here)
        @staticmethod
        def ee_state(q, zd):
            return (q[0], q[1]), (zd[0], zd[1])

    return [TransportNode(f"r{i}", _Ctl(), s) for i, s in enumerate(strategies)]  # type: ignore[arg-type]


KINDS = {
    "equal_share": [EqualShare()] * 5,
    "motion": [Motion()] * 5,
    "squeeze": [Squeeze(internal_force=20.0, ramp=2.0)] * 5,
    "mixed": [EqualShare(), Squeeze(internal_force=15.0, ramp=1.0), Motion(),
              LeaderFollower(role="leader"), Squeeze(internal_force=5.0, ramp=0.0)],
    "with a follower": [LeaderFollower(role="leader"), LeaderFollower(role="follower"),
                        EqualShare(), Motion(), Squeeze()],
}


@pytest.mark.parametrize("form", list(FORMS))
@pytest.mark.parametrize("kinds", list(KINDS), ids=list(KINDS))
@pytest.mark.parametrize("plan", PLANS, ids=[type(p).__name__ + str(i)
                                             for i, p in enumerate(PLANS)])
@pytest.mark.parametrize("belief", range(len(BELIEFS)))
def test_every_built_in_strategy_gives_the_per_robot_reference_bits(kinds, plan, belief, form):
    strategies = _strategies(plan, BELIEFS[belief], KINDS[kinds])
    nodes = _transport_nodes(strategies)
    state = [((0.1 * i, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0), (0.01 * i, -0.02, 0.0, 0.0), (0.0, 0.0))
             for i in range(len(nodes))]
    batch = _compare(strategies, [n.packed_reference for n in nodes], state, form)
    followers = [i for i, s in enumerate(strategies)
                 if isinstance(s, LeaderFollower) and s.role == "follower"]
    assert batch.generic == followers


@pytest.mark.parametrize("form", list(FORMS))
def test_beliefs_of_their_own_and_two_plans_in_one_fleet(form):
    """Robots that believe different payloads, over two plans: grouped by plan, the wrench
    once per belief."""
    strategies = []
    for i in range(5):
        plan = PLANS[1] if i % 2 else PLANS[3]
        ctx = SharingContext(i, plan, BELIEFS[i % 3], ANCHORS, SLOTS[i])
        strategies.append((Squeeze() if i == 3 else EqualShare()).bind(ctx))
    nodes = _transport_nodes(strategies)
    state = [((0.0,) * 7, (0.0,) * 4, (0.0, 0.0))] * 5
    batch = _compare(strategies, [n.packed_reference for n in nodes], state, form)
    assert batch.generic == [] and len(batch.groups) == 2


def test_what_has_no_array_form_goes_robot_by_robot():
    plan = PLANS[1]
    patched = EqualShare().bind(SharingContext(0, plan, BELIEFS[0], ANCHORS, SLOTS[0]))
    patched.desired_force = lambda t: (1.0, 2.0)  # type: ignore[method-assign]

    class Plugin(Motion):
        pass

    talker = EqualShare(redistribute=True)
    sources = [patched, Plugin().bind(SharingContext(1, plan, BELIEFS[0], ANCHORS, SLOTS[1])),
               LeaderFollower(role="follower").bind(
                   SharingContext(2, plan, BELIEFS[0], ANCHORS, SLOTS[2])),
               Motion().bind(SharingContext(3, plan, BELIEFS[0], ANCHORS, SLOTS[3])),
               None, object()]
    assert [batchable(s) for s in sources] == [False, False, False, True, False, False]
    assert not batchable(talker)


def _fleet_nodes():
    """A transport of four robots, mixed strategies, as the runner builds them."""
    from fleet.scenario import from_dict
    from fleet.sim.runner import build_nodes
    sc = from_dict({
        "name": "mixed", "duration": 0.2, "metrics": {"settle_time": 0.1},
        "payload": {"shape": {"kind": "box", "size": [1.2, 0.8]}, "mass": 10.0},
        "plan": {"kind": "arc", "center": [0.0, 2.0], "radius": 2.0,
                 "start_angle": -1.5707963267948966, "angular_speed": 0.2},
        "robots": [
            {"name": f"r{i}", "slot": [0.6 * sx, 0.9 * sy, 0.0], "anchor": [0.5 * sx, 0.35 * sy],
             "strategy": s}
            for i, ((sx, sy), s) in enumerate(zip(
                [(1, 1), (1, -1), (-1, 1), (-1, -1)],
                [{"kind": "equal_share"}, {"kind": "squeeze"},
                 {"kind": "leader_follower", "role": "leader"},
                 {"kind": "leader_follower", "role": "follower"}]))],
    })
    return sc, build_nodes(sc)


def test_the_batch_link_picks_the_array_form_and_the_robots_left():
    sc, nodes = _fleet_nodes()
    assert BatchLink.takes(nodes)
    link = BatchLink(nodes, list(nodes))
    assert link._refs is not None and link._refs.generic == [3]
    assert link._needs_state  # the follower reads its end-effector


@pytest.mark.parametrize("form", list(FORMS))
def test_a_mixed_transport_records_the_same_bits_batched(tmp_path, monkeypatch, form):
    import robot.ref_batch as rb
    from fleet.recording import load as load_recording
    from fleet.sim.runner import run
    from tests.golden.digests import digest
    monkeypatch.setattr(rb, "ARRAYS_FROM", FORMS[form]["arrays_from"])
    sc, _ = _fleet_nodes()
    run(sc, tmp_path / "b", progress=False, batched=True)
    run(sc, tmp_path / "g", progress=False, batched=False)
    got, want = digest(load_recording(tmp_path / "b")), digest(load_recording(tmp_path / "g"))
    assert got == want



def test_beliefs_equal_but_for_a_signed_zero_are_kept_apart():
    plan = PLANS[1]
    b0 = PayloadBelief(mass=12.0, inertia=1.5, com=(0.0, 0.0))
    b1 = PayloadBelief(mass=12.0, inertia=1.5, com=(-0.0, 0.0))
    b2 = PayloadBelief(mass=12.0, inertia=1.5, com=(0.0, 0.0))
    assert b0 == b1
    strategies = [EqualShare().bind(SharingContext(i, plan, b, ANCHORS, SLOTS[i]))
                  for i, b in enumerate((b0, b1, b2))]
    batch = ReferenceBatch(strategies)
    assert batch.groups[0].beliefs == [b0, b1]  # type: ignore[union-attr]
    assert batch.groups[0].bidx == [0, 1, 0]  # type: ignore[union-attr]


@pytest.mark.parametrize("plans_from", [1, 2])
def test_a_fleet_of_task_plans_records_the_same_bits_batched(tmp_path, monkeypatch,
                                                             plans_from):
    """Twelve robots, every end-effector path kind over line and hold bases, sampled
    together in the run's batch (or, with 2, the kinds one robot alone has robot by robot in
    it): the recording robot by robot's."""
    import robot.ref_batch as rb
    from fleet.recording import load as load_recording
    from fleet.scenario import from_dict
    from fleet.sim.runner import build_nodes, run
    from tests.golden.digests import digest
    gains = {"kv": 10, "kp": 25, "kf": 10, "k2": 5, "xi": 2, "kpv": 4, "kpw": 8, "k5": 0,
             "k6": 0}
    robots = []
    for i in range(12):
        y = 2.0 * i
        ee = [{"kind": "sine", "start": [0.0, y], "speed": 0.5 + 0.05 * i, "amplitude": 0.2,
               "wavenumber": 1.0 + 0.1 * i},
              {"kind": "line", "start": [0.0, y], "velocity": [0.4, 0.01 * i]},
              {"kind": "circle", "center": [0.0, y + 0.3], "radius": 0.3,
               "angular_velocity": 0.5, "phase": -1.5707963267948966},
              {"kind": "hold", "point": [0.6, y]}][i % 4]
        base = ({"kind": "line", "start": [0.0, y], "velocity": [0.4, 0.0]} if i % 3 else
                {"kind": "hold", "point": [0.0, y], "heading": 0.0})
        robots.append({"name": f"r{i + 1}", "controller": {"gains": gains},
                       "task": {"ee": ee, "base": base}})
    monkeypatch.setattr(rb, "PLANS_FROM", plans_from)
    sc = from_dict({"name": "plans", "duration": 0.3, "metrics": {"settle_time": 0.1},
                    "time": {"physics_dt": 0.001, "control_period": 0.001}, "robots": robots})
    nodes = build_nodes(sc)
    link = BatchLink(nodes, list(nodes))
    assert link._refs is not None
    assert len(link._refs.generic) == 4 if plans_from == 2 else link._refs.generic == []
    run(sc, tmp_path / "b", progress=False, batched=True)
    run(sc, tmp_path / "g", progress=False, batched=False)
    assert digest(load_recording(tmp_path / "b")) == digest(load_recording(tmp_path / "g"))


def test_a_belief_raising_in_the_batch_faults_as_robot_by_robot(tmp_path, monkeypatch, capfd):
    """The payload belief's wrench raising from t = 0.1 s on: the batch's array form fails,
    the robots go one by one with their state (not without it), so each robot faults with
    the belief's own error, as the general path has it, and the recordings are the same."""
    from fleet.recording import load as load_recording
    from fleet.scenario import load
    from fleet.sim.runner import run
    from robot.sharing import PayloadBelief
    from tests.golden.digests import digest

    wrench = PayloadBelief.wrench

    def raising(self, plan, t):
        if t >= 0.1:
            raise ValueError("the belief's own error")
        return wrench(self, plan, t)

    monkeypatch.setattr(PayloadBelief, "wrench", raising)
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    sc = load(root / "scenarios" / "transport" / "beam_line.yaml",
              ["duration=0.3", "metrics.settle_time=0.1"])
    run(sc, tmp_path / "b", progress=False, batched=True)
    batched_err = capfd.readouterr().err
    run(sc, tmp_path / "g", progress=False, batched=False)
    general_err = capfd.readouterr().err
    a, b = load_recording(tmp_path / "b"), load_recording(tmp_path / "g")
    faults = [e for e in a.events if e["kind"] == "fault"]
    assert faults and all(e["reason"] == "error" for e in faults)
    assert faults == [e for e in b.events if e["kind"] == "fault"]
    assert digest(a) == digest(b)
    assert "the belief's own error" in batched_err and "NoneType" not in batched_err
    assert batched_err.count("failed at tick") == general_err.count("failed at tick") > 0
