"""One robot's decentralized controller node: its plan, its controller, its own sensors only.

The same object serves every time mode: called directly in ``inprocess`` mode, behind the bus
in the distributed modes. Each call returns the motor torques with the reference they track
(:class:`NodeOutput`), which the world records: what the controller itself tracked, from its
own model and state (a stateful strategy's included), not a copy recomputed elsewhere. A
node's :meth:`packed_reference` is the first half of its :meth:`command` (the reference, as
the kernel takes it), for the in-process batch (:mod:`fleet.sim.batch`), which computes every
robot's law in one call.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from robot.controller import ControlOutput, RedundancyController, Reference
from robot.kernel import pack_reference
from robot.plan import TaskPlan
from robot.sharing import Strategy
from robot.trajectory import Path

__all__ = ["NodeOutput", "RobotNode", "TransportNode"]

Vec = tuple[float, float]


@dataclass(slots=True)
class NodeOutput:
    """One command of a node, for the reading at time ``t``: motor torques ``tau_m``
    (``[tau_R, tau_L, tau_1, tau_2]``, N m, after limits), whether a limit clipped them, and
    the reference they track (world frame): end-effector position ``x_d`` (m) and velocity
    ``xd_d`` (m/s), the force ``F_d`` (N) to exert on the environment, and the axle midpoint
    ``axle_d`` (m) of the base reference. Treated as immutable (not frozen: it is made every
    tick, and a frozen dataclass costs several times more to build)."""

    tau_m: tuple[float, float, float, float]
    saturated: bool
    x_d: Vec
    xd_d: Vec
    F_d: Vec
    axle_d: Vec

    @classmethod
    def of(cls, out: ControlOutput, ref: Reference) -> NodeOutput:
        """The controller's output ``out`` for the reference ``ref``."""
        base = ref.base
        return cls(tuple(out.tau_m), out.saturated, tuple(ref.x_d), tuple(ref.xd_d),  # type: ignore[arg-type]
                   tuple(ref.F_d), (base.x, base.y))  # type: ignore[arg-type]


@dataclass
class RobotNode:
    """Computes a robot's motor torques from its sensor reading and the shared plan."""

    name: str
    controller: RedundancyController
    plan: TaskPlan

    def command(self, t: float, q: Sequence[float], zd: Sequence[float],
                F: tuple[float, float]) -> NodeOutput:
        """Motor torques and their reference for the reading at time ``t`` (s): joint state
        ``q`` (7), ``zd`` (4) and the wrist force ``F`` (N, acting on the robot)."""
        ref = self.plan.reference(t)
        return NodeOutput.of(self.controller.compute(t, q, zd, ref, F), ref)

    def packed_reference(self, t: float, q: Sequence[float], zd: Sequence[float],
                         F: tuple[float, float]) -> tuple[float, ...]:
        """The reference :meth:`command` tracks for the reading at ``t``, as
        :func:`robot.kernel.pack_reference` packs it (the plan's samples unpacked directly,
        without making the :class:`Reference`)."""
        plan = self.plan
        if type(plan) is not TaskPlan or type(plan.base).unicycle is not Path.unicycle:
            return pack_reference(plan.reference(t))
        (a, b), (c, d), (e, f) = plan.ee.sample(t)
        g, h = plan.force
        return (a, b, c, d, e, f, g, h, *plan.base.unicycle_values(t))


@dataclass
class TransportNode:
    """A robot of a cooperative transport: its force-sharing strategy turns the shared plan and
    its own measurements into its reference."""

    name: str
    controller: RedundancyController
    strategy: Strategy

    def command(self, t: float, q: Sequence[float], zd: Sequence[float],
                F: tuple[float, float]) -> NodeOutput:
        """Motor torques and their reference for the reading at time ``t`` (s); ``F`` is the
        wrist (pin) force. The strategy sees the end-effector as the controller's model
        places it."""
        ee, ee_vel = self.controller.ee_state(q, zd)
        ref = self.strategy.reference(t, ee, ee_vel, F)
        return NodeOutput.of(self.controller.compute(t, q, zd, ref, F), ref)

    def packed_reference(self, t: float, q: Sequence[float], zd: Sequence[float],
                         F: tuple[float, float]) -> tuple[float, ...]:
        """The reference :meth:`command` tracks for this reading, as
        :func:`robot.kernel.pack_reference` packs it (a stateful strategy steps on: call it
        once per reading, in place of :meth:`command`)."""
        ee, ee_vel = self.controller.ee_state(q, zd)
        return pack_reference(self.strategy.reference(t, ee, ee_vel, F))
