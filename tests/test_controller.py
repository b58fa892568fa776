"""The redundancy-resolution controller against the dynamics it is meant to invert.

Every check uses the numpy reference model (robot.model.WMM) as the plant, so the fast scalar
forms the controller runs on are tested at the same time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robot.base_tracking import unicycle_setpoints, wheel_rate_loop, wrap_angle
from robot.controller import Gains, RedundancyController, Reference
from robot.dynamics import FastDynamics
from robot.ik import initial_q
from robot.model import WMM, WMMParams
from robot.plant import Plant, PlantState, Wall
from robot.trajectory import Line, Sine, Unicycle


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    q = rng.uniform(-np.pi, np.pi, 7)
    q[:2] = rng.uniform(-2, 2, 2)
    # keep the elbow away from the fully stretched / folded singularities
    q[6] = q[5] + rng.choice([-1, 1]) * rng.uniform(0.3, 2.8)
    return q, rng.normal(0, 1.5, 4)


def reference_projectors(m: WMM, q: np.ndarray, zd: np.ndarray):
    H, C, g = m.reduced(q, zd)
    J = m.J(q)
    Hi = np.linalg.inv(H)
    W = np.linalg.inv(J @ Hi @ J.T)
    Jbar = Hi @ J.T @ W
    Nbar = np.eye(4) - Jbar @ J
    return H, C, g, J, Hi, W, Jbar, Nbar


def test_task_acceleration_equals_u_with_measured_force():
    """Eq. 17 with the corrected Eq. 16: xddot = u exactly, whatever v and the measured F."""
    m = WMM()
    ctrl = RedundancyController(m.params)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(200):
        q, zd = random_state(rng)
        u = tuple(rng.normal(0, 5, 2))
        v = tuple(rng.normal(0, 20, 4))
        F = tuple(rng.normal(0, 30, 2))
        tm = ctrl.dyn.terms(q.tolist(), zd.tolist())
        tau = np.array(RedundancyController.decouple(tm, u, v, F))
        tau_m = np.linalg.solve(m.StE(), tau)
        zdd = m.forward_dynamics(q, zd, tau_m, F)
        xdd = m.J(q) @ zdd + m.Jdot_zdot(q, zd)
        worst = max(worst, np.abs(xdd - u).max() / (1 + np.abs(u).max()))
    assert worst < 1e-9


def test_null_space_acceleration_is_the_projected_v():
    """With tau_0 = H v inside Nbar^T: zddot = Jbar (u - Jdot zdot) + Nbar v (Eq. 12 form)."""
    m = WMM()
    ctrl = RedundancyController(m.params)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q, zd = random_state(rng)
        u, v, F = rng.normal(0, 5, 2), rng.normal(0, 20, 4), rng.normal(0, 30, 2)
        H, C, g, J, Hi, W, Jbar, Nbar = reference_projectors(m, q, zd)
        tm = ctrl.dyn.terms(q.tolist(), zd.tolist())
        tau = np.array(RedundancyController.decouple(tm, tuple(u), tuple(v), tuple(F)))
        zdd = np.linalg.solve(H, tau + J.T @ F - C @ zd - g)
        expect = Jbar @ (u - m.Jdot_zdot(q, zd)) + Nbar @ v
        np.testing.assert_allclose(zdd, expect, rtol=0, atol=1e-9 * (1 + np.abs(expect).max()))


def test_projector_identity():
    """J H^-1 Nbar^T tau0 = 0: null-space torques never accelerate the end-effector."""
    m = WMM()
    rng = np.random.default_rng(2)
    for _ in range(100):
        q, zd = random_state(rng)
        H, C, g, J, Hi, W, Jbar, Nbar = reference_projectors(m, q, zd)
        tau0 = rng.normal(0, 50, 4)
        assert np.abs(J @ Hi @ Nbar.T @ tau0).max() < 1e-10 * np.abs(tau0).max()
        # and Nbar is a projector, H^-1-orthogonal to the task space
        np.testing.assert_allclose(Nbar @ Nbar, Nbar, atol=1e-10)
        np.testing.assert_allclose(J @ Nbar, 0.0, atol=1e-10)


def _closed_loop_rhs(m: WMM, ctrl: RedundancyController, plan_ee, base, force_fn=None):
    def rhs(t, y):
        q, zd = y[:7], y[7:]
        x, v, a = plan_ee.sample(t)
        ref = Reference(x, v, a, (0.0, 0.0), base.unicycle(t))
        F = force_fn(q, zd) if force_fn else (0.0, 0.0)
        out = ctrl.compute(t, q, zd, ref, F)
        zdd = m.forward_dynamics(q, zd, np.array(out.tau_m), np.array(F))
        return np.concatenate([m.S(q) @ zd, zdd])

    return rhs


@pytest.mark.parametrize("kv,kp", [(10.0, 25.0), (40.0, 400.0)])
def test_closed_loop_error_follows_second_order_ode(kv, kp):
    """With no force, e'' + kv e' + kp e = 0 exactly: the continuous closed loop (controller
    evaluated inside the integrator) matches the analytic error to integrator precision."""
    m = WMM()
    ctrl = RedundancyController(m.params, Gains(kv=kv, kp=kp))
    ee, base = Sine((0.0, 0.0), 1.0, 0.25, 1.0), Line((0.0, 0.0), (1.0, 0.0))
    q0 = initial_q(m.params, (0.0, 0.0), 0.0, (0.05, -0.03))  # start off the path
    y0 = np.concatenate([q0, np.zeros(4)])
    T = 3.0
    ts = np.linspace(0, T, 61)
    sol = solve_ivp(_closed_loop_rhs(m, ctrl, ee, base), (0, T), y0, method="DOP853",
                    t_eval=ts, rtol=1e-11, atol=1e-12)
    assert sol.success
    # analytic solution of e'' + kv e' + kp e = 0 with e(0), e'(0) (per axis)
    e0 = np.array(ee.sample(0)[0]) - m.ee_position(q0)
    ed0 = np.array(ee.sample(0)[1]) - 0.0
    lam = np.roots([1.0, kv, kp]).astype(complex)
    l1, l2 = lam
    worst = 0.0
    for k, t in enumerate(ts):
        q = sol.y[:7, k]
        e = np.array(ee.sample(t)[0]) - m.ee_position(q)
        if abs(l1 - l2) < 1e-9:  # critically damped
            expect = (e0 + (ed0 - l1.real * e0) * t) * np.exp(l1.real * t)
        else:
            c1 = (ed0 - l2 * e0) / (l1 - l2)
            c2 = (l1 * e0 - ed0) / (l1 - l2)
            expect = (c1 * np.exp(l1 * t) + c2 * np.exp(l2 * t)).real
        worst = max(worst, np.abs(e - expect).max())
    assert worst < 1e-7, worst
    # the error did decay: the loop is not trivially on the path
    assert np.abs(e0).max() > 0.02


def test_discrete_loop_converges_to_continuous():
    """At the default 1 ms control period (torques held), the end-effector error stays within
    a small fraction of the continuous closed loop's."""
    p = WMMParams()
    ctrl = RedundancyController(p, Gains())
    plant = Plant(p)
    ee, base = Sine((0.0, 0.0), 1.0, 0.25, 1.0), Line((0.0, 0.0), (1.0, 0.0))
    s = PlantState.at_rest(initial_q(p, (0.0, 0.0), 0.0, (0.0, 0.0)))
    m = WMM(p)
    errs = []
    for k in range(4000):
        t = k * 1e-3
        x, v, a = ee.sample(t)
        out = ctrl.compute(t, s.q, s.zd, Reference(x, v, a, (0.0, 0.0), base.unicycle(t)))
        s = plant.step(s, out.tau_m, 1e-3)
        errs.append(np.linalg.norm(np.array(ee.sample(s.t)[0]) - m.ee_position(s.q)))
    # initial velocity error 0.25 m/s (at rest, path moving) decays as e'' + 10 e' + 25 e = 0
    assert max(errs[2500:]) < 1e-3
    t = np.arange(1, 4001) * 1e-3
    # analytic |e| for e(0) = 0, e'(0) = (1, 0.25) m/s (critically damped, lambda = -5)
    analytic = np.hypot(1.0, 0.25) * t * np.exp(-5 * t)
    assert np.max(np.abs(np.array(errs) - analytic)) < 2e-3


def _run_wall(kf_sign: float, T: float = 4.0):
    """Test 4 (Fig. 9) with the force term of Eq. 18 taken with the given sign of F_E."""
    p = WMMParams()
    wall = Wall((0.0, 0.125), (0.0, -1.0), 1000.0)
    plant = Plant(p, walls=[wall])
    g = Gains(kv=10.0, kp=25.0, kf=10.0)
    ctrl = RedundancyController(p, g)
    ee, base = Sine((0.0, 0.0), 1.0, 0.25, 1.0), Line((0.0, 0.0), (1.0, 0.0))
    s = PlantState.at_rest(initial_q(p, (0.0, 0.0), 0.0, (0.0, 0.0)))
    m = WMM(p)
    rows = []
    for k in range(int(T / 1e-3)):
        t = k * 1e-3
        x, v, a = ee.sample(t)
        F = plant.ee_forces(s).measured
        out = ctrl.compute(t, s.q, s.zd, Reference(x, v, a, (0.0, 0.0), base.unicycle(t)),
                           (kf_sign * F[0], kf_sign * F[1]))
        s = plant.step(s, out.tau_m, 1e-3)
        y = m.ee_position(s.q)[1]
        (_, yd), (_, vd), (_, ad) = ee.sample(s.t)
        rows.append((s.t, y, yd, vd, ad))
        if not np.isfinite(y) or abs(y) > 5:
            break
    return np.array(rows)


def test_wall_yields_as_in_fig9():
    """Pressed against the 1000 N/m wall, the end-effector follows the wall. On the wall
    (y, its rates ~ 0) Eq. 19 leaves kp (y_d - y) + kv yd_d + ydd_d = kf k (y - y_w): a
    penetration below a millimetre, and it resumes its path after."""
    rows = _run_wall(+1.0)
    t, y, yd, vd, ad = rows.T
    pen = y - 0.125
    pred = (25.0 * (yd - 0.125) + 10.0 * vd + ad) / (25.0 + 10.0 * 1000.0)
    on_wall = pred > 5e-5
    assert (on_wall & (t > 1.0)).sum() > 800
    dev = np.abs(pen - pred)
    early = on_wall & (t > 1.3) & (t < 1.5)
    late = on_wall & (t > 1.9)
    # the impact rings (kp + kf k = 10^4 against kv = 10) and the ringing dies out
    assert dev[late].max() < 0.5 * dev[early].max()
    assert dev[late].max() < 1e-4
    assert pen.max() < 3e-3  # never deep into the wall, impact included
    # after contact (y_d back below the wall) it tracks again
    after = (t > 3.3) & (yd < 0.1)
    assert np.max(np.abs(y[after] - yd[after])) < 0.02


def test_wrong_force_sign_pushes_into_the_wall():
    """Reading F_E in Eq. 18 as the force ON the robot (the paper's Eq. 15 definition) turns
    force feedback positive: the end-effector drives into the wall instead of yielding."""
    good = _run_wall(+1.0)
    bad = _run_wall(-1.0)
    assert (bad[:, 1] - 0.125).max() > 10 * (good[:, 1] - 0.125).max()


def test_wheel_rate_loop_inverts_unicycle_kinematics():
    """Eq. 23 corrected: the wheel accelerations give exactly the asked base accelerations."""
    p = WMMParams()
    vR, vL = wheel_rate_loop(1.3, -0.4, 0.9, 0.1, kpv=4.0, kpw=8.0, r=p.r, b=p.b)
    a_v = p.r * (vR + vL) / 2
    a_w = p.r * (vR - vL) / (2 * p.b)
    assert a_v == pytest.approx(4.0 * (1.3 - 0.9), rel=1e-12)
    assert a_w == pytest.approx(8.0 * (-0.4 - 0.1), rel=1e-12)


def test_unicycle_law_is_zero_on_the_reference():
    ref = Unicycle(1.0, 2.0, 0.3, 0.8, 0.2)
    v, w = unicycle_setpoints(1.0, 2.0, 0.3, ref, 0.0, k2=5.0, xi=2.0)
    assert v == pytest.approx(0.8) and w == pytest.approx(0.2)
    # an error ahead of the robot speeds it up; to its left turns it left
    v2, _ = unicycle_setpoints(0.9, 2.0 - 0.0, 0.3, Unicycle(1.0, 2.0, 0.3, 0.8, 0.2), 0.0,
                               5.0, 2.0)
    assert v2 > 0.8
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-3 * math.pi + 0.1) == pytest.approx(-math.pi + 0.1)


def test_torque_limits_clip():
    p = WMMParams()
    ctrl = RedundancyController(p, Gains(), torque_limits=[0.5, 0.5, 0.5, 0.5])
    q = initial_q(p, (0.0, 0.0), 0.0, (0.0, 0.0))
    ref = Reference((0.3, 0.3), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), Unicycle(1, 1, 0, 0, 0))
    out = ctrl.compute(0.0, q, np.zeros(4), ref)
    assert out.saturated
    assert max(abs(x) for x in out.tau_m) <= 0.5


def test_fast_dynamics_match_reference():
    m = WMM()
    fd = FastDynamics(m.params)
    rng = np.random.default_rng(5)
    iu = np.triu_indices(4)
    for _ in range(50):
        q, zd = random_state(rng)
        H, C, g = m.reduced(q, zd)
        tm = fd.terms(q.tolist(), zd.tolist())
        np.testing.assert_allclose(tm.H, H[iu], atol=1e-12)
        np.testing.assert_allclose(tm.h, C @ zd + g, atol=1e-12)
        np.testing.assert_allclose(np.reshape(tm.J, (2, 4)), m.J(q), atol=1e-12)
        np.testing.assert_allclose(tm.Jdz, m.Jdot_zdot(q, zd), atol=1e-12)
        np.testing.assert_allclose(tm.ee, m.ee_position(q), atol=1e-12)
        np.testing.assert_allclose(fd.qdot(q.tolist(), zd.tolist()), m.S(q) @ zd, atol=1e-12)
