"""The omnidirectional mobile manipulator: a Mecanum-wheeled base with the WMM's two-link arm.

The base is a planar rigid body (centre of mass C, heading ``phi``) on four Mecanum wheels of
radius ``r`` at ``(+-a, +-b)`` in the base frame (x ahead, y to the left), rollers at 45 degrees
in the usual X layout. It moves in any direction without turning: there is no nonholonomic
constraint, so the generalized velocities are the coordinates' rates. The planar two-link arm is
the WMM's (:mod:`robot.model`), mounted at P_a, a distance ``L_a`` ahead of C.

Coordinates (SI units, world frame):

- ``q = [x_c, y_c, phi, theta_1, theta_2]`` with ABSOLUTE link angles ``theta_1, theta_2``
  (from the world x axis), as in the WMM, so that the end-effector interface is the same;
- generalized velocities ``zdot = qdot`` (5);
- motor torques ``tau_m = [tau_fl, tau_fr, tau_rl, tau_rr, tau_1, tau_2]`` (6): the four wheels
  (front left, front right, rear left, rear right) and the two arm joints.

Equations of motion::

    M(q) qddot + c(q, qdot) + D qdot = B(q) tau_m + Jq(q)^T F

with ``M`` the inertia matrix (the bodies' kinetic energy plus the wheels' spin), ``c`` the
Coriolis, centrifugal and the wheels' gyroscopic forces (see :meth:`Omni.coriolis`), ``D qdot``
the viscous friction of the wheels and joints, ``B`` the input map and ``F`` the force on the
end-effector. The wheels: with the base-frame twist ``nu = [v_x, v_y, omega]`` the wheel rates
are ``w = Jw nu``; the wheel torques give the base-frame wrench ``Jw^T tau_w`` (virtual work),
and the wheels' spin energy is ``1/2 I_w |Jw nu|^2``. The rollers' own spin is neglected;
``m_c`` and ``I_c`` include the wheels' mass.

The methods below favour clarity; the generated terms (:mod:`robot.kinds.omni._terms`) are the
fast forms, tested against these, and both against an independent numerical derivation
(``tests/test_omni_model.py``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, cast

import numpy as np

from robot.ik import arm_ik
from robot.spec import SpecError, param

__all__ = ["N_M", "N_Q", "N_X", "N_Z", "Omni", "OmniParams", "MOTORS", "COORDINATES", "PARAMS",
           "initial_q"]

N_Q = 5  # coordinates q (the base pose and the two absolute link angles)
N_Z = 5  # generalized velocities zdot = qdot
N_M = 6  # motors: four wheels and two arm joints
N_X = 2  # the floor plane: an end-effector position, velocity or force

COORDINATES = (("x_c", "m"), ("y_c", "m"), ("phi", "rad"), ("theta_1", "rad"),
               ("theta_2", "rad"))
"""The coordinates' names and units, in the order of ``q`` (the rates: per second)."""

PARAMS = ("a", "b", "r", "L_a", "L1", "L2", "Lcm1", "Lcm2", "m_c", "I_c", "I_w", "m1", "m2",
          "I1", "I2", "c_w", "c1", "c2")
"""The parameters the dynamics read, in the order of the generated ``bind``'s tuple
(:mod:`robot.kinds.omni.codegen`; the footprint's ``length`` and ``width`` do not enter)."""

MOTORS = ("tau_fl", "tau_fr", "tau_rl", "tau_rr", "tau_1", "tau_2")
"""The motor torques' names (N m), in the order of ``tau_m``."""


@dataclass(frozen=True)
class OmniParams:
    """Kinematic and dynamic parameters (SI units). The arm's are the WMM's (Tables 1 and 2 of
    the paper); the base is a Mecanum platform of about the WMM's size."""

    a: float = param(0.2, doc="Wheel axles ahead of and behind C (m).")
    b: float = param(0.2, doc="Wheels left and right of the mid-line (m).")
    r: float = param(0.05, doc="Wheel radius (m).")
    length: float = param(0.5, doc="Footprint along the heading, centred on C (m).")
    width: float = param(0.5, doc="Footprint across the heading, centred on C (m).")
    L_a: float = param(0.1, doc="From C to the arm mount P_a, along the heading (m).")
    L1: float = param(0.514, doc="Link 1 length (m).")
    L2: float = param(0.362, doc="Link 2 length (m).")
    Lcm1: float = param(0.252, doc="Joint 1 to the link 1 centre of mass (m).")
    Lcm2: float = param(0.243, doc="Joint 2 to the link 2 centre of mass (m).")
    m_c: float = param(20.0, doc="Base mass, wheels included (kg).")
    I_c: float = param(0.75, doc="Base inertia about C, vertical axis, wheels included "
                       "(kg m^2).")
    I_w: float = param(3.75e-4, doc="Wheel spin inertia about its axle (kg m^2).")
    m1: float = param(2.56, doc="Link 1 mass (kg).")
    m2: float = param(1.07, doc="Link 2 mass (kg).")
    I1: float = param(0.148, doc="Link 1 inertia about its centre of mass (kg m^2).")
    I2: float = param(0.0228, doc="Link 2 inertia about its centre of mass (kg m^2).")
    c_w: float = param(0.1, doc="Wheel damping, each wheel (N m s/rad).")
    c1: float = param(0.1, doc="Joint 1 damping, base to link 1 (N m s/rad).")
    c2: float = param(0.1, doc="Joint 2 damping, link 1 to link 2 (N m s/rad).")

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SpecError(f.name, f"must be a finite number, got {v!r}")
        for name in ("a", "b", "r", "length", "width", "L1", "L2", "m_c", "I_c", "m1", "m2",
                     "I1", "I2"):
            if getattr(self, name) <= 0:
                raise SpecError(name, f"must be > 0, got {getattr(self, name)!r}")
        for name in ("L_a", "Lcm1", "Lcm2", "I_w", "c_w", "c1", "c2"):
            if getattr(self, name) < 0:
                raise SpecError(name, f"must be >= 0, got {getattr(self, name)!r}")
        if self.length < 2 * self.a:
            raise SpecError("length", f"must hold the wheels (>= 2 a = {2 * self.a!r} m), "
                            f"got {self.length!r}")
        if self.width < 2 * self.b:
            raise SpecError("width", f"must hold the wheels (>= 2 b = {2 * self.b!r} m), "
                            f"got {self.width!r}")

    @property
    def reach(self) -> tuple[float, float]:
        """Annulus of end-effector distances from the arm mount P_a: ``(|L1 - L2|, L1 + L2)``."""
        return abs(self.L1 - self.L2), self.L1 + self.L2

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def with_(self, **changes: float) -> OmniParams:
        """A copy with some parameters changed (validated)."""
        return replace(self, **changes)


def rotation(phi: float) -> np.ndarray:
    """The planar rotation (2x2) from the base frame to the world frame."""
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s], [s, c]])


class Omni:
    """Kinematics and dynamics of one omnidirectional mobile manipulator (reference
    implementation, numpy arrays; radians, metres, newtons, world frame)."""

    def __init__(self, params: OmniParams | None = None) -> None:
        self.params = params if params is not None else OmniParams()

    # ----------------------------------------------------------------- wheels
    def Jw(self) -> np.ndarray:
        """Wheel Jacobian (4x3): wheel rates ``[w_fl, w_fr, w_rl, w_rr] = Jw nu`` from the
        base-frame twist ``nu = [v_x, v_y, omega]`` (rollers at 45 degrees, X layout)."""
        p = self.params
        k = p.a + p.b
        return np.array([[1.0, -1.0, -k], [1.0, 1.0, k], [1.0, 1.0, -k], [1.0, -1.0, k]]) / p.r

    def body_twist(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """The base-frame twist ``nu = [v_x, v_y, omega]`` (3) of the base."""
        v = rotation(q[2]).T @ np.asarray(qdot[:2], float)
        return np.array([v[0], v[1], qdot[2]])

    def wheel_rates(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """The four wheel rates (rad/s)."""
        return self.Jw() @ self.body_twist(q, qdot)

    # ----------------------------------------------------------------- kinematics
    def Jq(self, q: np.ndarray) -> np.ndarray:
        """End-effector Jacobian (2x5): ``xdot = Jq qdot``."""
        p = self.params
        phi, t1, t2 = q[2], q[3], q[4]
        return np.array([
            [1.0, 0.0, -p.L_a * math.sin(phi), -p.L1 * math.sin(t1), -p.L2 * math.sin(t2)],
            [0.0, 1.0, p.L_a * math.cos(phi), p.L1 * math.cos(t1), p.L2 * math.cos(t2)],
        ])

    J = Jq  # no constraint: the generalized velocities are qdot

    def Jdot_qdot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """The velocity-product term ``Jdot qdot`` (2,) of ``xddot = J qddot + Jdot qdot``:
        the centripetal accelerations of the three rotating offsets."""
        p = self.params
        phi, t1, t2 = q[2], q[3], q[4]
        w, w1, w2 = qdot[2], qdot[3], qdot[4]
        return -np.array([
            p.L_a * math.cos(phi) * w**2 + p.L1 * math.cos(t1) * w1**2
            + p.L2 * math.cos(t2) * w2**2,
            p.L_a * math.sin(phi) * w**2 + p.L1 * math.sin(t1) * w1**2
            + p.L2 * math.sin(t2) * w2**2,
        ])

    def arm_points(self, q: np.ndarray) -> np.ndarray:
        """Mount P_a, elbow P_1 and end-effector (3x2)."""
        p = self.params
        phi, t1, t2 = q[2], q[3], q[4]
        pa = np.array([q[0] + p.L_a * math.cos(phi), q[1] + p.L_a * math.sin(phi)])
        p1 = pa + p.L1 * np.array([math.cos(t1), math.sin(t1)])
        ee = p1 + p.L2 * np.array([math.cos(t2), math.sin(t2)])
        return np.stack([pa, p1, ee])

    def ee_position(self, q: np.ndarray) -> np.ndarray:
        """End-effector (tip of link 2) position (2,), world frame."""
        return self.arm_points(q)[2]

    def ee_velocity(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """End-effector velocity (2,): ``J(q) qdot``."""
        return self.Jq(q) @ qdot

    def wheel_positions(self, q: np.ndarray) -> np.ndarray:
        """The four wheel centres (4x2), world frame, in the order of :meth:`Jw`'s rows."""
        p = self.params
        R = rotation(q[2])
        local = np.array([[p.a, p.b], [p.a, -p.b], [-p.a, p.b], [-p.a, -p.b]])
        return np.asarray(q[:2], float) + local @ R.T

    # ----------------------------------------------------------------- dynamics
    def M(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix (5x5). The wheels' spin adds ``4 I_w / r^2`` to the base's mass in
        every direction and ``4 I_w (a + b)^2 / r^2`` to its inertia (``Jw^T Jw`` is diagonal
        with equal translational entries, so the heading does not enter)."""
        p = self.params
        phi, t1, t2 = q[2], q[3], q[4]
        k = p.a + p.b
        mw = 4.0 * p.I_w / p.r**2
        m = p.m_c + p.m1 + p.m2 + mw
        p2 = p.L_a * (p.m1 + p.m2)
        p3 = p.m1 * p.Lcm1 + p.m2 * p.L1
        p4 = p.m2 * p.Lcm2
        p5 = p.I_c + p.L_a**2 * (p.m1 + p.m2) + mw * k**2
        p6 = p.m1 * p.Lcm1**2 + p.m2 * p.L1**2 + p.I1
        p8 = p.L_a * p3 * math.cos(t1 - phi)
        p9 = p.L_a * p4 * math.cos(t2 - phi)
        p10 = p.m2 * p.Lcm2**2 + p.I2
        p11 = p.L1 * p4 * math.cos(t1 - t2)
        sp, cp = math.sin(phi), math.cos(phi)
        s1, c1 = math.sin(t1), math.cos(t1)
        s2, c2 = math.sin(t2), math.cos(t2)
        return np.array([
            [m, 0.0, -p2 * sp, -p3 * s1, -p4 * s2],
            [0.0, m, p2 * cp, p3 * c1, p4 * c2],
            [-p2 * sp, p2 * cp, p5, p8, p9],
            [-p3 * s1, p3 * c1, p8, p6, p11],
            [-p4 * s2, p4 * c2, p9, p11, p10],
        ])

    def coriolis(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Coriolis, centrifugal and gyroscopic forces ``c(q, qdot)`` (5,).

        The bodies give the WMM's velocity products without the wheel rows (absolute link
        angles leave only squared rates). The wheels add a gyroscopic force
        ``(4 I_w / r^2) omega [ydot, -xdot]`` (no power: ``qdot . c`` is unchanged): the wheel
        angles are not functions of ``q`` (their rates ``Jw R(phi)^T qdot`` do not integrate),
        so the dynamics are ``S^T (M_e S qddot + M_e Sdot qdot + c_e)`` in the extended
        coordinates (``q`` and the wheel angles, ``M_e`` their inertia, ``S`` the wheel rates'
        map), as the WMM's. Lagrange's equations of the kinetic energy with the wheel rates
        substituted miss this term; the Newton-Euler balance of the base finds it
        (``tests/test_omni_model.py``)."""
        p = self.params
        phi, t1, t2 = q[2], q[3], q[4]
        w, w1, w2 = qdot[2], qdot[3], qdot[4]
        gyro = 4.0 * p.I_w / p.r**2 * w
        p2 = p.L_a * (p.m1 + p.m2)
        p3 = p.m1 * p.Lcm1 + p.m2 * p.L1
        p4 = p.m2 * p.Lcm2
        K1, K2, K3 = p.L_a * p3, p.L_a * p4, p.L1 * p4
        s1p, s2p, s12 = math.sin(t1 - phi), math.sin(t2 - phi), math.sin(t1 - t2)
        return np.array([
            -p2 * math.cos(phi) * w**2 - p3 * math.cos(t1) * w1**2 - p4 * math.cos(t2) * w2**2
            + gyro * qdot[1],
            -p2 * math.sin(phi) * w**2 - p3 * math.sin(t1) * w1**2 - p4 * math.sin(t2) * w2**2
            - gyro * qdot[0],
            -K1 * s1p * w1**2 - K2 * s2p * w2**2,
            K1 * s1p * w**2 + K3 * s12 * w2**2,
            K2 * s2p * w**2 - K3 * s12 * w1**2,
        ])

    def damping(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Viscous friction forces ``D qdot`` (5,) (on the left-hand side): each wheel's damper
        ``c_w`` on its rate, the joints' ``c1`` on ``theta_1 - phi`` and ``c2`` on
        ``theta_2 - theta_1``."""
        p = self.params
        nu = self.body_twist(q, qdot)
        f_body = p.c_w * self.Jw().T @ (self.Jw() @ nu)  # base-frame wrench of the dampers
        f_xy = rotation(q[2]) @ f_body[:2]
        w1 = qdot[3] - qdot[2]
        w2 = qdot[4] - qdot[3]
        return np.array([f_xy[0], f_xy[1], f_body[2] - p.c1 * w1, p.c1 * w1 - p.c2 * w2,
                         p.c2 * w2])

    def B(self, q: np.ndarray) -> np.ndarray:
        """Input map (5x6) from the motor torques to generalized forces: the wheels' base-frame
        wrench ``Jw^T tau_w`` rotated into the world frame; each arm motor acts on its outboard
        body and reacts on its inboard one."""
        out = np.zeros((5, 6))
        JwT = self.Jw().T
        out[:2, :4] = rotation(q[2]) @ JwT[:2]
        out[2, :4] = JwT[2]
        out[2, 4] = -1.0
        out[3, 4], out[3, 5] = 1.0, -1.0
        out[4, 5] = 1.0
        return out

    def B_solve(self, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The least-norm motor torques ``tau_m`` (6,) with ``B tau_m = tau`` (the four wheels
        are one more than the base's three degrees of freedom)."""
        return np.linalg.pinv(self.B(q)) @ np.asarray(tau, float)

    def forward_dynamics(self, q: np.ndarray, qdot: np.ndarray, tau_m: np.ndarray,
                         F: np.ndarray | None = None) -> np.ndarray:
        """``qddot`` (5,) under motor torques ``tau_m`` (6) and an end-effector force ``F`` (on
        the robot)."""
        rhs = self.B(q) @ np.asarray(tau_m, float) - self.coriolis(q, qdot) \
            - self.damping(q, qdot)
        if F is not None:
            rhs = rhs + self.Jq(q).T @ np.asarray(F, float)
        return np.linalg.solve(self.M(q), rhs)

    def kinetic_energy(self, q: np.ndarray, qdot: np.ndarray) -> float:
        """Kinetic energy (J): ``1/2 qdot^T M qdot``."""
        qd = np.asarray(qdot, float)
        return 0.5 * float(qd @ self.M(q) @ qd)

    def dissipation(self, q: np.ndarray, qdot: np.ndarray) -> float:
        """Power dissipated by the wheel and joint dampers (W, >= 0)."""
        p = self.params
        wr = self.wheel_rates(q, qdot)
        return float(p.c_w * wr @ wr + p.c1 * (qdot[3] - qdot[2]) ** 2
                     + p.c2 * (qdot[4] - qdot[3]) ** 2)


def initial_q(params: OmniParams, base: tuple[float, float, float], ee: tuple[float, float],
              elbow: int = 1) -> np.ndarray:
    """Coordinates ``q`` (5,) with the base's C at ``base[:2]``, heading ``base[2]``, and the
    end-effector at ``ee``, the elbow angle ``theta_2 - theta_1`` in ``(0, pi)``
    (``elbow=+1``) or ``(-pi, 0)``: the WMM's arm inverse kinematics (:func:`robot.ik.arm_ik`,
    which reads the arm's ``L1``, ``L2`` and ``reach``, the same here); raises
    :class:`robot.ik.UnreachableError` out of reach."""
    x, y, phi = base
    mount = (x + params.L_a * math.cos(phi), y + params.L_a * math.sin(phi))
    t1, t2 = arm_ik(cast(Any, params), mount, ee, elbow)
    return np.array([x, y, phi, t1, t2])
