"""The base's footprint: the outline that must not touch other bases or obstacles."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from robot.spec import param

__all__ = ["Footprint"]


@dataclass(frozen=True)
class Footprint:
    """The base's outline for collision checks: a rectangle centred on C, along the heading."""

    length: float = param(0.5, gt=0, doc="Along the heading (m).")
    width: float = param(0.44, gt=0, doc="Across the heading (m).")

    def vertices(self, q: Sequence[float]) -> list[tuple[float, float]]:
        """World vertices (m) at the configuration ``q`` (``q[0:3]`` = ``x_c, y_c, phi``)."""
        a, b = self.length / 2, self.width / 2
        c, s = math.cos(q[2]), math.sin(q[2])
        return [(q[0] + c * x - s * y, q[1] + s * x + c * y)
                for x, y in ((-a, -b), (a, -b), (a, b), (-a, b))]
