"""Cooperative transport: the payload world against physics, and the force-sharing strategies
against each other on the same task."""

from __future__ import annotations

import copy
import math
from pathlib import Path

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
    floor). The recorded twist is centred on its tick (half the step's friction impulse taken
    back: test_the_recorded_twist_is_the_poses_rate_at_its_tick); the momentum balance holds
    for the twist the step leaves, which the recording gives back exactly."""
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
    left = pay.vel - 0.5 * T * pay.friction / np.array([m, m, I])  # the step's end
    dv = np.diff(left, axis=0) / T
    total = pay.pin_wrench[1:] + pay.friction[1:] + pay.contact[1:]
    scale = np.abs(total).max()
    np.testing.assert_allclose(m * dv[:, :2], total[:, :2], rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(I * dv[:, 2], total[:, 2], rtol=0, atol=1e-9 * scale)
    assert np.abs(pay.contact[:, :2]).max() > 1.0  # it did hit the block
    assert np.abs(pay.friction[:, :2]).max() > 10.0  # and slid on the floor


def passive_beam(duration: float, damping: float) -> World:
    """The beam's world with no damping but the pins' (``damping``, N s/m) and no friction, its
    payload pushed (0.3, -0.2) m/s and 0.4 rad/s, for runs at zero torques."""
    d = beam(duration=duration)
    for r in d["robots"]:
        r["params"] = {"c_R": 0.0, "c_L": 0.0, "c1": 0.0, "c2": 0.0}
        r["pin"] = {"stiffness": 5.0e4, "damping": damping}
        r["strategy"] = {"kind": "motion"}
    d["plan"] = {"kind": "hold", "pose": [0.0, 0.0, 0.0]}
    world = World(from_dict(d))
    pw = world.payload
    pw.body.velocity = (0.3, -0.2)
    pw.body.angular_velocity = 0.4
    pw.sync()
    world.coupling._reset()  # the kept pin forces at the new velocities
    return world


def test_passive_system_energy_bounded(tmp_path):
    """No damping anywhere, no friction, zero torques, the payload pushed: robots + payload +
    pin springs keep their energy (kick-drift-kick of the pin impulses is symplectic)."""
    world = passive_beam(10.0, 0.0)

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


PIN_K = 5.0e4  # N/m, the pins' default stiffness
KP, KF = 100.0, 0.2  # the beam's gains


def test_strategies_differ_where_the_robots_disagree(tmp_path):
    """A 1 cm grasp error of the left robot (its anchor at -0.71 m, believed at -0.70) while
    the beam cruises (no friction, no acceleration): the internal force each strategy leaves,
    against its statics. Two equal and opposite pin forces ``f`` along the beam have the
    internal norm ``sqrt(2) f``.

    - motion: each end-effector holds its believed anchor (the decoupling law cancels the
      measured force), so the two pins in series take the whole 1 cm: ``f = k 0.01 / 2``
      (250 N, 354 N internal), the dampers carrying nothing (both ends of a pin move together;
      :func:`test_a_damper_whose_ends_move_together_carries_nothing`).
    - equal_share: at rest on the cruise ``k_p e + k_f (F_d + F) = 0``: each end-effector is a
      ``k_p / k_f = 500 N/m`` spring on its target, in series with its pin: ``f = 0.01 /
      (2 (k_f / k_p + 1 / k))`` (2.475 N, 3.50 N internal).
    - leader/follower: the follower's admittance ``damping xd = F`` at 0.3 m/s drags with
      ``2 x 0.3 = 0.6 N`` that the leader pulls (0.85 N internal); the grasp error is the
      follower's, which follows no plan.
    """
    late = slice(2000, None)
    d = beam(**GRASP_ERROR)
    for r in d["robots"]:
        r["strategy"] = {"kind": "motion"}
    _, _, mo = run_metrics(tmp_path, d, "motion")
    _, _, eq = strategy_run(tmp_path, {"kind": "equal_share"}, {"kind": "equal_share"}, "eq")
    # the follower (rear) drags with its admittance damping: a tension D v along the beam
    _, _, lf = strategy_run(tmp_path, {"kind": "leader_follower", "role": "follower",
                                       "damping": 2.0},
                            {"kind": "leader_follower", "role": "leader"}, "lf")
    gap = 0.01
    want = {"motion": PIN_K * gap / 2, "equal_share": gap / (2 * (KF / KP + 1 / PIN_K)),
            "leader_follower": 2.0 * 0.3}
    for name, tm in (("motion", mo), ("equal_share", eq), ("leader_follower", lf)):
        i_rms = float(np.sqrt(np.mean(tm.internal_norm[late] ** 2)))
        assert i_rms == pytest.approx(math.sqrt(2) * want[name], rel=2e-3), name
        # squeezed (motion, equal_share: the beam is 1 cm longer than the grasp) or stretched
        sign = -1.0 if name == "leader_follower" else 1.0
        assert (sign * tm.internal[late, 0, 0] > 0).all()
        assert (sign * tm.internal[late, 1, 0] < 0).all()


@pytest.mark.parametrize("damping", [0.0, 100.0, 200.0])
def test_a_damper_whose_ends_move_together_carries_nothing(tmp_path, damping):
    """The 1 cm grasp error under motion control (each end-effector held on its believed
    anchor while the beam cruises): whatever the pins' damping, each pin carries its spring's
    ``k 0.01 / 2`` = 250 N. (Evaluated on the velocities the drift leaves, before the second
    half kick, the damper would act on that half kick: 258 N at 100 N s/m, 266 N at 200.)"""
    d = beam(**GRASP_ERROR)
    for r in d["robots"]:
        r["strategy"] = {"kind": "motion"}
        r["pin"] = {"stiffness": PIN_K, "damping": damping}
    _, _, tm = run_metrics(tmp_path, d, "motion")
    late = tm.t >= 3.0  # the cruise's slow settling within 0.05 %
    per_pin = np.abs(tm.internal[late, :, 0])
    np.testing.assert_allclose(per_pin, PIN_K * 0.01 / 2, rtol=1e-3)


def test_damped_pins_dissipate_what_their_dampers_take(tmp_path):
    """No damping but the pins' (100 N s/m), no friction, zero torques, the payload pushed:
    the energy of robots, payload and pin springs falls by the integral of the dampers' power
    ``c |v_anchor - v_ee|^2`` (trapezoid over the ticks), within the 0.5 % that the undamped
    system's energy wanders (:func:`test_passive_system_energy_bounded`)."""
    world = passive_beam(3.0, 100.0)
    pw = world.payload

    def energy_and_power() -> tuple[float, float]:
        e, power, ees = pw.kinetic_energy(), 0.0, []
        bank = world.bank
        for pl, q, zd, (_, va), pin in zip(bank.plants, bank.q, bank.zd, pw.anchors(),
                                           pw.pins):
            e += pl.dyn.kinetic_energy(q, zd)
            ee, vee = pl.ee_state(q, zd)
            ees.append(ee)
            power += pin.damping * ((va[0] - vee[0]) ** 2 + (va[1] - vee[1]) ** 2)
        return e + pw.pin_energy(ees), power

    e0, p0 = energy_and_power()
    zero = {n: (0.0, 0.0, 0.0, 0.0) for n in world.names}
    taken, worst = 0.0, 0.0
    for _ in range(world.n_ticks):
        world.advance(zero)
        e, p = energy_and_power()
        taken += 0.5 * (p0 + p) * world.control_period
        p0 = p
        worst = max(worst, abs((e0 - e) - taken) / e0)
    assert taken > 0.2 * e0  # the dampers did work
    assert worst < 5e-3, worst


def test_squeeze_tracks_its_internal_force_setpoint(tmp_path):
    """The setpoint (20 N) less what the pins' compliance takes: each end-effector yields as a
    ``k_p / k_f`` spring in series with its pin, so ``f = F_d / (1 + k_p / (k_f k))``: 1 %
    below the setpoint here (the docs' "within 1 %")."""
    d = beam(duration=5.0)
    for r in d["robots"]:
        r["strategy"] = {"kind": "squeeze", "internal_force": 20.0, "ramp": 2.0}
    _, _, tm = run_metrics(tmp_path, d)
    steady = tm.t > 3.0
    want = 20.0 / (1 + KP / (KF * PIN_K))
    np.testing.assert_allclose(tm.internal_norm[steady], want, rtol=1e-3)
    assert np.abs(tm.internal_norm[steady] / 20.0 - 1).max() <= 0.01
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


# ------------------------------------------------------------------ statics of the coupled friction
def _sideways(anchors, shape, mass, com=None, strategy="motion"):
    """Robots behind the payload (y < 0) at ``anchors`` push it along +y at 0.2 m/s on equal
    stiff pins, mu 0.3."""
    robots = [{"name": f"r{i}", "slot": [ax, -0.75, math.pi / 2], "anchor": [ax, ay],
               "strategy": {"kind": strategy},
               "controller": {"gains": {"kv": 20, "kp": 100, "kf": 0.2}}}
              for i, (ax, ay) in enumerate(anchors)]
    payload = {"shape": shape, "mass": mass, "friction": {"mu": 0.3}}
    if com is not None:
        payload["com"] = com
    return {"name": "sideways", "duration": 5.0, "metrics": {"settle_time": 3.0},
            "payload": payload, "robots": robots,
            "plan": {"kind": "line", "start": [0.0, 0.0, 0.0], "velocity": [0.0, 0.2],
                     "ramp": 1.0}}


def _predicted_shares(sc) -> np.ndarray:
    """The minimum-norm distribution G+ w of the wrench w that balances the floor friction of
    a pure translation along +y: mu m g against it, through the centre of mass (a body resting
    on a rigid floor presses it with its weight's resultant there, whatever its shape),
    independent of the simulation."""
    body = sc.setup.payload
    com = np.array(body.center_of_mass())
    F = 0.3 * body.mass * 9.81
    w = np.array([0.0, F, 0.0])  # the pins balance -F y at the centre of mass: no moment
    rel = np.array([r.pin.anchor for r in sc.setup.robots]) - com
    from robot.sharing import distribute

    f = distribute(rel, w)
    mag = np.linalg.norm(f, axis=1)
    return mag / mag.sum()


@pytest.mark.parametrize("case", ["beam", "polygon", "trapezoid", "L"])
@pytest.mark.parametrize("strategy", ["motion", "equal_share"])
def test_pushed_at_constant_velocity_the_load_shares_are_the_minimum_norm_ones(tmp_path, case,
                                                                               strategy):
    """A beam pushed sideways by three robots at unequal spacing, and an asymmetric polygon, a
    trapezoid and an L with their centres of mass off their centroids: the shares are those of
    G+ w within 0.005 (two independent Coulomb laws, the spin part acting as stiction, gave
    equal shares and no heading error; a uniform pressure off the centre of mass, a moment
    about it that a body resting on the floor cannot feel)."""
    if case == "beam":
        d = _sideways([(-0.8, -0.1), (-0.3, -0.1), (0.8, -0.1)],
                      {"kind": "box", "size": [2.0, 0.2]}, 12.0, strategy=strategy)
    elif case == "polygon":
        d = _sideways([(-0.6, -0.2), (0.1, -0.25), (0.7, -0.2)],
                      {"kind": "polygon", "vertices": [[-0.8, -0.3], [0.9, -0.3], [0.5, 0.6],
                                                       [-0.6, 0.4]]}, 10.0, com=[0.15, 0.05],
                      strategy=strategy)
    elif case == "trapezoid":  # its centre of mass far off the centroid: part of it lifts off
        d = _sideways([(-0.8, -0.2), (0.2, -0.2), (1.1, -0.2)],
                      {"kind": "polygon", "vertices": [[-1.2, -0.25], [1.4, -0.25], [0.9, 0.6],
                                                       [-0.7, 0.6]]}, 12.0, com=[0.6, -0.05],
                      strategy=strategy)
    else:  # an L with its centre of mass off the area centroid
        d = _sideways([(-0.6, -0.25), (0.0, -0.25), (0.6, -0.25)],
                      {"kind": "compound", "pieces": [
                          [[-0.8, -0.3], [0.8, -0.3], [0.8, 0.0], [-0.8, 0.0]],
                          [[0.4, 0.0], [0.8, 0.0], [0.8, 0.7], [0.4, 0.7]]]}, 10.0,
                      com=[0.3, 0.05], strategy=strategy)
    sc = from_dict(d)
    _, _, tm = run_metrics(tmp_path, d)
    late = tm.t > 3.5
    got = np.nanmean(tm.load_share[late], axis=0)
    want = _predicted_shares(sc)
    np.testing.assert_allclose(got, want, atol=0.005)
    assert np.ptp(want) > 0.03  # unequal: what the test is about


def test_a_robot_with_a_wrong_belief_of_its_own_alone_shows_a_force_error(tmp_path):
    """Robot 'right' alone believes the beam weighs 15 kg (10 kg) and the floor mu 0.3 (0.2):
    its desired force departs from the true distribution; the others' do not, bit for bit."""
    d = beam(duration=3.0)
    d["payload"]["friction"] = {"mu": 0.2}
    d["robots"].append({"name": "middle", "slot": [-0.2, -0.55, 0.0], "anchor": [0.0, 0.0],
                        "strategy": {"kind": "equal_share"},
                        "controller": {"gains": {"kv": 20, "kp": 100, "kf": 0.2}}})
    _, rec_true, _ = run_metrics(tmp_path, d, "true")
    d["robots"][1]["belief"] = {"mass": 15.0, "mu": 0.3}
    sc = from_dict(d)
    assert sc.setup.robots[1].context.belief.mass == 15.0
    assert sc.setup.robots[0].context.belief.mass == 10.0 == sc.setup.robots[2].context.belief.mass
    _, rec, _ = run_metrics(tmp_path, d, "wrong")
    for name in ("left", "middle"):
        assert np.array_equal(rec.robots[name].F_des, rec_true.robots[name].F_des)
    err = np.linalg.norm(rec.robots["right"].F_des - rec_true.robots["right"].F_des, axis=1)
    # during the cruise it asks for its share of 0.3 instead of 0.2 of m g (1.5 x 3 = 4.5)
    late = rec.robots["right"].t > 2.0
    share = np.linalg.norm(rec_true.robots["right"].F_des[late], axis=1)
    np.testing.assert_allclose(err[late], 1.25 * share, rtol=0.02)
    # the resolved beliefs are in the recording's view data
    beliefs = rec.view["beliefs"]
    assert beliefs["right"]["mass"] == 15.0 and beliefs["left"]["mass"] == 10.0
    assert beliefs["left"]["com"] == [0.0, 0.0] and beliefs["right"]["mu"] == 0.3


def test_the_robots_believe_the_true_centre_of_mass_where_the_scenario_says_nothing():
    d = beam()
    d["payload"]["com"] = [0.2, 0.05]
    sc = from_dict(d)
    assert all(r.context.belief.com == (0.2, 0.05) for r in sc.setup.robots)
    d["payload"]["belief"] = {"com": [0.0, 0.0]}
    d["robots"][0]["belief"] = {"com": [0.1, 0.0], "anchor": [-0.69, 0.0]}
    sc = from_dict(d)
    assert sc.setup.robots[0].context.belief.com == (0.1, 0.0)
    assert sc.setup.robots[1].context.belief.com == (0.0, 0.0)
    assert sc.setup.robots[0].context.anchor == (-0.69, 0.0)
    assert sc.setup.robots[1].context.anchors[0] == (-0.7, 0.0)  # the others go by the shared


def test_a_passive_payload_slides_to_rest_with_no_robots(tmp_path):
    """The passive disc scenario: recorded, summarised and drawn without robots; it stops."""
    from fleet.output.report import make_report
    from fleet.scenario import load

    sc = load(Path(__file__).parents[1] / "scenarios" / "transport" / "passive_disc.yaml")
    res = run(sc, tmp_path, progress=False)
    assert res.complete and res.summary["ticks"] == 1000 and res.summary["duration_s"] > 0.99
    pay = load_recording(tmp_path).tracks["payload"]
    np.testing.assert_allclose(pay.vel[0], [1.0, 0.0, 4.0], atol=0.01)
    assert np.all(pay.vel[-1] == 0.0)
    names = {f.name for f in make_report(tmp_path)}
    assert names == {"payload_path.png", "payload_friction.png", "payload_tracking.png"}


@pytest.mark.parametrize("plan", ["line", "arc"])
def test_the_recorded_twist_is_the_poses_rate_at_its_tick(tmp_path, plan):
    """The payload's recorded velocity and spin are those of the pose at the same tick (the
    centred difference of the recorded poses): on a steady tow the spin is 0 while the heading
    is constant (it read -5e-4 rad/s, the twist between the half steps, before)."""
    d = beam(duration=4.0, plan__velocity=[0.3, 0.0])
    d["payload"]["friction"] = {"mu": 0.3}
    if plan == "arc":
        d["plan"] = {"kind": "arc", "center": [0.0, 3.0], "radius": 3.0,
                     "start_angle": -math.pi / 2, "angular_speed": 0.1, "rotate": True}
    _, rec, _ = run_metrics(tmp_path, d)
    pay = rec.tracks["payload"]
    t, th, com = pay.t, pay.pose[:, 2], pay.com
    steady = slice(2500, len(t) - 2)
    rate_th = (th[2:] - th[:-2]) / (t[2:] - t[:-2])
    rate_com = (com[2:] - com[:-2]) / (t[2:, None] - t[:-2, None])
    v = pay.vel[1:-1]
    # the centred difference is the rate to O(h^2): on the arc (a = v^2 / r) 1e-7 m/s
    tol = 1e-9 if plan == "line" else 2e-7
    np.testing.assert_allclose(v[steady, :2], rate_com[steady], rtol=0, atol=tol)
    np.testing.assert_allclose(v[steady, 2], rate_th[steady], rtol=0, atol=tol)
