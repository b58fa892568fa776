"""The omnidirectional mobile manipulator as a robot kind (:class:`robot.kind.RobotKind`).

Its sizes differ from the WMM's in every count (5 coordinates, 5 rates, 6 motors, a 9-number
base pose in its reference), so what is generic is checked against it; a scenario names it on
a robot (``kind: omni``), beside WMMs in one fleet (``docs/robot-kinds.md``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from robot.body import ARM_Z, BODY_H, BODY_Z, EE_RADIUS, LINK_H, LINK_W, WHEEL_W
from robot.controller import Gains
from robot.kind import KINDS, Drawing, Field, Layout, Part, RobotKind
from robot.kinds.omni import model
from robot.kinds.omni.controller import OmniController, OmniGains
from robot.kinds.omni.plant import OmniPlant

__all__ = ["OmniKind"]


@KINDS.register("omni")
class OmniKind(RobotKind):
    """A Mecanum-wheeled base carrying the WMM's two-link arm (:mod:`robot.kinds.omni`)."""

    params_class = model.OmniParams
    n_q = model.N_Q
    n_z = model.N_Z
    n_u = model.N_M
    q_labels = tuple(name for name, _ in model.COORDINATES)
    q_units = tuple(unit for _, unit in model.COORDINATES)
    z_labels = tuple(f"{name}dot" for name, _ in model.COORDINATES)
    z_units = tuple(f"{unit}/s" for _, unit in model.COORDINATES)
    u_labels = model.MOTORS
    reference_layout = Layout("reference", (
        Field("x_d", 2, "m", ("x_d", "y_d"), "desired end-effector position"),
        Field("xd_d", 2, "m/s", ("xd_d", "yd_d"), "desired end-effector velocity"),
        Field("xdd_d", 2, "m/s^2", ("xdd_d", "ydd_d"), "desired end-effector acceleration"),
        Field("F_d", 2, "N", ("Fx_d", "Fy_d"), "desired end-effector force"),
        Field("base_pose", 3, ("m", "m", "rad"), ("base_x", "base_y", "base_phi"),
              "the base's pose (its centre C)"),
        Field("base_rate", 3, ("m/s", "m/s", "rad/s"), ("base_vx", "base_vy", "base_w"),
              "the pose's rates"),
        Field("base_accel", 3, ("m/s^2", "m/s^2", "rad/s^2"), ("base_ax", "base_ay",
              "base_alpha"), "the pose's accelerations"),
    ), groups={"base": ("base_pose", "base_rate", "base_accel")})
    sensed = Layout("sensed", (
        Field("q", model.N_Q, q_units, q_labels, "coordinates (base pose included)"),
        Field("zd", model.N_Z, z_units, z_labels, "rates"),
        Field("F", model.N_X, "N", ("Fx", "Fy"), "wrist force on the robot, world frame"),
    ))
    parts = (
        Part("base", "box", "base", (None, None, BODY_H), BODY_Z, ("length", "width"),
             "the footprint, centred on C"),
        *(Part(f"wheel_{w}", "cylinder", f"wheel_{w}", (None, None, WHEEL_W), 0.0,
               ("r", "a", "b"), f"diameter 2 r at ({x}a, {y}b)")
          for w, x, y in (("fl", "+", "+"), ("fr", "+", "-"), ("rl", "-", "+"), ("rr", "-", "-"))),
        Part("link1", "box", "link1", (None, LINK_W, LINK_H), ARM_Z, ("L1",)),
        Part("link2", "box", "link2", (None, LINK_W, LINK_H), ARM_Z, ("L2",)),
        Part("ee", "sphere", "ee", (2 * EE_RADIUS,) * 3, ARM_Z),
    )
    wired = True
    # the arm's joints (the wheels' angles are no coordinates); its motors 4, 5
    joints = (("theta_1", 3, 3, 4), ("theta_2", 4, 4, 5))

    @classmethod
    def plant(cls, params: Any = None, walls: Sequence[Any] = (),
              disturbances: Sequence[Any] = ()) -> OmniPlant:
        return OmniPlant(params, walls, disturbances)

    @classmethod
    def controller(cls, params: Any = None, gains: Any = None,
                   torque_limits: Sequence[float] | None = None) -> OmniController:
        """``gains``: :class:`OmniGains`, or a scenario's :class:`robot.controller.Gains` (after
        its strategy's changes), whose task-space impedance ``kv``, ``kp``, ``kf`` it takes
        (the same keys and meaning), the base's gains their defaults."""
        if isinstance(gains, Gains):
            gains = OmniGains(kv=gains.kv, kp=gains.kp, kf=gains.kf)
        return OmniController(params, gains, torque_limits)

    @classmethod
    def initial_state(cls, params: Any = None, *, base: tuple[float, float, float],
                      ee: tuple[float, float], elbow: int = 1) -> np.ndarray:
        """``q`` at rest with the base's C and heading at ``base`` (m, m, rad) and the
        end-effector at ``ee`` (m): :func:`robot.kinds.omni.model.initial_q`."""
        p = params if params is not None else model.OmniParams()
        return model.initial_q(p, base, ee, elbow)

    @classmethod
    def rest_state(cls, params: Any, base: tuple[float, float, float], ee: tuple[float, float],
                   elbow: int = 1) -> np.ndarray:
        """The base's reference point is its centre C: :meth:`initial_state`."""
        return cls.initial_state(params, base=base, ee=ee, elbow=elbow)

    @classmethod
    def effective_mass(cls, params: Any, q: Any) -> float:
        """From the mass matrix ``M`` and the Jacobian ``Jq`` (:class:`model.Omni`)."""
        m = model.Omni(params if params is not None else model.OmniParams())
        q = np.asarray(q, float)
        M, J = m.M(q), m.Jq(q)
        W = np.linalg.inv(J @ np.linalg.solve(M, J.T))
        return float(np.linalg.eigvalsh(W).min())

    @classmethod
    def footprint_size(cls, params: Any) -> tuple[float, float] | None:
        """The params' ``length`` and ``width``: the base's outline, centred on C."""
        return float(params.length), float(params.width)

    @classmethod
    def drawing(cls, params: Any = None) -> Drawing:
        """The base box ``length`` long (the footprint's) and between the wheels, centred on
        C; four wheels at ``(+-a, +-b)`` (their angles are no coordinates: drawn unturned);
        C the reference point."""
        p = params if params is not None else model.OmniParams()
        a, b, r = float(p.a), float(p.b), float(p.r)
        i = cls.q_labels.index
        return Drawing(box=(-0.5 * float(p.length), 0.5 * float(p.length),
                            max(2 * b - 2 * WHEEL_W, 0.1)),
                       wheels=tuple((f"wheel_{w}", x * a, y * b, r, -1)
                                    for w, x, y in (("fl", 1, 1), ("fr", 1, -1),
                                                    ("rl", -1, 1), ("rr", -1, -1))),
                       ref=0.0, L_a=float(p.L_a), L1=float(p.L1), L2=float(p.L2),
                       qi=(i("x_c"), i("y_c"), i("phi"), i("theta_1"), i("theta_2")))
