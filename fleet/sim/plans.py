"""What every robot of a scenario is meant to do, over time, from its setup: the desired
end-effector and axle positions and the payload's desired pose, for whatever draws the plan (the
browser view, the recording's Foxglove scene)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["Plan", "on_body"]


def on_body(pose: Sequence[float] | np.ndarray, p: Sequence[float] | np.ndarray) -> np.ndarray:
    """World position of point ``p`` (m, body frame) of a body at ``pose`` ``(x, y, theta)``."""
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return np.array([x + c * p[0] - s * p[1], y + s * p[0] + c * p[1]])


class Plan:
    """What each robot of ``scenario`` (a :class:`fleet.scenario.Scenario`) is meant to do, from
    its setup: desired end-effector and axle positions at time ``t``, and the payload's pose."""

    def __init__(self, scenario: Any) -> None:
        self.setup = setup = scenario.setup
        self.names = setup.names
        self.transport = setup.transport
        self.anchors = [r.pin.anchor for r in setup.robots] if self.transport else []

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(ee_des (N, 2), axle_des (N, 2), payload pose_des (3,) or None)`` at ``t`` (s)."""
        ee, axle, pose = self.setup.planned(t)
        return (np.array(ee, float), np.array(axle, float),
                None if pose is None else np.asarray(pose, float))

    @staticmethod
    def paths(view: Mapping[str, Any]
              ) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], np.ndarray | None]:
        """Every robot's desired ``(ee, axle)`` path over the run, and the payload's planned
        positions, from the setup's view data (:meth:`fleet.scenario.Setup.view`)."""
        plans = {n: (np.asarray(p["ee"], float), np.asarray(p["axle"], float))
                 for n, p in view["plans"].items()}
        pay = view.get("payload")
        return plans, (np.asarray(pay["path"], float)[:, :2] if pay is not None else None)
