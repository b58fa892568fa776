"""Decentralized force sharing: what each robot of a cooperative transport asks of its own
end-effector, from the shared plan, the shared geometry and its own measurements only.

The grasp matrix ``G`` (3 x 2N) maps the N point forces ``f_i`` that the end-effectors apply to
the payload at its anchors ``r_i`` (relative to the centre of mass) to the net wrench
``[F_x, F_y, M_z]``. For a wanted wrench ``w`` the minimum-norm distribution is ``G+ w``; any
``(I - G+ G) f`` is internal (squeezes the payload, moves nothing). Both are computed once in
the payload frame, where ``G`` is constant, and rotated each tick.

Strategies register by name. Each turns the plan into the robot's :class:`Reference` (desired
end-effector motion and force ``F_d``, which the end-effector exerts on the payload, and the
base reference) and may adjust the controller gains.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from robot.controller import Gains, Reference
from robot.pose_path import PosePath, point_on_body
from robot.registry import Registry
from robot.trajectory import Unicycle

__all__ = [
    "grasp_matrix",
    "PayloadBelief",
    "SharingContext",
    "Strategy",
    "STRATEGIES",
    "make_strategy",
    "slot_reference",
    "squeeze_setpoint",
]

Vec = tuple[float, float]


def grasp_matrix(anchors: np.ndarray) -> np.ndarray:
    """``G`` (..., 3, 2N) for anchors ``(..., N, 2)`` relative to the centre of mass (m)."""
    a = np.asarray(anchors, float)
    n = a.shape[-2]
    G = np.zeros(a.shape[:-2] + (3, 2 * n))
    G[..., 0, 0::2] = 1.0
    G[..., 1, 1::2] = 1.0
    G[..., 2, 0::2] = -a[..., 1]
    G[..., 2, 1::2] = a[..., 0]
    return G


@dataclass(frozen=True)
class PayloadBelief:
    """What the robots believe of the payload: mass (kg), inertia about the centre of mass
    (kg m^2), centre of mass in the payload frame (m), floor friction ``mu`` and its lever arm
    ``radius`` (m), viscous friction (N s/m), gravity (m/s^2)."""

    mass: float
    inertia: float
    com: Vec = (0.0, 0.0)
    mu: float = 0.0
    radius: float = 0.0
    viscous: float = 0.0
    g: float = 9.81

    def wrench(self, plan: PosePath, t: float) -> tuple[float, float, float]:
        """Net wrench ``[F_x, F_y, M_z]`` (N, N m, world frame, about the centre of mass) the
        robots must apply for the planned motion, floor friction included."""
        sample = plan.sample(t)
        _, (vx, vy), (ax, ay) = point_on_body(sample, self.com)
        w, al = sample[1][2], sample[2][2]
        m = self.mass
        fx, fy = m * ax + self.viscous * vx, m * ay + self.viscous * vy
        sp = math.hypot(vx, vy)
        if self.mu > 0.0 and sp > 1e-6:
            k = self.mu * m * self.g / sp
            fx, fy = fx + k * vx, fy + k * vy
        tz = self.inertia * al + self.viscous * self.radius**2 * w
        if self.mu > 0.0 and abs(w) > 1e-6:
            tz += math.copysign(self.mu * m * self.g * self.radius, w)
        return fx, fy, tz


@dataclass(frozen=True)
class SharingContext:
    """What robot ``index`` knows: the plan, the payload belief, every robot's anchor as it
    believes it (payload frame, m), its own slot (axle-midpoint pose in the payload frame) and
    the heading it starts with."""

    index: int
    plan: PosePath
    belief: PayloadBelief
    anchors: tuple[Vec, ...]
    slot: tuple[float, float, float]

    @property
    def anchor(self) -> Vec:
        return self.anchors[self.index]

    def share_matrix(self) -> np.ndarray:
        """Rows of ``G+`` (2 x 3) for this robot, payload frame."""
        rel = np.array(self.anchors) - np.array(self.belief.com)
        Gp = np.linalg.pinv(grasp_matrix(rel))
        return Gp[2 * self.index: 2 * self.index + 2]

    def internal_direction(self) -> np.ndarray:
        """Unit internal-force direction (2N, payload frame): every end-effector pushing toward
        the anchors' centroid, projected on the null space of ``G`` and normalised."""
        a = np.array(self.anchors)
        d = a.mean(axis=0) - a
        n = np.linalg.norm(d, axis=1, keepdims=True)
        d = np.where(n > 0, d / np.maximum(n, 1e-12), 0.0).reshape(-1)
        rel = a - np.array(self.belief.com)
        G = grasp_matrix(rel)
        P = np.eye(len(d)) - np.linalg.pinv(G) @ G
        v = P @ d
        nv = np.linalg.norm(v)
        if nv < 1e-9:
            raise ValueError("these anchors admit no internal (squeeze) force")
        return v / nv


def slot_reference(plan: PosePath, slot: tuple[float, float, float], t: float) -> Unicycle:
    """Unicycle reference of the axle midpoint riding on its slot of the planned payload.

    A nonholonomic base moves along its heading, so the reference heading is the direction of
    the slot's motion, taken forward or backward, whichever is nearer the slot's own heading.
    """
    sample = plan.sample(t)
    (x, y), (vx, vy), (ax, ay) = point_on_body(sample, slot[:2])
    th, w = sample[0][2], sample[1][2]
    heading = th + slot[2]
    v2 = vx * vx + vy * vy
    if v2 < 1e-10:
        return Unicycle(x, y, heading, 0.0, w)
    phi = math.atan2(vy, vx)
    v = math.sqrt(v2)
    if math.cos(phi - heading) < 0.0:
        phi += math.pi
        v = -v
    return Unicycle(x, y, phi, v, (vx * ay - vy * ax) / v2)


class Strategy:
    """Base: tracks the robot's anchor on the planned payload, base on its slot."""

    name = "?"

    def __init__(self, ctx: SharingContext) -> None:
        self.ctx = ctx

    def gains(self, g: Gains) -> Gains:
        """The controller gains this strategy runs with, from the scenario's."""
        return g

    def desired_force(self, t: float) -> Vec:
        return (0.0, 0.0)

    def reference(self, t: float, ee: Vec, ee_vel: Vec, F: Vec) -> Reference:
        ctx = self.ctx
        x, v, a = point_on_body(ctx.plan.sample(t), ctx.anchor)
        return Reference(x, v, a, self.desired_force(t), slot_reference(ctx.plan, ctx.slot, t))


STRATEGIES: Registry[type[Strategy]] = Registry("force-sharing strategy")


@STRATEGIES.register("motion")
class Motion(Strategy):
    """Impedance tracking of its own anchor trajectory, no force term (``k_f = 0``)."""

    name = "motion"

    def gains(self, g: Gains) -> Gains:
        return replace(g, kf=0.0)


@STRATEGIES.register("equal_share")
class EqualShare(Strategy):
    """Feedforward of its part of the minimum-norm distribution of the planned wrench
    (``G+ w``), with force feedback ``k_f``."""

    name = "equal_share"

    def __init__(self, ctx: SharingContext) -> None:
        super().__init__(ctx)
        self._share = ctx.share_matrix()

    def desired_force(self, t: float) -> Vec:
        ctx = self.ctx
        fx, fy, tz = ctx.belief.wrench(ctx.plan, t)
        th = ctx.plan.sample(t)[0][2]
        c, s = math.cos(th), math.sin(th)
        bx, by = c * fx + s * fy, -s * fx + c * fy  # wrench in the payload frame
        S = self._share
        f0 = S[0, 0] * bx + S[0, 1] * by + S[0, 2] * tz
        f1 = S[1, 0] * bx + S[1, 1] * by + S[1, 2] * tz
        return (c * f0 - s * f1, s * f0 + c * f1)


def squeeze_setpoint(t: float, internal_force: float, ramp: float) -> float:
    """The internal-force norm (N) a ``squeeze`` strategy commands at time ``t`` (s): from 0 to
    ``internal_force`` along a smoothstep over ``ramp`` s (a report draws it from the scenario
    alone)."""
    u = 1.0 if ramp <= 0 else min(max(t / ramp, 0.0), 1.0)
    return internal_force * (3 * u * u - 2 * u**3)


@STRATEGIES.register("squeeze")
class Squeeze(EqualShare):
    """``equal_share`` plus a commanded internal force of magnitude ``internal_force`` (N,
    the norm of the whole internal force vector), reached along a smoothstep over ``ramp`` s."""

    name = "squeeze"

    def __init__(self, ctx: SharingContext, internal_force: float = 20.0,
                 ramp: float = 2.0) -> None:
        super().__init__(ctx)
        self.internal_force = internal_force
        self.ramp = ramp
        d = ctx.internal_direction()
        self._dir = (float(d[2 * ctx.index]), float(d[2 * ctx.index + 1]))

    def setpoint(self, t: float) -> float:
        return squeeze_setpoint(t, self.internal_force, self.ramp)

    def desired_force(self, t: float) -> Vec:
        fx, fy = super().desired_force(t)
        s = self.setpoint(t)
        th = self.ctx.plan.sample(t)[0][2]
        c, sn = math.cos(th), math.sin(th)
        dx, dy = self._dir
        return (fx + s * (c * dx - sn * dy), fy + s * (sn * dx + c * dy))


@STRATEGIES.register("leader_follower")
class LeaderFollower(Strategy):
    """``role: leader`` follows the plan as ``equal_share`` would with its whole share of the
    motion; ``role: follower`` does not know the plan: an admittance ``mass xdd + damping xd = F``
    (kg, N s/m) moves its end-effector with what it feels, and its base follows its
    end-effector at the offset it started with."""

    name = "leader_follower"

    def __init__(self, ctx: SharingContext, role: str = "follower", mass: float = 2.0,
                 damping: float = 10.0) -> None:
        super().__init__(ctx)
        if role not in ("leader", "follower"):
            raise ValueError(f"leader_follower role must be 'leader' or 'follower', got {role!r}")
        self.role = role
        self.mass = mass
        self.damping = damping
        # the follower keeps its base where it started relative to its end-effector
        x, _, _ = point_on_body(ctx.plan.sample(0.0), ctx.anchor)
        ref0 = slot_reference(ctx.plan, ctx.slot, 0.0)
        c, s = math.cos(ref0.phi), math.sin(ref0.phi)
        dx, dy = ref0.x - x[0], ref0.y - x[1]
        self._offset = (c * dx + s * dy, -s * dx + c * dy)  # in the base frame
        self._heading = ref0.phi

    def gains(self, g: Gains) -> Gains:
        if self.role == "leader":
            return replace(g, kf=0.0)
        # u = (F_d + F)/mass - (damping/mass) xdot: the impedance law with kp = 0
        return replace(g, kp=0.0, kv=self.damping / self.mass, kf=1.0 / self.mass)

    def reference(self, t: float, ee: Vec, ee_vel: Vec, F: Vec) -> Reference:
        if self.role == "leader":
            return super().reference(t, ee, ee_vel, F)
        sp = math.hypot(ee_vel[0], ee_vel[1])
        if sp > 0.02:
            phi = math.atan2(ee_vel[1], ee_vel[0])
            v = sp
            if math.cos(phi - self._heading) < 0.0:
                phi += math.pi
                v = -v
            self._heading = phi
        else:
            v = 0.0
        c, s = math.cos(self._heading), math.sin(self._heading)
        ox, oy = self._offset
        base = Unicycle(ee[0] + c * ox - s * oy, ee[1] + s * ox + c * oy, self._heading, v, 0.0)
        return Reference(ee, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), base)


def make_strategy(kind: str, ctx: SharingContext, **params: object) -> Strategy:
    """A strategy of a registered kind for the robot of ``ctx``."""
    return STRATEGIES[kind](ctx, **params)  # type: ignore[arg-type]


def distribute(anchors: Sequence[Vec], wrench: Sequence[float]) -> np.ndarray:
    """Minimum-norm forces (N, 2) on the payload at ``anchors`` (relative to the centre of
    mass) that produce ``wrench``."""
    return (np.linalg.pinv(grasp_matrix(np.asarray(anchors))) @ np.asarray(wrench)).reshape(-1, 2)
