"""The paper's dynamic redundancy resolution for the omnidirectional mobile manipulator.

The same law as the WMM's (:mod:`robot.controller`, Eq. 16 corrected): with the dynamically
consistent pseudoinverse ``Jbar = M^-1 J^T W``, ``W = (J M^-1 J^T)^-1``,

    tau = M v + h + J^T (W (u - Jdot zdot - J v) - F)

gives the end-effector acceleration ``xddot = u`` exactly, whatever ``v``; the rates'
acceleration is ``zddot = Jbar (u - Jdot zdot) + Nbar v`` with ``Nbar = I - Jbar J``. Here the
null space is 3-dimensional (5 rates, a 2-D task) and there is no nonholonomic constraint, so
the null-space task is the base's pose (position of C and heading) tracked by a PD law with
feed-forward, ``v = [a_d + k_bv (v_d - v) + k_bp (p_d - p), alpha_d + k_hv (w_d - w)
+ k_hp wrap(phi_d - phi), 0, 0]``; the arm's rates get no null-space acceleration of their own
(with the base's three and the task's two, all five are held).

The task law is the WMM's impedance law (Eq. 18), ``u = xdd_d + k_v edot + k_p e +
k_f (F_d + F)``, on the same :class:`robot.controller.Reference` (``x_d``, ``xd_d``, ``xdd_d``,
``F_d``), so a strategy that makes references for the WMM makes them for this kind: its ``base``
is either a :class:`BasePose` or the WMM's :class:`robot.trajectory.Unicycle` (then the pose of
C moves along its heading at the unicycle's speed, the centripetal acceleration fed forward).
The motor torques are the least-norm ones (four wheels for the base's three degrees of freedom),
clipped to the limits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from robot.base_tracking import wrap_angle
from robot.controller import Reference, TaskGains, task_law
from robot.kinds.omni import _terms
from robot.kinds.omni.model import N_M, N_Z, PARAMS, OmniParams
from robot.spec import param
from robot.trajectory import Unicycle

__all__ = ["BasePose", "OmniController", "OmniGains", "OmniOutput", "base_pose"]

Vec = tuple[float, float]


@dataclass(frozen=True)
class OmniGains(TaskGains):
    """Controller gains: the WMM's task-space impedance (Eq. 18, the same keys and defaults) and
    the base's pose tracking in the null space (critically damped by default: ``k_v^2 = 4
    k_p``)."""

    kbp: float = param(4.0, ge=0, doc="Base position gain (1/s^2), null space.")
    kbv: float = param(4.0, ge=0, doc="Base velocity gain (1/s), null space.")
    khp: float = param(4.0, ge=0, doc="Base heading gain (1/s^2), null space.")
    khv: float = param(4.0, ge=0, doc="Base yaw-rate gain (1/s), null space.")


@dataclass(frozen=True)
class BasePose:
    """The reference of the base's centre C: pose ``(x, y, phi)`` (m, rad), its rates
    ``(vx, vy, w)`` (m/s, rad/s) and accelerations ``(ax, ay, alpha)``, world frame."""

    x: float
    y: float
    phi: float
    vx: float = 0.0
    vy: float = 0.0
    w: float = 0.0
    ax: float = 0.0
    ay: float = 0.0
    alpha: float = 0.0


def base_pose(base: BasePose | Unicycle) -> BasePose:
    """``base`` as a :class:`BasePose`: a unicycle's pose moving along its heading at speed
    ``v``, turning at ``w`` (centripetal acceleration ``v w`` across the heading)."""
    if isinstance(base, BasePose):
        return base
    c, s = math.cos(base.phi), math.sin(base.phi)
    vw = base.v * base.w
    return BasePose(base.x, base.y, base.phi, base.v * c, base.v * s, base.w, -vw * s, vw * c)


class OmniOutput(NamedTuple):
    """Motor torques ``tau_m = [tau_fl, tau_fr, tau_rl, tau_rr, tau_1, tau_2]`` (N m, after
    limits), the task acceleration ``u`` (m/s^2), the null-space acceleration ``v`` (5) and
    whether a torque limit clipped the command."""

    tau_m: tuple[float, ...]
    u: Vec
    v: tuple[float, ...]
    saturated: bool


class OmniController:
    """One robot's decentralized controller: sees only its own state and measured force. Its
    parameters are its model (belief) of the robot, separate from the plant's."""

    def __init__(self, params: OmniParams | None = None, gains: OmniGains | None = None,
                 torque_limits: Sequence[float] | None = None) -> None:
        self.params = params if params is not None else OmniParams()
        self.gains = gains if gains is not None else OmniGains()
        self.torque_limits = tuple(float(x) for x in torque_limits) if torque_limits else None
        if self.torque_limits is not None and len(self.torque_limits) != N_M:
            raise ValueError(f"torque_limits must have {N_M} entries "
                             "[tau_fl, tau_fr, tau_rl, tau_rr, tau_1, tau_2]")
        self.fns = _terms.bind(tuple(float(getattr(self.params, n)) for n in PARAMS))

    def ee_state(self, q: Sequence[float], zd: Sequence[float]) -> tuple[Vec, Vec]:
        """End-effector position and velocity as this controller's model sees them."""
        _, _, _, _, (ex, ey, vx, vy) = self.fns.terms(q[2], q[3], q[4], *zd)
        return (q[0] + ex, q[1] + ey), (vx, vy)

    def task_law(self, x: Vec, xd: Vec, ref: Reference, F: Vec) -> Vec:
        """Eq. 18 with ``F_E = -F`` (:func:`robot.controller.task_law`)."""
        return task_law(self.gains, x, xd, ref, F)

    def null_law(self, q: Sequence[float], zd: Sequence[float], base: BasePose | Unicycle
                 ) -> tuple[float, ...]:
        """The null-space acceleration ``v`` (5) from the base's pose tracking."""
        g, b = self.gains, base_pose(base)
        return (b.ax + g.kbv * (b.vx - zd[0]) + g.kbp * (b.x - q[0]),
                b.ay + g.kbv * (b.vy - zd[1]) + g.kbp * (b.y - q[1]),
                b.alpha + g.khv * (b.w - zd[2]) + g.khp * wrap_angle(b.phi - q[2]),
                0.0, 0.0)

    def compute(self, t: float, q: Sequence[float], zd: Sequence[float], ref: Reference,
                F: Vec = (0.0, 0.0)) -> OmniOutput:
        """Motor torques at time ``t`` (s) for the state ``q`` (5), ``zd`` (5) and the measured
        end-effector force ``F`` (N, on the robot)."""
        q = [float(x) for x in q]
        zd = [float(x) for x in zd]
        F = (float(F[0]), float(F[1]))
        M, h, J, Jdz, (ex, ey, evx, evy), W = self.fns.control_terms(q[2], q[3], q[4], *zd)
        u = self.task_law((q[0] + ex, q[1] + ey), (evx, evy), ref, F)
        v = self.null_law(q, zd, ref.base)
        tau = decouple(M, h, J, Jdz, W, u, v, F)
        tau_m = self.fns.motors(q[2], *tau)
        saturated = False
        if self.torque_limits is not None:
            clipped = tuple(max(-m, min(m, x)) for x, m in zip(tau_m, self.torque_limits))
            saturated = clipped != tuple(tau_m)
            tau_m = clipped
        return OmniOutput(tuple(tau_m), u, v, saturated)


def decouple(M: Sequence[float], h: Sequence[float], J: Sequence[float], Jdz: Sequence[float],
             W: Sequence[float], u: Vec, v: Sequence[float], F: Vec) -> tuple[float, ...]:
    """Eq. 16 (corrected): ``tau = M v + h + J^T (W (u - Jdot zdot - J v) - F)``, for ``M`` as
    its upper triangle (15), ``J`` row-major (10) and ``W`` as its upper triangle (3)."""
    w00, w01, w11 = W
    r0 = u[0] - Jdz[0] - sum(J[i] * v[i] for i in range(N_Z))
    r1 = u[1] - Jdz[1] - sum(J[N_Z + i] * v[i] for i in range(N_Z))
    f0 = w00 * r0 + w01 * r1 - F[0]
    f1 = w01 * r0 + w11 * r1 - F[1]
    full = [[0.0] * N_Z for _ in range(N_Z)]
    it = iter(M)
    for i in range(N_Z):
        for j in range(i, N_Z):
            full[i][j] = full[j][i] = next(it)
    return tuple(sum(full[i][j] * v[j] for j in range(N_Z)) + h[i] + J[i] * f0
                 + J[N_Z + i] * f1 for i in range(N_Z))
