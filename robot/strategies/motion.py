"""``motion``: each robot tracks its own anchor's planned trajectory, with no force term."""

from __future__ import annotations

from dataclasses import dataclass, replace

from robot.controller import Gains
from robot.sharing import STRATEGIES, Strategy


@STRATEGIES.register("motion")
@dataclass
class Motion(Strategy):
    """Impedance tracking of its own anchor trajectory, no force term (``k_f = 0``)."""

    def gains(self, g: Gains) -> Gains:
        return replace(g, kf=0.0)
