"""The payload world: a rigid payload in pymunk, held by compliant pin joints at the robots'
end-effectors, sliding on a floor with friction among static walls and obstacles.

Coupling scheme (one physics step ``h``, robots and payload together)::

    kick  h/2 : pin impulses on the payload and on every robot (exact flow of the pin springs)
    friction  : floor friction as a bounded impulse (it can stop the payload, never reverse
                it; :mod:`payload.friction`)
    drift h   : robots RK4 without pin force; payload ``space.step`` (collisions)
    forces    : pin forces at the new positions
    kick  h/2 : pin impulses again

Positions change only in the drift, so the payload world computes what depends on them alone
(the anchors' and the centre of mass's world positions) once per drift and keeps it; the
friction and the drift also keep the velocities they leave, until the next kick. After moving
the body or changing its velocity by hand, call :meth:`PayloadWorld.sync`.

:meth:`PayloadWorld.save` and :meth:`PayloadWorld.restore` copy the payload's state (pose,
velocities, the forces of the last step) so a run can be paused, copied and restored. pymunk
keeps two things out of reach of its API: the warm-start impulses of its contacts (kept for
``space.collision_persistence`` steps after a contact ends) and the body's centre-of-mass
position (it hands out the frame origin, and setting it back rounds). A restore is therefore
exact, bit for bit, when the centre of mass is the frame origin and no contact is cached
(:attr:`PayloadState.exact`); otherwise the run goes on from cold contacts, within rounding.

The pin springs form a potential of positions only, so kick-drift-kick (Strang splitting) is
symplectic in them: a stiff undamped pin keeps its energy bounded. (pymunk alone moves positions
before it updates velocities, so a pin force held through its step is forward Euler on the
payload and gains energy without bound.) The pin force is computed by the project, exactly:
pymunk's own constraints give only impulse magnitudes, and over-constrained rigid pins split
the load arbitrarily.

What runs every physics step besides pymunk's ``space.step`` (the floor friction, the pin
forces and their wrench, the kicks) runs in C where the robot kernel is compiled
(``robot/csrc/fk_payload.c``, chosen by ``FLEET_KERNEL`` as the robots' kernel is, or by
:meth:`PayloadWorld.use_compiled`), the Python here being the reference with the same bits. The
kicks are applied with pymunk's own arithmetic and handed to pymunk as one velocity, not as one
``apply_impulse_at_world_point`` per pin. A whole step can also be computed outside, pymunk's
step included (the coupling's fused steps, :mod:`fleet.sim.coupling`): :meth:`PayloadWorld.chipmunk`
hands out chipmunk's functions, :meth:`PayloadWorld.fused_state` takes back the state such a step
leaves.

Pure: no processes, no files. Forces in N, world frame; a pin force ``F_i`` acts on robot
``i``'s end-effector, ``-F_i`` on the payload at its anchor.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import cast

import pymunk

from payload.friction import FloorFriction, Friction
from payload.obstacles import Obstacle
from payload.shape import Shape
from robot import kernel
from robot.spec import NO_SCHEMA, param

__all__ = ["PinJoint", "Friction", "PayloadBody", "PayloadState", "PayloadWorld"]

Vec = tuple[float, float]
NO_FRICTION = Friction()
# pymunk's velocity setters, called as functions: b.velocity = v goes through a __setattr__
# of pymunk's (a typing helper) before it reaches them, a Python call per step for nothing
_SET_VELOCITY = pymunk.Body.velocity.fset  # type: ignore[attr-defined]
_SET_ANGULAR_VELOCITY = pymunk.Body.angular_velocity.fset  # type: ignore[attr-defined]
try:  # the chipmunk functions behind pymunk's Body properties: the same doubles, no Vec2d
    from pymunk import _chipmunk_cffi

    _CHIPMUNK = _chipmunk_cffi.lib
except (ImportError, AttributeError):  # a pymunk without them: its properties
    _CHIPMUNK = None

State = tuple[float, float, float, float, float, float]
# the chipmunk functions a step computed outside calls, in fk_chipmunk's order
_CHIPMUNK_FUNCTIONS = ("cpSpaceStep", "cpBodyGetPosition", "cpBodyGetAngle", "cpBodyGetVelocity",
                       "cpBodyGetAngularVelocity", "cpBodySetVelocity",
                       "cpBodySetAngularVelocity", "cpBodyEachArbiter", "cpArbiterGetShapes",
                       "cpArbiterTotalImpulse", "cpShapeGetBody", "cpBodyLocalToWorld")


def body_io(body: pymunk.Body) -> tuple[Callable[[], State],
                                        Callable[[float, float, float], None]]:
    """``read()``: the body's ``(x, y, angle, vx, vy, w)`` as pymunk keeps them (position of
    its frame, m, rad; velocity of its centre of mass, m/s, rad/s), and ``write(vx, vy, w)``:
    its velocity, through chipmunk's accessors where this pymunk has them (what its properties
    call, one Python call each instead of a property and a Vec2d), else its properties."""
    handle = getattr(body, "_body", None)
    if _CHIPMUNK is not None and handle is not None:
        lib = _CHIPMUNK
        gp, ga = lib.cpBodyGetPosition, lib.cpBodyGetAngle
        gv, gw = lib.cpBodyGetVelocity, lib.cpBodyGetAngularVelocity
        sv, sw = lib.cpBodySetVelocity, lib.cpBodySetAngularVelocity

        def read() -> State:
            p, v = gp(handle), gv(handle)
            return p.x, p.y, ga(handle), v.x, v.y, gw(handle)

        def write(vx: float, vy: float, w: float) -> None:
            sv(handle, (vx, vy))
            sw(handle, w)

        return read, write

    def read_props() -> State:
        p, v = body.position, body.velocity
        return p.x, p.y, body.angle, v.x, v.y, body.angular_velocity

    def write_props(vx: float, vy: float, w: float) -> None:
        _SET_VELOCITY(body, (vx, vy))
        _SET_ANGULAR_VELOCITY(body, w)

    return read_props, write_props


@dataclass(frozen=True)
class PinJoint:
    """The compliant pin joint between an end-effector and its anchor (payload frame, m): an
    isotropic spring-damper. It transmits force, no moment."""

    anchor: Vec = field(default=(0.0, 0.0), metadata=NO_SCHEMA)  # the robot's ``anchor`` key
    stiffness: float = param(5.0e4, gt=0, doc="Spring stiffness (N/m).")
    damping: float = param(100.0, ge=0, doc="Damping (N s/m).")

    def force(self, ee: Vec, ee_vel: Vec, a: Vec, a_vel: Vec) -> Vec:
        """Force on the end-effector (N): ``k (a - ee) + c (a_vel - ee_vel)``."""
        k, c = self.stiffness, self.damping
        return (k * (a[0] - ee[0]) + c * (a_vel[0] - ee_vel[0]),
                k * (a[1] - ee[1]) + c * (a_vel[1] - ee_vel[1]))


@dataclass(frozen=True)
class PayloadBody:
    """The rigid payload the robots carry (a pymunk body in the floor plane): its ``shape`` in
    its own frame, ``mass`` (kg), ``inertia`` about its centre of mass (kg m^2; None: uniform
    over the shape), centre of mass ``com`` in its frame (m; None: the shape's centroid), and
    the velocity it starts with, ``initial_velocity`` (of the centre of mass, m/s world frame,
    and rad/s)."""

    shape: Shape = param(doc="Its outline, in its own frame.")
    mass: float = param(gt=0, doc="Mass (kg).")
    inertia: float | None = param(None, gt=0, doc="Inertia about the centre of mass (kg m^2); "
                                  "null: uniform density.")
    com: Vec | None = param(None, doc="True centre of mass [x, y] (m), payload frame; null: "
                            "the shape's centroid (uniform density).")
    initial_velocity: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), doc="Velocity at t = 0 [vx, vy, w] of the centre of mass (m/s, world "
        "frame; rad/s).")

    def moment(self) -> float:
        """Inertia about the centre of mass (kg m^2)."""
        return self.inertia if self.inertia is not None else self.shape.moment(self.mass)

    def center_of_mass(self) -> Vec:
        """The centre of mass (m, payload frame): ``com``, else the shape's centroid (a
        coordinate within 1e-12 m of the frame origin is the origin: a symmetric outline's
        rounding)."""
        if self.com is not None:
            return (float(self.com[0]), float(self.com[1]))
        cx, cy = self.shape.centroid()
        return (0.0 if abs(cx) < 1e-12 else cx, 0.0 if abs(cy) < 1e-12 else cy)


@dataclass(frozen=True)
class PayloadState:
    """A copy of the payload's state (:meth:`PayloadWorld.save`): pose of its frame
    ``(x, y, theta)`` (m, rad), velocity of the centre of mass (m/s) and angular velocity
    (rad/s) as the body holds them, the velocities kept for the next pin forces (or None), the
    friction and contact wrenches of the last step, and whether restoring it is exact."""

    pose: tuple[float, float, float]
    velocity: tuple[float, float, float]
    kept: tuple[float, float, float] | None
    friction: tuple[float, float, float]
    contact: tuple[float, float, float]
    exact: bool


class PayloadWorld:
    """The pymunk space with the payload, its pins and the static environment."""

    def __init__(
        self,
        body: PayloadBody,
        pose: tuple[float, float, float],
        pins: Sequence[PinJoint],
        friction: Friction = NO_FRICTION,
        obstacles: Sequence[Obstacle] = (),
    ) -> None:
        self.spec = body
        self.pins = tuple(pins)
        self.friction = friction
        com = body.center_of_mass()
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.damping = 1.0
        b = pymunk.Body(body.mass, body.moment())
        b.center_of_gravity = com  # before the position: the position is the frame origin
        b.position = (pose[0], pose[1])
        b.angle = pose[2]
        b.velocity = body.initial_velocity[:2]
        b.angular_velocity = body.initial_velocity[2]
        shapes = body.shape.pymunk_shapes(b)
        for shape in shapes:
            shape.friction = 0.0  # the floor friction is the project's; contacts frictionless
            shape.elasticity = 0.0
        self.space.add(b, *shapes)
        self.body, self.shapes = b, tuple(shapes)
        self._read, self._write = body_io(b)
        self._pending = False  # the kept velocity not handed to pymunk yet (kick_kept)
        self._told: tuple[float, float, float] = (0.0, 0.0, 0.0)  # pymunk's velocity, as last
        # handed to it or read from it
        # constants of the hot loop, as pymunk stores them
        self._mass, self._moment = b.mass, b.moment
        self._cog = b.center_of_gravity
        self._cog_tuple = com
        self._cog_zero = self._cog.x == 0.0 and self._cog.y == 0.0
        self._anchor_local = tuple((p.anchor[0], p.anchor[1]) for p in self.pins)
        self._pin_kc = tuple((p.stiffness, p.damping) for p in self.pins)
        self.static: list[pymunk.Shape] = []
        for ob in obstacles:
            s = ob.pymunk_shape(self.space.static_body)
            s.friction = 0.0
            s.elasticity = 0.0
            self.space.add(s)
            self.static.append(s)
        self._contact = [0.0, 0.0, 0.0]
        self._fric = [0.0, 0.0, 0.0]
        self._has_friction = friction.active
        self._m_inv, self._i_inv = 1.0 / b.mass, 1.0 / b.moment  # as pymunk keeps them
        self.use_compiled(None)
        # drifts since the last one with a contact (for PayloadState.exact); none yet
        self._apart = self.space.collision_persistence + 1
        self.sync()

    def use_compiled(self, compiled: bool | None) -> None:
        """Run the friction and the pins in C (the compiled robot kernel,
        ``robot/csrc/fk_payload.c``) or in Python (the reference; same bits); None: as
        :func:`robot.kernel.mode` says."""
        if compiled is None:
            compiled = kernel.mode() == "c"
        fr, b = self.friction, self.body
        self.floor = FloorFriction(fr, fr.support(self.spec.shape, self._cog_tuple, compiled),
                                   b.mass, b.moment) if fr.active else None
        if self.floor is not None and fr.mu > 0.0:
            self.floor.support.build_static_limit()  # with the world, not in its first stop
        self._kernel: _PinsKernel | None = _PinsKernel(self) if compiled and self.pins else None
        if hasattr(self, "_com"):
            self.sync()

    def sync(self) -> None:
        """Recompute what depends on the body's position alone (the anchors' and the centre of
        mass's world positions) and forget the velocities kept. The drift calls it; call it
        after moving the body or changing its velocity by hand (which then wins over what a
        :meth:`kick_kept` kept; else pymunk is handed that)."""
        b = self.body
        x, y, th, vx, vy, w = self._read()
        if self._pending:
            self._pending = False
            if (vx, vy, w) == self._told:  # untouched since the kick: the kick's velocity
                vx, vy, w = self._vel  # type: ignore[misc]
                self._write(vx, vy, w)
        self._told = (vx, vy, w)
        self._vel: tuple[float, float, float] | None = None  # read from pymunk when asked
        self._synced = (vx, vy, w)  # pymunk's now, for the drift
        c, s = math.cos(th), math.sin(th)
        self._cs = (c, s)  # for the friction, which works in the body frame
        cgx, cgy = self._cog
        self._g = (x + c * cgx - s * cgy, y + s * cgx + c * cgy)
        if self._cog_zero:  # pymunk's position is its local_to_world((0, 0)), bit for bit
            self._com = (x, y)
        else:
            com = b.local_to_world(self._cog)
            self._com = (com.x, com.y)
        k = self._kernel
        self._anchor_pos: list[Vec] | None
        if k is None:
            self._anchor_pos = [(x + c * ax - s * ay, y + s * ax + c * ay)
                                for ax, ay in self._anchor_local]
        else:  # in C; as tuples only when asked (_anchors_world)
            k.place(k.ptr, x, y, c, s, self._g[0], self._g[1], self._com[0], self._com[1])
            self._anchor_pos = None

    # ---------------------------------------------------------------- state
    def pose(self) -> tuple[float, float, float]:
        """Pose of the payload frame ``(x, y, theta)``."""
        x, y, th = self._read()[:3]
        return (x, y, th)

    def _velocity(self) -> tuple[float, float, float]:
        """``(vx, vy, omega)`` of the centre of mass: as kept by the friction or the drift
        (until the next kick), else read from the body."""
        if self._vel is not None:
            return self._vel
        vx, vy, w = self._read()[3:]
        return (vx, vy, w)

    def com_state(self) -> tuple[Vec, Vec, float]:
        """Centre-of-mass position, its velocity, and the angular velocity."""
        vx, vy, w = self._velocity()
        return self._com, (vx, vy), w

    def _anchors_world(self) -> list[Vec]:
        """The anchors' world positions (m), as :meth:`sync` placed them."""
        pos = self._anchor_pos
        if pos is None:  # placed in C
            flat = self._kernel.positions()  # type: ignore[union-attr]
            pos = self._anchor_pos = list(zip(flat[0::2], flat[1::2]))
        return pos

    def anchors(self) -> list[tuple[Vec, Vec]]:
        """World position and velocity of every pin anchor."""
        vx, vy, w = self._velocity()
        gx, gy = self._g
        return [((ax, ay), (vx - w * (ay - gy), vy + w * (ax - gx)))
                for ax, ay in self._anchors_world()]

    def pin_forces(self, ees: Sequence[Vec], ee_vels: Sequence[Vec],
                   twist: tuple[float, float, float] | None = None) -> list[Vec]:
        """Force on each robot's end-effector (N) from its pin: :meth:`PinJoint.force`,
        inlined (the Python reference of :meth:`pin_forces_wrench`), the anchors moving with
        the payload's twist (default: its own)."""
        vx, vy, w = self._velocity() if twist is None else twist
        gx, gy = self._g
        out = []
        for (ax, ay), (k, c), e, v in zip(self._anchors_world(), self._pin_kc, ees, ee_vels):
            out.append((k * (ax - e[0]) + c * (vx - w * (ay - gy) - v[0]),
                        k * (ay - e[1]) + c * (vy + w * (ax - gx) - v[1])))
        return out

    def pin_wrench(self, forces: Sequence[Vec]) -> tuple[float, float, float]:
        """Net force and moment (about the centre of mass) on the payload of the pin forces
        ``forces`` (each on its robot; the payload feels the opposite), N and N m."""
        cx, cy = self._com
        fx = fy = mz = 0.0
        for (ax, ay), f in zip(self._anchors_world(), forces):
            fx -= f[0]
            fy -= f[1]
            mz -= (ax - cx) * f[1] - (ay - cy) * f[0]
        return fx, fy, mz

    def pin_forces_wrench(self, ees: Sequence[Vec], ee_vels: Sequence[Vec],
                          twist: tuple[float, float, float] | None = None
                          ) -> tuple[list[Vec], tuple[float, float, float]]:
        """:meth:`pin_forces` and their :meth:`pin_wrench` in one call (this runs every
        physics step: in C where the kernel is compiled, same bits)."""
        k = self._kernel
        if k is None:
            forces = self.pin_forces(ees, ee_vels, twist)
            return forces, self.pin_wrench(forces)
        return k.forces(ees, ee_vels, self._velocity() if twist is None else twist)

    def kicked(self, forces: Sequence[Vec], h: float) -> tuple[float, float, float]:
        """The twist :meth:`kick` by ``forces`` over ``h`` would leave (the body unchanged)."""
        return self._kicked(forces, h)

    # ---------------------------------------------------------------- stepping
    def _kicked(self, forces: Sequence[Vec], h: float) -> tuple[float, float, float]:
        """The twist after the pins' impulses ``-F_i h`` at the anchors, applied one after
        another with pymunk's own arithmetic (``apply_impulse_at_world_point``: ``v += j / m``,
        ``w += (r x j) / I``, ``r`` from the centre of mass as pymunk places it), so the result
        is the same bits as pymunk's but takes one setter call instead of one call per pin."""
        k = self._kernel
        if k is not None:
            return k.kick(forces, h, self._velocity())
        vx, vy, w = self._velocity()
        mi, ii = self._m_inv, self._i_inv
        cx, cy = self._com
        for (ax, ay), f in zip(self._anchors_world(), forces):
            jx, jy = -f[0] * h, -f[1] * h
            rx, ry = ax - cx, ay - cy
            vx = vx + jx * mi
            vy = vy + jy * mi
            w = w + ii * (rx * jy - ry * jx)
        return vx, vy, w

    def _set_velocity(self, vel: tuple[float, float, float]) -> None:
        self._write(vel[0], vel[1], vel[2])
        self._vel = self._told = vel  # pymunk keeps these very numbers
        self._pending = False

    def _flush(self) -> None:
        """Hand pymunk the velocity :meth:`kick_kept` kept."""
        if self._pending:
            self._set_velocity(self._vel)  # type: ignore[arg-type]

    def kick(self, forces: Sequence[Vec], h: float) -> None:
        """Apply the pins' impulses ``-F_i h`` to the payload at the anchors."""
        self._set_velocity(self._kicked(forces, h))

    def kick_kept(self, forces: Sequence[Vec], h: float) -> None:
        """:meth:`kick`, the new velocity kept here and handed to pymunk only when pymunk
        needs it (the next drift, :meth:`sync`, :meth:`save`), or never if the next
        :meth:`kick_and_friction` replaces it first (the same bits, two pymunk calls fewer
        per physics step). The body's own velocity properties lag until then."""
        self._vel = self._kicked(forces, h)
        self._pending = True

    def chipmunk(self) -> tuple[int, int, list[int]] | None:
        """For a step computed outside (the coupling's fused steps, ``fk_couple_drift``): the
        addresses of the chipmunk space and body and of the chipmunk functions pymunk calls
        (in ``fk_chipmunk``'s order, robot/csrc/fk_payload.cdef); None where this pymunk does
        not hand them out or its space is threaded."""
        if _CHIPMUNK is None or self.space.threaded:
            return None
        from pymunk import _chipmunk_cffi

        ffi = _chipmunk_cffi.ffi

        def address(x) -> int:
            return int(ffi.cast("uintptr_t", x))

        return (address(self.space._space), address(self.body._body),
                [address(ffi.addressof(_CHIPMUNK, name)) for name in _CHIPMUNK_FUNCTIONS])

    def space_clean(self) -> bool:
        """Whether pymunk's ``space.step`` would do nothing but chipmunk's (no body to check,
        nothing added, removed or to call after the step), so that calling chipmunk's step
        alone is the same step."""
        sp = self.space
        return not (sp._bodies_to_check or sp._add_later or sp._remove_later
                    or sp._post_step_callbacks or sp._removed_shapes)

    def fused_state(self, vel: tuple[float, float, float], friction: Sequence[float],
                    synced: tuple[float, float, float], cs: tuple[float, float],
                    contact: Sequence[float], apart: int) -> None:
        """The state a physics step computed outside (the coupling's fused steps) leaves:
        ``vel``, the twist a second :meth:`kick_kept` kept; the friction wrench; what the
        drift's :meth:`sync` read (``synced``, the twist in pymunk; ``cs``, cos and sin of the
        angle; the anchors and centres of mass are in the pins' kernel, placed there); the
        contact wrench of the drift and the drifts since the last contact."""
        self._vel = vel
        self._pending = True
        self._fric = list(friction)
        self._told = self._synced = synced
        self._cs = cs
        k = self._kernel
        assert k is not None
        ptr = k.ptr
        self._g = (ptr.gx, ptr.gy)
        self._com = (ptr.comx, ptr.comy)
        self._anchor_pos = None
        self._contact = list(contact)
        self._apart = apart

    def kick_and_friction(self, forces: Sequence[Vec], h_kick: float, h: float) -> None:
        """:meth:`kick` by ``h_kick``, then :meth:`apply_friction` over ``h`` (s), the
        velocities handed to pymunk once."""
        vel = self._kicked(forces, h_kick)
        if self.floor is None:
            self._set_velocity(vel)
            self._fric = [0.0, 0.0, 0.0]
        else:
            self._friction_from(vel, h)

    def apply_friction(self, h: float) -> Vec:
        """Floor friction over ``h`` (s) as an impulse that can stop, never reverse, the
        motion (:mod:`payload.friction`). Returns the friction force (impulse / h, N) at the
        centre of mass; the torque is kept in :attr:`last_friction`."""
        if self.floor is None:
            self._fric = [0.0, 0.0, 0.0]
            return (0.0, 0.0)
        return self._friction_from(self._velocity(), h)

    def _friction_from(self, vel: tuple[float, float, float], h: float) -> Vec:
        c, s = self._cs  # positions change only in the drift
        nx, ny, nw, fx, fy, tz = self.floor.apply(  # type: ignore[union-attr]
            vel[0], vel[1], vel[2], c, s, h)
        self._set_velocity((nx, ny, nw))
        self._fric = [fx, fy, tz]
        return (fx, fy)

    def drift(self, h: float) -> None:
        """Move the payload over ``h`` with no applied force; contacts resolved by pymunk.

        The contact force is the sum of pymunk's contact impulses (its arbiters) over ``h``;
        the contact torque about the centre of mass is the angular-momentum change of the step
        (pymunk does not report per-point impulses, and nothing else acts during a drift).
        """
        self._flush()
        b = self.body
        w0 = self._velocity()[2]
        self.space.step(h)
        jx = jy = 0.0
        touched = False

        def collect(arb: pymunk.Arbiter) -> None:
            nonlocal jx, jy, touched
            touched = True
            # total_impulse is the impulse on the arbiter's first shape; make it the payload's
            sign = 1.0 if arb.shapes[0] in own else -1.0
            ix, iy = arb.total_impulse
            jx += sign * ix
            jy += sign * iy

        own = self.shapes
        if self.static:  # with nothing to touch there is no arbiter
            b.each_arbiter(collect)
        self._apart = 0 if touched else self._apart + 1
        self.sync()
        self._vel = vel = self._synced  # for the pin forces, until the kick
        self._contact = [jx / h, jy / h, self._moment * (vel[2] - w0) / h]

    @property
    def last_contact(self) -> tuple[float, float, float]:
        """Contact force and torque (about the centre of mass) of the last drift (N, N m)."""
        return tuple(self._contact)  # type: ignore[return-value]

    @property
    def last_friction(self) -> tuple[float, float, float]:
        """Friction force and torque of the last :meth:`apply_friction` (N, N m)."""
        return tuple(self._fric)  # type: ignore[return-value]

    # ---------------------------------------------------------------- snapshots
    def save(self) -> PayloadState:
        """A copy of the payload's state, for :meth:`restore` (see the module docstring for
        when restoring it is exact)."""
        self._flush()
        vx, vy, w = self._read()[3:]
        persist = self.space.collision_persistence
        return PayloadState(self.pose(), (vx, vy, w), self._vel,
                            tuple(self._fric), tuple(self._contact),  # type: ignore[arg-type]
                            self._cog_zero and (not self.static or self._apart > persist))

    def restore(self, state: PayloadState) -> None:
        """Put the payload back in ``state``; pymunk forgets its cached contacts."""
        self._pending = False  # the state replaces what a kick kept
        b = self.body
        b.angle = state.pose[2]  # first: setting the position places the centre of mass
        b.position = (state.pose[0], state.pose[1])
        b.velocity = (state.velocity[0], state.velocity[1])
        b.angular_velocity = state.velocity[2]
        # removing a shape drops its cached contacts (the future's, here)
        self.space.remove(*self.shapes)
        self.space.add(*self.shapes)
        self.sync()
        self._vel = state.kept
        self._fric = list(state.friction)
        self._contact = list(state.contact)
        self._apart = self.space.collision_persistence + 1  # no contact cached now

    def kinetic_energy(self) -> float:
        self._flush()
        b = self.body
        v = b.velocity
        return 0.5 * b.mass * (v.x * v.x + v.y * v.y) + 0.5 * b.moment * b.angular_velocity**2

    def pin_energy(self, ees: Sequence[Vec]) -> float:
        """Elastic energy stored in the pins (J)."""
        e = 0.0
        for pin, ee, (a, _) in zip(self.pins, ees, self.anchors()):
            dx, dy = a[0] - ee[0], a[1] - ee[1]
            e += 0.5 * pin.stiffness * (dx * dx + dy * dy)
        return e


class _PinsKernel:
    """The pins of a :class:`PayloadWorld` in C (``fk_pins_*``): the anchors placed by
    :meth:`PayloadWorld.sync`, the pin forces and wrench, the kicks."""

    def __init__(self, pw: PayloadWorld) -> None:
        ffi, lib = kernel._lib()
        n = self.n = len(pw.pins)
        self._local = ffi.new("double[]", [float(v) for a in pw._anchor_local for v in a])
        self._kc = ffi.new("double[]", [float(v) for kc in pw._pin_kc for v in kc])
        self._pos = ffi.new("double[]", 2 * n)
        p = self.ptr = ffi.new("fk_pins *")
        p.n, p.local, p.kc, p.pos = n, self._local, self._kc, self._pos
        p.m_inv, p.i_inv = pw._m_inv, pw._i_inv
        self.place = lib.fk_pins_place
        self._forces, self._kick = lib.fk_pins_forces, lib.fk_pins_kick
        self._F = ffi.new("double[]", 2 * n)
        self._wrench, self._vel = ffi.new("double[3]"), ffi.new("double[3]")
        self._pos_values = memoryview(ffi.buffer(self._pos)).cast("d").tolist
        self._F_values = memoryview(ffi.buffer(self._F)).cast("d").tolist
        self._wrench_values = memoryview(ffi.buffer(self._wrench)).cast("d").tolist
        self._vel_values = memoryview(ffi.buffer(self._vel)).cast("d").tolist
        self._last: list[Vec] | None = None  # the forces whose numbers _F holds

    def positions(self) -> list[float]:
        return cast("list[float]", self._pos_values())

    def forces(self, ees: Sequence[Vec], vels: Sequence[Vec], vel: tuple[float, float, float]
               ) -> tuple[list[Vec], tuple[float, float, float]]:
        self._forces(self.ptr, [x for e in ees for x in e], [x for v in vels for x in v],
                     vel[0], vel[1], vel[2], self._F, self._wrench)
        f = self._F_values()
        forces = self._last = list(zip(f[0::2], f[1::2]))
        fx, fy, mz = self._wrench_values()
        return forces, (fx, fy, mz)

    def kick(self, forces: Sequence[Vec], h: float, vel: tuple[float, float, float]
             ) -> tuple[float, float, float]:
        if forces is not self._last:  # not the list forces() made (and _F holds)
            self._F[0:2 * self.n] = [float(x) for f in forces for x in f]
            self._last = None
        v = self._vel
        v[0], v[1], v[2] = vel
        self._kick(self.ptr, self._F, h, v)
        vx, vy, w = self._vel_values()
        return vx, vy, w
