"""payload.world keeps what depends on the payload's position (anchors, centre of mass) from one
drift to the next, and the velocities the friction and the drift leave until the next kick:
what it keeps must be, bit for bit, what pymunk's body says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from payload.obstacles import SegmentObstacle
from payload.shape import Box, Circle
from payload.world import Friction, PayloadBody, PayloadWorld, PinJoint

PINS = (PinJoint((-0.7, 0.05)), PinJoint((0.6, -0.1)), PinJoint((0.1, 0.3), 2.0e4, 50.0))


def fresh(pw: PayloadWorld):
    """Anchors, centre of mass and velocities computed from the pymunk body now."""
    b = pw.body
    x, y = b.position
    th = b.angle
    c, s = math.cos(th), math.sin(th)
    cg = b.center_of_gravity
    gx, gy = x + c * cg.x - s * cg.y, y + s * cg.x + c * cg.y
    com = b.local_to_world(cg)
    vx, vy = b.velocity
    w = b.angular_velocity
    anchors = []
    for pin in pw.pins:
        ax = x + c * pin.anchor[0] - s * pin.anchor[1]
        ay = y + s * pin.anchor[0] + c * pin.anchor[1]
        anchors.append(((ax, ay), (vx - w * (ay - gy), vy + w * (ax - gx))))
    return anchors, ((com.x, com.y), (vx, vy), w)


@pytest.mark.parametrize("com", [(0.0, 0.0), (0.12, -0.03)])
def test_what_the_payload_world_keeps_is_what_pymunk_says(com):
    body = PayloadBody(Box((1.6, 0.4)), mass=8.0, com=com)
    wall = SegmentObstacle("wall", (1.2, -2.0), (1.2, 2.0), radius=0.05)
    pw = PayloadWorld(body, (0.1, -0.2, 0.3), PINS, Friction(mu=0.2, viscous=1.0),
                      [wall])
    rng = np.random.default_rng(7)
    h = 1e-3
    touched = False
    for _ in range(3000):
        F = [tuple(rng.uniform(-30, 30, 2) + (-40.0, 0.0)) for _pin in PINS]  # pushed to the wall
        pw.kick(F, 0.5 * h)
        assert (pw.anchors(), pw.com_state()) == fresh(pw)
        pw.apply_friction(h)
        assert (pw.anchors(), pw.com_state()) == fresh(pw)
        pw.drift(h)
        assert (pw.anchors(), pw.com_state()) == fresh(pw)
        # the pin forces from the kept state: PinJoint.force on the fresh one
        ees = [tuple(rng.uniform(-1, 1, 2)) for _ in PINS]
        vels = [tuple(rng.uniform(-1, 1, 2)) for _ in PINS]
        expected = [pin.force(e, v, a, av)
                    for pin, e, v, (a, av) in zip(PINS, ees, vels, fresh(pw)[0])]
        assert pw.pin_forces(ees, vels) == expected
        (cx, cy), _, _ = fresh(pw)[1]
        fx = fy = mz = 0.0
        for (a, _), f in zip(fresh(pw)[0], F):
            fx, fy = fx - f[0], fy - f[1]
            mz -= (a[0] - cx) * f[1] - (a[1] - cy) * f[0]
        assert pw.pin_wrench(F) == (fx, fy, mz)
        pw.kick(F, 0.5 * h)
        touched = touched or abs(pw.last_contact[0]) > 0.0
    assert touched  # the contact path ran too


def test_sync_after_moving_the_body_by_hand():
    body = PayloadBody(Circle(0.3), mass=2.0)
    pw = PayloadWorld(body, (0.0, 0.0, 0.0), PINS)
    pw.body.position = (1.0, 2.0)
    pw.body.angle = 0.5
    pw.body.velocity = (0.3, -0.1)
    pw.sync()
    assert (pw.anchors(), pw.com_state()) == fresh(pw)


@pytest.mark.parametrize("com", [(0.0, 0.0), (0.12, -0.03)])
def test_a_restored_payload_goes_on_bit_for_bit_whenever_its_state_says_exact(com):
    """Pushed into a wall and pulled back: snapshots in contact (pymunk keeps the contacts'
    impulses out of reach) or with the centre of mass off the frame origin (pymunk rounds it
    on the way back) say they are not exact; every other one restores the same bits."""
    body = PayloadBody(Box((1.6, 0.4)), mass=8.0, com=com)
    wall = SegmentObstacle("wall", (1.2, -2.0), (1.2, 2.0), radius=0.05)
    pw = PayloadWorld(body, (0.1, -0.2, 0.3), PINS, Friction(mu=0.2), [wall])
    h, n, ahead = 1e-3, 1500, 40
    rng = np.random.default_rng(2)
    push = [[tuple(rng.uniform(-20, 20, 2) + (-60.0 if k < 700 else 60.0, 0.0)) for _ in PINS]
            for k in range(n + ahead)]

    def step(k: int) -> tuple:
        pw.kick(push[k], 0.5 * h)
        pw.apply_friction(h)
        pw.drift(h)
        pw.kick(push[k], 0.5 * h)
        return pw.pose(), pw.com_state(), pw.last_contact, pw.last_friction

    exact = inexact = 0
    for k in range(n):
        step(k)
        if k % 50:
            continue
        state = pw.save()
        went_on = [step(j) for j in range(k + 1, k + 1 + ahead)]
        pw.restore(state)
        again = [step(j) for j in range(k + 1, k + 1 + ahead)]
        pw.restore(state)
        if state.exact:
            exact += 1
            assert again == went_on, k
        else:
            inexact += 1
    if com == (0.0, 0.0):
        assert exact and inexact  # both kinds were taken (it did touch the wall)
    else:
        assert not exact
