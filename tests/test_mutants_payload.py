"""Payload-side geometry against distances worked out by hand, for one-line bugs bench/mutate.py
found unnoticed: segment-to-polygon distances (an endpoint inside, a crossing, a clear gap to
an edge or a corner, a segment of zero length) and the thick-segment overlap built on them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from payload.friction import FloorFriction, Friction
from payload.geometry import segment_polygon_distance, shape_overlap
from payload.obstacles import BoxObstacle, SegmentObstacle
from payload.shape import Box, convex_hull, polygon_area
from payload.world import PayloadBody, PayloadWorld, PinJoint
from robot.floor import FloorSupport

SQUARE = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))
TILTED = ((0.0, -1.0), (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0))  # |x| + |y| <= 1


@pytest.mark.parametrize("a,b,want", [
    ((-1.0, 2.0), (3.0, 2.0), 1.0),  # parallel above the top edge
    ((0.5, 3.0), (0.5, 5.0), 2.0),  # pointing away from the top edge
    ((2.0, 2.0), (3.0, 3.0), math.sqrt(2.0)),  # nearest points: (2, 2) and the corner (1, 1)
    ((-0.5, 0.5), (-0.5, 0.5), 0.5),  # zero length: a point left of the square
    ((3.0, -1.0), (3.0, 4.0), 2.0),  # the corner-free side: the right edge 2 m away
    ((1.5, -2.0), (3.0, 0.5), None),  # a clear gap to the corner (1, 0): checked below
    ((0.2, 0.3), (5.0, 5.0), 0.0),  # one endpoint inside
    ((-1.0, 0.5), (2.0, 0.5), 0.0),  # through the square, both endpoints outside
])
def test_segment_to_square_distances(a, b, want):
    if want is None:  # distance from (1, 0) to the segment's line, the foot inside the segment
        dx, dy = b[0] - a[0], b[1] - a[1]
        want = abs(dx * (a[1] - 0.0) - dy * (a[0] - 1.0)) / math.hypot(dx, dy)
    assert segment_polygon_distance(a, b, SQUARE) == pytest.approx(want, abs=1e-12)
    assert segment_polygon_distance(b, a, SQUARE) == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("p,inside", [((0.1, 0.2), True), ((0.6, 0.6), False),
                                      ((-0.3, -0.3), True), ((0.3, 0.9), False),
                                      ((-0.9, 0.05), True), ((0.95, -0.1), False)])
def test_a_point_segment_is_inside_the_diamond_exactly_when_abs_x_plus_abs_y_below_1(p, inside):
    d = segment_polygon_distance(p, p, TILTED)
    if inside:
        assert d == 0.0
    else:  # distance to the nearest edge (its foot inside the edge for these points)
        assert d == pytest.approx((abs(p[0]) + abs(p[1]) - 1.0) / math.sqrt(2.0))


def test_a_thick_segment_overlaps_a_polygon_closer_than_its_radius():
    seg = ((-1.0, 2.0), (3.0, 2.0))  # 1 m above the square
    assert shape_overlap(SQUARE, seg, radius=1.1, segment=True)
    assert not shape_overlap(SQUARE, seg, radius=0.9, segment=True)
    assert not shape_overlap(SQUARE, seg, radius=0.0, segment=True)
    assert shape_overlap(SQUARE, ((-1.0, 0.5), (2.0, 0.5)), radius=0.0, segment=True)


@pytest.mark.parametrize("angle", [0.0, math.pi / 32, 0.3, 1.9, -2.5])
@pytest.mark.parametrize("frac", [0.99, 0.999])
def test_a_slide_the_static_limit_can_absorb_in_one_step_stops_exactly(angle, frac):
    """The implicit step's twist is 0 exactly when ``M V / h`` lies in the static limit ``L``;
    a pure slide of momentum ``frac * h mu m g`` (frac < 1) does, on any support. 0.999 lies
    outside the inner polyhedron for some directions, so the Newton path must find the stop."""
    feet = ((0.5, 0.3), (-0.5, 0.3), (-0.5, -0.3), (0.5, -0.3))
    m, I, mu, h = 10.0, 1.0, 0.5, 0.01
    ff = FloorFriction(Friction(mu=mu), FloorSupport(feet, [1.0] * 4), m, I)
    v = frac * h * mu * m * 9.81 / m
    for theta in (0.0, 0.8):
        got = ff.step(v * math.cos(angle), v * math.sin(angle), 0.0, math.cos(theta),
                      math.sin(theta), h)
        assert got == (0.0, 0.0, 0.0)
    # a little faster than the limit: it slides on, slowed by h mu g exactly (pure sliding)
    v2 = 1.5 * h * mu * 9.81
    nx, ny, nw = ff.step(v2 * math.cos(angle), v2 * math.sin(angle), 0.0, 1.0, 0.0, h)
    assert math.hypot(nx, ny) == pytest.approx(0.5 * h * mu * 9.81, rel=1e-6)
    assert math.atan2(ny, nx) == pytest.approx(angle)
    assert nw == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("angle", [0.0, 0.5, math.pi / 2, -2.2])
def test_a_turned_box_has_its_sides_along_its_angle(angle):
    """The corners of a box ``L x W`` at ``angle``: its first side is ``L`` along (cos, sin)
    of the angle, the next ``W`` across it, all corners at the half-diagonal from the centre."""
    L, W, c = 2.0, 0.6, (1.5, -0.5)
    box = BoxObstacle(name="b", center=c, size=(L, W), angle=angle)
    v = [tuple(p) for p in box.vertices]
    u = (math.cos(angle), math.sin(angle))
    assert (v[1][0] - v[0][0], v[1][1] - v[0][1]) == pytest.approx((L * u[0], L * u[1]))
    assert (v[2][0] - v[1][0], v[2][1] - v[1][1]) == pytest.approx((-W * u[1], W * u[0]))
    for p in v:
        assert math.hypot(p[0] - c[0], p[1] - c[1]) == pytest.approx(math.hypot(L, W) / 2)
    xs, ys = [p[0] for p in v], [p[1] for p in v]
    assert box.bounding_box() == pytest.approx((min(xs), min(ys), max(xs), max(ys)))


def test_a_thin_wall_s_bounding_box_grows_by_its_thickness():
    wall = SegmentObstacle(name="w", a=(0.0, 1.0), b=(3.0, 2.0), radius=0.1)
    assert wall.bounding_box() == pytest.approx((-0.1, 0.9, 3.1, 2.1))
    # its drawn outline: a 2 r wide rectangle along the segment
    o = wall.outline()
    assert math.hypot(o[3][0] - o[0][0], o[3][1] - o[0][1]) == pytest.approx(0.2)
    assert math.hypot(o[1][0] - o[0][0], o[1][1] - o[0][1]) == pytest.approx(math.sqrt(10.0))


def test_segments_crossing_a_polygon_away_from_the_origin_touch_it():
    """Crossings through a square at (2..3, 1..2), endpoints outside: distance 0."""
    sq = ((2.0, 1.0), (3.0, 1.0), (3.0, 2.0), (2.0, 2.0))
    for a, b in (((1.5, 1.2), (3.5, 1.9)), ((2.4, 0.2), (2.7, 2.9)), ((1.0, 2.5), (3.5, 0.5))):
        assert segment_polygon_distance(a, b, sq) == 0.0
        assert segment_polygon_distance(b, a, sq) == 0.0
    # and one that passes by: 0.5 m right of the square's right side
    assert segment_polygon_distance((3.5, 0.0), (3.5, 3.0), sq) == pytest.approx(0.5)


def test_the_convex_hull_of_a_ring_and_its_inside_is_the_ring_counter_clockwise():
    ring = [(2.0 + math.cos(a), -1.0 + 0.5 * math.sin(a))
            for a in np.linspace(0.0, 2 * math.pi, 24, endpoint=False)]
    inside = [(2.0 + 0.3 * math.cos(a), -1.0 + 0.2 * math.sin(a)) for a in np.linspace(0, 6, 17)]
    hull = convex_hull(ring + inside + ring[:5])
    assert np.array(sorted(hull)) == pytest.approx(np.array(sorted(ring)))
    assert polygon_area(hull) > 0  # counter-clockwise
    # the ellipse's inscribed 24-gon: area (n / 2) a b sin(2 pi / n)
    assert polygon_area(hull) == pytest.approx(12 * 0.5 * math.sin(2 * math.pi / 24))


def test_a_snapshot_is_not_exact_while_pymunk_may_still_cache_a_contact():
    """pymunk keeps a contact ``collision_persistence`` steps after its last arbiter: snapshots
    from a drift with an arbiter to ``persist`` drifts after it are not exact, the others are
    (centre of mass at the frame origin). The arbiters are read from pymunk's body itself."""
    body = PayloadBody(Box((1.6, 0.4)), mass=8.0)
    wall = SegmentObstacle("wall", (1.2, -2.0), (1.2, 2.0), radius=0.05)
    pins = (PinJoint((-0.7, 0.05)), PinJoint((0.6, -0.1)))
    pw = PayloadWorld(body, (0.1, -0.2, 0.0), pins, Friction(mu=0.2), [wall])
    persist = int(pw.space.collision_persistence)
    h, touched, exact = 1e-3, [], []
    for k in range(1000):
        push = [(-60.0 if k < 600 else 60.0, 0.0)] * 2
        pw.kick(push, 0.5 * h)
        pw.apply_friction(h)
        pw.drift(h)
        pw.kick(push, 0.5 * h)
        arbiters: list[object] = []
        pw.body.each_arbiter(arbiters.append)
        touched.append(bool(arbiters))
        exact.append(pw.save().exact)
    assert any(touched) and not touched[-1]  # it touched the wall, then left it
    want = [not any(touched[max(0, k - persist):k + 1]) for k in range(len(touched))]
    assert exact == want
