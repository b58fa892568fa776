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
    # feet with arbitrary shares, seen from any centre of mass: the law's arithmetic (which a
    # scenario's feet, whose shares put the weight at the centre of mass, also run)
    out["feet"] = FloorSupport([f[:2] for f in FEET], [f[2] for f in FEET], com, compiled)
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
    from fast sliding to nearly at rest; the C hands only the first viscous step (which sets
    the viscous matrix) to the Python (the world builds the static limit's polyhedron)."""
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
    assert declined == (1 if viscous else 0)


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


# ---------------------------------------------------------------- the implicit steps near rest
def near_rest(rng: np.random.Generator, n: int) -> list[tuple[float, float, float]]:
    """Twists from 1e-5 to 0.2 m/s (and rad/s): the payload sticks, slips (Newton's method)
    or slides (the explicit step) in a step of 1 ms at mu = 0.3; some purely sliding or
    purely spinning."""
    out = []
    for i in range(n):
        t = rng.normal(size=3) * 10.0 ** rng.uniform(-5, -0.7)
        if i % 6 == 0:
            t[2] = 0.0
        if i % 11 == 0:
            t[:2] = 0.0
        out.append((float(t[0]), float(t[1]), float(t[2])))
    return out


def path(floor, vx: float, vy: float, w: float, h: float) -> str:
    """Which of the three steps FloorFriction takes at the body-frame twist (no viscous
    part): the same tests as FloorFriction._coulomb."""
    m, I, k = floor._m, floor._I, h * floor.weight
    fx, fy, tz = floor.support.coulomb(vx, vy, w)
    dx, dy, dw = k * fx / m, k * fy / m, k * tz / I
    if m * (dx * dx + dy * dy) + I * dw * dw <= 0.05 ** 2 * (m * (vx * vx + vy * vy)
                                                              + I * w * w):
        return "explicit"
    return "stick" if floor.support.sticks(m * vx / k, m * vy / k, I * w / k) else "newton"


@needs_c
@pytest.mark.parametrize("com", COMS)
def test_compiled_dissipation_hessian_and_stop_check_are_the_python_ones(com):
    rng = np.random.default_rng(31)
    c, py = supports(com, True), supports(com, False)
    for name in c:
        kc = c[name]._kernel
        assert kc is not None
        for tw in near_rest(rng, 150) + twists(rng, 100):
            assert kc.dissipation(*tw) == py[name].dissipation(*tw), (name, tw)
            assert kc.coulomb_hessian(*tw) == py[name].coulomb_hessian(*tw)
        assert py[name].sticks(0.0, 0.0, 0.0) and c[name].sticks(0.0, 0.0, 0.0)  # builds both
        inside = 0
        for _ in range(300):  # wrenches (per unit mu m g) inside and outside the limit
            fx, fy, tz = (rng.normal(size=3) * [0.6, 0.6, 0.6 * c[name].reach]).tolist()
            want = py[name].sticks(fx, fy, tz)
            assert kc.sticks(fx, fy, tz) == want
            inside += want
        assert 0 < inside < 300


def test_the_hessian_is_the_derivative_of_the_friction_law():
    """``coulomb_hessian`` is minus the Jacobian of ``coulomb`` (central differences), and
    ``dissipation`` is ``-coulomb . X`` (the law is the gradient of a function homogeneous
    of degree 1)."""
    rng = np.random.default_rng(37)
    for sup in supports((0.08, -0.05), False).values():
        for tw in near_rest(rng, 30):
            X = np.array(tw)
            if np.linalg.norm(X[:2]) + sup.reach * abs(X[2]) < 1e-4:
                continue
            e = 1e-6 * (np.linalg.norm(X[:2]) + sup.reach * abs(X[2]))
            J = np.empty((3, 3))
            for j, d in enumerate((e, e, e / sup.reach)):
                dX = np.zeros(3)
                dX[j] = d
                J[:, j] = (np.array(sup.coulomb(*(X + dX))) - np.array(sup.coulomb(*(X - dX)))
                           ) / (2 * d)
            h00, h01, h02, h11, h12, h22 = sup.coulomb_hessian(*tw)
            H = np.array([[h00, h01, h02], [h01, h11, h12], [h02, h12, h22]])
            scale = np.abs(H).max()
            assert np.allclose(H, -J, rtol=0, atol=1e-5 * scale), (tw, H, -J)
            assert sup.dissipation(*tw) == pytest.approx(-float(np.dot(sup.coulomb(*tw), X)),
                                                         rel=1e-12, abs=1e-300)


def test_the_fixed_order_solve_solves_symmetric_positive_definite_systems():
    from robot.floor import solve_spd3

    rng = np.random.default_rng(41)
    for _ in range(300):
        A = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-3, 3, size=3)
        H = A @ A.T + np.diag(10.0 ** rng.uniform(-2, 2, size=3))
        b = rng.normal(size=3).tolist()
        h = [float(H[i, j]) for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]
        x: np.ndarray = np.array(solve_spd3(h, b))
        assert np.linalg.norm(H @ x - b) <= 1e-9 * (np.linalg.norm(H) * np.linalg.norm(x)
                                                    + np.linalg.norm(b))
        if kernel.available():
            from robot.floor import solve_spd3_c

            assert solve_spd3_c(h, b) == solve_spd3(h, b)


@needs_c
@pytest.mark.parametrize("viscous", [0.0, 2.0])
@pytest.mark.parametrize("name", sorted(SHAPES) + ["feet"])
def test_compiled_implicit_steps_are_the_python_ones_bit_for_bit(name, viscous):
    """Near rest: the payload sticks (the stop check), slips (Newton's method) or slides;
    the C takes all three once the support's polyhedron is built and the viscous matrix is
    set (the first step of each), and gives the Python's bits."""
    rng = np.random.default_rng(43)
    com = COMS[1] if name != "circle" else COMS[0]
    shape = SHAPES["box" if name == "feet" else name]

    def floor(compiled: bool):
        body = PayloadBody(shape=shape, mass=7.0, com=com)
        feet = tuple(f[:2] for f in FEET)  # their shares from the centre of mass
        fr = Friction(mu=0.3, viscous=viscous, supports=feet if name == "feet" else ())
        pw = PayloadWorld(body, (0.3, -0.2, 0.4), [], fr)
        pw.use_compiled(compiled)
        assert pw.floor is not None
        return pw.floor

    c, py = floor(True), floor(False)
    h = 1e-3
    c.apply(0.0, 0.0, 1e-6, 1.0, 0.0, h)  # the first step: K (viscous), in Python
    assert c.support._kernel is not None and c.support._kernel.ptr.nf > 0
    paths = {"explicit": 0, "stick": 0, "newton": 0}
    for vx, vy, w in near_rest(rng, 400):
        th = float(rng.uniform(-4, 4))
        args = (vx, vy, w, math.cos(th), math.sin(th), h)
        assert c._kernel._step(c._kernel.ptr, *args, c._kernel._out) == 0, args
        got = c.apply(*args)
        assert got == py.apply(*args), args
        if viscous == 0.0:
            bx, by = args[3] * vx + args[4] * vy, -args[4] * vx + args[3] * vy
            paths[path(py, bx, by, w, h)] += 1
            if path(py, bx, by, w, h) == "stick":
                assert got[:3] == (0.0, 0.0, 0.0)
    if viscous == 0.0:
        assert min(paths.values()) >= 20, paths


@needs_c
def test_a_step_the_c_cannot_finish_is_the_pythons():
    """A twist that is not finite raises a floating-point exception in C: the Python's
    answer stands."""
    c = floors(SHAPES["box"], COMS[1], 0.0, True)
    py = floors(SHAPES["box"], COMS[1], 0.0, False)
    assert c._kernel is not None
    for bad in ((float("nan"), 0.0, 0.0), (0.0, float("inf"), 1.0)):
        args = (*bad, 0.6, 0.8, 1e-3)
        assert c._kernel._step(c._kernel.ptr, *args, c._kernel._out) == 1
        with np.errstate(invalid="ignore"):
            assert str(c.apply(*args)) == str(py.apply(*args))


# ---------------------------------------------------------------- fewer pymunk calls
@pytest.mark.parametrize("chipmunk", [True, False])
def test_body_io_reads_and_writes_what_pymunks_properties_do(chipmunk, monkeypatch):
    """The state read through chipmunk's accessors is pymunk's properties', bit for bit, and
    a velocity written through them is what the properties then return (and the properties
    themselves where this pymunk has no accessors)."""
    from payload import world

    if not chipmunk:
        monkeypatch.setattr(world, "_CHIPMUNK", None)
    rng = np.random.default_rng(47)
    for com in COMS:
        b = pymunk.Body(5.0, 2.0)
        b.center_of_gravity = com
        read, write = world.body_io(b)
        for _ in range(100):
            b.angle = float(rng.uniform(-7, 7))
            b.position = tuple(rng.normal(size=2) * 3)
            b.velocity = tuple(rng.normal(size=2))
            b.angular_velocity = float(rng.normal())
            assert read() == (b.position.x, b.position.y, b.angle, b.velocity.x,
                              b.velocity.y, b.angular_velocity)
            v = tuple(float(x) for x in rng.normal(size=3))
            write(*v)
            assert (b.velocity.x, b.velocity.y, b.angular_velocity) == v


def test_a_kept_kick_ends_in_the_bits_of_a_kick():
    """kick_kept (pymunk told later) then friction, drift and save give the same payload,
    bit for bit, as kick (pymunk told at once)."""
    rng = np.random.default_rng(53)
    kept, told = pin_worlds(COMS[1])[1], pin_worlds(COMS[1])[1]
    for _ in range(100):
        forces = [tuple(float(x) for x in rng.normal(size=2) * 30) for _ in kept.pins]
        kept.kick_kept(forces, 5e-4)
        told.kick(forces, 5e-4)
        assert kept.com_state() == told.com_state()
        if rng.uniform() < 0.5:
            kept.kick_and_friction(forces, 5e-4, 1e-3)
            told.kick_and_friction(forces, 5e-4, 1e-3)
        else:
            assert kept.save() == told.save()  # hands pymunk the kept velocity
        kept.drift(1e-3)
        told.drift(1e-3)
        assert kept.save() == told.save()
        assert (kept.body.velocity, kept.body.angular_velocity, kept.body.position) == \
            (told.body.velocity, told.body.angular_velocity, told.body.position)


def test_a_velocity_set_by_hand_after_a_kept_kick_wins():
    """sync() after kick_kept hands pymunk the kick's velocity, unless the body's velocity
    was set by hand since (the documented way: set it, then sync)."""
    pw = pin_worlds(COMS[1])[1]
    forces = [(30.0, -20.0)] * len(pw.pins)
    pw.kick_kept(forces, 5e-4)
    kicked = pw.com_state()
    pw.sync()
    assert pw.com_state() == kicked
    assert (*pw.body.velocity, pw.body.angular_velocity) == (*kicked[1], kicked[2])
    pw.kick_kept(forces, 5e-4)
    pw.body.velocity = (0.5, 0.25)
    pw.body.angular_velocity = -0.125
    pw.sync()
    assert pw.com_state()[1:] == ((0.5, 0.25), -0.125)
