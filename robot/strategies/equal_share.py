"""``equal_share``: each robot feeds forward its part of the minimum-norm distribution of the
wrench the plan needs, and corrects with force feedback."""

from __future__ import annotations

import math
from dataclasses import dataclass

from robot.sharing import STRATEGIES, Strategy, Vec


@STRATEGIES.register("equal_share")
@dataclass
class EqualShare(Strategy):
    """Feedforward of its part of the minimum-norm distribution of the planned wrench
    (``G+ w``), with force feedback (controller gain ``k_f``)."""

    def start(self) -> None:
        self._share = self.ctx.share_matrix()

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
