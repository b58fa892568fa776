"""The strategies' commands against closed forms, for one-line bugs bench/mutate.py found
unnoticed: the squeeze of three robots on a held payload (the equal-share part is zero at rest,
so what is left is the smoothstep times each robot's unit push toward the centre, turned with
the payload), and the leader-follower's gains and base reference (the follower's base keeps the
offset to its end-effector it started with)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.controller import Gains
from robot.pose_path import HoldPose, LinePose
from robot.sharing import PayloadBelief, SharingContext, slot_reference
from robot.strategies.leader_follower import LeaderFollower
from robot.strategies.motion import Motion
from robot.strategies.squeeze import Squeeze

BELIEF = PayloadBelief(mass=10.0, inertia=1.0)
# an equilateral triangle about the centre of mass: the pushes toward the centre are internal
ANCHORS = tuple((0.6 * math.cos(a), 0.6 * math.sin(a))
                for a in (0.2, 0.2 + 2 * math.pi / 3, 0.2 + 4 * math.pi / 3))


@pytest.mark.parametrize("t,level", [(0.0, 0.0), (1.0, 0.5), (0.5, 0.15625), (3.0, 1.0)])
def test_three_robots_squeeze_a_held_payload_toward_its_centre(t, level):
    """Smoothstep ``3u^2 - 2u^3`` of ``u = t / ramp`` times ``F``, split as ``F / sqrt(3)``
    per robot along ``-a_i / |a_i|``, rotated by the payload's heading."""
    theta, F = 0.6, 20.0
    plan = HoldPose(pose=(1.0, -2.0, theta))
    R = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    forces = []
    for i, a in enumerate(ANCHORS):
        ctx = SharingContext(i, plan, BELIEF, ANCHORS, (0.0, 0.0, 0.0))
        s = Squeeze(internal_force=F, ramp=2.0).bind(ctx)
        assert s.internal_setpoint(t) == pytest.approx(level * F)
        got = s.desired_force(t)
        want = level * F / math.sqrt(3) * R @ (-np.array(a) / np.linalg.norm(a))
        assert got == pytest.approx(tuple(want), abs=1e-12)
        forces.append(got)
    # internal: no net force on the payload
    assert np.sum(forces, axis=0) == pytest.approx((0.0, 0.0), abs=1e-12)


def test_the_leader_follower_gains_are_the_admittance_law():
    g = Gains()
    ctx = SharingContext(0, HoldPose(pose=(0.0, 0.0, 0.0)), BELIEF, ANCHORS, (0.0, 0.0, 0.0))
    leader = LeaderFollower(role="leader").bind(ctx).gains(g)
    assert (leader.kf, leader.kp, leader.kv) == (0.0, g.kp, g.kv)
    follower = LeaderFollower(role="follower", mass=4.0, damping=12.0).bind(ctx).gains(g)
    assert (follower.kp, follower.kv, follower.kf) == (0.0, 3.0, 0.25)
    assert Motion().bind(ctx).gains(g).kf == 0.0


def test_the_follower_base_keeps_its_starting_offset_to_the_end_effector():
    plan = LinePose(start=(0.5, 0.3, 0.4), velocity=(0.2, 0.0), ramp=1.0)
    slot = (-0.9, 0.4, 0.0)
    ctx = SharingContext(1, plan, BELIEF, ANCHORS, slot)
    f = LeaderFollower(role="follower").bind(ctx)
    th = 0.4
    anchor = np.array((0.5, 0.3)) + np.array(
        [[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]]) @ np.array(ANCHORS[1])
    start = slot_reference(plan, slot, 0.0)
    # at the start, with the end-effector on its anchor, the base reference is the slot's
    ref = f.reference(0.0, tuple(anchor), (0.0, 0.0), (0.0, 0.0))
    assert (ref.base.x, ref.base.y, ref.base.phi) == pytest.approx((start.x, start.y, start.phi))
    assert ref.base.v == 0.0 and ref.F_d == (0.0, 0.0)
    assert ref.x_d == tuple(anchor)
    # the end-effector moved by (0.1, -0.05) slowly: the base reference moved with it
    moved = f.reference(1.0, (anchor[0] + 0.1, anchor[1] - 0.05), (0.01, 0.0), (0.0, 0.0))
    assert (moved.base.x, moved.base.y) == pytest.approx((start.x + 0.1, start.y - 0.05))
    # moving at 0.3 m/s along the heading's opposite: the base backs up, heading kept
    back = (-0.3 * math.cos(start.phi), -0.3 * math.sin(start.phi))
    rev = f.reference(1.5, tuple(anchor), back, (0.0, 0.0))
    assert rev.base.v == pytest.approx(-0.3)
    assert math.cos(rev.base.phi - start.phi) == pytest.approx(1.0)
