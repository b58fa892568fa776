"""``leader_follower``: the leader follows the plan; a follower knows no plan and moves with
what it feels through the payload."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

from robot.controller import Gains, Reference
from robot.pose_path import point_on_body
from robot.sharing import STRATEGIES, Strategy, Vec, slot_reference
from robot.spec import param
from robot.trajectory import Unicycle


@STRATEGIES.register("leader_follower")
@dataclass
class LeaderFollower(Strategy):
    """The leader follows the plan; a follower knows no plan and moves with what it feels, as
    the admittance ``mass xdd + damping xd = F``.

    ``role: leader`` follows the plan as ``equal_share`` would with its whole share of the
    motion; ``role: follower`` moves its end-effector with what it feels, and its base follows
    its end-effector at the offset it started with."""

    role: Literal["leader", "follower"] = param("follower", required=True,
                                                doc="leader or follower.")
    mass: float = param(2.0, gt=0, doc="Follower admittance mass (kg).")
    damping: float = param(10.0, ge=0, doc="Follower admittance damping (N s/m).")

    def __post_init__(self) -> None:
        if self.role not in ("leader", "follower"):
            raise ValueError(f"leader_follower role must be 'leader' or 'follower', got "
                             f"{self.role!r}")

    def start(self) -> None:
        ctx = self.ctx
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
