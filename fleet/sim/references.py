"""The world's own copy of every robot's references, for the recording only.

The controllers compute their references themselves; the world recomputes them from the
scenario so the recording has ``ee_des``, ``ee_vel_des``, ``F_des`` and ``axle_des`` of every
tick. Once every controller reports its references through the loop's ``extra``
(:meth:`fleet.sim.record.RecordLayout.write` takes any field given there), this module goes.
"""

from __future__ import annotations

from typing import Any

from fleet.scenario import Scenario
from robot.plan import TaskPlan

__all__ = ["References"]


class _TaskRefs:
    """A robot of its own task plan: ``(x_d, xd_d, F_d, axle_des)`` at time ``t``."""

    def __init__(self, plan: TaskPlan) -> None:
        self.plan = plan

    def at(self, t: float, ee, ee_vel, F):
        (xd, vd, _), axle = self.plan.ee.sample(t), self.plan.base.sample(t)[0]
        return xd, vd, self.plan.force, axle


class _StrategyRefs:
    """A robot of a transport: its force-sharing strategy's reference at ``t``."""

    def __init__(self, strategy) -> None:
        self.strategy = strategy

    def at(self, t: float, ee, ee_vel, F):
        ref = self.strategy.reference(t, ee, ee_vel, F)
        return ref.x_d, ref.xd_d, ref.F_d, (ref.base.x, ref.base.y)


class References:
    """Every robot's ``(ee_des, ee_vel_des, F_des, axle_des)`` (m, m/s, N, m; world frame),
    recomputed as its controller does, from its plan or its strategy."""

    def __init__(self, refs: list[Any]) -> None:
        self._refs = refs

    @classmethod
    def from_scenario(cls, scenario: Scenario, task_plans: list[TaskPlan] | None = None,
                      pose_plan: Any = None) -> References:
        """From the robots' task plans (no payload) or their strategies on the payload's
        ``pose_plan``."""
        if scenario.payload is not None:
            from fleet.scenario import assembly

            return cls([_StrategyRefs(assembly.build_strategy(scenario, i, pose_plan))
                        for i in range(len(scenario.robots))])
        return cls([_TaskRefs(p) for p in task_plans or []])

    def at(self, i: int, t: float, ee, ee_vel, F):
        """Robot ``i``'s references at time ``t`` (s), its end-effector at ``ee`` moving with
        ``ee_vel`` and measuring ``F``."""
        return self._refs[i].at(t, ee, ee_vel, F)
