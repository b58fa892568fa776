"""The wheeled mobile manipulator (WMM) of the paper, in the paper's notation.

A differential-drive base (centre of mass C, heading ``phi``, drive wheels a distance ``b``
either side of the mid-line on an axle a distance ``d`` behind C) carries a planar two-link arm
mounted at P_a, a distance ``L_a`` ahead of C along the heading.

Coordinates (SI units, world frame):

- extended ``q = [x_c, y_c, phi, theta_R, theta_L, theta_1, theta_2]`` with ABSOLUTE link
  angles ``theta_1, theta_2`` (measured from the world x axis, Table 1 of the paper);
- independent velocities ``zdot = [thetadot_R, thetadot_L, thetadot_1, thetadot_2]``;
- ``qdot = S(q) zdot`` satisfies the three nonholonomic constraints ``A(q) qdot = 0``.

The methods below are the reference API, one per matrix of Sections 3 and Appendix A, with the
corrections listed in ``docs/paper-errata.md``. They favour clarity; :mod:`robot.dynamics` holds
the fast scalar forms used in the simulation loop, tested against these.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from robot.spec import param

__all__ = ["N_Q", "N_U", "N_X", "N_Z", "WMMParams", "WMM"]

N_Q = 7  # extended coordinates q (the base pose, the wheel angles and the link angles)
N_Z = 4  # independent velocities zdot, and as many motors (tau_m = [tau_R, tau_L, tau_1, tau_2])
N_U = N_Z  # motor torques tau_m, one per independent velocity
N_X = 2  # the floor plane: an end-effector position, velocity or force, the axle midpoint


@dataclass(frozen=True)
class WMMParams:
    """Kinematic and dynamic parameters (Tables 1 and 2 of the paper; SI units).

    ``L_a`` (distance from the base centre of mass C to the arm mount P_a, along the heading) is
    not given in the paper; 0.1 m is this project's default.
    """

    b: float = param(0.182, doc="Half the distance between the drive wheels (m).")
    d: float = param(0.116, doc="From the wheel axle to the base centre of mass C (m).")
    r: float = param(0.0508, doc="Wheel radius (m).")
    L_a: float = param(0.1, doc="From C to the arm mount P_a, along the heading (m; "
                       "project default, not in the paper).")
    L1: float = param(0.514, doc="Link 1 length (m).")
    L2: float = param(0.362, doc="Link 2 length (m).")
    Lcm1: float = param(0.252, doc="Joint 1 to the link 1 centre of mass (m).")
    Lcm2: float = param(0.243, doc="Joint 2 to the link 2 centre of mass (m).")
    m_c: float = param(17.25, doc="Base mass (kg).")
    I_c: float = param(0.297, doc="Base inertia about C, vertical axis (kg m^2).")
    m_w: float = param(0.159, doc="Wheel mass (kg).")
    I_w: float = param(2.0e-4, doc="Wheel inertia about its axle (kg m^2).")
    m1: float = param(2.56, doc="Link 1 mass (kg).")
    m2: float = param(1.07, doc="Link 2 mass (kg).")
    I1: float = param(0.148, doc="Link 1 inertia about its centre of mass (kg m^2).")
    I2: float = param(0.0228, doc="Link 2 inertia about its centre of mass (kg m^2).")
    c_R: float = param(0.1, doc="Right wheel damping (N m s/rad).")
    c_L: float = param(0.1, doc="Left wheel damping (N m s/rad).")
    c1: float = param(0.1, doc="Joint 1 damping, base to link 1 (N m s/rad).")
    c2: float = param(0.1, doc="Joint 2 damping, link 1 to link 2 (N m s/rad).")

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"WMMParams.{f.name} must be a finite number, got {v!r}")
        positive = ("b", "r", "L1", "L2", "m_c", "I_c", "m1", "m2", "I1", "I2", "I_w")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"WMMParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("d", "L_a", "Lcm1", "Lcm2", "m_w", "c_R", "c_L", "c1", "c2"):
            if getattr(self, name) < 0:
                raise ValueError(f"WMMParams.{name} must be >= 0, got {getattr(self, name)!r}")

    @property
    def c(self) -> float:
        """The paper's ``c = r / (2 b)`` (rad of base yaw per rad of wheel-angle difference)."""
        return self.r / (2.0 * self.b)

    @property
    def reach(self) -> tuple[float, float]:
        """Annulus of end-effector distances from the arm mount P_a: ``(|L1 - L2|, L1 + L2)``."""
        return abs(self.L1 - self.L2), self.L1 + self.L2

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def with_(self, **changes: float) -> WMMParams:
        """A copy with some parameters changed (validated)."""
        return replace(self, **changes)


class WMM:
    """Kinematics and dynamics of one WMM (reference implementation, numpy arrays).

    All angles in radians; positions in metres; forces in newtons; world frame.
    """

    def __init__(self, params: WMMParams | None = None) -> None:
        self.params = params if params is not None else WMMParams()

    # ----------------------------------------------------------------- kinematics
    def A(self, q: np.ndarray) -> np.ndarray:
        """Constraint matrix (3x7) of Eq. 4: ``A(q) qdot = 0``.

        Row 1: no lateral slip of the axle midpoint (Eq. 1); rows 2-3: rolling without slip of
        the right and left wheels (Eqs. 2-3).
        """
        p = self.params
        s, c = math.sin(q[2]), math.cos(q[2])
        return np.array(
            [
                [-s, c, -p.d, 0.0, 0.0, 0.0, 0.0],
                [-c, -s, -p.b, p.r, 0.0, 0.0, 0.0],
                [-c, -s, p.b, 0.0, p.r, 0.0, 0.0],
            ]
        )

    def S(self, q: np.ndarray) -> np.ndarray:
        """Null-space basis of ``A`` (7x4), Eq. 5: ``qdot = S(q) zdot``."""
        p = self.params
        s, co = math.sin(q[2]), math.cos(q[2])
        c = p.c
        return np.array(
            [
                [c * (p.b * co - p.d * s), c * (p.b * co + p.d * s), 0.0, 0.0],
                [c * (p.b * s + p.d * co), c * (p.b * s - p.d * co), 0.0, 0.0],
                [c, -c, 0.0, 0.0],
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )

    def Sdot(self, q: np.ndarray, zdot: np.ndarray) -> np.ndarray:
        """Time derivative of ``S`` along the motion (7x4); ``S`` depends on ``phi`` only."""
        p = self.params
        s, co = math.sin(q[2]), math.cos(q[2])
        c = p.c
        phidot = c * (zdot[0] - zdot[1])
        out = np.zeros((7, 4))
        out[0, 0] = c * (-p.b * s - p.d * co) * phidot
        out[0, 1] = c * (-p.b * s + p.d * co) * phidot
        out[1, 0] = c * (p.b * co - p.d * s) * phidot
        out[1, 1] = c * (p.b * co + p.d * s) * phidot
        return out

    def Jq(self, q: np.ndarray) -> np.ndarray:
        """End-effector Jacobian in extended coordinates (2x7), Eq. 6: ``xdot = Jq qdot``."""
        p = self.params
        phi, t1, t2 = q[2], q[5], q[6]
        return np.array(
            [
                [1.0, 0.0, -p.L_a * math.sin(phi), 0.0, 0.0,
                 -p.L1 * math.sin(t1), -p.L2 * math.sin(t2)],
                [0.0, 1.0, p.L_a * math.cos(phi), 0.0, 0.0,
                 p.L1 * math.cos(t1), p.L2 * math.cos(t2)],
            ]
        )

    def J(self, q: np.ndarray) -> np.ndarray:
        """End-effector Jacobian in independent velocities (2x4), Eq. 7: ``J = Jq S``."""
        return self.Jq(q) @ self.S(q)

    def Jdot_zdot(self, q: np.ndarray, zdot: np.ndarray) -> np.ndarray:
        """The velocity-product term ``Jdot zdot`` (2,) of the end-effector acceleration
        ``xddot = J zddot + Jdot zdot``."""
        p = self.params
        qd = self.S(q) @ zdot
        phi, t1, t2 = q[2], q[5], q[6]
        # d(Jq)/dt qdot: the centripetal terms of the three rotating offsets
        jq_dot_qd = -np.array(
            [
                p.L_a * math.cos(phi) * qd[2] ** 2 + p.L1 * math.cos(t1) * qd[5] ** 2
                + p.L2 * math.cos(t2) * qd[6] ** 2,
                p.L_a * math.sin(phi) * qd[2] ** 2 + p.L1 * math.sin(t1) * qd[5] ** 2
                + p.L2 * math.sin(t2) * qd[6] ** 2,
            ]
        )
        return jq_dot_qd + self.Jq(q) @ (self.Sdot(q, zdot) @ zdot)

    def ee_position(self, q: np.ndarray) -> np.ndarray:
        """End-effector (tip of link 2) position (2,) in the world frame."""
        p = self.params
        phi, t1, t2 = q[2], q[5], q[6]
        return np.array(
            [
                q[0] + p.L_a * math.cos(phi) + p.L1 * math.cos(t1) + p.L2 * math.cos(t2),
                q[1] + p.L_a * math.sin(phi) + p.L1 * math.sin(t1) + p.L2 * math.sin(t2),
            ]
        )

    def ee_velocity(self, q: np.ndarray, zdot: np.ndarray) -> np.ndarray:
        """End-effector velocity (2,): ``J(q) zdot``."""
        return self.J(q) @ zdot

    def axle_midpoint(self, q: np.ndarray) -> np.ndarray:
        """Midpoint of the drive-wheel axle (2,), a distance ``d`` behind C."""
        p = self.params
        return np.array([q[0] - p.d * math.cos(q[2]), q[1] - p.d * math.sin(q[2])])

    def arm_points(self, q: np.ndarray) -> np.ndarray:
        """Mount P_a, elbow P_1 and end-effector (3x2), for drawing and for inverse kinematics."""
        p = self.params
        phi, t1, t2 = q[2], q[5], q[6]
        pa = np.array([q[0] + p.L_a * math.cos(phi), q[1] + p.L_a * math.sin(phi)])
        p1 = pa + p.L1 * np.array([math.cos(t1), math.sin(t1)])
        ee = p1 + p.L2 * np.array([math.cos(t2), math.sin(t2)])
        return np.stack([pa, p1, ee])

    # ----------------------------------------------------------------- dynamics
    def Hu(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix in extended coordinates (7x7), Appendix A."""
        p = self.params
        phi, t1, t2 = q[2], q[5], q[6]
        p1 = p.m_c + p.m1 + p.m2
        p2 = p.L_a * (p.m1 + p.m2)
        p3 = p.m1 * p.Lcm1 + p.m2 * p.L1
        p4 = p.m2 * p.Lcm2
        p5 = p.L_a**2 * (p.m1 + p.m2) + p.I_c
        p6 = p.m1 * p.Lcm1**2 + p.m2 * p.L1**2 + p.I1
        p7 = p.m_w * p.r**2 + p.I_w
        p8 = p.L_a * (p.m1 * p.Lcm1 + p.m2 * p.L1) * math.cos(-phi + t1)
        p9 = p.m2 * p.L_a * p.Lcm2 * math.cos(-phi + t2)
        p10 = p.m2 * p.Lcm2**2 + p.I2
        p11 = p.m2 * p.L1 * p.Lcm2 * math.cos(t1 - t2)
        sp, cp = math.sin(phi), math.cos(phi)
        s1, c1 = math.sin(t1), math.cos(t1)
        s2, c2 = math.sin(t2), math.cos(t2)
        return np.array(
            [
                [p1, 0.0, -p2 * sp, 0.0, 0.0, -p3 * s1, -p4 * s2],
                [0.0, p1, p2 * cp, 0.0, 0.0, p3 * c1, p4 * c2],
                [-p2 * sp, p2 * cp, p5, 0.0, 0.0, p8, p9],
                [0.0, 0.0, 0.0, p7, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 0.0, p7, 0.0, 0.0],
                [-p3 * s1, p3 * c1, p8, 0.0, 0.0, p6, p11],
                [-p4 * s2, p4 * c2, p9, 0.0, 0.0, p11, p10],
            ]
        )

    def V(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Velocity-product and damping forces (7,) in extended coordinates, Appendix A.

        Corrected: the paper's ``V_1, V_2`` print ``theta_1^2, theta_2^2`` where the squared
        link RATES belong (erratum E1 in docs/paper-errata.md).
        """
        p = self.params
        phi, t1, t2 = q[2], q[5], q[6]
        phid, tRd, tLd, t1d, t2d = qdot[2], qdot[3], qdot[4], qdot[5], qdot[6]
        K1 = p.L_a * (p.m1 * p.Lcm1 + p.m2 * p.L1)
        K2 = p.m2 * p.L_a * p.Lcm2
        K3 = p.m2 * p.L1 * p.Lcm2
        p2 = p.L_a * (p.m1 + p.m2)
        p3 = p.m1 * p.Lcm1 + p.m2 * p.L1
        p4 = p.m2 * p.Lcm2
        V1 = -p2 * math.cos(phi) * phid**2 - p3 * t1d**2 * math.cos(t1) - p4 * math.cos(t2) * t2d**2
        V2 = -p2 * math.sin(phi) * phid**2 - p3 * t1d**2 * math.sin(t1) - p4 * math.sin(t2) * t2d**2
        V3 = (
            -K1 * t1d**2 * math.sin(-phi + t1)
            - K2 * t2d**2 * math.sin(-phi + t2)
            - p.c1 * t1d
            + p.c1 * phid
        )
        V6 = (
            K1 * phid**2 * math.sin(-phi + t1)
            - p.c1 * phid
            - p.c2 * t2d
            + (p.c1 + p.c2) * t1d
            + K3 * t2d**2 * math.sin(t1 - t2)
        )
        V7 = (
            K2 * phid**2 * math.sin(-phi + t2)
            - K3 * t1d**2 * math.sin(t1 - t2)
            + p.c2 * t2d
            - p.c2 * t1d
        )
        return np.array([V1, V2, V3, p.c_R * tRd, p.c_L * tLd, V6, V7])

    def E(self) -> np.ndarray:
        """Map (7x4) from the motor torques ``[tau_R, tau_L, tau_1, tau_2]`` to extended
        generalized forces: each arm motor acts on its outboard body and reacts on its inboard
        one."""
        return np.array(
            [
                [0.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, -1.0, 0.0],
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, -1.0],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )

    def E2(self, q: np.ndarray) -> np.ndarray:
        """Map (7x2) from an end-effector force ``[F_x, F_y]`` to extended generalized forces
        (``E2 = Jq^T``)."""
        return self.Jq(q).T

    def reduced(self, q: np.ndarray, zdot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reduced, constraint-free dynamics of Eq. 10: ``H zddot + C zdot + g = tau + tau_E``.

        Returns ``(H, C, g)`` with ``H = S^T Hu S`` (4x4), ``C = S^T Hu Sdot`` (4x4) and
        ``g = S^T V(q, S zdot)`` (4,), where ``tau = S^T E tau_m`` and ``tau_E = J^T F``.
        """
        S = self.S(q)
        Hu = self.Hu(q)
        H = S.T @ Hu @ S
        C = S.T @ Hu @ self.Sdot(q, zdot)
        g = S.T @ self.V(q, S @ zdot)
        return H, C, g

    def StE(self) -> np.ndarray:
        """``S^T E`` (4x4): motor torques to generalized forces, ``tau = S^T E tau_m``."""
        # S^T E does not depend on q: only the phi row of S (constant c, -c) meets E's reaction
        # of motor 1 on the base.
        return self.S(np.zeros(7)).T @ self.E()

    def forward_dynamics(
        self, q: np.ndarray, zdot: np.ndarray, tau_m: np.ndarray, F: np.ndarray | None = None
    ) -> np.ndarray:
        """``zddot`` (4,) from motor torques ``tau_m`` and an end-effector force ``F`` (acting on
        the robot)."""
        H, C, g = self.reduced(q, zdot)
        rhs = self.StE() @ np.asarray(tau_m, float) - C @ zdot - g
        if F is not None:
            rhs = rhs + self.J(q).T @ np.asarray(F, float)
        return np.linalg.solve(H, rhs)

    def inverse_dynamics(
        self, q: np.ndarray, zdot: np.ndarray, zddot: np.ndarray, F: np.ndarray | None = None
    ) -> np.ndarray:
        """Motor torques ``tau_m`` (4,) that give ``zddot`` under the end-effector force ``F``."""
        H, C, g = self.reduced(q, zdot)
        tau = H @ zddot + C @ zdot + g
        if F is not None:
            tau = tau - self.J(q).T @ np.asarray(F, float)
        return np.linalg.solve(self.StE(), tau)

    def kinetic_energy(self, q: np.ndarray, zdot: np.ndarray) -> float:
        """Kinetic energy (J): ``1/2 qdot^T Hu qdot`` with ``qdot = S zdot``."""
        qd = self.S(q) @ zdot
        return 0.5 * float(qd @ self.Hu(q) @ qd)

    def dissipation(self, q: np.ndarray, zdot: np.ndarray) -> float:
        """Power dissipated by the joint and wheel dampers (W, >= 0)."""
        p = self.params
        qd = self.S(q) @ zdot
        return float(
            p.c_R * qd[3] ** 2
            + p.c_L * qd[4] ** 2
            + p.c1 * (qd[5] - qd[2]) ** 2
            + p.c2 * (qd[6] - qd[5]) ** 2
        )
