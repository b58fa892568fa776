"""Where each part of a WMM is, from its joint state: pure geometry, vectorised over robots
(the browser view and the recording's Foxglove scene draw the same parts).

Frames and units: world frame, metres, radians, the floor is z = 0 and z points up. With
``q = [x_c, y_c, phi, theta_R, theta_L, theta_1, theta_2]`` (absolute link angles, as in
:mod:`robot.model`), heading ``h = (cos phi, sin phi)`` and left normal ``n = (-sin phi, cos phi)``:

- base centre of mass ``C = (x_c, y_c)``; axle midpoint ``M = C - d h``;
- right and left wheels at ``M - b n`` and ``M + b n``, turning by ``theta_R`` and ``theta_L``;
- arm mount ``P_a = C + L_a h``; elbow ``P_1 = P_a + L1 (cos theta_1, sin theta_1)``;
- end-effector ``P_2 = P_1 + L2 (cos theta_2, sin theta_2)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["BodyParams", "Poses", "poses", "yaw_quaternions"]


@dataclass(frozen=True)
class BodyParams:
    """The kinematic parameters the drawing needs (m), one array entry per robot."""

    b: np.ndarray
    d: np.ndarray
    r: np.ndarray
    L_a: np.ndarray
    L1: np.ndarray
    L2: np.ndarray

    @classmethod
    def from_params(cls, params: Sequence[Mapping[str, Any]]) -> BodyParams:
        """From each robot's parameter mapping (``robots[i].params`` of a resolved scenario);
        missing keys take :class:`robot.model.WMMParams` defaults."""
        from robot.model import WMMParams

        default = WMMParams()
        cols = {}
        for key in ("b", "d", "r", "L_a", "L1", "L2"):
            cols[key] = np.array([float(p.get(key, getattr(default, key))) for p in params])
        return cls(**cols)

    def __len__(self) -> int:
        return len(self.b)


@dataclass(frozen=True)
class Poses:
    """Floor-plane points (N, 2) and angles (N,) of every robot's parts."""

    centre: np.ndarray  # C
    phi: np.ndarray
    axle: np.ndarray  # M
    wheel_right: np.ndarray
    wheel_left: np.ndarray
    theta_right: np.ndarray
    theta_left: np.ndarray
    mount: np.ndarray  # P_a
    elbow: np.ndarray  # P_1
    ee: np.ndarray  # P_2
    theta1: np.ndarray
    theta2: np.ndarray


def poses(q: np.ndarray, body: BodyParams) -> Poses:
    """The parts of N robots with joint states ``q`` (N, 7)."""
    q = np.asarray(q, dtype=float).reshape(-1, 7)
    c = q[:, :2]
    phi = q[:, 2]
    h = np.column_stack([np.cos(phi), np.sin(phi)])
    n = np.column_stack([-h[:, 1], h[:, 0]])
    axle = c - body.d[:, None] * h
    mount = c + body.L_a[:, None] * h
    t1, t2 = q[:, 5], q[:, 6]
    elbow = mount + body.L1[:, None] * np.column_stack([np.cos(t1), np.sin(t1)])
    ee = elbow + body.L2[:, None] * np.column_stack([np.cos(t2), np.sin(t2)])
    return Poses(
        centre=c, phi=phi, axle=axle,
        wheel_right=axle - body.b[:, None] * n, wheel_left=axle + body.b[:, None] * n,
        theta_right=q[:, 3], theta_left=q[:, 4],
        mount=mount, elbow=elbow, ee=ee, theta1=t1, theta2=t2,
    )


def yaw_quaternions(yaw: np.ndarray, pitch: np.ndarray | None = None) -> np.ndarray:
    """Unit quaternions (N, 4), ``wxyz``, of a rotation by ``yaw`` about world z, then (in the
    rotated frame) by ``pitch`` about local y: ``q_z(yaw) * q_y(pitch)``."""
    yaw = np.asarray(yaw, dtype=float)
    cz, sz = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    if pitch is None:
        zero = np.zeros_like(cz)
        return np.column_stack([cz, zero, zero, sz])
    pitch = np.asarray(pitch, dtype=float)
    cy, sy = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    return np.column_stack([cz * cy, -sz * sy, cz * sy, sz * cy])
