"""A robot's task plan: its desired end-effector path and force, and its base path.

The plan is what a robot knows of the task; :meth:`TaskPlan.reference` turns it into the
instantaneous :class:`robot.controller.Reference` the controller tracks.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot.controller import Reference
from robot.spec import param
from robot.trajectory import Path

__all__ = ["TaskPlan"]


@dataclass(frozen=True)
class TaskPlan:
    """End-effector path ``ee``, base axle-midpoint path ``base`` and desired end-effector
    force ``force`` (N, exerted on the environment)."""

    ee: Path = param(doc="Desired end-effector path.")
    base: Path = param(doc="Desired path of the base axle midpoint.")
    force: tuple[float, float] = param((0.0, 0.0), doc="Desired force F_d [Fx, Fy] (N) the "
                                       "end-effector exerts on the environment.")

    def reference(self, t: float) -> Reference:
        x, v, a = self.ee.sample(t)
        return Reference(x, v, a, self.force, self.base.unicycle(t))
