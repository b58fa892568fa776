"""Cooperative transport: the payload world against physics, and the force-sharing strategies
against each other on the same task."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from fleet.recording import load as load_recording
from fleet.scenario import ScenarioError, from_dict
from fleet.sim.runner import build_nodes, run
from fleet.sim.world import World
from payload.metrics import transport_metrics

BEAM = {
    "name": "beam",
    "duration": 4.0,
    "metrics": {"settle_time": 1.0},
    "payload": {"shape": {"kind": "box", "size": [1.6, 0.2]}, "mass": 10.0},
    "plan": {"kind": "line", "start": [0.0, 0.0, 0.0], "velocity": [0.3, 0.0], "ramp": 1.0},
    "robots": [
        {"name": "left", "slot": [-0.9, -0.55, 0.0], "anchor": [-0.7, 0.0],
         "strategy": {"kind": "equal_share"},
         "controller": {"gains": {"kv": 20, "kp": 100, "kf": 0.2}}},
        {"name": "right", "slot": [0.5, -0.55, 0.0], "anchor": [0.7, 0.0],
         "strategy": {"kind": "equal_share"},
         "controller": {"gains": {"kv": 20, "kp": 100, "kf": 0.2}}},
    ],
}


def beam(**changes):
    d = copy.deepcopy(BEAM)
    for path, value in changes.items():
        node = d
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        node[keys[-1] if not keys[-1].isdigit() else int(keys[-1])] = value
    return d


def run_metrics(tmp_path, data, name="run"):
    res = run(from_dict(data), tmp_path / name, progress=False)
    assert res.complete
    rec = load_recording(tmp_path / name)
    return res.summary, rec, transport_metrics(rec)


def test_newton_pin_friction_and_contact_forces_balance(tmp_path):
    """Every tick: the pin, friction and contact forces on the payload sum to m dv/dt, and
    their moments to I domega/dt (the payload is pushed into a box obstacle, on a rough
    floor)."""
    d = beam(duration=3.0, plan__velocity=[0.4, 0.0])
    d["payload"]["friction"] = {"mu": 0.3}
    d["environment"] = {"obstacles": [
        {"kind": "box", "name": "block", "center": [1.4, 0.3], "size": [0.4, 0.8],
         "angle": 0.3}]}
    _, rec, _ = run_metrics(tmp_path, d)
    pay = rec.tracks["payload"]
    T = 1e-3
    m = 10.0
    I = m * (1.6**2 + 0.2**2) / 12
    dv = np.diff(pay.vel, axis=0) / T
    total = pay.pin_wrench[1:] + pay.friction[1:] + pay.contact[1:]
    scale = np.abs(total).max()
    np.testing.assert_allclose(m * dv[:, :2], total[:, :2], rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(I * dv[:, 2], total[:, 2], rtol=0, atol=1e-9 * scale)
    assert np.abs(pay.contact[:, :2]).max() > 1.0  # it did hit the block
    assert np.abs(pay.friction[:, :2]).max() > 10.0  # and slid on the floor


def test_passive_system_energy_bounded(tmp_path):
    """No damping anywhere, no friction, zero torques, the payload pushed: robots + payload +
    pin springs keep their energy (kick-drift-kick of the pin impulses is symplectic)."""
    d = beam(duration=10.0)
    for r in d["robots"]:
        r["params"] = {"c_R": 0.0, "c_L": 0.0, "c1": 0.0, "c2": 0.0}
        r["pin"] = {"stiffness": 5.0e4, "damping": 0.0}
        r["strategy"] = {"kind": "motion"}
    d["plan"] = {"kind": "hold", "pose": [0.0, 0.0, 0.0]}
    world = World(from_dict(d))
    world.payload.body.velocity = (0.3, -0.2)
    world.payload.body.angular_velocity = 0.4

    def energy():
        e = world.payload.kinetic_energy()
        ees = []
        bank = world.bank
        for pl, q, zd in zip(bank.plants, bank.q, bank.zd):
            e += pl.dyn.kinetic_energy(q, zd)
            ees.append(pl.ee_state(q, zd)[0])
        return e + world.payload.pin_energy(ees)

    e0 = energy()
    zero = {n: (0.0, 0.0, 0.0, 0.0) for n in world.names}
    worst = 0.0
    for _ in range(world.n_ticks):
        world.advance(zero)
        worst = max(worst, abs(energy() - e0) / e0)
    assert worst < 5e-3, worst
    # the system did move and exchange energy with the robots
    assert np.hypot(*world.payload.body.position) > 0.5


def test_equal_share_splits_a_symmetric_beam_in_half(tmp_path):
    s, rec, tm = run_metrics(tmp_path, beam())
    busy = np.abs(tm.forces).sum(axis=(1, 2)) > 1.0  # while accelerating
    assert busy.sum() > 300
    np.testing.assert_allclose(tm.load_share[busy], 0.5, atol=0.005)
    assert tm.internal_norm[busy].max() < 1e-3 * np.linalg.norm(tm.forces[busy], axis=2).max()
    assert s["payload"]["position_error_max"] < 1e-3


def test_shares_follow_the_true_mass_distribution(tmp_path):
    """The beam carried sideways, its centre of mass 0.2 m toward the right end, unknown to
    the robots (they feed forward half each): to accelerate without turning, the right end must
    carry 0.9/1.4 of the force, and it does."""
    d = beam(plan__velocity=[0.0, 0.3])
    d["payload"]["com"] = [0.2, 0.0]
    d["payload"]["belief"] = {"com": [0.0, 0.0]}  # the truth by default
    d["robots"][0]["slot"] = [-0.7, -0.55, math.pi / 2]
    d["robots"][1]["slot"] = [0.7, -0.55, math.pi / 2]
    _, _, tm = run_metrics(tmp_path, d)
    busy = (tm.t > 0.3) & (tm.t < 0.7)  # mid-ramp, force several newtons
    assert np.linalg.norm(tm.forces[busy], axis=2).min() > 1.0
    share_right = tm.load_share[busy, 1]
    assert abs(np.median(share_right) - 0.9 / 1.4) < 0.01, np.median(share_right)
    # what the robots believed (half each) is off by the difference: the force error
    assert np.median(tm.force_error[busy, 1]) > 0.1 * np.median(
        np.linalg.norm(tm.forces[busy, 1], axis=1))


GRASP_ERROR = {"robots__0__anchor": [-0.71, 0.0], "robots__0__anchor_belief": [-0.70, 0.0]}


def strategy_run(tmp_path, left, right, name):
    d = beam(**GRASP_ERROR)
    d["robots"][0]["strategy"] = left
    d["robots"][1]["strategy"] = right
    return run_metrics(tmp_path, d, name)


def test_strategies_differ_where_the_robots_disagree(tmp_path):
    """A 1 cm grasp error of the left robot: motion control squeezes the beam through the
    stiff pins; equal_share's force feedback yields; a compliant follower yields further."""
    late = slice(2000, None)
    _, _, mo = strategy_run(tmp_path, {"kind": "motion"}, {"kind": "motion"}, "motion")
    _, _, eq = strategy_run(tmp_path, {"kind": "equal_share"}, {"kind": "equal_share"}, "eq")
    # the follower (rear) drags with its admittance damping: a tension D v along the beam
    _, _, lf = strategy_run(tmp_path, {"kind": "leader_follower", "role": "follower",
                                       "damping": 2.0},
                            {"kind": "leader_follower", "role": "leader"}, "lf")
    i_mo = float(np.sqrt(np.mean(mo.internal_norm[late] ** 2)))
    i_eq = float(np.sqrt(np.mean(eq.internal_norm[late] ** 2)))
    i_lf = float(np.sqrt(np.mean(lf.internal_norm[late] ** 2)))
    # figures (pins 5e4 N/m, kp = 100, kf = 0.2): motion ~ 700 N; equal_share ~ 3.5 N (the
    # force feedback is a 500 N/m spring against 1 cm); leader/follower ~ 0.85 N (the drag
    # 2 N s/m x 0.3 m/s, as tension)
    assert i_mo > 100.0
    assert i_eq < i_mo / 20
    assert i_lf < i_eq / 2


def test_squeeze_tracks_its_internal_force_setpoint(tmp_path):
    d = beam(duration=5.0)
    for r in d["robots"]:
        r["strategy"] = {"kind": "squeeze", "internal_force": 20.0, "ramp": 2.0}
    _, _, tm = run_metrics(tmp_path, d)
    steady = tm.t > 3.0
    np.testing.assert_allclose(tm.internal_norm[steady], 20.0, rtol=0.05)
    # it squeezes: the forces point inward, toward the other end
    assert (tm.internal[steady, 0, 0] > 0).all() and (tm.internal[steady, 1, 0] < 0).all()


def test_follower_without_the_plan_keeps_the_payload_on_it(tmp_path):
    """The leader (front) tows; the follower knows no plan and yields to what it feels."""
    d = beam(duration=6.0)
    d["robots"][0]["strategy"] = {"kind": "leader_follower", "role": "follower"}
    d["robots"][1]["strategy"] = {"kind": "leader_follower", "role": "leader"}
    s, rec, tm = run_metrics(tmp_path, d)
    assert s["payload"]["position_error_max"] < 0.02
    assert s["payload"]["heading_error_max"] < 0.02
    assert rec.tracks["payload"].pose[-1, 0] > 1.4  # it travelled with the plan
    nodes = build_nodes(from_dict(d))
    assert nodes["left"].controller.gains.kp == 0.0  # the follower has no position goal


def _error(d) -> str:
    with pytest.raises(ScenarioError) as e:
        from_dict(d, source="t.yaml")
    return str(e.value)


def test_assembly_errors_are_clear():
    msg = _error(beam(robots__1__anchor=[2.5, 0.0]))
    assert "robots[1].anchor" in msg and "reaches only" in msg
    msg = _error(beam(robots__1__slot=[-0.7, -0.6, 0.0], robots__1__anchor=[-0.4, 0.0]))
    assert "robots[1].slot" in msg and "overlaps robot 'left'" in msg
    d = beam()
    d["environment"] = {"obstacles": [{"kind": "box", "name": "pillar", "center": [0.6, -0.55],
                                       "size": [0.3, 0.3]}]}
    msg = _error(d)
    assert "robots[1].slot" in msg and "'pillar'" in msg
    msg = _error(beam(robots__0__strategy={"kind": "equal_shares"}))
    assert "did you mean 'equal_share'" in msg
    msg = _error(beam(robots__0__task={"ee": {"kind": "hold", "point": [0, 0]},
                                       "base": {"kind": "hold", "point": [0, 0]}}))
    assert "robots[0].task" in msg and "plan sets" in msg
    d = beam()
    del d["plan"]
    assert "plan: required with a payload" in _error(d)


def test_unstable_force_gain_is_refused_with_the_numbers():
    """The paper's k_f = 10 with stiff, well-damped pins at a 1 ms control period."""
    d = beam()
    for r in d["robots"]:
        r["controller"]["gains"]["kf"] = 10.0
        r["pin"] = {"stiffness": 1.0e5, "damping": 300.0}
    msg = _error(d)
    assert "robots[0].controller.gains.kf" in msg and ">= 2" in msg and "k_f <" in msg
    # the same gains pass with a softer pin damping
    for r in d["robots"]:
        r["pin"] = {"stiffness": 1.0e5, "damping": 50.0}
    from_dict(d)


def test_collision_of_a_base_with_an_obstacle_is_an_event(tmp_path):
    d = beam(duration=3.0)
    d["environment"] = {"obstacles": [{"kind": "segment", "name": "kerb", "a": [1.2, -0.9],
                                       "b": [1.2, -0.7], "radius": 0.02}]}
    s, rec, _ = run_metrics(tmp_path, d)
    hits = [e for e in rec.events if e["kind"] == "collision"]
    assert hits and hits[0]["b"] == "kerb" and hits[0]["a"] == "right"
    assert s["collisions"] and s["collisions"][0]["a"] == "right"


def test_arc_and_waypoint_plans_run(tmp_path):
    d = beam(duration=3.0)
    d["plan"] = {"kind": "arc", "center": [0.0, 3.0], "radius": 3.0,
                 "start_angle": -math.pi / 2, "angular_speed": 0.1, "rotate": True}
    s, _, _ = run_metrics(tmp_path, d, "arc")
    assert s["payload"]["position_error_max"] < 5e-3
    d["plan"] = {"kind": "waypoints", "poses": [[0, 0, 0], [0.6, 0.1, 0.1], [1.0, 0.2, 0.2]],
                 "max_speed": 0.4, "max_turn_rate": 0.3}
    s, _, _ = run_metrics(tmp_path, d, "wp")
    assert s["payload"]["position_error_max"] < 5e-3
