"""The payload side of a physics step in C (robot/csrc/fk_payload.c) against its Python
reference (robot/floor.py, payload/friction.py, payload/world.py), bit for bit, and the
reference against independent expectations: the friction law's sums in index order, and the
pins' kicks against pymunk's own apply_impulse_at_world_point."""

from __future__ import annotations

import math

import numpy as np
import pymunk
import pytest

from payload.friction import Friction
from payload.shape import Box, Circle, Compound, Polygon
from payload.world import PayloadBody, PayloadWorld, PinJoint
from robot import kernel
from robot.floor import TINY, FloorSupport

needs_c = pytest.mark.skipif(not kernel.available(), reason="compiled kernel not built")

ELL = Compound((((-0.6, -0.1), (0.6, -0.1), (0.6, 0.1), (-0.6, 0.1)),
                ((0.4, 0.1), (0.6, 0.1), (0.6, 0.7), (0.4, 0.7))))
SHAPES = {"box": Box((1.6, 0.4)), "circle": Circle(0.45), "compound": ELL,
          "polygon": Polygon(((-0.5, -0.2), (0.7, -0.3), (0.4, 0.5), (-0.3, 0.4)))}
FEET = ((-0.7, -0.3, 1.0), (0.7, -0.3, 2.0), (0.7, 0.35, 1.0), (-0.6, 0.3, 0.5))
COMS = ((0.0, 0.0), (0.08, -0.05))


def twists(rng: np.random.Generator, n: int) -> list[tuple[float, float, float]]:
    """Random twists over many scales, some with components exactly zero (pure sliding,
    pure spin) and some nearly at rest."""
    out = []
    for i in range(n):
        t = rng.normal(size=3) * 10.0 ** rng.uniform(-9, 1, size=3)
        if i % 5 == 0:
            t[rng.integers(3)] = 0.0
        if i % 7 == 0:
            t[:2] = 0.0
        out.append((float(t[0]), float(t[1]), float(t[2])))
    return out


def supports(com, compiled: bool) -> dict[str, FloorSupport]:
    out = {name: Friction(mu=0.3).support(shape, com, compiled)
           for name, shape in SHAPES.items()}
    out["feet"] = Friction(mu=0.3, supports=FEET).support(SHAPES["box"], com, compiled)
    return out


@needs_c
@pytest.mark.parametrize("com", COMS)
def test_compiled_friction_law_is_the_python_one_bit_for_bit(com):
    rng = np.random.default_rng(11)
    c, py = supports(com, True), supports(com, False)
    for name in c:
        assert c[name]._kernel is not None and py[name]._kernel is None
        for tw in twists(rng, 400):
            assert c[name].coulomb(*tw) == py[name].coulomb(*tw), (name, tw)


def test_friction_law_sums_every_point_in_index_order():
    """The reference is the per-point Coulomb force summed point after point (an order C can
    reproduce): the same bits as a plain Python loop over the points."""
    rng = np.random.default_rng(5)
    for sup in supports((0.05, 0.02), False).values():
        for vx, vy, w in twists(rng, 60):
            fx = fy = mz = None
            for (x, y), p in zip(sup.rel.tolist(), sup.shares.tolist()):
                ux, uy = vx - w * y, vy + w * x
                q = -p / (math.sqrt(ux * ux + uy * uy) + TINY)
                f0, f1 = ux * q, uy * q
                m = x * f1 - y * f0
                fx, fy, mz = (f0, f1, m) if fx is None else (fx + f0, fy + f1, mz + m)
            assert sup.coulomb(vx, vy, w) == [fx, fy, mz]


def floors(shape, com, viscous: float, compiled: bool):
    body = PayloadBody(shape=shape, mass=7.0, com=com)
    fr = Friction(mu=0.3, viscous=viscous)
    pw = PayloadWorld(body, (0.3, -0.2, 0.4), [], fr)
    pw.use_compiled(compiled)
    assert pw.floor is not None
    return pw.floor


@needs_c
@pytest.mark.parametrize("viscous", [0.0, 2.0])
@pytest.mark.parametrize("name", sorted(SHAPES))
def test_compiled_friction_step_is_the_python_one_bit_for_bit(name, viscous):
    """The whole step (to the body frame, viscous part, Coulomb impulse or its stop, back),
    from fast sliding to nearly at rest, where the C hands the step to the Python."""
    rng = np.random.default_rng(23)
    com = COMS[1] if name != "circle" else COMS[0]
    c, py = floors(SHAPES[name], com, viscous, True), floors(SHAPES[name], com, viscous, False)
    assert c._kernel is not None and py._kernel is None
    declined = 0
    for vx, vy, w in twists(rng, 300):
        th = float(rng.uniform(-4, 4))
        args = (vx, vy, w, math.cos(th), math.sin(th), 1e-3)
        declined += c._kernel._step(c._kernel.ptr, *args, c._kernel._out)
        assert c.apply(*args) == py.apply(*args), args
    assert 0 < declined < 300  # both the C's explicit steps and the Python's were compared


def pin_worlds(com, n: int = 5):
    rng = np.random.default_rng(7)
    pins = [PinJoint(anchor=(float(a), float(b)), stiffness=float(k), damping=float(d))
            for a, b, k, d in zip(rng.uniform(-0.8, 0.8, n), rng.uniform(-0.5, 0.5, n),
                                  rng.uniform(1e3, 1e5, n), rng.uniform(0, 300, n))]
    body = PayloadBody(shape=SHAPES["box"], mass=9.0, com=com, initial_velocity=(0.2, -0.1, 0.3))
    worlds = []
    for compiled in (True, False):
        pw = PayloadWorld(body, (1.0, 2.0, 0.7), pins, Friction(mu=0.2))
        pw.use_compiled(compiled)
        worlds.append(pw)
    return worlds


@needs_c
@pytest.mark.parametrize("com", COMS)
def test_compiled_pins_are_the_python_ones_bit_for_bit(com):
    rng = np.random.default_rng(3)
    c, py = pin_worlds(com)
    assert c._kernel is not None and py._kernel is None
    n = len(c.pins)
    for _ in range(200):
        pose = (float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)), float(rng.uniform(-7, 7)))
        vel = tuple(float(v) for v in rng.normal(size=3))
        for pw in (c, py):
            pw.body.angle = pose[2]
            pw.body.position = pose[:2]
            pw.body.velocity = vel[:2]
            pw.body.angular_velocity = vel[2]
            pw.sync()
        assert c.anchors() == py.anchors()
        ees = [tuple(float(x) for x in a + rng.normal(size=2) * 0.01)
               for a, _ in py.anchors()]
        vels = [tuple(float(x) for x in rng.normal(size=2)) for _ in range(n)]
        Fc, wc = c.pin_forces_wrench(ees, vels)
        Fp, wp = py.pin_forces_wrench(ees, vels)
        assert Fc == Fp and wc == wp
        assert Fp == py.pin_forces(ees, vels) and wp == py.pin_wrench(Fp)
        h = float(rng.uniform(1e-4, 1e-3))
        c.kick(Fc, h)  # the forces C holds
        py.kick(Fp, h)
        assert c.com_state() == py.com_state()
        c.kick(list(Fp), h)  # forces from elsewhere
        py.kick(Fp, h)
        c.kick_and_friction(Fc, h, 1e-3)
        py.kick_and_friction(Fp, h, 1e-3)
        assert c.com_state() == py.com_state() and c.last_friction == py.last_friction
        assert (c.body.velocity, c.body.angular_velocity) == \
            (py.body.velocity, py.body.angular_velocity)


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("com", COMS)
def test_kick_is_pymunks_impulses_at_the_anchors(com, compiled):
    """PayloadWorld.kick gives pymunk's apply_impulse_at_world_point at every anchor, one
    after another, to the last bit (it applies them itself and sets the velocity once)."""
    if compiled and not kernel.available():
        pytest.skip("compiled kernel not built")
    rng = np.random.default_rng(19)
    pw = pin_worlds(com)[0 if compiled else 1]
    for _ in range(200):
        pose = (float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)), float(rng.uniform(-7, 7)))
        vel = tuple(float(v) for v in rng.normal(size=3))
        ref = pymunk.Body(pw.body.mass, pw.body.moment)
        ref.center_of_gravity = com
        for b in (pw.body, ref):
            b.angle = pose[2]
            b.position = pose[:2]
            b.velocity = vel[:2]
            b.angular_velocity = vel[2]
        pw.sync()
        forces = [tuple(float(x) for x in rng.normal(size=2) * 50) for _ in pw.pins]
        h = 5e-4
        for (a, _), f in zip(pw.anchors(), forces):
            ref.apply_impulse_at_world_point((-f[0] * h, -f[1] * h), a)
        pw.kick(forces, h)
        (_, v, w) = pw.com_state()
        assert (v, w) == (tuple(ref.velocity), ref.angular_velocity)
        assert (pw.body.velocity, pw.body.angular_velocity) == (ref.velocity,
                                                                 ref.angular_velocity)


@needs_c
def test_compiled_kick_rate_and_ee_state_are_the_python_ones_bit_for_bit():
    """The robots' side of the pins: Plant.kick (H^-1 J^T F from rest) and Plant.ee_state,
    compiled, against the class's Python methods, at random configurations and forces."""
    from robot.model import WMMParams
    from robot.plant import Plant

    plant = Plant(WMMParams())
    assert plant._kernel is not None
    rng = np.random.default_rng(29)
    for _ in range(500):
        q = [float(x) for x in rng.uniform(-4, 4, 7)]
        zd = [float(x) for x in rng.normal(size=4) * 2]
        F = (float(rng.normal() * 40), float(rng.normal() * 40))
        dt = float(rng.choice([1.0, 5e-4]))
        assert plant.kick(q, zd, F, dt) == Plant.kick(plant, q, zd, F, dt)
        assert plant.ee_state(q, zd) == Plant.ee_state(plant, q, zd)
    bad = [float("inf")] * 7  # the C reports it; the Python's answer (here, its error) stands
    with pytest.raises(ValueError):
        Plant.ee_state(plant, bad, [0.0] * 4)
    with pytest.raises(ValueError):
        plant.ee_state(bad, [0.0] * 4)
