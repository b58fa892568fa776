"""Floor friction integrated over the support (payload/friction.py, robot/floor.py) against
physics: a fine numerical integration of Coulomb friction over the shape, the published
terminal motion of sliding, spinning discs and rings, its limits (pure sliding, pure spin,
sticking under a wrench inside the static limit, never adding energy)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from payload.friction import Friction
from payload.shape import Box, Circle, Compound, Polygon
from payload.world import PayloadBody, PayloadWorld
from robot.floor import FloorSupport

MU, M, G = 0.3, 10.0, 9.81
QUAD = Polygon(((-0.5, -0.2), (0.7, -0.3), (0.4, 0.5), (-0.3, 0.4)))
ELL = Compound(((( -0.6, -0.1), (0.6, -0.1), (0.6, 0.1), (-0.6, 0.1)),
                ((0.4, 0.1), (0.6, 0.1), (0.6, 0.7), (0.4, 0.7))))
SHAPES = {"box": Box((1.6, 0.4)), "polygon": QUAD, "circle": Circle(0.45), "compound": ELL}
QUADRATURE_ERROR = 0.02
"""What the default quadrature (about 128 cells) is stated to get right: the force within this
fraction of ``mu m g`` and the moment within this fraction of ``mu m g`` times the support's
reach, at any twist (measured over the twists here, force / moment: box 0.012 / 0.005,
circle 0.006 / 0.005, compound 0.015 / 0.009, polygon 0.006 / 0.005; the error comes from the
cells around the centre of rotation, where the direction of sliding turns)."""


def fine(shape, n: int = 600) -> tuple[np.ndarray, np.ndarray]:
    """An independent fine rule: the midpoints of an ``n x n`` grid over the bounding box that
    fall inside the shape (its convex pieces by half-plane tests, a disc by its radius), equal
    weights."""
    if isinstance(shape, Circle):
        R = shape.radius
        x = (np.arange(n) + 0.5) / n * 2 * R - R
        X, Y = np.meshgrid(x, x)
        inside = X**2 + Y**2 <= R * R
    else:
        pieces = shape.pieces()
        allv = np.array([v for p in pieces for v in p])
        lo, hi = allv.min(axis=0), allv.max(axis=0)
        X, Y = np.meshgrid(lo[0] + (np.arange(n) + 0.5) / n * (hi[0] - lo[0]),
                           lo[1] + (np.arange(n) + 0.5) / n * (hi[1] - lo[1]))
        inside = np.zeros(X.shape, bool)
        for p in pieces:
            here = np.ones(X.shape, bool)
            for (x0, y0), (x1, y1) in zip(p, p[1:] + p[:1]):
                here &= (x1 - x0) * (Y - y0) - (y1 - y0) * (X - x0) >= 0
            inside |= here
    pts = np.column_stack([X[inside], Y[inside]])
    return pts, np.full(len(pts), 1.0 / len(pts))


def coulomb_sum(pts: np.ndarray, w: np.ndarray, com, twist) -> np.ndarray:
    """Coulomb friction per unit ``mu m g`` summed point by point (no shared code)."""
    vx, vy, om = twist
    r = pts - np.asarray(com)
    u = np.column_stack([vx - om * r[:, 1], vy + om * r[:, 0]])
    d = u / np.linalg.norm(u, axis=1, keepdims=True)
    f = -(w[:, None] * d)
    return np.array([f[:, 0].sum(), f[:, 1].sum(), (r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]).sum()])


def twists(rng, reach: float, n: int = 40):
    """Random twists: centres of rotation inside, near and far from the support, both senses,
    and pure translations."""
    out = []
    for k in range(n):
        th = rng.uniform(0, 2 * np.pi)
        if k % 8 == 0:
            out.append((math.cos(th), math.sin(th), 0.0))
            continue
        rho = reach * rng.choice([0.0, 0.3, 0.7, 1.0, 2.0, 10.0]) * rng.uniform(0.5, 1.0)
        w = rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 3.0)
        cx, cy = rho * math.cos(th), rho * math.sin(th)
        out.append((w * cy, -w * cx, w))
    return out


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_the_quadrature_equals_a_fine_integration_of_coulomb_friction(name):
    shape = SHAPES[name]
    com = shape.centroid()
    support = Friction(mu=MU).support(shape, com)
    pts, w = fine(shape)
    assert abs(w.sum() - 1.0) < 1e-12
    rng = np.random.default_rng(3)
    worst_f = worst_t = 0.0
    for tw in twists(rng, support.reach):
        want = coulomb_sum(pts, w, com, tw)
        got = np.array(support.coulomb(*tw))
        worst_f = max(worst_f, float(np.hypot(*(got[:2] - want[:2]))))
        worst_t = max(worst_t, abs(got[2] - want[2]) / support.reach)
    assert worst_f < QUADRATURE_ERROR and worst_t < QUADRATURE_ERROR, (worst_f, worst_t)


def test_support_points_are_summed_exactly_with_their_shares():
    feet = ((-0.7, -0.3, 1.0), (0.7, -0.3, 1.0), (0.7, 0.3, 2.0), (-0.7, 0.3, 2.0))
    com = (0.0, 0.1)  # where these shares put the weight's resultant
    support = Friction(mu=MU, supports=feet).support(Box((1.6, 0.8)), com)
    pts = np.array([f[:2] for f in feet])
    w = np.array([f[2] for f in feet]) / 6.0
    for tw in twists(np.random.default_rng(5), support.reach):
        np.testing.assert_allclose(support.coulomb(*tw), coulomb_sum(pts, w, com, tw),
                                   rtol=0, atol=1e-14)


def test_feet_whose_shares_put_the_weight_elsewhere_than_the_centre_of_mass_are_refused():
    from robot.floor import SupportError

    feet = ((-0.7, -0.3, 1.0), (0.7, -0.3, 1.0), (0.7, 0.3, 2.0), (-0.7, 0.3, 2.0))
    with pytest.raises(SupportError, match=r"put the weight at \(0, 0.1\) m, but the centre "
                       r"of mass is at \(0.05, 0.1\) m"):
        Friction(mu=MU, supports=feet).support(Box((1.6, 0.8)), (0.05, 0.1))


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_pure_sliding_gives_mu_m_g_through_the_centre_of_mass(name):
    """The rigid floor's pressure has its resultant at the centre of mass wherever that is:
    sliding without turning, the friction has no moment about it (a uniform pressure off the
    centre of mass would give (centroid - com) x F, a moment a body resting on the floor
    cannot feel)."""
    shape = SHAPES[name]
    com = (0.03, -0.02)  # off the centroid
    support = Friction(mu=MU).support(shape, com)
    for th in np.linspace(0, 2 * np.pi, 7):
        f = support.coulomb(0.4 * math.cos(th), 0.4 * math.sin(th), 0.0)
        np.testing.assert_allclose(f[:2], [-math.cos(th), -math.sin(th)], atol=1e-12)
        assert abs(f[2]) < 1e-12


def test_pure_spin_of_a_disc_gives_two_thirds_of_its_radius():
    R = 0.45
    support = Friction(mu=MU).support(Circle(R), (0.0, 0.0))
    f = support.coulomb(0.0, 0.0, 2.0)
    assert np.hypot(f[0], f[1]) < 1e-12
    # the cells' centroids give the exact mean of |r| ring by ring: 2 R / 3
    assert f[2] == pytest.approx(-2.0 / 3.0 * R, rel=2e-3)


def test_a_payload_that_slides_fast_and_turns_slowly_feels_little_friction_torque():
    """The coupling: at v = 0.3 m/s and w = 0.1 rad/s a 1.2 m triangle feels a few percent of
    its pure-spin torque (two independent Coulomb laws would give all of it)."""
    tri = Polygon(((0.7, 0.0), (-0.35, 0.606), (-0.35, -0.606)))
    support = Friction(mu=MU).support(tri, tri.centroid())
    spin = abs(support.coulomb(0.0, 0.0, 0.1)[2])
    slide = abs(support.coulomb(0.3, 0.0, 0.1)[2])
    assert slide < 0.1 * spin
    pts, w = fine(tri)
    assert slide == pytest.approx(abs(coulomb_sum(pts, w, tri.centroid(), (0.3, 0.0, 0.1))[2]),
                                  rel=0.05)


# ------------------------------------------------------------------------- published results
def terminal_ratio(body: PayloadBody, friction: Friction, R: float) -> tuple[float, float]:
    """Slide and spin ``body`` until it stops (no pins, the world's scheme at 0.2 ms steps: the
    ratio approaches its end value algebraically, so the end is resolved finely); the ratio
    v / (R w) when ``v + R |w|`` has fallen below 0.1 % of its start, and how many steps apart
    the sliding and the spinning stopped."""
    pw = PayloadWorld(body, (0.0, 0.0, 0.0), [], friction)
    h = 2e-4
    v0 = math.hypot(*body.initial_velocity[:2]) + R * abs(body.initial_velocity[2])
    ratio = None
    stop_v = stop_w = None
    for k in range(200000):
        pw.kick([], h / 2)
        pw.apply_friction(h)
        pw.drift(h)
        pw.kick([], h / 2)
        (vx, vy), w = pw.body.velocity, pw.body.angular_velocity
        v = math.hypot(vx, vy)
        if ratio is None and v + R * abs(w) < 1e-3 * v0:
            ratio = v / (R * abs(w))
        if stop_v is None and v == 0.0:
            stop_v = k
        if stop_w is None and w == 0.0:
            stop_w = k
        if stop_v is not None and stop_w is not None:
            break
    assert ratio is not None and stop_v is not None and stop_w is not None
    return ratio, abs(stop_v - stop_w)


DISC_RATIO = 0.653
"""Farkas, Bartels, Unger and Wolf, Phys. Rev. Lett. 90, 248302 (2003): a uniform disc under
uniform pressure ends its motion with v / (R w) = 0.653, whatever its start."""
RING_RATIO = 1.0
"""Weidman and Malhotra, Phys. Rev. Lett. 95, 264303 (2005): a thin ring (all its weight and
mass on its rim, I = m R^2) ends with v / (R w) = 1."""


def ratio_of_law(support: FloorSupport, inertia_ratio: float, R: float) -> float:
    """The fixed point of d(v / R w)/dt = 0 from the law itself: f(e) = e (m R^2 / I) t(e)."""
    from scipy.optimize import brentq

    def g(e: float) -> float:
        f = support.coulomb(e * R, 0.0, 1.0)
        return -f[0] + e * inertia_ratio * f[2] / R

    return brentq(g, 0.1, 3.0)


def test_the_disc_law_ends_at_the_published_ratio_within_its_quadrature_error():
    support = Friction(mu=MU).support(Circle(0.45), (0.0, 0.0))
    assert ratio_of_law(support, 2.0, 0.45) == pytest.approx(DISC_RATIO, abs=0.015)


@pytest.mark.parametrize("start", [(1.0, 0.0, 5.0), (0.6, 0.0, -2.0), (2.0, -1.0, 1.0),
                                   (0.5, 1.0, 1.5)])
def test_a_disc_stops_sliding_and_spinning_together_at_the_published_ratio(start):
    """From starts on either side of the end ratio (v / R w from 0.44 to 5) the ratio ends at
    the law's fixed point (within 0.015: its approach is algebraic, not reached in full), which
    is the published 0.653 within the quadrature's error."""
    R = 0.45
    body = PayloadBody(Circle(R), M, initial_velocity=start)
    friction = Friction(mu=MU)
    ratio, apart = terminal_ratio(body, friction, R)
    assert ratio == pytest.approx(ratio_of_law(friction.support(body.shape, (0, 0)), 2.0, R),
                                  abs=0.015)
    assert ratio == pytest.approx(DISC_RATIO, abs=0.02)
    assert apart <= 3  # within three 0.2 ms steps of each other


@pytest.mark.parametrize("start", [(1.0, 0.0, 4.0), (0.5, 0.5, -3.0), (1.5, 0.0, 1.0)])
def test_a_ring_stops_sliding_and_spinning_together_at_its_published_ratio(start):
    R, n = 0.45, 96
    rim = tuple((R * math.cos(2 * math.pi * k / n), R * math.sin(2 * math.pi * k / n), 1.0)
                for k in range(n))
    body = PayloadBody(Circle(R), M, inertia=M * R * R, initial_velocity=start)
    friction = Friction(mu=MU, supports=rim)
    ratio, apart = terminal_ratio(body, friction, R)
    assert ratio == pytest.approx(RING_RATIO, abs=0.01)
    assert apart <= 3
    # and the law's own fixed point is the published one
    assert ratio_of_law(friction.support(body.shape, (0, 0)), 1.0, R) == pytest.approx(
        RING_RATIO, abs=1e-3)


def test_the_ring_law_equals_its_one_dimensional_integral():
    """The rim's friction at v = e R w, by adaptive quadrature of the exact integral."""
    R, n = 1.0, 96
    rim = [(math.cos(2 * math.pi * k / n), math.sin(2 * math.pi * k / n)) for k in range(n)]
    support = FloorSupport(rim, [1.0] * n)
    for e in (0.3, 0.8, 1.5):
        def ux(p: float, e: float = e) -> float:
            return e - math.sin(p)

        def norm(p: float, e: float = e) -> float:
            return math.hypot(ux(p, e), math.cos(p))

        F = quad(lambda p: ux(p) / norm(p), 0, 2 * math.pi, limit=200)[0] / (2 * math.pi)
        T = quad(lambda p: (math.cos(p) ** 2 - math.sin(p) * ux(p)) / norm(p), 0, 2 * math.pi,
                 limit=200)[0] / (2 * math.pi)
        f = support.coulomb(e * R, 0.0, 1.0)
        assert f[0] == pytest.approx(-F, abs=2e-3) and f[2] == pytest.approx(-T * R, abs=2e-3)


# ------------------------------------------------------------------------------------ limits
def pushed(pw: PayloadWorld, wrench, h: float) -> None:
    """One step of the world's scheme with a constant wrench (N, N m about the centre of mass)
    in place of the pins: kick h/2, friction, drift, kick h/2."""
    b = pw.body
    for _ in range(2):
        b.velocity = (b.velocity.x + wrench[0] * h / 2 / b.mass,
                      b.velocity.y + wrench[1] * h / 2 / b.mass)
        b.angular_velocity += wrench[2] * h / 2 / b.moment
        pw.sync()
        if _ == 0:
            pw.apply_friction(h)
            pw.drift(h)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_a_payload_at_rest_sticks_under_a_wrench_inside_the_static_limit(name):
    shape = SHAPES[name]
    body = PayloadBody(shape, M)
    fr = Friction(mu=MU)
    k = MU * M * G
    support = fr.support(shape, body.center_of_mass())
    rng = np.random.default_rng(11)
    for tw in twists(rng, support.reach, 12):
        limit = np.array(support.coulomb(*tw)) * k  # on the boundary of the static limit
        c, s = math.cos(0.3), math.sin(0.3)  # the payload's heading: the world frame's wrench
        limit = np.array([c * limit[0] - s * limit[1], s * limit[0] + c * limit[1], limit[2]])
        for scale, moves in ((0.9, False), (1.1, True)):
            pw = PayloadWorld(body, (0.0, 0.0, 0.3), [], fr)
            p0 = pw.body.position
            for _ in range(200):
                pushed(pw, -scale * limit, 1e-3)
            moved = np.hypot(*(pw.body.position - p0)) + abs(pw.body.angle - 0.3)
            assert (moved > 1e-6) == moves, (tw, scale, moved)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_friction_never_adds_energy(name):
    """At every step of a payload pushed about at random, the friction's impulse takes kinetic
    energy out (its power is <= 0)."""
    body = PayloadBody(SHAPES[name], M, initial_velocity=(0.2, -0.1, 0.5))
    pw = PayloadWorld(body, (0.0, 0.0, 0.0), [], Friction(mu=MU, viscous=2.0))
    rng = np.random.default_rng(2)
    h = 1e-3
    for k in range(3000):
        wrench = rng.normal(0, 40, 3) if k % 300 < 150 else np.zeros(3)
        b = pw.body
        b.velocity = (b.velocity.x + wrench[0] * h / b.mass, b.velocity.y + wrench[1] * h / b.mass)
        b.angular_velocity += wrench[2] * h / b.moment
        pw.sync()
        e0 = pw.kinetic_energy()
        pw.apply_friction(h)
        fx, fy, tz = pw.last_friction
        (vx, vy), w = pw.body.velocity, pw.body.angular_velocity
        assert fx * vx + fy * vy + tz * w <= 1e-12
        assert pw.kinetic_energy() <= e0 * (1 + 1e-12)
        pw.drift(h)
