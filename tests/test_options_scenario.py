"""Scenario keys that no other test exercised (``python bench/options_audit.py``), each checked
against what its description, the docs or the physics say it does, so that a key that is
ignored or inverted fails here: the payload's shared belief and each robot's own over it, the
``estimate`` strategy's prior and its row options, ``recording.every``, and the coupling's
order of accuracy as ``time.physics_dt`` shrinks."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from fleet.recording import load as load_recording
from fleet.scenario import from_dict
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run

ROOT = Path(__file__).resolve().parents[1]
G = 9.81
GAINS = {"gains": {"kv": 20, "kp": 100, "kf": 0.2}}
BEAM = {  # tests/test_transport.py's beam, three robots, on a floor with mu 0.2
    "name": "beam",
    "duration": 0.2,
    "metrics": {"settle_time": 0.1},
    "time": {"mode": "inprocess"},
    "recording": {"scene_rate": 0},
    "payload": {"shape": {"kind": "box", "size": [1.6, 0.2]}, "mass": 10.0,
                "friction": {"mu": 0.2}},
    "plan": {"kind": "line", "start": [0.0, 0.0, 0.0], "velocity": [0.3, 0.0], "ramp": 1.0},
    "robots": [
        {"name": "left", "slot": [-0.9, -0.55, 0.0], "anchor": [-0.7, 0.0],
         "strategy": {"kind": "equal_share"}, "controller": GAINS},
        {"name": "middle", "slot": [-0.2, -0.55, 0.0], "anchor": [0.0, 0.0],
         "strategy": {"kind": "equal_share"}, "controller": GAINS},
        {"name": "right", "slot": [0.5, -0.55, 0.0], "anchor": [0.7, 0.0],
         "strategy": {"kind": "equal_share"}, "controller": GAINS},
    ],
}


def beam(**top) -> dict:
    d = copy.deepcopy(BEAM)
    d.update(copy.deepcopy(top))
    return d


# ------------------------------------------------------------------ beliefs
def with_beliefs(plan: dict | None = None) -> dict:
    """payload.belief for everyone; 'middle' alone believes another mass, 'right' another
    inertia (docs/transport.md: key by key, robots[i].belief, else payload.belief, else the
    truth)."""
    d = beam()
    if plan is not None:
        d["plan"] = plan
    d["payload"]["belief"] = {"mass": 12.0, "mu": 0.3, "inertia": 2.5}
    d["robots"][1]["belief"] = {"mass": 15.0}
    d["robots"][2]["belief"] = {"inertia": 4.0}
    return d


def test_each_robot_believes_its_own_keys_then_the_shared_ones_then_the_truth():
    truth = from_dict(beam()).setup
    box_inertia = 10.0 * (1.6**2 + 0.2**2) / 12  # a uniform 1.6 m x 0.2 m box of 10 kg
    for r in truth.robots:
        b = r.context.belief
        assert (b.mass, b.mu) == (10.0, 0.2) and b.inertia == pytest.approx(box_inertia)
    s = from_dict(with_beliefs()).setup
    got = {r.name: (r.context.belief.mass, r.context.belief.mu, r.context.belief.inertia)
           for r in s.robots}
    assert got == {"left": (12.0, 0.3, 2.5), "middle": (15.0, 0.3, 2.5),
                   "right": (12.0, 0.3, 4.0)}
    assert (s.belief.mass, s.belief.mu, s.belief.inertia) == (12.0, 0.3, 2.5)  # the shared one
    assert s.payload.mass == 10.0  # the truth is the truth


def test_the_believed_mass_and_friction_give_the_wrench_newton_and_coulomb_say():
    """On the line plan: in the ramp (t = 0.5 s, a = 0.3 m/s x 1.5 /s) the net force is
    m a + mu m g, in the cruise (t = 3 s) mu m g alone, each robot with the mass and mu it
    believes."""
    s = from_dict(with_beliefs()).setup
    for r in s.robots:
        b = r.context.belief
        for t, a in ((0.5, 0.3 * 1.5), (3.0, 0.0)):
            fx, fy, tz = b.wrench(r.context.plan, t)
            assert fx == pytest.approx(b.mass * a + b.mu * b.mass * G, rel=1e-9)
            assert fy == pytest.approx(0.0, abs=1e-9) and tz == pytest.approx(0.0, abs=1e-9)


def test_the_believed_inertia_gives_the_moment_of_the_planned_turn():
    """On an arc that turns the payload: the moment differs between two robots of the same mass
    and friction belief by their inertias' difference times the planned angular
    acceleration (omega / T x 6u(1 - u) in the ramp)."""
    omega, ramp, t = 0.2, 1.0, 0.5
    plan = {"kind": "arc", "center": [0.0, 2.0], "radius": 2.0, "start_angle": -math.pi / 2,
            "angular_speed": omega, "ramp": ramp}
    s = from_dict(with_beliefs(plan)).setup
    left, right = s.robots[0].context, s.robots[2].context
    u = t / ramp
    alpha = omega / ramp * 6 * u * (1 - u)
    dz = right.belief.wrench(right.plan, t)[2] - left.belief.wrench(left.plan, t)[2]
    assert dz == pytest.approx((4.0 - 2.5) * alpha, rel=1e-9)


def test_the_shared_belief_changes_every_robot_s_desired_force_in_a_run(tmp_path):
    """In the cruise the equal_share robots ask for their share of the friction they believe:
    mu m g of 0.3 x 12 kg instead of 0.2 x 10 kg is 1.8 times the force, for every robot."""
    d = beam(duration=1.5, metrics={"settle_time": 1.0})
    run(from_dict(d), tmp_path / "truth", progress=False)
    d["payload"]["belief"] = {"mass": 12.0, "mu": 0.3}
    run(from_dict(d), tmp_path / "belief", progress=False)
    a, b = load_recording(tmp_path / "truth"), load_recording(tmp_path / "belief")
    for name in a.robot_names:
        late = a.robots[name].t > 1.3
        f0 = np.linalg.norm(a.robots[name].F_des[late], axis=1)
        f1 = np.linalg.norm(b.robots[name].F_des[late], axis=1)
        np.testing.assert_allclose(f1 / f0, 1.8, rtol=0.03)


# ------------------------------------------------------------------ the estimate strategy
ESTIMATE = ROOT / "scenarios" / "transport" / "decentralized" / "estimate.yaml"
PRIOR_MASS, TRUE_MASS, TRUE_COM_X = 10.0, 15.0, 0.08  # estimate.yaml: told 10 kg, centred


def estimates(tmp_path: Path, name: str, *overrides: str) -> np.ndarray:
    """The first robot's estimates (mass, com_x, com_y, inertia, team) at every tick of a 2 s
    run in process."""
    out = tmp_path / name
    run(load_scenario(ESTIMATE, ["duration=2.0", "metrics.settle_time=1.0", *overrides]), out,
        progress=False)
    rec = load_recording(out)
    assert rec.view["estimates"]["front_left"][:4] == ["mass", "com_x", "com_y", "inertia"]
    return np.asarray(rec.robots["front_left"].belief)


@pytest.fixture(scope="module")
def free(tmp_path_factory) -> np.ndarray:
    """The estimates with the scenario's own options: they reach the truth in 2 s."""
    b = estimates(tmp_path_factory.mktemp("estimate"), "free")
    assert abs(b[-1, 0] - TRUE_MASS) < 0.05 * TRUE_MASS and abs(b[-1, 1] - TRUE_COM_X) < 0.01
    return b


def test_a_tight_mass_prior_holds_the_mass_at_the_prior(free, tmp_path):
    b = estimates(tmp_path, "mass", "robots.*.strategy.mass_std=0.01")
    assert abs(b[-1, 0] - PRIOR_MASS) < 0.1  # 10 g of prior against the 5 kg the data say
    assert abs(free[-1, 0] - PRIOR_MASS) > 4.0


def test_a_tight_com_prior_holds_the_centre_of_mass_but_not_the_mass(free, tmp_path):
    b = estimates(tmp_path, "com", "robots.*.strategy.com_std=0.001")
    assert np.hypot(b[-1, 1], b[-1, 2]) < 1e-3
    assert abs(b[-1, 0] - TRUE_MASS) < 0.05 * TRUE_MASS  # the mass is free as before


def test_a_tight_inertia_prior_holds_the_inertia_about_the_anchors_centroid(free, tmp_path):
    """The prior is on the inertia about the anchors' centroid (the box's middle), 1.7 kg m^2
    as told: held there, the estimate about the estimated centre of mass c is 1.7 - m |c|^2
    (parallel axes)."""
    b = estimates(tmp_path, "inertia", "robots.*.strategy.inertia_std=0.001")
    m, cx, cy, inertia = b[-1, :4]
    assert inertia == pytest.approx(1.7 - m * (cx * cx + cy * cy), abs=2e-3)
    fm, fx, fy, fi = free[-1, :4]
    assert abs(fi - (1.7 - fm * (fx * fx + fy * fy))) > 0.1  # free, the data move it


def test_a_large_force_noise_leaves_the_estimates_at_the_prior(free, tmp_path):
    b = estimates(tmp_path, "noise", "robots.*.strategy.force_noise=1000")
    assert abs(b[-1, 0] - PRIOR_MASS) < 0.1 and np.hypot(b[-1, 1], b[-1, 2]) < 1e-3


def test_rows_need_the_footprint_to_slide_faster_than_v_min(free, tmp_path):
    """Nothing slides at 50 m/s: no row is ever taken and nothing is estimated (NaN), where the
    default 0.02 m/s estimates from the first second on."""
    b = estimates(tmp_path, "vmin", "robots.*.strategy.v_min=50")
    assert np.isnan(b[:, :4]).all()
    assert np.isfinite(free[len(free) // 2:, :4]).all()


# ------------------------------------------------------------------ recording.every
def test_recording_every_n_th_tick_records_those_ticks_of_the_same_run(tmp_path):
    run(from_dict(beam()), tmp_path / "all", progress=False)
    d = beam()
    d["recording"]["every"] = 3
    run(from_dict(d), tmp_path / "third", progress=False)
    a, b = load_recording(tmp_path / "all"), load_recording(tmp_path / "third")
    assert a.ticks == 200
    for name in a.robot_names:
        ra, rb = a.robots[name], b.robots[name]
        assert np.array_equal(rb.t, ra.t[::3])
        for key in ra.keys():
            np.testing.assert_array_equal(rb[key], ra[key][::3], err_msg=key)
    pa, pb = a.tracks["payload"], b.tracks["payload"]
    np.testing.assert_array_equal(pb.pose, pa.pose[::3])


# ------------------------------------------------------------------ order of accuracy
def final_state(tmp_path: Path, h: float, mu: float, damping: float | None) -> np.ndarray:
    """The payload's pose and twist, every robot's joints, rates and pin force at the end of
    0.2 s at physics step ``h`` (the control period 1 ms throughout)."""
    d = beam()
    d["time"] = {"physics_dt": h, "control_period": 0.001, "mode": "inprocess"}
    d["payload"]["friction"] = {"mu": mu}
    if damping is not None:
        for r in d["robots"]:
            r["pin"] = {"damping": damping}
    out = tmp_path / f"h{h:g}-{mu:g}-{damping}"
    run(from_dict(d), out, progress=False)
    rec = load_recording(out)
    p = rec.tracks["payload"]
    parts = [p.pose[-1], p.vel[-1]]
    for name in rec.robot_names:
        r = rec.robots[name]
        parts += [r.q[-1], r.zd[-1], r.F_pin[-1]]
    return np.concatenate([np.ravel(x) for x in parts])


def observed_orders(tmp_path: Path, mu: float, damping: float | None) -> list[float]:
    """log2 of the error ratio between h and h/2, at h = 1 ms and 0.5 ms, the errors against
    h/16 (max norm)."""
    ref = final_state(tmp_path, 0.001 / 16, mu, damping)
    errs = [np.max(np.abs(final_state(tmp_path, 0.001 / k, mu, damping) - ref))
            for k in (1, 2, 4)]
    assert errs[-1] > 1e-12  # a difference to measure, above rounding
    return [math.log2(a / b) for a, b in zip(errs, errs[1:], strict=False)]


@pytest.mark.parametrize("damping", [0.0, None], ids=["undamped", "damped"])
def test_the_coupling_is_second_order_in_the_physics_step_without_floor_friction(
        tmp_path, damping):
    """Kick-drift-kick of the pin impulses around the robots' RK4 and pymunk's step (Strang
    splitting, payload/world.py) is second order: halving h quarters the error, with the
    control period and so the torques' schedule fixed. Undamped pins: 2.05 and 2.08 measured;
    the scenario's damped pins (their damper on the velocities the second half kick leaves,
    docs/transport.md): 2.6 and 2.4. A first-order scheme (a pin force held through the
    step, or the damper on the drift's velocities) gives about 1."""
    orders = observed_orders(tmp_path, 0.0, damping)
    assert all(1.8 < p < 3.0 for p in orders), orders


def test_with_floor_friction_the_coupling_is_at_least_first_order_in_the_physics_step(
        tmp_path):
    """Floor friction is a bounded impulse once per step before the drift (it can stop the
    payload, never reverse it), not a symmetric split, and Coulomb's law is not smooth: no
    second order is claimed. Measured on this beam at mu 0.2: 1.94 and 1.73 (two robots, 1.17
    and 1.22). At least first order is what must hold."""
    orders = observed_orders(tmp_path, 0.2, None)
    assert all(p > 0.8 for p in orders), orders
