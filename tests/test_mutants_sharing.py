"""The force sharing's pieces against values derived here by other means (bench/mutate.py found
one-line bugs in them that the rest of the suite let pass): the payload belief's floor friction
summed point by point in the world frame, its wrench against Newton with the acceleration from
finite differences of the plan, the minimum-norm distribution of a two-anchor grasp in closed
form, and the unicycle reference of a slot on a straight and a circular plan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.pose_path import ArcPose, LinePose
from robot.sharing import PayloadBelief, SharingContext, distribute, slot_reference

MASS, G = 12.0, 9.81
FEET = ((0.6, 0.1), (-0.4, 0.3), (-0.2, -0.5))
SHARES = (0.5, 0.3, 0.2)


def friction_by_points(mu, c, com, feet, shares, v, w, theta):
    """The floor's wrench on the payload (world frame, moment about the centre of mass) as a
    sum over the feet of ``-mu p m g u/|u| - c p u``, each foot's velocity ``u = v + w x r``
    with ``r`` its world-frame offset from the centre of mass."""
    R = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    F, M = np.zeros(2), 0.0
    p = np.array(shares) / sum(shares)
    for (fx, fy), pk in zip(feet, p):
        r = R @ (np.array((fx, fy)) - np.array(com))
        u = np.array(v) + w * np.array((-r[1], r[0]))
        f = -mu * pk * MASS * G * u / np.linalg.norm(u) - c * pk * u
        F += f
        M += r[0] * f[1] - r[1] * f[0]
    return F[0], F[1], M


@pytest.mark.parametrize("mu,c", [(0.3, 0.0), (0.0, 4.0), (0.25, 2.0)])
@pytest.mark.parametrize("theta", [0.0, 0.9, -2.3])
def test_the_belief_friction_is_the_sum_of_its_feet(mu, c, theta):
    com = (0.05, -0.1)
    belief = PayloadBelief(mass=MASS, inertia=2.0, com=com, mu=mu, viscous=c,
                           support=(FEET, SHARES))
    v, w = (0.3, -0.2), 0.45
    got = belief.friction(v[0], v[1], w, theta)
    want = friction_by_points(mu, c, com, FEET, SHARES, v, w, theta)
    assert got == pytest.approx(want, rel=1e-9, abs=1e-9)


def test_a_belief_sliding_on_one_foot_feels_mu_m_g_against_its_motion():
    belief = PayloadBelief(mass=MASS, inertia=1.0, mu=0.4, support=(((0.0, 0.0),), (1.0,)))
    fx, fy, tz = belief.friction(0.3, 0.4, 0.0, 1.1)
    assert (fx, fy, tz) == pytest.approx((-0.4 * MASS * G * 0.6, -0.4 * MASS * G * 0.8, 0.0))


def test_a_belief_at_rest_or_without_friction_feels_none():
    resting = PayloadBelief(mass=MASS, inertia=1.0, mu=0.4, support=(FEET, SHARES))
    assert resting.friction(0.0, 0.0, 0.0, 0.3) == (0.0, 0.0, 0.0)
    frictionless = PayloadBelief(mass=MASS, inertia=1.0, support=(FEET, SHARES))
    assert frictionless.friction(0.3, 0.1, 0.2, 0.3) == (0.0, 0.0, 0.0)


def com_motion(plan, com, t, dt=1e-4):
    """The centre of mass's velocity and acceleration (world) by central differences of its
    position, and the heading's second derivative, from the plan's poses alone."""
    def pos(s):
        x, y, th = plan.sample(s)[0]
        c, sn = math.cos(th), math.sin(th)
        return np.array((x + c * com[0] - sn * com[1], y + sn * com[0] + c * com[1], th))

    a, b, m = pos(t - dt), pos(t + dt), pos(t)
    return (b - a) / (2 * dt), (a - 2 * m + b) / dt**2


@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_the_belief_wrench_is_newton_plus_the_friction_it_must_overcome(mu):
    com = (0.1, -0.05)
    plan = LinePose(start=(0.0, 0.0, 0.4), velocity=(0.2, 0.1), angular_velocity=0.3, ramp=2.0)
    belief = PayloadBelief(mass=MASS, inertia=2.5, com=com, mu=mu, support=(FEET, SHARES))
    t = 0.7
    vel, acc = com_motion(plan, com, t)
    th = plan.sample(t)[0][2]
    fr = friction_by_points(mu, 0.0, com, FEET, SHARES, vel[:2], vel[2], th) if mu else (0, 0, 0)
    want = (MASS * acc[0] - fr[0], MASS * acc[1] - fr[1], 2.5 * acc[2] - fr[2])
    assert belief.wrench(plan, t) == pytest.approx(want, rel=1e-5, abs=1e-6)


def test_two_anchors_share_a_wrench_in_closed_form():
    """Anchors at (+-L, 0): the minimum-norm forces split F evenly and carry the moment M as
    opposite y forces M / (2 L)."""
    L, F, M = 0.8, (6.0, -4.0), 2.4
    f = distribute([(L, 0.0), (-L, 0.0)], (F[0], F[1], M))
    assert f == pytest.approx(np.array([[F[0] / 2, F[1] / 2 + M / (2 * L)],
                                        [F[0] / 2, F[1] / 2 - M / (2 * L)]]))


def test_each_robot_s_share_matrix_is_its_rows_of_the_distribution():
    anchors = ((0.8, 0.2), (-0.6, 0.5), (-0.1, -0.7))
    belief = PayloadBelief(mass=MASS, inertia=1.0, com=(0.05, 0.1))
    plan = LinePose(start=(0.0, 0.0, 0.0), velocity=(0.1, 0.0))
    wrench = np.array((3.0, -1.0, 0.7))
    rel = np.array(anchors) - np.array(belief.com)
    f = distribute(rel, wrench.tolist())
    for i in range(3):
        ctx = SharingContext(i, plan, belief, anchors, (0.0, 0.0, 0.0))
        assert ctx.share_matrix() @ wrench == pytest.approx(f[i])
    # the forces themselves: the net force and the moment about the centre of mass
    assert f.sum(axis=0) == pytest.approx(wrench[:2])
    assert float(np.sum(rel[:, 0] * f[:, 1] - rel[:, 1] * f[:, 0])) == pytest.approx(wrench[2])


@pytest.mark.parametrize("slot_heading,sign", [(0.0, 1.0), (math.pi, -1.0)])
def test_a_slot_on_a_straight_plan_rides_it_forward_or_backward(slot_heading, sign):
    plan = LinePose(start=(1.0, 2.0, 0.0), velocity=(0.3, 0.4), ramp=1.0)
    ref = slot_reference(plan, (0.5, -0.2, slot_heading), 3.0)
    assert (ref.x, ref.y) == pytest.approx((1.0 + 0.3 * 2.5 + 0.5, 2.0 + 0.4 * 2.5 - 0.2))
    assert ref.v == pytest.approx(sign * 0.5)
    phi = math.atan2(0.4, 0.3) + (0.0 if sign > 0 else math.pi)
    assert math.cos(ref.phi - phi) == pytest.approx(1.0)
    assert ref.w == pytest.approx(0.0, abs=1e-12)


def test_a_slot_on_an_arc_turns_at_the_arc_s_rate():
    """A point at radius R of a body turning at w about the centre moves at R w along the
    tangent, turning at w."""
    plan = ArcPose(center=(0.0, 0.0), radius=2.0, start_angle=0.0, angular_speed=0.2,
                   heading=math.pi / 2, ramp=1.0)
    ref = slot_reference(plan, (0.0, 0.0, 0.0), 4.0)
    a = 0.2 * 3.5
    assert (ref.x, ref.y) == pytest.approx((2.0 * math.cos(a), 2.0 * math.sin(a)))
    assert ref.v == pytest.approx(0.4)
    assert ref.w == pytest.approx(0.2)
    assert math.cos(ref.phi - (a + math.pi / 2)) == pytest.approx(1.0)


def test_a_slot_at_rest_keeps_its_heading():
    plan = LinePose(start=(0.0, 0.0, 0.3), velocity=(0.3, 0.0), ramp=1.0)
    ref = slot_reference(plan, (0.2, 0.0, 0.5), 0.0)
    assert (ref.phi, ref.v, ref.w) == (0.8, 0.0, 0.0)
