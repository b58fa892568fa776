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

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot.kind import Drawing, Part
from robot.model import N_Q

__all__ = ["BodyParams", "Poses", "poses", "yaw_quaternions", "PARTS", "PALETTE", "BODY_Z",
           "BODY_H", "BODY_TOP", "ARM_Z", "LINK_W", "LINK_H", "EE_RADIUS", "WHEEL_W"]

# Heights and sizes (m) of the drawn parts: the browser view and the Foxglove scene draw these.
BODY_Z, BODY_H = 0.085, 0.09  # the base box's centre height and its height
BODY_TOP = BODY_Z + BODY_H / 2
ARM_Z = 0.20  # the arm's plane
LINK_W, LINK_H = 0.05, 0.035  # a link's width and height
EE_RADIUS = 0.05  # the end-effector's sphere
WHEEL_W = 0.04  # a wheel's width

PARTS = (
    Part("base", "box", "base", (None, None, BODY_H), BODY_Z, ("d", "L_a", "b"),
         "from 0.10 m behind the axle to 0.06 m ahead of the mount, between the wheels "
         "(2 b - 2 WHEEL_W, at least 0.1 m)"),
    Part("wheel_right", "cylinder", "wheel_right", (None, None, WHEEL_W), 0.0, ("r",),
         "diameter 2 r, on the axle, turning by theta_R"),
    Part("wheel_left", "cylinder", "wheel_left", (None, None, WHEEL_W), 0.0, ("r",),
         "diameter 2 r, on the axle, turning by theta_L"),
    Part("link1", "box", "link1", (None, LINK_W, LINK_H), ARM_Z, ("L1",),
         "from the mount, along theta_1"),
    Part("link2", "box", "link2", (None, LINK_W, LINK_H), ARM_Z, ("L2",),
         "from the elbow, along theta_2"),
    Part("ee", "sphere", "ee", (2 * EE_RADIUS, 2 * EE_RADIUS, 2 * EE_RADIUS), ARM_Z),
)
"""The WMM's drawn parts (:class:`robot.kind.Part`), each moving with the frame of its name."""

# The robots' colours (RGB, 0-255), robot after robot: Tableau's ten without its red (wall
# forces) and grey (wheels); the views continue with golden-angle hues.
PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (188, 189, 34), (23, 190, 207))


@dataclass(frozen=True)
class BodyParams:
    """The kinematic parameters the drawing needs (m), one array entry per robot: the WMM's
    (``b``, ``d``, ``r``; for a robot of another kind, ``d`` the distance its reference point
    is behind C and ``b``, ``r`` of its first wheel) and, in a fleet with a robot of another
    kind than the WMM, every robot's :class:`robot.kind.Drawing` (``drawings``; empty: all
    WMMs), from which :func:`poses` and the views place its base, its wheels and its arm."""

    b: np.ndarray
    d: np.ndarray
    r: np.ndarray
    L_a: np.ndarray
    L1: np.ndarray
    L2: np.ndarray
    drawings: tuple[Drawing, ...] = ()

    @classmethod
    def from_params(cls, params: Sequence[Mapping[str, Any]],
                    kinds: Sequence[Any] | None = None) -> BodyParams:
        """From each robot's parameter mapping (``robots[i].params`` of a resolved scenario);
        missing keys take :class:`robot.model.WMMParams` defaults. ``kinds``: each robot's
        :class:`robot.kind.RobotKind` (None: each mapping's ``kind``, registered in
        :data:`robot.kind.KINDS`, else the WMM); a robot of another kind is drawn
        from its kind's :meth:`~robot.kind.RobotKind.drawing` of its mapping's parameters
        (its ``params_class`` fields; a mapping with other keys, the WMM's defaults an old
        resolved scenario wrote for it, is drawn with its kind's defaults)."""
        from robot.model import WMMParams

        default = WMMParams()
        cols: dict[str, np.ndarray] = {}
        for key in ("b", "d", "r", "L_a", "L1", "L2"):
            cols[key] = np.array([float(p.get(key, getattr(default, key))) for p in params])
        if kinds is None and any(p.get("kind", "wmm") != "wmm" for p in params):
            from robot.kind import KINDS  # a mapping's own kind (a view's, from a recording)

            kinds = [KINDS[str(p.get("kind", "wmm"))] for p in params]
        if kinds is None or all(getattr(k, "kind", "wmm") == "wmm" for k in kinds):
            return cls(cols["b"], cols["d"], cols["r"], cols["L_a"], cols["L1"], cols["L2"])
        drawings = []
        for i, (p, k) in enumerate(zip(params, kinds, strict=True)):
            if k.kind == "wmm":
                drawings.append(k.drawing(WMMParams().with_(**{
                    key: float(v) for key, v in p.items() if hasattr(default, key)})))
                continue
            names = {f.name for f in dataclasses.fields(k.params_class)}
            own = {key: float(v) for key, v in p.items() if key in names}
            dr = k.drawing(None if set(p) - names - {"kind"} else k.params_class(**own))
            drawings.append(dr)
            cols["d"][i], cols["L_a"][i] = -dr.ref, dr.L_a
            cols["L1"][i], cols["L2"][i] = dr.L1, dr.L2
            cols["b"][i], cols["r"][i] = abs(dr.wheels[0][2]), dr.wheels[0][3]
        return cls(cols["b"], cols["d"], cols["r"], cols["L_a"], cols["L1"], cols["L2"],
                   tuple(drawings))

    def __len__(self) -> int:
        return len(self.b)

    def boxes(self) -> np.ndarray:
        """Every robot's base box ``(rear, front, width)`` (N, 3), m, about C along its
        heading."""
        if self.drawings:
            return np.array([dr.box for dr in self.drawings], float)
        d, La = self.d, self.L_a
        return np.column_stack([-(d + 0.10), La + 0.06,
                                np.maximum(2 * self.b - 2 * WHEEL_W, 0.1)])

    def wheels(self) -> list[tuple[tuple[str, float, float, float, int], ...]]:
        """Every robot's wheels ``(name, x, y, radius, spin)`` in its base frame (see
        :class:`robot.kind.Drawing`)."""
        if self.drawings:
            return [dr.wheels for dr in self.drawings]
        return [(("wheel_right", -float(d), -float(b), float(r), 3),
                 ("wheel_left", -float(d), float(b), float(r), 4))
                for d, b, r in zip(self.d, self.b, self.r)]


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
    # every wheel of every robot, robot after robot (a WMM's: right, left): its centre (W, 2),
    # angle (W,) and its robot (W,)
    wheels: np.ndarray | None = None
    wheel_angle: np.ndarray | None = None
    wheel_robot: np.ndarray | None = None


def poses(q: Any, body: BodyParams) -> Poses:
    """The parts of N robots with joint states ``q`` (N, 7); in a fleet of several kinds
    (``body.drawings``) each robot's own ``q`` (a row each, of its kind's size or longer, e.g.
    padded with NaN)."""
    if body.drawings:
        return _mixed_poses(q, body)
    q = np.asarray(q, dtype=float).reshape(-1, N_Q)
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
        wheels=np.stack([axle - body.b[:, None] * n, axle + body.b[:, None] * n],
                        axis=1).reshape(-1, 2),
        wheel_angle=q[:, 3:5].reshape(-1),
        wheel_robot=np.repeat(np.arange(len(q)), 2),
    )


def _mixed_poses(q: Any, body: BodyParams) -> Poses:
    """:func:`poses` of robots of several kinds, each placed by its :class:`Drawing`."""
    rows = [np.asarray(r, dtype=float).reshape(-1) for r in q]
    if isinstance(q, np.ndarray) and q.ndim == 1:
        rows = [np.asarray(q, float)]
    base = np.array([[r[i] for i in dr.qi] for r, dr in zip(rows, body.drawings, strict=True)],
                    float).reshape(-1, 5)
    c, phi, t1, t2 = base[:, :2], base[:, 2], base[:, 3], base[:, 4]
    h = np.column_stack([np.cos(phi), np.sin(phi)])
    n = np.column_stack([-h[:, 1], h[:, 0]])
    axle = c - body.d[:, None] * h
    mount = c + body.L_a[:, None] * h
    elbow = mount + body.L1[:, None] * np.column_stack([np.cos(t1), np.sin(t1)])
    ee = elbow + body.L2[:, None] * np.column_stack([np.cos(t2), np.sin(t2)])
    wheels, angles, owner = [], [], []
    for i, (r, dr) in enumerate(zip(rows, body.drawings)):
        for _, x, y, _, spin in dr.wheels:
            wheels.append(c[i] + x * h[i] + y * n[i])
            angles.append(float(r[spin]) if spin >= 0 else 0.0)
            owner.append(i)
    W = np.array(wheels, float).reshape(-1, 2)
    A = np.array(angles, float)
    first = np.array([owner.index(i) for i in range(len(rows))], int)
    second = np.array([owner.index(i) + 1 for i in range(len(rows))], int)
    return Poses(
        centre=c, phi=phi, axle=axle, wheel_right=W[first], wheel_left=W[second],
        theta_right=A[first], theta_left=A[second], mount=mount, elbow=elbow, ee=ee,
        theta1=t1, theta2=t2, wheels=W, wheel_angle=A, wheel_robot=np.array(owner, int))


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
