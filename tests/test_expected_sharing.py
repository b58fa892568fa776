"""Force sharing and load metrics against values derived here, independently of the code they
test: ``equal_share``'s feedforward against the wrench the plan needs (``m a`` of the centre of
mass and ``I alpha``, with the floor friction summed foot by foot, on a payload that turns), and
the load shares of pin forces with a known internal part."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from payload.metrics import pin_metrics, transport_metrics
from robot.pose_path import ArcPose, LinePose
from robot.sharing import PayloadBelief, SharingContext
from robot.strategies import make_strategy

MASS, INERTIA, COM, MU, VISCOUS, G = 12.0, 1.7, (0.12, -0.05), 0.3, 2.5, 9.81
FEET = ((-0.6, -0.2), (0.6, -0.2), (0.6, 0.25), (-0.5, 0.2))
SHARES = (1.0, 1.0, 2.0, 1.5)
ANCHORS = ((-0.7, 0.1), (0.75, 0.15), (0.05, -0.3))
ARC = ArcPose(center=(0.5, 2.0), radius=2.0, start_angle=-math.pi / 2, angular_speed=0.35,
              heading=0.4, rotate=True, ramp=1.0)


def rot(th: float) -> np.ndarray:
    return np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])


def cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def needed_wrench(plan, t: float, mu: float = MU, viscous: float = VISCOUS) -> np.ndarray:
    """The net wrench (N, N, N m about the centre of mass, world frame) the robots must apply
    for the planned motion: m a_C + I alpha of the rigid body, less the floor's friction, each
    foot ``k`` sliding with its own velocity ``u_k = v_o + w x (P_k - o)`` and feeling
    ``-p_k (mu m g u_k / |u_k| + c u_k)`` (p_k its share of the weight)."""
    (_, _, th), (vx, vy, w), (ax, ay, al) = plan.sample(t)
    vo, ao = np.array((vx, vy)), np.array((ax, ay))
    R = rot(th)
    rc = R @ np.array(COM)  # from the frame origin to the centre of mass, world frame
    perp = np.array((-rc[1], rc[0]))
    a_c = ao + al * perp - w * w * rc  # tangential and centripetal terms
    F = np.zeros(2)
    Mz = 0.0
    p = np.array(SHARES) / sum(SHARES)
    for foot, pk in zip(FEET, p):
        r = R @ np.array(foot)
        u = vo + w * np.array((-r[1], r[0]))
        f = -pk * (mu * MASS * G * u / np.linalg.norm(u) + viscous * u)
        F += f
        Mz += cross(r - rc, f)
    return np.array((*(MASS * a_c - F), INERTIA * al - Mz))


def contexts(plan, mu: float = MU, viscous: float = VISCOUS) -> list[SharingContext]:
    belief = PayloadBelief(mass=MASS, inertia=INERTIA, com=COM, mu=mu, viscous=viscous, g=G,
                           support=(FEET, SHARES))
    return [SharingContext(i, plan, belief, ANCHORS, (0.0, -0.5, 0.0)) for i in
            range(len(ANCHORS))]


@pytest.mark.parametrize("mu, viscous", [(MU, VISCOUS), (MU, 0.0), (0.0, 0.0)])
@pytest.mark.parametrize("plan", [ARC, LinePose(start=(0.3, -0.2, 2.1), velocity=(0.25, -0.1),
                                                angular_velocity=-0.2, ramp=1.5)],
                         ids=["arc", "turning_line"])
def test_equal_share_feeds_forward_the_minimum_norm_forces_of_the_wrench_the_plan_needs(
        plan, mu, viscous):
    """Summed over the robots, the desired forces make the needed wrench (force and moment
    about the centre of mass), and they are the minimum-norm ones: in the row space of the
    grasp matrix, built here in the world frame from the anchors' world positions."""
    robots = [make_strategy("equal_share", c) for c in contexts(plan, mu, viscous)]
    for t in (0.3, 0.8, 1.6, 3.0):
        want = needed_wrench(plan, t, mu, viscous)
        (x, y, th), _, _ = plan.sample(t)
        o, R = np.array((x, y)), rot(th)
        C = o + R @ np.array(COM)
        arms = [o + R @ np.array(a) - C for a in ANCHORS]
        f = np.array([r.desired_force(t) for r in robots])
        got = np.array((*f.sum(axis=0), sum(cross(a, fi) for a, fi in zip(arms, f))))
        scale = np.abs(want).max()
        assert scale > 0.05  # the plan does ask for a wrench (the turn: at least w^2 m |c|)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * scale)
        # minimum norm: f = G^T lambda, G (3 x 2N) the world-frame grasp matrix
        G_w = np.zeros((3, 2 * len(arms)))
        for i, a in enumerate(arms):
            G_w[:, 2 * i: 2 * i + 2] = [[1.0, 0.0], [0.0, 1.0], [-a[1], a[0]]]
        lam = np.linalg.solve(G_w @ G_w.T, want)
        np.testing.assert_allclose(f.reshape(-1), G_w.T @ lam, rtol=0, atol=1e-9 * scale)


def test_the_friction_feedforward_opposes_the_floor():
    """Cruising straight at constant velocity (no acceleration), the whole feedforward is the
    floor's friction turned around: mu m g plus c v along the motion."""
    plan = LinePose(start=(0.0, 0.0, 0.9), velocity=(0.3, 0.4), ramp=0.5)
    robots = [make_strategy("equal_share", c) for c in contexts(plan)]
    f = np.array([r.desired_force(2.0) for r in robots]).sum(axis=0)
    speed = 0.5
    np.testing.assert_allclose(f, (MU * MASS * G + VISCOUS * speed) * np.array((0.6, 0.8)),
                               rtol=1e-12)


# ------------------------------------------------------------------------ load shares
def beam_forces(net: float, squeeze: float) -> np.ndarray:
    """Two pins at (-0.7, 0) and (0.7, 0) about the centre of mass: each pulls half of ``net``
    along x, and the pair squeezes with ``squeeze`` (N) each, toward the middle."""
    return np.array([[net / 2 + squeeze, 0.0], [net / 2 - squeeze, 0.0]])


@pytest.mark.parametrize("net, squeeze", [(10.0, 3.0), (10.0, 8.0), (0.0, 5.0), (4.0, 0.0)])
def test_load_shares_of_pin_forces_with_a_known_internal_force(net, squeeze):
    """The share of a pin is its force's magnitude over the sum of them, internal part
    included: (5 + 3) / 10 and (5 - 3) / 10 for a 10 N pull squeezed by 3 N; the internal
    norm is sqrt(2) times the squeeze."""
    forces = beam_forces(net, squeeze)
    internal, share = pin_metrics(forces, np.array([[-0.7, 0.0], [0.7, 0.0]]))
    a, b = abs(net / 2 + squeeze), abs(net / 2 - squeeze)
    np.testing.assert_allclose(share, [a / (a + b), b / (a + b)], rtol=1e-12)
    assert internal == pytest.approx(math.sqrt(2) * squeeze, abs=1e-12)


def synthetic_recording(forces: np.ndarray, anchors: np.ndarray, com, n: int = 3):
    """What :func:`transport_metrics` reads of a recording, for ``n`` ticks of constant pin
    forces on the payload ``forces`` (N, 2) at ``anchors`` (payload at rest on its plan)."""
    N = len(forces)
    names = [f"r{i}" for i in range(N)]
    t = np.arange(n) * 1e-3
    payload = SimpleNamespace(t=t, anchors=np.tile(anchors.reshape(-1), (n, 1)),
                              com=np.tile(com, (n, 1)), pose=np.zeros((n, 3)),
                              pose_des=np.zeros((n, 3)))
    robots = {k: SimpleNamespace(t=t, F_pin=np.tile(-forces[i], (n, 1)),
                                 F_des=np.tile(forces[i], (n, 1))) for i, k in enumerate(names)}
    return SimpleNamespace(tracks={"payload": payload}, robot_names=names, robots=robots)


def test_transport_metrics_split_known_manipulating_and_internal_forces():
    """Three pins: a chosen net wrench's minimum-norm forces plus a chosen internal force (a
    null vector of G, built here from two pins' squeeze and the third's nothing) give back
    both parts, the internal norm and the shares of the total forces."""
    anchors = np.array([[-0.8, 0.1], [0.6, 0.2], [0.1, -0.5]])
    com = np.array([0.05, 0.02])
    rel = anchors - com
    # internal: equal and opposite forces along the line between pins 0 and 1
    d = (rel[1] - rel[0]) / np.linalg.norm(rel[1] - rel[0])
    internal = np.array([6.0 * d, -6.0 * d, [0.0, 0.0]])
    G = np.zeros((3, 6))
    for i, a in enumerate(rel):
        G[:, 2 * i: 2 * i + 2] = [[1.0, 0.0], [0.0, 1.0], [-a[1], a[0]]]
    wrench = np.array([9.0, -4.0, 1.5])
    manip = (G.T @ np.linalg.solve(G @ G.T, wrench)).reshape(3, 2)
    total = manip + internal
    tm = transport_metrics(synthetic_recording(total, anchors, com))
    np.testing.assert_allclose(tm.net_wrench[0], wrench, atol=1e-12)
    np.testing.assert_allclose(tm.manipulating[0], manip, atol=1e-12)
    np.testing.assert_allclose(tm.internal[0], internal, atol=1e-12)
    assert tm.internal_norm[0] == pytest.approx(6.0 * math.sqrt(2), abs=1e-12)
    mag = np.linalg.norm(total, axis=1)
    np.testing.assert_allclose(tm.load_share[0], mag / mag.sum(), rtol=1e-12)
    # the squeeze changes the shares: they are not those of the manipulating part
    m = np.linalg.norm(manip, axis=1)
    assert np.abs(tm.load_share[0] - m / m.sum()).max() > 0.05
    np.testing.assert_allclose(tm.force_error[0], 0.0, atol=1e-12)
