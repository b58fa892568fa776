"""The simulated robot: reduced dynamics (Eq. 10) stepped with RK4, and its environment.

The plant integrates the independent velocities ``zdot`` and the extended coordinates ``q``
through ``qdot = S(q) zdot``, so the nonholonomic constraints hold by construction. Motor torques
are held over a step (zero-order hold, as from a digital controller). Forces at the end-effector
come from compliant walls, from scripted disturbances and from an optional external force
(a pin joint to a payload); walls and disturbances are re-evaluated at every RK4 stage because
they depend on the end-effector's motion.

Everything is pure: :meth:`Plant.step` returns a new :class:`PlantState`.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from math import cos, sin
from typing import Literal

import numpy as np

from robot import kernel
from robot._params import PARAMS
from robot.dynamics import FastDynamics
from robot.kernel import PlantKernel
from robot.model import WMMParams
from robot.registry import Registry
from robot.spec import SpecError, param

__all__ = [
    "PlantState",
    "env_force",
    "split_ee_forces",
    "Plant",
    "Wall",
    "Disturbance",
    "ConstantForce",
    "TimeSineForce",
    "PositionSineForce",
    "DISTURBANCES",
    "make_disturbance",
    "EEForces",
]

Vec = tuple[float, float]


@dataclass(frozen=True)
class PlantState:
    """State of one robot at time ``t`` (s): ``q`` (7,) and ``zd`` (4,), numpy arrays."""

    t: float
    q: np.ndarray
    zd: np.ndarray

    @staticmethod
    def at_rest(q: Sequence[float], t: float = 0.0) -> PlantState:
        return PlantState(float(t), np.asarray(q, float).copy(), np.zeros(4))


@dataclass(frozen=True)
class Wall:
    """A compliant planar wall acting on the end-effectors that press into it: the half-plane
    behind the line through ``point`` with unit ``normal`` pointing into free space.
    Penetration ``delta`` (m) gives the force ``(stiffness delta + damping * max(0, -v.n)) n``
    on the end-effector (pushing only)."""

    point: Vec = param(doc="A point [x, y] (m) on the wall surface.")
    normal: Vec = param(doc="Normal [nx, ny] pointing into free space (normalized on load; "
                        "nonzero).")
    stiffness: float = param(1000.0, gt=0, doc="Contact stiffness (N/m).")
    damping: float = param(0.0, ge=0, doc="Contact damping (N s/m).")
    measured: bool = param(True, doc="Whether the robot's wrist sensor measures this wall's "
                           "force.")
    name: str = param("wall", required=True, pattern=r"^[A-Za-z0-9_-]+$",
                      doc="Unique wall name.")

    def __post_init__(self) -> None:
        nx, ny = self.normal
        scale = max(abs(nx), abs(ny))
        if scale == 0:
            raise SpecError("normal", "must be a nonzero vector, got [0, 0]")
        # Two steps, as the scenario and the plant always did (the bits of every recording
        # depend on them): scaled first so that hypot cannot overflow, unless already unit;
        # then divided by its norm.
        if abs(math.hypot(nx, ny) - 1.0) > 4 * sys.float_info.epsilon:
            nx, ny = nx / scale, ny / scale
            norm = math.hypot(nx, ny)
            nx, ny = nx / norm, ny / norm
        n = math.hypot(nx, ny)
        object.__setattr__(self, "normal", (nx / n, ny / n))

    def force(self, x: float, y: float, vx: float, vy: float) -> tuple[float, float, float]:
        """``(Fx, Fy, penetration)`` on a point at ``(x, y)`` moving with ``(vx, vy)``."""
        nx, ny = self.normal
        pen = (self.point[0] - x) * nx + (self.point[1] - y) * ny
        if pen <= 0.0:
            return 0.0, 0.0, 0.0
        vn = vx * nx + vy * ny
        f = self.stiffness * pen - self.damping * vn
        if f < 0.0:  # a wall pulls nothing
            f = 0.0
        return f * nx, f * ny, pen


class Disturbance:
    """An unmeasured force on the end-effector, a function of time and end-effector motion,
    active for ``start <= t < stop``."""

    start: float = 0.0
    stop: float | None = None

    def __post_init__(self) -> None:
        if self.stop is not None and self.stop <= self.start:
            raise SpecError("stop", f"must be > start ({self.start!r} s), got {self.stop!r}")

    def active(self, t: float) -> bool:
        return t >= self.start and (self.stop is None or t < self.stop)

    def at(self, t: float, ee: Vec, ee_vel: Vec) -> Vec:
        """The force (N, world frame, on the end-effector) at time ``t`` (s)."""
        raise NotImplementedError


DISTURBANCES: Registry[type[Disturbance]] = Registry("disturbance kind")



def _start() -> float:
    return param(0.0, ge=0, doc="Time (s) the force switches on.")


def _stop() -> float | None:
    return param(None, doc="Time (s) the force switches off; null: never.")


@DISTURBANCES.register("constant")
@dataclass(frozen=True)
class ConstantForce(Disturbance):
    """A constant force ``F = force`` (N) while active."""

    force: Vec = param(doc="Force [Fx, Fy] (N).")
    start: float = _start()
    stop: float | None = _stop()

    def at(self, t: float, ee: Vec, ee_vel: Vec) -> Vec:
        return self.force if self.active(t) else (0.0, 0.0)


@DISTURBANCES.register("time_sine")
@dataclass(frozen=True)
class TimeSineForce(Disturbance):
    """A force oscillating in time: ``F = amplitude sin(frequency t + phase)``."""

    amplitude: Vec = param(doc="Amplitude [Ax, Ay] (N).")
    frequency: float = param(doc="Angular frequency (rad/s).")
    phase: float = param(0.0, doc="Phase (rad) at t = 0.")
    start: float = _start()
    stop: float | None = _stop()

    def at(self, t: float, ee: Vec, ee_vel: Vec) -> Vec:
        if not self.active(t):
            return (0.0, 0.0)
        s = math.sin(self.frequency * t + self.phase)
        return (self.amplitude[0] * s, self.amplitude[1] * s)


@DISTURBANCES.register("position_sine")
@dataclass(frozen=True)
class PositionSineForce(Disturbance):
    """A force that varies with the end-effector position:
    ``F = amplitude sin(wavenumber * ee[axis] + phase)``; the paper's test 3 uses
    ``F_y = 10 sin(4 x_EE)``."""

    amplitude: Vec = param(doc="Amplitude [Ax, Ay] (N).")
    wavenumber: float = param(doc="Spatial frequency (rad/m).")
    axis: Literal["x", "y"] = param("x", doc="The end-effector coordinate it depends on.")
    phase: float = param(0.0, doc="Phase (rad) at ee[axis] = 0.")
    start: float = _start()
    stop: float | None = _stop()

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.axis not in ("x", "y"):
            raise SpecError("axis", f"must be 'x' or 'y', got {self.axis!r}")

    def at(self, t: float, ee: Vec, ee_vel: Vec) -> Vec:
        if not self.active(t):
            return (0.0, 0.0)
        s = math.sin(self.wavenumber * ee[0 if self.axis == "x" else 1] + self.phase)
        return (self.amplitude[0] * s, self.amplitude[1] * s)


def make_disturbance(kind: str, **params: object) -> Disturbance:
    """Build a disturbance of a registered kind (lists accepted for tuples)."""
    cls = DISTURBANCES[kind]
    conv = {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
    return cls(**conv)


@dataclass(frozen=True)
class EEForces:
    """Forces on the end-effector at one state (N, world frame, acting on the robot).

    ``measured``: what the wrist sensor reads (measured walls); ``unmeasured``: disturbances and
    unmeasured walls; ``walls``: per wall ``(Fx, Fy)``; ``penetration``: per wall (m).
    """

    measured: Vec
    unmeasured: Vec
    walls: tuple[Vec, ...] = field(default=())
    penetration: tuple[float, ...] = field(default=())


def env_force(walls: Sequence[Wall], disturbances: Sequence[Disturbance], t: float, ee: Vec,
              ee_vel: Vec) -> Vec:
    """The walls' and disturbances' force (N, world frame, on the end-effector at ``ee``
    moving at ``ee_vel``, at time ``t``); any robot kind's plant steps with it."""
    fx = fy = 0.0
    for w in walls:
        wx, wy, _ = w.force(ee[0], ee[1], ee_vel[0], ee_vel[1])
        fx += wx
        fy += wy
    for d in disturbances:
        dx, dy = d.at(t, ee, ee_vel)
        fx += dx
        fy += dy
    return fx, fy


def split_ee_forces(walls: Sequence[Wall], disturbances: Sequence[Disturbance], t: float,
                    ee: Vec, ee_vel: Vec) -> EEForces:
    """The forces of :func:`env_force` split into what the robot measures and not, with each
    wall's force and penetration."""
    mx = my = ux = uy = 0.0
    forces, pens = [], []
    for w in walls:
        wx, wy, pen = w.force(ee[0], ee[1], ee_vel[0], ee_vel[1])
        forces.append((wx, wy))
        pens.append(pen)
        if w.measured:
            mx, my = mx + wx, my + wy
        else:
            ux, uy = ux + wx, uy + wy
    for d in disturbances:
        dx, dy = d.at(t, ee, ee_vel)
        ux, uy = ux + dx, uy + dy
    return EEForces((mx, my), (ux, uy), tuple(forces), tuple(pens))


class Plant:
    """One simulated WMM with its true parameters, walls and disturbances."""

    def __init__(
        self,
        params: WMMParams | None = None,
        walls: Sequence[Wall] = (),
        disturbances: Sequence[Disturbance] = (),
    ) -> None:
        self.params = params if params is not None else WMMParams()
        self.dyn = FastDynamics(self.params)
        self._accel = self.dyn.base_frame.plant_accel
        self._rk4 = self.dyn.base_frame.rk4_step
        self._rk4_env = self.dyn.base_frame.rk4_step_env
        self._c = self.params.r / (2.0 * self.params.b)
        self._cb = 0.5 * self.params.r
        self.walls = tuple(walls)
        self.disturbances = tuple(disturbances)
        self._has_env = bool(self.walls or self.disturbances)
        # the compiled step, where it is built and chosen (robot.kernel), else None
        self._kernel = self._make_kernel()
        if self._kernel is not None:
            # the compiled step in the method's place: one Python call less per step
            self.step_lists = self._kernel.stepper(self._step_python)  # type: ignore[method-assign]
            # and the pins' kick rate and end-effector state (robot/csrc/fk_payload.c)
            self.kick = self._kernel.kicker(self.kick)  # type: ignore[method-assign]
            self.ee_state = self._kernel.ee_stater(self.ee_state)  # type: ignore[method-assign]

    def _make_kernel(self) -> PlantKernel | None:
        """The compiled step of this plant, or None where the Python path runs: the kernel is
        not chosen, or a wall or disturbance is of a kind the C does not know (a subclass may
        compute its force otherwise)."""
        if kernel.mode() != "c" or any(type(w) is not Wall for w in self.walls):
            return None
        walls = [(*w.point, *w.normal, w.stiffness, w.damping) for w in self.walls]
        dist = []
        for d in self.disturbances:
            head = (0, d.start, 0.0) if d.stop is None else (1, d.start, d.stop)
            if type(d) is ConstantForce:
                dist.append((0, 0, *head, *d.force, 0.0, 0.0))
            elif type(d) is TimeSineForce:
                dist.append((1, 0, *head, *d.amplitude, d.frequency, d.phase))
            elif type(d) is PositionSineForce:
                dist.append((2, "xy".index(d.axis), *head, *d.amplitude, d.wavenumber, d.phase))
            else:
                return None
        return PlantKernel([getattr(self.params, n) for n in PARAMS], walls, dist)

    # ------------------------------------------------------------------ forces
    def _ee_force(self, t: float, ee: Vec, ee_vel: Vec) -> Vec:
        return env_force(self.walls, self.disturbances, t, ee, ee_vel)

    def ee_forces(self, state: PlantState) -> EEForces:
        """The end-effector forces at ``state``, split into what the robot measures and not."""
        tm = self.dyn.terms(state.q.tolist(), state.zd.tolist())
        return split_ee_forces(self.walls, self.disturbances, state.t, tm.ee, tm.ee_vel)

    # ------------------------------------------------------------------ dynamics
    def _env_force(self, t: float, x: float, y: float, c: float, s: float, t1: float, t2: float,
                   xd: float, yd: float, w: float, z2: float, z3: float) -> Vec:
        """Wall and disturbance force (world frame) at one state, from the base pose
        ``(x, y, phi)`` with ``c, s = cos, sin phi``, the link angles and the base and link
        rates; the end-effector velocity is ``Jq qdot`` (Eq. 6)."""
        p = self.params
        la, l1, l2 = p.L_a, p.L1, p.L2
        c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
        ee = (x + la * c + l1 * c1 + l2 * c2, y + la * s + l1 * s1 + l2 * s2)
        vel = (xd - la * s * w - l1 * s1 * z2 - l2 * s2 * z3,
               yd + la * c * w + l1 * c1 * z2 + l2 * c2 * z3)
        return self._ee_force(t, ee, vel)

    def derivatives(
        self, t: float, q: Sequence[float], zd: Sequence[float],
        tau: Sequence[float], F_ext: Vec = (0.0, 0.0),
    ) -> tuple[tuple[float, ...], tuple[float, float, float, float]]:
        """``(qdot, zddot)`` at one state under generalized forces ``tau = S^T E tau_m`` and an
        extra end-effector force ``F_ext`` (on the robot), walls and disturbances included."""
        phi, t1, t2 = q[2], q[5], q[6]
        c, s = math.cos(phi), math.sin(phi)
        z0, z1, z2, z3 = zd
        v = self._cb * (z0 + z1)
        w = self._c * (z0 - z1)
        dw = self.params.d * w
        xd, yd = v * c - dw * s, v * s + dw * c
        fx, fy = F_ext
        if self._has_env:
            ex, ey = self._env_force(t, q[0], q[1], c, s, t1, t2, xd, yd, w, z2, z3)
            fx += ex
            fy += ey
        # J^T F = Jb^T (R^T F): the force goes into the base frame, J stays there
        zdd = self._accel(t1 - phi, t2 - phi, z0, z1, z2, z3, tau[0], tau[1], tau[2], tau[3],
                          c * fx + s * fy, c * fy - s * fx)
        return (xd, yd, w, z0, z1, z2, z3), zdd

    def step(self, state: PlantState, tau_m: Sequence[float], dt: float,
             F_ext: Vec = (0.0, 0.0)) -> PlantState:
        """Advance one step of ``dt`` (s) with RK4, motor torques ``tau_m`` (N m) and
        ``F_ext`` (N, on the end-effector) held constant."""
        t0 = state.t
        qn, zn = self.step_lists(t0, state.q.tolist(), state.zd.tolist(), tau_m, dt, F_ext)
        return PlantState(t0 + dt, np.array(qn), np.array(zn))

    def step_lists(self, t0: float, q0: list[float], z0: list[float], tau_m: Sequence[float],
                   dt: float, F_ext: Vec = (0.0, 0.0)) -> tuple[list[float], list[float]]:
        """:meth:`step` on plain lists ``q`` (7) and ``zd`` (4), for hot loops: the compiled
        kernel's step where there is one (the same bits), else the generated Python."""
        return self._step_python(t0, q0, z0, tau_m, dt, F_ext)  # (without a kernel)

    def _step_python(self, t0: float, q0: list[float], z0: list[float],
                     tau_m: Sequence[float], dt: float, F_ext: Vec = (0.0, 0.0)
                     ) -> tuple[list[float], list[float]]:
        """:meth:`step_lists` on the generated Python (the reference path)."""
        tR, tL, tm1, tm2 = tau_m
        fx, fy = F_ext
        if not (type(q0[0]) is type(z0[0]) is type(tR) is type(fx) is float):
            # numpy scalars (np.float64) give the same numbers, but every operation on them is
            # a numpy call, several times slower than on floats: the step runs on floats
            q0, z0 = [float(x) for x in q0], [float(x) for x in z0]
            tR, tL, tm1, tm2, fx, fy = map(float, (tR, tL, tm1, tm2, fx, fy))
        k = self._c
        g0, g1, g2, g3 = tR - k * tm1, tL + k * tm1, tm1 - tm2, tm2  # S^T E tau_m
        if not self._has_env:  # the force is F_ext alone
            return self._rk4(q0, z0, g0, g1, g2, g3, fx, fy, dt)
        # walls and disturbances: Python objects, called back at every stage
        return self._rk4_env(q0, z0, g0, g1, g2, g3, fx, fy, dt, t0, self._ee_force)

    def kick(self, q: Sequence[float], zd: Sequence[float], F: Vec, dt: float) -> list[float]:
        """Independent velocities after the impulse ``F dt`` (N s) at the end-effector, the
        configuration held: ``zd + dt H^-1 J^T F`` (the exact flow of a force that depends on
        positions only, as a pin spring's does)."""
        phi = q[2]
        c, s = cos(phi), sin(phi)
        fx, fy = F
        # H^-1 J^T F is the acceleration the force alone gives from rest (no velocity terms)
        d0, d1, d2, d3 = self._accel(q[5] - phi, q[6] - phi, 0.0, 0.0, 0.0, 0.0,
                                     0.0, 0.0, 0.0, 0.0, c * fx + s * fy, c * fy - s * fx)
        return [zd[0] + dt * d0, zd[1] + dt * d1, zd[2] + dt * d2, zd[3] + dt * d3]

    def ee_state(self, q: Sequence[float], zd: Sequence[float]) -> tuple[Vec, Vec]:
        """End-effector position (m) and velocity (m/s), world frame."""
        return self.dyn.ee_state(q, zd)

    def axle_midpoint(self, q: Sequence[float]) -> Vec:
        """Axle midpoint (m) of the extended coordinates ``q``."""
        d = self.params.d
        return (q[0] - d * math.cos(q[2]), q[1] - d * math.sin(q[2]))

    def energy(self, state: PlantState) -> float:
        """Kinetic energy of the robot plus the elastic energy stored in its walls (J)."""
        ke = self.dyn.kinetic_energy(state.q.tolist(), state.zd.tolist())
        if not self.walls:
            return ke
        ee = self.dyn.terms(state.q.tolist(), state.zd.tolist()).ee
        for w in self.walls:
            pen = (w.point[0] - ee[0]) * w.normal[0] + (w.point[1] - ee[1]) * w.normal[1]
            if pen > 0.0:
                ke += 0.5 * w.stiffness * pen * pen
        return ke
