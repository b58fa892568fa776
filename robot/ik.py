"""Arm inverse kinematics and the initial state of a robot.

The paper gives no initial state; this project starts each robot at rest with heading ``phi``,
its axle midpoint on the start of its base path and its end-effector on the start of its
end-effector path, the elbow angle ``theta_2 - theta_1`` in ``(0, pi)`` (``elbow=+1``) or in
``(-pi, 0)`` (``elbow=-1``).
"""

from __future__ import annotations

import math

import numpy as np

from robot.model import WMMParams

__all__ = ["UnreachableError", "mount_point", "arm_ik", "initial_q"]


class UnreachableError(ValueError):
    """The end-effector target lies outside the arm's reach annulus."""


def mount_point(params: WMMParams, axle: tuple[float, float], phi: float) -> tuple[float, float]:
    """Arm mount P_a (m) for the axle midpoint ``axle`` and heading ``phi``."""
    k = params.d + params.L_a
    return axle[0] + k * math.cos(phi), axle[1] + k * math.sin(phi)


def arm_ik(params: WMMParams, mount: tuple[float, float], target: tuple[float, float],
           elbow: int = 1) -> tuple[float, float]:
    """Absolute link angles ``(theta_1, theta_2)`` placing the end-effector at ``target``."""
    dx, dy = target[0] - mount[0], target[1] - mount[1]
    D = math.hypot(dx, dy)
    lo, hi = params.reach
    if not lo < D < hi:
        raise UnreachableError(
            f"end-effector target {target} is {D:.4f} m from the arm mount {mount}; "
            f"the arm reaches only ({lo:.4f}, {hi:.4f}) m"
        )
    L1, L2 = params.L1, params.L2
    cb = (D * D - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    beta = math.copysign(math.acos(max(-1.0, min(1.0, cb))), elbow)
    t1 = math.atan2(dy, dx) - math.atan2(L2 * math.sin(beta), L1 + L2 * math.cos(beta))
    return t1, t1 + beta


def initial_q(params: WMMParams, axle: tuple[float, float], phi: float,
              ee: tuple[float, float], elbow: int = 1) -> np.ndarray:
    """Extended coordinates ``q`` (7,) with wheel angles zero."""
    xc = axle[0] + params.d * math.cos(phi)
    yc = axle[1] + params.d * math.sin(phi)
    t1, t2 = arm_ik(params, mount_point(params, axle, phi), ee, elbow)
    return np.array([xc, yc, phi, 0.0, 0.0, t1, t2])
