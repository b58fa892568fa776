"""robot.pose_path: every payload plan's analytic derivatives against finite differences of its
own pose, the smooth start from rest, and the waypoint spline's promises (through every pose,
never faster than its limits)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from robot.pose_path import (
    ArcPose,
    HoldPose,
    LinePose,
    WaypointsPose,
    make_pose_path,
    point_on_body,
)

H = 1e-5  # s, finite-difference step

PLANS = {
    "hold": HoldPose((0.3, -0.2, 0.4)),
    "line": LinePose((0.1, 0.2, 0.3), (0.4, -0.25), angular_velocity=0.3, ramp=1.5),
    "line, no ramp": LinePose((0.0, 0.0, 0.0), (0.2, 0.1), ramp=0.0),
    "arc, turning with it": ArcPose((0.5, 2.0), 1.7, -1.2, angular_speed=0.35, heading=0.2,
                                    ramp=1.2),
    "arc, clockwise, fixed heading": ArcPose((0.0, 0.0), 2.5, 0.4, angular_speed=-0.2,
                                             heading=-0.5, rotate=False, ramp=0.8),
    "waypoints": WaypointsPose(((0.0, 0.0, 0.0), (0.8, 0.3, 0.4), (1.5, -0.2, -0.3),
                                (2.0, 0.5, 0.6)), max_speed=0.4, max_turn_rate=0.5),
}


def times(plan) -> np.ndarray:
    """Sample times before, during and after the ramp (and past a waypoint path's end), none
    within a few finite-difference steps of a kink of the third derivative."""
    end = plan.duration if isinstance(plan, WaypointsPose) else 6.0
    t = np.linspace(-0.5, end + 1.0, 97)
    kinks = [0.0, getattr(plan, "ramp", 0.0), end]
    if isinstance(plan, WaypointsPose):
        kinks += list(plan._spline.x)  # the spline's knots
    return np.array([x for x in t if min(abs(x - k) for k in kinks) > 100 * H])


def pose(plan, t: float) -> np.ndarray:
    return np.array(plan.sample(t)[0])


def rates(plan, t: float) -> tuple[np.ndarray, np.ndarray]:
    _, v, a = plan.sample(t)
    return np.array(v), np.array(a)


@pytest.mark.parametrize("name", PLANS)
def test_velocity_and_acceleration_are_the_derivatives_of_the_pose(name):
    plan = PLANS[name]
    for t in times(plan):
        v, a = rates(plan, t)
        v_fd = (pose(plan, t + H) - pose(plan, t - H)) / (2 * H)
        a_fd = (rates(plan, t + H)[0] - rates(plan, t - H)[0]) / (2 * H)
        np.testing.assert_allclose(v, v_fd, rtol=0, atol=1e-8, err_msg=f"velocity at t={t}")
        np.testing.assert_allclose(a, a_fd, rtol=0, atol=1e-7, err_msg=f"acceleration, t={t}")


@pytest.mark.parametrize("name", [n for n, p in PLANS.items() if getattr(p, "ramp", 0) > 0])
def test_ramp_starts_from_rest_with_continuous_acceleration(name):
    plan = PLANS[name]
    T = plan.ramp
    for t in (-1.0, 0.0):
        v, a = rates(plan, t)
        assert np.all(v == 0.0) and np.all(a == 0.0), t
    np.testing.assert_array_equal(pose(plan, -1.0), pose(plan, 0.0))
    # no jump of the acceleration where the ramp starts and ends, nor anywhere between
    for k in (0.0, T):
        a_before, a_after = rates(plan, k - 1e-9)[1], rates(plan, k + 1e-9)[1]
        np.testing.assert_allclose(a_before, a_after, rtol=0, atol=1e-7)
    t = np.linspace(-0.2, T + 0.5, 4001)
    acc = np.array([rates(plan, x)[1] for x in t])
    jerk_bound = 1.6 * np.abs(acc).max() / T * 6  # smoothstep: |sddd| <= 6/T^2, |sdd| <= 1.5/T
    assert np.abs(np.diff(acc, axis=0)).max() <= jerk_bound * (t[1] - t[0]) + 1e-12
    # the cruise rate is reached at the end of the ramp and kept
    v_end, v_later = rates(plan, T)[0], rates(plan, T + 2.0)[0]
    if isinstance(plan, LinePose):
        np.testing.assert_allclose(v_later, [*plan.velocity, plan.angular_velocity], atol=1e-15)
        np.testing.assert_allclose(v_end, v_later, atol=1e-15)
    else:
        assert math.hypot(*v_later[:2]) == pytest.approx(abs(plan.angular_speed) * plan.radius)
        assert math.hypot(*v_end[:2]) == pytest.approx(math.hypot(*v_later[:2]))


def test_hold_and_a_rampless_line():
    (p, v, a) = PLANS["hold"].sample(3.0)
    assert p == (0.3, -0.2, 0.4) and v == a == (0.0, 0.0, 0.0)
    line = PLANS["line, no ramp"]
    np.testing.assert_allclose(line.sample(2.0)[0], (0.4, 0.2, 0.0))
    np.testing.assert_allclose(line.sample(1e-9)[1], (0.2, 0.1, 0.0))


def test_arc_keeps_its_radius_and_heading_to_the_tangent():
    arc = PLANS["arc, turning with it"]
    for t in np.linspace(0, 8, 33):
        (x, y, th), (vx, vy, w), _ = arc.sample(t)
        assert math.hypot(x - 0.5, y - 2.0) == pytest.approx(1.7, abs=1e-12)
        polar = math.atan2(y - 2.0, x - 0.5)
        # heading - polar angle is constant when the body turns with the arc
        d = (th - polar) - (0.2 - (-1.2))
        assert abs((d + math.pi) % (2 * math.pi) - math.pi) < 1e-9
    fixed = PLANS["arc, clockwise, fixed heading"]
    assert all(fixed.sample(t)[0][2] == -0.5 for t in (0.0, 1.0, 5.0))


# ---------------------------------------------------------------------------------- waypoints
def check_waypoints(path: WaypointsPose, poses) -> None:
    end = path.duration
    # densely (the spline itself, vectorized; sample() is checked against it on a subset)
    t = np.linspace(0.0, end, 200_001)
    P, v = path._spline(t), path._spline(t, 1)
    for k in range(0, len(t) - 1, 10_007):
        np.testing.assert_allclose(path.sample(t[k])[1], v[k], rtol=0, atol=1e-15)
    speed, turn = np.hypot(v[:, 0], v[:, 1]), np.abs(v[:, 2])
    assert speed.max() <= path.max_speed * (1 + 1e-9), speed.max() / path.max_speed
    assert turn.max() <= path.max_turn_rate * (1 + 1e-9), turn.max() / path.max_turn_rate
    # at rest at both ends, on the first and the last pose
    for x in (0.0, end):
        np.testing.assert_allclose(path.sample(x)[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(path.sample(0.0)[0], poses[0], atol=1e-12)
    np.testing.assert_allclose(path.sample(end)[0], path.sample(end + 5.0)[0], atol=1e-12)
    # through every pose (heading modulo a turn): the nearest approach, refined, is nil
    for target in poses:
        dth = (P[:, 2] - target[2] + math.pi) % (2 * math.pi) - math.pi
        k = int(np.argmin((P[:, 0] - target[0]) ** 2 + (P[:, 1] - target[1]) ** 2 + dth**2))

        def miss(x: float, target=target) -> float:
            p = path.sample(x)[0]
            dth = (p[2] - target[2] + math.pi) % (2 * math.pi) - math.pi
            return (p[0] - target[0]) ** 2 + (p[1] - target[1]) ** 2 + dth**2

        lo, hi = t[max(k - 2, 0)], t[min(k + 2, len(t) - 1)]
        best = minimize_scalar(miss, bounds=(lo, hi), method="bounded",
                               options={"xatol": 1e-12})
        assert math.sqrt(best.fun) < 1e-6, (target, best.fun)


def test_waypoints_pass_through_their_poses_within_the_limits():
    path = PLANS["waypoints"]
    check_waypoints(path, path.poses)


def test_waypoints_turn_the_short_way_round():
    """Headings 3.0 then -3.0 rad: 0.28 rad through pi, not 6 rad back."""
    path = WaypointsPose(((0.0, 0.0, 3.0), (0.5, 0.0, -3.0)), max_speed=0.5, max_turn_rate=0.2)
    check_waypoints(path, path.poses)
    th = np.array([path.sample(x)[0][2] for x in np.linspace(0, path.duration, 101)])
    assert th.min() >= 3.0 - 1e-12 and th.max() <= 2 * math.pi - 3.0 + 1e-12


def test_waypoints_sample_is_the_splines_own_value_whatever_was_asked_before():
    """A tick asks for the same time many times and the last sample is kept: in any order of
    times (repeated, interleaved, before the start, past the end, -0.0) every sample is the
    spline's own evaluation at that time, bit for bit."""
    path = PLANS["waypoints"]
    sp, end = path._spline, path.duration
    ts = [0.3, 0.3, 1.7, 0.3, 1.7, 1.7, -0.0, 0.0, -0.4, end + 1.0, 0.3, end, end]

    def direct(t: float):
        if t >= end:  # the last pose as given (unwrapped), at rest
            return path._last, (0.0,) * 3, (0.0,) * 3
        x = max(t, 0.0)
        p, v, a = (tuple(map(float, sp(x, k))) for k in range(3))
        return (p, v, a) if t >= 0.0 else (p, (0.0,) * 3, (0.0,) * 3)

    for t in ts:
        got, want = path.sample(t), direct(t)
        assert np.array(got).tobytes() == np.array(want).tobytes(), t


def test_waypoints_refuse_bad_poses():
    with pytest.raises(ValueError, match="at least two poses"):
        WaypointsPose(((0.0, 0.0, 0.0),))
    with pytest.raises(ValueError, match="equal"):
        WaypointsPose(((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)))


coordinate = st.floats(-3.0, 3.0, allow_nan=False)
heading = st.floats(-math.pi, math.pi, allow_nan=False)
waypoint_sets = st.lists(st.tuples(coordinate, coordinate, heading), min_size=2, max_size=5)


@settings(max_examples=40, deadline=None)
@given(waypoint_sets, st.floats(0.05, 1.0), st.floats(0.05, 1.5))
def test_any_waypoints_pass_through_their_poses_within_the_limits(poses, v_max, w_max):
    # consecutive poses apart, so that every segment has a length or a turn to time
    for a, b in zip(poses, poses[1:]):
        if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-2 and abs(b[2] - a[2]) < 1e-2:
            return
    path = WaypointsPose(tuple(poses), max_speed=v_max, max_turn_rate=w_max)
    check_waypoints(path, poses)


def test_make_pose_path_takes_lists():
    path = make_pose_path("waypoints", poses=[[0, 0, 0], [1, 0, 0]], max_speed=0.3)
    assert isinstance(path, WaypointsPose) and path.poses == ((0, 0, 0), (1, 0, 0))
    with pytest.raises(KeyError):
        make_pose_path("spiral")


# ------------------------------------------------------------------------------ point_on_body
@pytest.mark.parametrize("name", PLANS)
def test_point_on_body_derivatives(name):
    plan = PLANS[name]
    p = (0.35, -0.6)

    def point(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return tuple(np.array(x) for x in point_on_body(plan.sample(t), p))

    for t in times(plan):
        x, v, a = point(t)
        v_fd = (point(t + H)[0] - point(t - H)[0]) / (2 * H)
        a_fd = (point(t + H)[1] - point(t - H)[1]) / (2 * H)
        np.testing.assert_allclose(v, v_fd, rtol=0, atol=1e-8, err_msg=f"velocity at t={t}")
        np.testing.assert_allclose(a, a_fd, rtol=0, atol=1e-7, err_msg=f"acceleration, t={t}")
        # rigid: the point keeps its distance to the frame origin
        (ox, oy, th), _, _ = plan.sample(t)
        assert math.hypot(x[0] - ox, x[1] - oy) == pytest.approx(math.hypot(*p), abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.tuples(coordinate, coordinate, heading), st.tuples(*[st.floats(-2, 2)] * 3),
       st.tuples(*[st.floats(-2, 2)] * 3), st.tuples(coordinate, coordinate),
       st.floats(-1.0, 1.0))
def test_point_on_body_of_any_motion(pose0, vel, acc, p, dt):
    """A body moving with constant acceleration (a quadratic pose in time): the point's
    velocity and acceleration are the derivatives of its position."""

    def sample(t: float):
        return (tuple(pose0[i] + vel[i] * t + 0.5 * acc[i] * t * t for i in range(3)),
                tuple(vel[i] + acc[i] * t for i in range(3)), acc)

    def at(t: float) -> list[np.ndarray]:
        return [np.array(x) for x in point_on_body(sample(t), p)]

    h = 1e-6
    x, v, a = at(dt)
    np.testing.assert_allclose(v, (at(dt + h)[0] - at(dt - h)[0]) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(a, (at(dt + h)[1] - at(dt - h)[1]) / (2 * h), atol=1e-5)


def test_the_waypoint_spline_is_scipys_clamped_cubic_spline():
    """The spline's coefficients are solved in Python floats (not LAPACK's banded solve, whose
    bits depend on the CPU): the same curve as scipy's CubicSpline(bc_type="clamped")."""
    from scipy.interpolate import CubicSpline

    from robot.pose_path import _clamped_spline

    rng = np.random.default_rng(7)
    for n in (2, 3, 4, 9):
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 2.0, n - 1))])
        P = rng.normal(size=(n, 3))
        ref, mine = CubicSpline(t, P, bc_type="clamped"), _clamped_spline(t, P)
        ts = np.linspace(0.0, t[-1], 301)
        for d in (0, 1, 2):
            np.testing.assert_allclose(mine(ts, d), ref(ts, d), rtol=1e-10, atol=1e-10)


def test_the_waypoint_spline_evaluates_to_scipys_ppoly_bits():
    """The spline is evaluated without SciPy (whose interpolate module costs half a second to
    import in each process), to the bits of scipy's own PPoly of the same coefficients: at
    random times, on the knots, at both ends and beyond them, value and two derivatives."""
    from scipy.interpolate import PPoly

    from robot.pose_path import _clamped_spline

    rng = np.random.default_rng(11)
    for n in (2, 3, 5, 12):
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 3.0, n - 1))])
        P = rng.normal(scale=5.0, size=(n, 3))
        mine = _clamped_spline(t, P)
        ref = PPoly(mine.c, mine.x)
        ts = np.concatenate([rng.uniform(-0.5, t[-1] + 0.5, 400), t, np.nextafter(t, -1.0),
                             np.nextafter(t, 10.0 * t[-1] + 1.0), [-0.0]])
        for nu in (0, 1, 2):
            want = ref(ts, nu)
            assert mine(ts, nu).tobytes() == want.tobytes(), (n, nu)
            assert all(mine(x, nu).tobytes() == want[i].tobytes() for i, x in enumerate(ts))


def test_the_waypoint_splines_one_pass_is_its_three_evaluations():
    """``pva`` (the value and both derivatives in one pass, what a waypoint plan's sample
    uses) gives the bits of the three evaluations one by one, signed zeros included."""
    from robot.pose_path import _clamped_spline

    rng = np.random.default_rng(5)
    for n in (2, 3, 6):
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 3.0, n - 1))])
        P = rng.normal(scale=3.0, size=(n, 3))
        P[1 % n, 2] = 0.0
        sp = _clamped_spline(t, P)
        ts = np.concatenate([rng.uniform(-0.5, t[-1] + 0.5, 300), t, np.nextafter(t, -1.0),
                             [-0.0, 0.0]])
        for x in ts.tolist():
            got = sp.pva(x)
            for nu in (0, 1, 2):
                assert np.array(got[nu]).tobytes() == sp(x, nu).tobytes(), (n, x, nu)


@settings(max_examples=500, deadline=None)
@given(st.lists(st.floats(-10.0, 10.0, allow_nan=False), min_size=2, max_size=4))
def test_the_real_roots_are_numpys(coefficients):
    from robot.pose_path import _real_roots

    c = np.array(coefficients)
    if abs(c[0]) < 1e-3:
        c[0] = 1e-3 if c[0] >= 0 else -1e-3  # a well-defined degree
    want = sorted(r.real for r in np.roots(c) if abs(r.imag) < 1e-7 * max(1.0, abs(r)))
    got = sorted(_real_roots(c.tolist()))
    # near a double root the two computations may see one root, two or none: compare values
    for r in got:
        assert abs(np.polyval(c, r)) <= 1e-7 * max(1.0, np.abs(c).max() * max(1.0, abs(r)) ** 3)
    if all(abs(a - b) > 1e-4 for a in want for b in want if a is not b):
        assert len(got) == len(want)
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-8)
