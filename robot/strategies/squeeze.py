"""``squeeze``: ``equal_share`` plus a commanded internal (grip) force."""

from __future__ import annotations

import math
from dataclasses import dataclass

from robot.sharing import STRATEGIES, Vec
from robot.spec import param
from robot.strategies.equal_share import EqualShare


def squeeze_setpoint(t: float, internal_force: float, ramp: float) -> float:
    """The internal-force norm (N) commanded at time ``t`` (s): from 0 to ``internal_force``
    along a smoothstep over ``ramp`` s."""
    u = 1.0 if ramp <= 0 else min(max(t / ramp, 0.0), 1.0)
    return internal_force * (3 * u * u - 2 * u**3)


@STRATEGIES.register("squeeze")
@dataclass
class Squeeze(EqualShare):
    """``equal_share`` plus a commanded internal force of magnitude ``internal_force`` (N, the
    norm of the internal force vector of all robots), reached along a smoothstep over
    ``ramp`` s."""

    internal_force: float = param(20.0, ge=0, doc="Norm of the internal force vector of all "
                                  "robots (N).")
    ramp: float = param(2.0, ge=0, doc="Smoothstep ramp to the setpoint (s).")

    def start(self) -> None:
        super().start()
        ctx = self.ctx
        d = ctx.internal_direction()
        self._dir = (float(d[2 * ctx.index]), float(d[2 * ctx.index + 1]))

    def setpoint(self, t: float) -> float:
        return squeeze_setpoint(t, self.internal_force, self.ramp)

    def internal_setpoint(self, t: float) -> float | None:
        return self.setpoint(t)

    def desired_force(self, t: float) -> Vec:
        fx, fy = super().desired_force(t)
        s = self.setpoint(t)
        th = self.ctx.plan.sample(t)[0][2]
        c, sn = math.cos(th), math.sin(th)
        dx, dy = self._dir
        return (fx + s * (c * dx - sn * dy), fy + s * (sn * dx + c * dy))
