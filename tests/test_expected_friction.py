"""The floor friction's magnitudes and directions against its law, in closed form: a payload
sliding on dry friction decelerates at ``mu g`` against its velocity and stops at
``v0 / (mu g)`` after ``v0^2 / (2 mu g)``; a disc spinning in place stops at ``3 R w0 / (4 mu
g)``; viscous friction ``-c v`` decays the velocity as ``exp(-c t / m)`` (and, mass and pressure
both uniform, the spin at the same rate); a beam towed at constant velocity feels exactly
``mu m g`` (29.43 N for 10 kg and mu 0.3) against its motion, which the pins balance.

(The area integral itself is tests/test_friction.py's: the quadrature against a fine
integration of the law over each shape.)"""

from __future__ import annotations

import math

import numpy as np
import pytest

from payload.friction import Friction
from payload.shape import Box, Circle
from payload.world import PayloadBody, PayloadWorld

MU, M, G = 0.3, 10.0, 9.81
H = 1e-3


def slide(pw: PayloadWorld, steps: int) -> list[tuple[float, float, float, float]]:
    """The world's scheme without pins (kick, friction, drift, kick): per step the friction
    force returned, the moment, and the twist after."""
    out = []
    for _ in range(steps):
        pw.kick([], H / 2)
        fx, fy = pw.apply_friction(H)
        pw.drift(H)
        pw.kick([], H / 2)
        out.append((fx, fy, pw.last_friction[2], pw.body.angular_velocity))
    return out


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.0])
def test_a_sliding_box_decelerates_at_mu_g_and_stops_where_kinematics_says(heading):
    v0, a = 0.5, 2.2  # speed (m/s) and direction (rad) in the world frame
    body = PayloadBody(Box((1.6, 0.4)), M, initial_velocity=(v0 * math.cos(a),
                                                            v0 * math.sin(a), 0.0))
    pw = PayloadWorld(body, (0.0, 0.0, heading), [], Friction(mu=MU))
    start = np.array(pw.body.position)
    stop = v0 / (MU * G)  # s
    steps = slide(pw, int(stop / H) + 20)
    # while it slides: the force is mu m g (29.43 N), straight against the velocity, no moment
    for fx, fy, tz, w in steps[: int(stop / H) - 1]:
        assert math.hypot(fx, fy) == pytest.approx(MU * M * G, rel=1e-12)
        assert math.atan2(-fy, -fx) == pytest.approx(a, abs=1e-12)
        assert abs(tz) < 1e-9 and abs(w) < 1e-15
    moving = [k for k, s in enumerate(steps) if s[0] != 0.0 or s[1] != 0.0]
    assert abs((moving[-1] + 1) * H - stop) <= H  # it stops within the step it should
    assert tuple(pw.body.velocity) == (0.0, 0.0)  # and stays stopped (no reversal)
    travelled = float(np.hypot(*(np.array(pw.body.position) - start)))
    assert travelled == pytest.approx(v0 * v0 / (2 * MU * G), abs=v0 * H)
    assert pw.body.angle == pytest.approx(heading, abs=1e-9)


def test_a_disc_spinning_in_place_stops_at_three_quarters_r_w_over_mu_g():
    """The moment of a pure spin is mu m g times the mean of |r| over the disc, 2 R / 3: with
    I = m R^2 / 2 the spin falls at 4 mu g / (3 R)."""
    R, w0 = 0.45, 3.0
    body = PayloadBody(Circle(R), M, initial_velocity=(0.0, 0.0, w0))
    pw = PayloadWorld(body, (0.0, 0.0, 0.0), [], Friction(mu=MU))
    stop = 3 * R * w0 / (4 * MU * G)
    steps = slide(pw, int(stop / H) + 30)
    fx, fy, tz, _ = steps[10]
    assert math.hypot(fx, fy) < 1e-9
    assert tz == pytest.approx(-MU * M * G * 2 * R / 3, rel=3e-3)  # against the spin
    spinning = [k for k, s in enumerate(steps) if s[3] != 0.0]
    assert (spinning[-1] + 1) * H == pytest.approx(stop, rel=3e-3, abs=H)
    assert pw.body.angular_velocity == 0.0


def test_viscous_friction_decays_the_velocity_and_the_spin_as_exp_of_minus_c_t_over_m():
    """``-c v`` integrated implicitly: each step divides the velocity by ``1 + h c / m``
    exactly; over 1 s that is ``exp(-c t / m)`` to O(h). The spin: the moment ``-c w r^2``
    averaged over a uniform pressure, against ``I = m (a^2 + b^2) / 12``, decays at ``c / m``
    too (within the quadrature's error on the mean of ``r^2``)."""
    c, v0, w0 = 4.0, (0.3, -0.2), 1.5
    body = PayloadBody(Box((1.6, 0.4)), M, initial_velocity=(*v0, 0.0))
    pw = PayloadWorld(body, (0.0, 0.0, 0.4), [], Friction(viscous=c))
    for fx, fy, _, _ in slide(pw, 1):
        vx, vy = pw.body.velocity
        # the force is -c times the velocity it leaves (the implicit step) ...
        assert (fx, fy) == pytest.approx((-c * vx, -c * vy), rel=1e-12)
    # ... and the velocity it leaves is v0 / (1 + h c / m)
    assert tuple(pw.body.velocity) == pytest.approx(tuple(x / (1 + H * c / M) for x in v0),
                                                    rel=1e-12)
    slide(pw, 999)
    np.testing.assert_allclose(pw.body.velocity, np.array(v0) * math.exp(-c * 1.0 / M),
                               rtol=c * H / M)
    spin = PayloadWorld(PayloadBody(Box((1.6, 0.4)), M, initial_velocity=(0.0, 0.0, w0)),
                        (0.0, 0.0, 0.0), [], Friction(viscous=c))
    slide(spin, 1000)
    assert spin.body.angular_velocity == pytest.approx(w0 * math.exp(-c * 1.0 / M), rel=0.01)


def test_a_beam_towed_at_constant_velocity_feels_mu_m_g_against_its_motion(tmp_path):
    """In a whole run (10 kg beam, mu 0.3, towed along x at 0.3 m/s by equal_share): the
    recorded friction during the cruise is (-29.43 N, 0) with no moment, and the pins pull
    +29.43 N (Newton at constant velocity)."""
    from fleet.recording import load
    from fleet.scenario import from_dict
    from fleet.sim.runner import run

    d = {
        "name": "towed", "duration": 2.5, "metrics": {"settle_time": 1.0},
        "payload": {"shape": {"kind": "box", "size": [1.6, 0.2]}, "mass": M,
                    "friction": {"mu": MU}},
        "plan": {"kind": "line", "start": [0.0, 0.0, 0.0], "velocity": [0.3, 0.0], "ramp": 1.0},
        "robots": [{"name": n, "slot": [x - 0.2, -0.55, 0.0], "anchor": [x, 0.0],
                    "strategy": {"kind": "equal_share"},
                    "controller": {"gains": {"kv": 20, "kp": 100, "kf": 0.2}}}
                   for n, x in (("left", -0.7), ("right", 0.7))],
    }
    assert run(from_dict(d), tmp_path, progress=False).complete
    pay = load(tmp_path).tracks["payload"]
    cruise = pay.t > 1.5
    assert (pay.vel[cruise, 0] > 0.29).all()
    fr = pay.friction[cruise]
    # the magnitude exactly, straight against the velocity; the beam hardly turns (1e-4 rad/s),
    # so the moment is a small fraction of mu m g times its half-length
    np.testing.assert_allclose(np.hypot(fr[:, 0], fr[:, 1]), MU * M * G, rtol=1e-8)
    v = pay.vel[cruise]
    np.testing.assert_allclose(np.arctan2(-fr[:, 1], -fr[:, 0]), np.arctan2(v[:, 1], v[:, 0]),
                               atol=1e-6)
    assert np.abs(fr[:, 2]).max() < 1e-4 * MU * M * G * 0.8
    np.testing.assert_allclose(pay.pin_wrench[cruise, 0], MU * M * G, rtol=1e-3)
