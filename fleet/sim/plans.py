"""What every robot of a scenario is meant to do, over time: the desired end-effector and axle
positions and the payload's desired pose, for whatever draws the plan (the browser view, the
recording's Foxglove scene)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from fleet.scenario import RobotSpec
from robot.plan import TaskPlan
from robot.trajectory import make_path

__all__ = ["Plan", "build_plan", "on_body"]


def build_plan(spec: RobotSpec) -> TaskPlan:
    """The task plan of one robot from its scenario entry."""
    task = spec.task

    def fields(model) -> dict:
        d = model.model_dump()
        d.pop("kind", None)
        return d

    return TaskPlan(
        ee=make_path(task.ee.kind, **fields(task.ee)),
        base=make_path(task.base.kind, **fields(task.base)),
        force=(float(task.force[0]), float(task.force[1])),
    )


def on_body(pose: Sequence[float], p: Sequence[float]) -> np.ndarray:
    """World position of point ``p`` (m, body frame) of a body at ``pose`` ``(x, y, theta)``."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return np.array([x + c * p[0] - s * p[1], y + s * p[0] + c * p[1]])


class Plan:
    """What each robot of ``scenario`` (a :class:`fleet.scenario.Scenario`) is meant to do:
    desired end-effector and axle positions at time ``t``, and the payload's pose."""

    def __init__(self, scenario: Any) -> None:
        self.scenario = scenario
        self.names = [r.name for r in scenario.robots]
        self.transport = getattr(scenario, "payload", None) is not None
        if self.transport:
            from fleet.scenario import assembly

            self.pose_path = assembly.build_plan(scenario)
            self.slots = [tuple(r.slot) for r in scenario.robots]
            self.anchors = [tuple(r.anchor) for r in scenario.robots]
        else:
            self.plans = [build_plan(r) for r in scenario.robots]

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(ee_des (N, 2), axle_des (N, 2), payload pose_des (3,) or None)`` at ``t`` (s)."""
        if self.transport:
            pose = self.pose_path.sample(t)[0]
            ee = np.array([on_body(pose, a) for a in self.anchors])
            axle = np.array([on_body(pose, s[:2]) for s in self.slots])
            return ee, axle, np.asarray(pose, float)
        ee = np.array([p.ee.sample(t)[0] for p in self.plans], float)
        axle = np.array([p.base.sample(t)[0] for p in self.plans], float)
        return ee, axle, None

    def paths(self, duration: float, points: int = 200
              ) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], np.ndarray | None]:
        """Every robot's desired ``(ee, axle)`` path over the run, and the payload's."""
        ts = np.linspace(0.0, duration, points)
        samples = [self.at(float(t)) for t in ts]
        ee = np.stack([s[0] for s in samples], axis=1)  # (N, points, 2)
        axle = np.stack([s[1] for s in samples], axis=1)
        plans = {n: (ee[i], axle[i]) for i, n in enumerate(self.names)}
        pay = np.array([s[2][:2] for s in samples]) if self.transport else None
        return plans, pay
