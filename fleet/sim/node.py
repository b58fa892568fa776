"""One robot's decentralized controller node: its plan, its controller, its own sensors only.

The same object serves every time mode: called directly in ``inprocess`` mode, behind the bus
in the distributed modes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from robot.controller import ControlOutput, RedundancyController
from robot.plan import TaskPlan
from robot.sharing import Strategy

__all__ = ["RobotNode", "TransportNode"]


@dataclass
class RobotNode:
    """Computes a robot's motor torques from its sensor reading and the shared plan."""

    name: str
    controller: RedundancyController
    plan: TaskPlan

    def command(self, t: float, q: Sequence[float], zd: Sequence[float],
                F: tuple[float, float]) -> ControlOutput:
        """Motor torques for the reading at time ``t`` (s): joint state ``q`` (7), ``zd`` (4)
        and the wrist force ``F`` (N, acting on the robot)."""
        return self.controller.compute(t, q, zd, self.plan.reference(t), F)


@dataclass
class TransportNode:
    """A robot of a cooperative transport: its force-sharing strategy turns the shared plan and
    its own measurements into its reference."""

    name: str
    controller: RedundancyController
    strategy: Strategy

    def command(self, t: float, q: Sequence[float], zd: Sequence[float],
                F: tuple[float, float]) -> ControlOutput:
        """Motor torques for the reading at time ``t`` (s); ``F`` is the wrist (pin) force."""
        ee, ee_vel = self.controller.ee_state(q, zd)
        return self.controller.compute(t, q, zd, self.strategy.reference(t, ee, ee_vel, F), F)
