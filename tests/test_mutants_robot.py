"""Robot-side pieces against independent expectations, for one-line bugs bench/mutate.py found
unnoticed: the plant's wall force taken where the model's forward kinematics puts the
end-effector, a unit wall normal kept to the bit, the floor's static limit for pure forces,
and noise models that add nothing drawing nothing from the shared generator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.base_tracking import wrap_angle
from robot.body import BodyParams, poses, yaw_quaternions
from robot.floor import FloorSupport
from robot.footprint import Footprint
from robot.model import WMM, WMMParams
from robot.plant import Plant, Wall
from robot.pose_path import WaypointsPose
from robot.sensors import BasePoseNoise, JointEncoders
from robot.trajectory import Circle, Line, Sine


@pytest.mark.parametrize("normal", [(0.0, -1.0), (-0.6, -0.8), (1.0, 0.0)])
@pytest.mark.parametrize("moving", [False, True])
def test_the_plant_feels_the_wall_where_the_model_puts_the_end_effector(normal, moving):
    """derivatives with a wall == derivatives without it under ``F_ext`` = the wall's law
    ``(k delta - c v.n) n`` at the model's end-effector position and velocity ``J zdot``
    (``delta`` its depth behind the wall)."""
    params = WMMParams()
    q = np.array([0.3, -0.4, 0.7, 0.0, 0.0, 0.9, 1.6])  # y != phi: a swapped index shows
    ee = WMM(params).ee_position(q)
    n = np.array(normal)
    depth = 0.02
    point = ee + depth * n  # the surface 2 cm in front of the end-effector, along the normal
    k, c = 1500.0, 30.0
    walled = Plant(params, walls=[Wall(tuple(point), normal, k, c)])
    free = Plant(params)
    zd, tau = ([0.2, -0.1, 0.3, -0.4] if moving else [0.0] * 4), [0.5, -0.3, 0.2, 0.1]
    v = WMM(params).ee_velocity(q, np.array(zd))
    F = (k * depth - c * float(v @ n)) * n
    assert k * depth - c * float(v @ n) > 0  # pressing, not clamped
    got = walled.derivatives(0.0, list(q), zd, tau)
    want = free.derivatives(0.0, list(q), zd, tau, (float(F[0]), float(F[1])))
    assert got[1] == pytest.approx(want[1], rel=1e-12, abs=1e-12)
    assert got[0] == pytest.approx(want[0], rel=1e-12, abs=1e-12)


UNIT = [(math.cos(a), math.sin(a)) for a in np.linspace(0.05, 6.2, 40)]


@pytest.mark.parametrize("n", [n for n in UNIT if math.hypot(*n) == 1.0])
def test_a_unit_wall_normal_is_kept_to_the_bit(n):
    """A normal of norm 1 (math.hypot gives exactly 1.0) is its own normalisation."""
    assert Wall((0.0, 0.0), n).normal == n


@pytest.mark.parametrize("feet", [
    ((0.5, 0.3), (-0.5, 0.3), (-0.5, -0.3), (0.5, -0.3)),
    ((0.6, 0.1), (-0.4, 0.3), (-0.2, -0.5)),
])
def test_the_floor_holds_any_pure_force_below_mu_m_g(feet):
    """At rest every foot can take up to its share of ``mu m g`` in any direction, so any
    force below ``mu m g`` (1 per unit) without a moment about the pressure centroid is held:
    the inner polyhedron must contain it (its 32 translation wrenches bound it at
    cos(pi/32) = 0.995)."""
    sup = FloorSupport(feet, [1.0] * len(feet))
    cx, cy = sup.centroid
    for a in np.linspace(0.0, 2 * math.pi, 64, endpoint=False):
        fx, fy = 0.99 * math.cos(a), 0.99 * math.sin(a)
        assert sup.sticks(fx, fy, cx * fy - cy * fx), a
        assert not sup.sticks(1.01 * math.cos(a), 1.01 * math.sin(a), cx * fy - cy * fx)
    # the translation wrenches are vertices of the polyhedron: 0.9999 of one is inside it
    for a in np.linspace(0.0, 2 * math.pi, 32, endpoint=False):
        fx, fy = 0.9999 * math.cos(a), 0.9999 * math.sin(a)
        assert sup.sticks(fx, fy, cx * fy - cy * fx), a


def test_noise_that_adds_nothing_draws_nothing():
    """The noise models share one generator per run: one that adds no noise must leave it as
    it is, or adding it to a scenario would change every other model's noise."""
    rng = np.random.default_rng(7)
    before = rng.bit_generator.state
    q = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
    assert JointEncoders(std=0.0, resolution=0.0).apply(q, 0.0, rng) == q
    assert rng.bit_generator.state == before


def test_encoder_counts_round_to_the_nearest_count():
    rng = np.random.default_rng(7)
    q = (0.1, 0.2, 0.3, 0.0123, -0.0456, 1.0, 2.0)
    got = JointEncoders(resolution=0.01).apply(q, 0.0, rng)
    assert got[:3] == q[:3]
    assert got[3:] == pytest.approx((0.01, -0.05, 1.0, 2.0))


def test_base_pose_noise_has_the_stated_spread():
    rng = np.random.default_rng(11)
    noise = BasePoseNoise(std=(0.02, 0.05, 0.01))
    q = (1.0, 2.0, 0.5, 0.1, 0.2, 0.3, 0.4)
    draws = np.array([noise.apply(q, 0.0, rng) for _ in range(4000)])
    assert (draws[:, 3:] == q[3:]).all()
    # mean within 4 standard errors, spread within 5 % of the stated deviations
    sigma = np.array((0.02, 0.05, 0.01))
    assert (np.abs(draws[:, :3].mean(axis=0) - q[:3]) < 4 * sigma / math.sqrt(4000)).all()
    assert draws[:, :3].std(axis=0) == pytest.approx(sigma, rel=0.05)


@pytest.mark.parametrize("a", [0.3, -2.9, math.pi - 1e-3, 1.0])
@pytest.mark.parametrize("turns", [-3, -1, 1, 2, 5])
def test_wrap_angle_forgets_whole_turns(a, turns):
    got = wrap_angle(a + 2 * math.pi * turns)
    assert -math.pi < got <= math.pi
    assert got == pytest.approx(a, abs=1e-12)


def test_the_drawn_parts_are_where_the_kinematics_puts_them():
    """robot.body against the frame definitions: end-effector where the model's forward
    kinematics puts it, wheels 2b apart across the axle, the axle d behind the centre, the
    arm mount L_a ahead of it, the elbow L1 from the mount."""
    p = WMMParams()
    q = np.array([[0.3, -0.4, 0.7, 0.1, 0.2, 0.9, 1.6], [-1.0, 2.0, -2.5, 0.0, 0.0, -0.3, 0.4]])
    body = BodyParams.from_params([{}, {"b": 0.3, "d": 0.05}])
    got = poses(q, body)
    for i, (b, d) in enumerate([(p.b, p.d), (0.3, 0.05)]):
        h = np.array((math.cos(q[i, 2]), math.sin(q[i, 2])))
        assert got.axle[i] == pytest.approx(q[i, :2] - d * h)
        assert got.mount[i] == pytest.approx(q[i, :2] + p.L_a * h)
        assert np.linalg.norm(got.wheel_left[i] - got.wheel_right[i]) == pytest.approx(2 * b)
        # the left wheel on the left: (right -> left) is the heading turned +90 degrees
        lr = got.wheel_left[i] - got.wheel_right[i]
        assert lr == pytest.approx(2 * b * np.array((-h[1], h[0])))
        assert np.linalg.norm(got.elbow[i] - got.mount[i]) == pytest.approx(p.L1)
        if i == 0:
            assert got.ee[i] == pytest.approx(WMM(p).ee_position(q[i]))
    assert (got.theta_right, got.theta_left) == (pytest.approx(q[:, 3]), pytest.approx(q[:, 4]))
    assert (got.theta1, got.theta2) == (pytest.approx(q[:, 5]), pytest.approx(q[:, 6]))


def rotate(quat, v):
    """``v`` rotated by the unit quaternion ``quat`` (w, x, y, z)."""
    w, x, y, z = quat
    u = np.array((x, y, z))
    return v + 2 * np.cross(u, np.cross(u, v) + w * v)


@pytest.mark.parametrize("yaw,pitch", [(0.7, None), (-2.0, None), (0.7, 0.4), (2.5, -1.1)])
def test_yaw_quaternions_point_the_x_axis_along_yaw_and_pitch(yaw, pitch):
    """``q_z(yaw) q_y(pitch)`` takes x to (cos yaw cos pitch, sin yaw cos pitch, -sin pitch)."""
    quat = yaw_quaternions(np.array([yaw]), None if pitch is None else np.array([pitch]))[0]
    assert np.linalg.norm(quat) == pytest.approx(1.0)
    pt = 0.0 if pitch is None else pitch
    want = (math.cos(yaw) * math.cos(pt), math.sin(yaw) * math.cos(pt), -math.sin(pt))
    assert rotate(quat, np.array((1.0, 0.0, 0.0))) == pytest.approx(want)
    # and the y axis stays horizontal (pitch is about the rotated y)
    assert rotate(quat, np.array((0.0, 1.0, 0.0)))[2] == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("phi", [0.0, 0.6, 2.2, -1.3])
def test_the_footprint_is_a_rectangle_along_the_heading_listed_counter_clockwise(phi):
    fp = Footprint(length=0.5, width=0.44)
    q = (1.0, -2.0, phi, 0.0, 0.0, 0.0, 0.0)
    v = np.array(fp.vertices(q))
    h = np.array((math.cos(phi), math.sin(phi)))
    left = np.array((-h[1], h[0]))
    assert v[1] - v[0] == pytest.approx(0.5 * h)
    assert v[2] - v[1] == pytest.approx(0.44 * left)
    assert v.mean(axis=0) == pytest.approx(q[:2])


@pytest.mark.parametrize("path", [
    Circle(center=(1.0, -0.5), radius=0.8, angular_velocity=0.35, phase=0.4),
    Circle(center=(0.0, 0.0), radius=2.0, angular_velocity=-1.7),
    Sine(start=(0.2, 0.1), speed=0.3, amplitude=0.25, wavenumber=2.5, phase=0.3),
    Line(start=(0.5, 0.5), velocity=(0.2, -0.1)),
])
def test_a_path_s_derivatives_are_those_of_its_positions(path):
    """Velocity and acceleration against central differences of the sampled positions."""
    dt = 1e-4
    for t in (0.0, 0.7, 3.1):
        p0, p1, p2 = (np.array(path.sample(s)[0]) for s in (t - dt, t, t + dt))
        _, v, a = path.sample(t)
        assert v == pytest.approx((p2 - p0) / (2 * dt), rel=1e-6, abs=1e-9)
        assert a == pytest.approx((p0 - 2 * p1 + p2) / dt**2, rel=1e-4, abs=1e-5)


@pytest.mark.parametrize("vmax", [0.4, 1.6])
def test_a_two_pose_waypoint_path_is_the_rest_to_rest_cubic_at_the_speed_limit(vmax):
    """From rest to rest over ``L`` in ``T`` a clamped cubic is ``L (3u^2 - 2u^3)``, peak speed
    ``1.5 L / T``: the shortest ``T`` within ``vmax`` is ``1.5 L / vmax``."""
    L = 2.0
    path = WaypointsPose(poses=((1.0, 1.0, 0.0), (1.0 + L, 1.0, 0.0)), max_speed=vmax,
                         max_turn_rate=0.5)
    T = 1.5 * L / vmax
    assert path.duration == pytest.approx(T)
    (x, _, _), (vx, _, _), _ = path.sample(T / 2)
    assert (x, vx) == pytest.approx((1.0 + L / 2, vmax))


@pytest.mark.parametrize("wmax", [0.3, 2.0])
def test_a_turn_in_place_waypoint_path_is_the_cubic_at_the_turn_rate_limit(wmax):
    """The same cubic in the heading: a turn by ``A`` in place takes ``1.5 A / wmax``."""
    A = 1.0
    path = WaypointsPose(poses=((0.5, 0.5, 0.2), (0.5, 0.5, 0.2 + A)), max_speed=0.5,
                         max_turn_rate=wmax)
    T = 1.5 * A / wmax
    assert path.duration == pytest.approx(T)
    (_, _, th), (_, _, w), _ = path.sample(T / 2)
    assert (th, w) == pytest.approx((0.2 + A / 2, wmax))
