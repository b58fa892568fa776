"""The omnidirectional kind's redundancy-resolution controller against the dynamics it inverts.

The instant checks use the numpy reference model (robot.kinds.omni.model.Omni) as the plant and
numpy's projectors as the reference; the closed-loop checks step the generated-terms plant and
compare the end-effector's error with the solution of the error dynamics the gains set,
``e'' + k_v e' + k_p e = -k_f (F_d + F)``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from robot.controller import Reference
from robot.kinds.omni.controller import BasePose, OmniController, OmniGains, base_pose, decouple
from robot.kinds.omni.model import Omni, OmniParams
from robot.kinds.omni.plant import OmniPlant, OmniState
from robot.plant import ConstantForce
from robot.trajectory import Unicycle

P = OmniParams()
G0 = OmniGains()


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    q = rng.uniform(-np.pi, np.pi, 5)
    q[:2] = rng.uniform(-2, 2, 2)
    q[4] = q[3] + rng.choice([-1, 1]) * rng.uniform(0.3, 2.8)  # away from the elbow's
    return q, rng.normal(0, 1.5, 5)                             # singularities


def test_task_acceleration_equals_u_whatever_v_and_F():
    """Eq. 17: ``xddot = u`` exactly, the null-space ``v`` and the measured ``F`` arbitrary;
    and ``zddot = Jbar (u - Jdot zdot) + Nbar v`` with numpy's projectors."""
    m = Omni()
    ctrl = OmniController(P)
    rng = np.random.default_rng(0)
    for _ in range(200):
        q, zd = random_state(rng)
        u = rng.normal(0, 5, 2)
        v = rng.normal(0, 20, 5)
        F = rng.normal(0, 30, 2)
        M, h, J, Jdz, _, W = ctrl.fns.control_terms(q[2], q[3], q[4], *zd)
        tau = np.array(decouple(M, h, J, Jdz, W, tuple(u), tuple(v), tuple(F)))
        tau_m = ctrl.fns.motors(q[2], *tau)
        zdd = m.forward_dynamics(q, zd, np.array(tau_m), F)
        xdd = m.Jq(q) @ zdd + m.Jdot_qdot(q, zd)
        np.testing.assert_allclose(xdd, u, atol=1e-9 * (1 + np.abs(u).max()))
        Mi = np.linalg.inv(m.M(q))
        Jq = m.Jq(q)
        Jbar = Mi @ Jq.T @ np.linalg.inv(Jq @ Mi @ Jq.T)
        Nbar = np.eye(5) - Jbar @ Jq
        expect = Jbar @ (u - m.Jdot_qdot(q, zd)) + Nbar @ v
        np.testing.assert_allclose(zdd, expect, atol=1e-8 * (1 + np.abs(expect).max()))
        # the null space is 3-dimensional: no nonholonomic constraint takes a rate away
        assert np.linalg.matrix_rank(Nbar, tol=1e-9) == 3


def test_null_space_acceleration_does_no_work_on_the_task():
    """``Nbar^T M v`` (the null-space part of Eq. 16) moves no end-effector force: the torques
    for two ``v`` differ by ``M Nbar (v1 - v2)``, whose task-space force ``Jbar^T`` is zero."""
    m = Omni()
    ctrl = OmniController(P)
    rng = np.random.default_rng(1)
    for _ in range(50):
        q, zd = random_state(rng)
        M, h, J, Jdz, _, W = ctrl.fns.control_terms(q[2], q[3], q[4], *zd)
        u, F = (0.3, -0.2), (1.0, 2.0)
        v1, v2 = tuple(rng.normal(0, 5, 5)), tuple(rng.normal(0, 5, 5))
        d = np.array(decouple(M, h, J, Jdz, W, u, v1, F)) \
            - np.array(decouple(M, h, J, Jdz, W, u, v2, F))
        Mi = np.linalg.inv(m.M(q))
        Jq = m.Jq(q)
        Jbar = Mi @ Jq.T @ np.linalg.inv(Jq @ Mi @ Jq.T)
        assert np.abs(Jbar.T @ d).max() < 1e-9 * (1 + np.abs(d).max())


def test_motor_torques_are_least_norm_and_clipped():
    m = Omni()
    rng = np.random.default_rng(2)
    for _ in range(20):
        q, zd = random_state(rng)
        ref = Reference(tuple(rng.normal(0, 1, 2)), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0),
                        BasePose(*rng.normal(0, 1, 3)))
        out = OmniController(P).compute(0.0, q, zd, ref)
        M, h, J, Jdz, _, W = OmniController(P).fns.control_terms(q[2], q[3], q[4], *zd)
        tau = decouple(M, h, J, Jdz, W, out.u, out.v, (0.0, 0.0))
        np.testing.assert_allclose(out.tau_m, np.linalg.pinv(m.B(q)) @ np.array(tau),
                                   atol=1e-9 * (1 + np.abs(tau).max()))
        limits = (0.5,) * 6
        clipped = OmniController(P, torque_limits=limits).compute(0.0, q, zd, ref)
        assert clipped.tau_m == tuple(max(-0.5, min(0.5, x)) for x in out.tau_m)
        assert clipped.saturated == any(abs(x) > 0.5 for x in out.tau_m)
    with pytest.raises(ValueError, match="6 entries"):
        OmniController(P, torque_limits=(1.0,) * 4)


def test_unicycle_reference_is_a_pose_moving_along_its_heading():
    b = base_pose(Unicycle(1.0, 2.0, 0.5, 0.3, 0.2))
    assert (b.x, b.y, b.phi, b.w) == (1.0, 2.0, 0.5, 0.2)
    assert (b.vx, b.vy) == pytest.approx((0.3 * math.cos(0.5), 0.3 * math.sin(0.5)))
    # the centripetal acceleration v w, across the heading
    assert (b.ax, b.ay) == pytest.approx((-0.06 * math.sin(0.5), 0.06 * math.cos(0.5)))


# ------------------------------------------------------------------ closed loop
Q0 = np.array([0.0, 0.0, 0.0, 0.6, -0.4])
V = np.array([0.2, 0.1])  # the line's velocity (m/s)
E0 = np.array([0.05, -0.03])  # the end-effector reference's offset at t = 0 (m)


def run(dt: float, T: float, gains: OmniGains = G0, base_offset=(0.0, 0.0, 0.0),
        disturbance=(0.0, 0.0), F_d=(0.0, 0.0), model: OmniParams = P):
    """The end-effector tracking a line from an offset, the base following the same line
    (shifted by ``base_offset`` in x, y and heading), under a constant measured force
    ``disturbance`` on the end-effector; returns the times, the end-effector errors and the
    base's pose errors."""
    plant = OmniPlant(P, disturbances=[ConstantForce(force=disturbance)]
                      if any(disturbance) else ())
    ctrl = OmniController(model, gains)
    s = OmniState.at_rest(Q0)
    x0 = np.array(plant.ee_state(Q0, [0.0] * 5)[0])
    ts, ee_err, base_err = [], [], []
    for k in range(int(round(T / dt))):
        t = k * dt
        xd = x0 + E0 + V * t
        base = BasePose(Q0[0] + V[0] * t + base_offset[0], Q0[1] + V[1] * t + base_offset[1],
                        Q0[2] + base_offset[2], V[0], V[1], 0.0)
        ref = Reference(tuple(xd), tuple(V), (0.0, 0.0), F_d, base)
        x, _ = plant.ee_state(s.q, s.zd)
        ts.append(t)
        ee_err.append(xd - np.array(x))
        base_err.append(np.array([base.x - s.q[0], base.y - s.q[1], base.phi - s.q[2]]))
        out = ctrl.compute(t, s.q, s.zd, ref, disturbance)
        s = plant.step(s, out.tau_m, dt)
    return np.array(ts), np.array(ee_err), np.array(base_err)


def predicted_error(t: np.ndarray, kv: float, kp: float, e0: np.ndarray, ed0: np.ndarray,
                    offset: np.ndarray | None = None) -> np.ndarray:
    """Critically damped ``e'' + kv e' + kp e = kp offset`` (``kv^2 = 4 kp``) from ``e0``,
    ``ed0``: ``e = offset + (d0 + (ed0 + lam d0) t) exp(-lam t)``, ``d0 = e0 - offset``."""
    lam = kv / 2
    assert kv * kv == pytest.approx(4 * kp)
    off = np.zeros(2) if offset is None else offset
    d0 = e0 - off
    return off + (d0[None] + (ed0 + lam * d0)[None] * t[:, None]) * np.exp(-lam * t)[:, None]


def test_end_effector_error_follows_the_gains_and_the_base_its_reference():
    """The end-effector's error is the solution of ``e'' + k_v e' + k_p e = 0`` (to the
    discretisation's first order); the base, started at rest behind its moving reference, lags
    as its own PD law predicts (``e'' + k_bv e' + k_bp e = 0`` from ``e' = V``) to within the
    part of its acceleration the null-space projection takes (a tenth of its peak)."""
    g = OmniGains()
    errs = {}
    for dt in (2e-3, 1e-3):
        t, e, b = run(dt, 3.0)
        errs[dt] = np.abs(e - predicted_error(t, g.kv, g.kp, E0, V)).max()
        lag = predicted_error(t, g.kbv, g.kbp, np.zeros(2), V)
        assert np.abs(lag).max() > 0.03
        assert np.abs(b[:, :2] - lag).max() < 0.1 * np.abs(lag).max()
        assert np.abs(b[:, 2]).max() < 0.005  # the heading: disturbed a little, held
        assert np.abs(b[-1]).max() < 3e-3
    # the discrete controller (torques held over a period) converges to the predicted error
    # as the period shrinks, at first order
    assert errs[1e-3] < 2e-4
    assert 1.6 < errs[2e-3] / errs[1e-3] < 2.5


def test_end_effector_is_decoupled_from_the_null_space_motion():
    """A base reference 10 cm aside and turned 0.3 rad, with other base gains, moves the base
    elsewhere and leaves the end-effector's error as it was (the paper's decoupling: exact in
    continuous time, to the discretisation here)."""
    dt = 1e-3
    _, e1, b1 = run(dt, 3.0)
    g = OmniGains(kbp=9.0, kbv=6.0, khp=16.0, khv=8.0)
    _, e2, b2 = run(dt, 3.0, gains=g, base_offset=(0.0, 0.1, 0.3))
    assert np.abs(b2[0] - b1[0] - np.array([0.0, 0.1, 0.3])).max() < 1e-12
    assert np.abs(b2[-1]).max() < 1e-3  # the base went to its new reference...
    assert np.abs(b2 - b1).max(axis=0)[1:] == pytest.approx([0.1, 0.3])
    assert np.abs(e1 - e2).max() < 1e-3 * np.abs(e1).max()  # ...the end-effector did not care


def test_measured_force_enters_as_the_impedance_law_says():
    """A constant force on the end-effector, measured: with ``F_d = 0`` the error settles at
    ``-k_f F / k_p``; with ``F_d = -F`` (the force it should exert) at zero."""
    g = OmniGains()
    F = np.array([0.2, -0.1])  # an offset of -k_f F / k_p = (-8, 4) cm
    dt = 1e-3
    t, e, _ = run(dt, 2.0, disturbance=tuple(F))
    off = -g.kf * F / g.kp
    pred = predicted_error(t, g.kv, g.kp, E0, V, off)
    assert np.abs(e - pred).max() < 2e-4
    assert np.abs(e[-1] - off).max() < 1e-4
    _, e2, _ = run(dt, 2.0, disturbance=tuple(F), F_d=tuple(-F))
    np.testing.assert_allclose(e2, predicted_error(t, g.kv, g.kp, E0, V), atol=2e-4)


def test_controller_model_error_is_its_own():
    """The controller's model is its belief, separate from the plant: believing the arm 40 %
    heavier, it still tracks, but its error leaves the gains' prediction (by far more than the
    discretisation's part with the true model)."""
    g = OmniGains()
    dt = 1e-3
    t, e, _ = run(dt, 3.0)
    wrong = replace(P, m1=1.4 * P.m1, m2=1.4 * P.m2, I1=1.4 * P.I1, I2=1.4 * P.I2)
    _, e_wrong, _ = run(dt, 3.0, model=wrong)
    pred = predicted_error(t, g.kv, g.kp, E0, V)
    assert np.abs(e_wrong - pred).max() > 10 * np.abs(e - pred).max()
    assert np.abs(e_wrong[-1]).max() < 5e-3
