"""Dynamic redundancy resolution (Section 4 of the paper), with the corrections of
``docs/paper-errata.md``.

Task space: the end-effector position ``x`` (2). With the dynamically consistent pseudoinverse
``Jbar = H^-1 J^T W``, ``W = (J H^-1 J^T)^-1`` (Eq. 13) and ``Nbar = I - Jbar J``, the
decoupling law (Eq. 16, corrected) is::

    tau = J^T W (u - Jdot zdot) + Nbar^T H v + C zdot + g + J^T F_E

where ``F_E = -F`` is the force the end-effector exerts ON the environment (``F``, the force on
the robot, is what the wrist sensor reads). It gives ``xddot = u`` exactly (Eq. 17) whatever
``v``. Because ``Nbar^T H v = H v - J^T W J v``, it is evaluated as::

    tau = H v + C zdot + g + J^T (W (u - Jdot zdot - J v) - F)

which needs only ``W``: with ``H = L L^T`` and ``Y = L^-1 J^T``, ``J H^-1 J^T = Y^T Y`` (one
forward substitution per row of ``J``). :meth:`RedundancyController.compute` evaluates it in the
base frame, on the generated terms of :mod:`robot._terms`. The task law is the impedance law of
Eq. 18, ``u = xdd_d + k_v edot + k_p e + k_f (F_d - F_E)``, and ``v`` comes from the base
tracking law (:mod:`robot.base_tracking`). Motor torques follow from ``tau = S^T E tau_m``.

The controller holds its own model parameters (its belief), separate from the plant's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol

from robot import kernel
from robot._params import PARAMS
from robot.base_tracking import unicycle_setpoints, wheel_rate_loop
from robot.dynamics import FastDynamics, cholesky4, solve4
from robot.kernel import ControllerKernel
from robot.model import WMMParams
from robot.registry import Registry
from robot.spec import param
from robot.trajectory import Unicycle

__all__ = ["CONTROLLERS", "Controller", "ControllerKind", "ControlOutput", "Gains",
           "RedundancyController", "RedundancyResolution", "Reference", "TaskGains", "task_law",
           "unpack_reference"]

Vec = tuple[float, float]


@dataclass(frozen=True)
class TaskGains:
    """The task-space impedance gains of Eq. 18, which every robot kind's controller has:
    ``kv`` (1/s), ``kp`` (1/s^2), ``kf`` (m/(N s^2))."""

    kv: float = param(10.0, ge=0, doc="Task-space velocity gain k_v (1/s), Eq. 18.")
    kp: float = param(25.0, ge=0, doc="Task-space position gain k_p (1/s^2), Eq. 18.")
    kf: float = param(10.0, ge=0, doc="Task-space force gain k_f (m/(N s^2)), Eq. 18.")


def task_law(g: TaskGains, x: Vec, xd: Vec, ref: Reference, F: Vec) -> Vec:
    """Eq. 18 with ``F_E = -F``, the task-space acceleration ``u = xdd_d + kv edot + kp e + kf
    (F_d + F)`` of the end-effector at ``x`` moving at ``xd``, feeling ``F`` (N)."""
    return (
        ref.xdd_d[0] + g.kv * (ref.xd_d[0] - xd[0]) + g.kp * (ref.x_d[0] - x[0])
        + g.kf * (ref.F_d[0] + F[0]),
        ref.xdd_d[1] + g.kv * (ref.xd_d[1] - xd[1]) + g.kp * (ref.x_d[1] - x[1])
        + g.kf * (ref.F_d[1] + F[1]),
    )


@dataclass(frozen=True)
class Gains(TaskGains):
    """Controller gains (Table 3 of the paper; the defaults are its Fig. 6 row).

    ``kv`` (1/s), ``kp`` (1/s^2), ``kf`` (m/(N s^2)): task-space impedance (Eq. 18);
    ``k2`` (the paper's ``b``, 1/m^2) and ``xi`` (damping ratio): unicycle tracking (Eq. 21);
    ``kpv``, ``kpw`` (1/s): wheel-rate loop (Eq. 23); ``k5`` (1/s), ``k6``: point stabilisation
    (Eq. 22).
    """

    k2: float = param(5.0, gt=0, doc="Unicycle tracking gain (the paper's b, 1/m^2), Eq. 21.")
    xi: float = param(2.0, gt=0, doc="Unicycle tracking damping ratio (1), Eq. 21.")
    kpv: float = param(4.0, gt=0, doc="Wheel-rate loop forward-speed gain (1/s), Eq. 23.")
    kpw: float = param(8.0, gt=0, doc="Wheel-rate loop yaw-rate gain (1/s), Eq. 23.")
    k5: float = param(0.0, ge=0, doc="Point-stabilisation gain (1/s), Eq. 22.")
    k6: float = param(0.0, ge=0, doc="Point-stabilisation gain (1), Eq. 22.")


@dataclass(frozen=True)
class Reference:
    """The desired task at one instant: end-effector position, velocity, acceleration (m, m/s,
    m/s^2), desired force ``F_d`` exerted on the environment (N), and the base unicycle
    reference (axle midpoint)."""

    x_d: Vec
    xd_d: Vec
    xdd_d: Vec
    F_d: Vec
    base: Unicycle


class ControlOutput(NamedTuple):
    """Motor torques ``tau_m = [tau_R, tau_L, tau_1, tau_2]`` (N m, after limits), the task
    acceleration ``u`` (m/s^2), the null-space acceleration ``v`` (rad/s^2) and whether a
    torque limit clipped the command."""

    tau_m: tuple[float, float, float, float]
    u: Vec
    v: tuple[float, float, float, float]
    saturated: bool


class RedundancyController:
    """One robot's decentralized controller: sees only its own state and measured force."""

    def __init__(
        self,
        params: WMMParams | None = None,
        gains: Gains | None = None,
        torque_limits: Sequence[float] | None = None,
    ) -> None:
        self.params = params if params is not None else WMMParams()
        self.gains = gains if gains is not None else Gains()
        self.torque_limits = tuple(float(x) for x in torque_limits) if torque_limits else None
        if self.torque_limits is not None and len(self.torque_limits) != 4:
            raise ValueError("torque_limits must have 4 entries [tau_R, tau_L, tau_1, tau_2]")
        self.dyn = FastDynamics(self.params)
        # the compiled law, where it is built and chosen (robot.kernel), else None; point
        # stabilisation (k5, k6) stays in Python: it needs math.hypot, CPython's own algorithm
        g = self.gains
        self._kernel = None
        if kernel.mode() == "c" and not (g.k5 or g.k6) and own_laws(type(self)):
            self._kernel = ControllerKernel(
                [getattr(self.params, n) for n in PARAMS],
                (g.kv, g.kp, g.kf, g.k2, g.xi, g.kpv, g.kpw), self.torque_limits, ControlOutput)
            # the compiled law in the method's place: one Python call less per tick
            self.compute = self._kernel.computer(self._compute_python)  # type: ignore[method-assign]

    def ee_state(self, q: Sequence[float], zd: Sequence[float]) -> tuple[Vec, Vec]:
        """End-effector position and velocity as this controller's model sees them."""
        return self.dyn.ee_state(q, zd)

    def task_law(self, x: Vec, xd: Vec, ref: Reference, F: Vec) -> Vec:
        """Eq. 18 with ``F_E = -F`` (:func:`task_law`)."""
        return task_law(self.gains, x, xd, ref, F)

    def null_law(self, t: float, q: Sequence[float], zd: Sequence[float], base: Unicycle
                 ) -> tuple[float, float, float, float]:
        """Eqs. 20-23: the null-space acceleration ``v`` from the axle-midpoint tracking."""
        p, g = self.params, self.gains
        phi = q[2]
        ax = q[0] - p.d * math.cos(phi)
        ay = q[1] - p.d * math.sin(phi)
        v = 0.5 * p.r * (zd[0] + zd[1])
        w = p.r / (2.0 * p.b) * (zd[0] - zd[1])
        v_s, w_s = unicycle_setpoints(ax, ay, phi, base, t, g.k2, g.xi, g.k5, g.k6)
        vR, vL = wheel_rate_loop(v_s, w_s, v, w, g.kpv, g.kpw, p.r, p.b)
        return (vR, vL, 0.0, 0.0)

    def compute(self, t: float, q: Sequence[float], zd: Sequence[float], ref: Reference,
                F: Vec = (0.0, 0.0)) -> ControlOutput:
        """Motor torques at time ``t`` (s) for state ``(q, zd)`` and the measured end-effector
        force ``F`` (N, acting on the robot). The compiled kernel's law where there is one
        (the same bits), else the generated Python."""
        return self._compute_python(t, q, zd, ref, F)  # (without a kernel)

    def _compute_packed(self, t: float, q: Sequence[float], zd: Sequence[float],
                        ref: Sequence[float], F: Vec) -> ControlOutput:
        """:meth:`_compute_python` with the reference as :func:`robot.kernel.pack_reference`
        packs it (:data:`robot.kernel.REFERENCE`)."""
        return self._compute_python(t, q, zd, unpack_reference(ref), F)

    def _compute_python(self, t: float, q: Sequence[float], zd: Sequence[float],
                        ref: Reference, F: Vec) -> ControlOutput:
        """:meth:`compute` on the generated Python (the reference path), ``q`` and ``zd`` as
        sequences of numbers."""
        q = q.tolist() if hasattr(q, "tolist") else q
        zd = zd.tolist() if hasattr(zd, "tolist") else zd
        if not (type(q[0]) is type(zd[0]) is type(F[0]) is float):
            # numpy scalars: the same numbers, several times slower (see Plant.step_lists)
            q, zd, F = [float(x) for x in q], [float(x) for x in zd], (float(F[0]), float(F[1]))
        phi, t1, t2 = q[2], q[5], q[6]
        z0, z1, z2, z3 = zd
        # Eq. 16 is evaluated in the base frame, where the generated terms are: with J = R Jb,
        # W = R Wb R^T and Jdot zdot = R (Jbdot zdot), only u and F need rotating into it.
        H, h, Jb, Jdb, (ex, ey, vx, vy), W = self.dyn.base_frame.control_terms(
            t1 - phi, t2 - phi, z0, z1, z2, z3)
        c, s = math.cos(phi), math.sin(phi)
        u = self.task_law((q[0] + c * ex - s * ey, q[1] + s * ex + c * ey),
                          (c * vx - s * vy, s * vx + c * vy), ref, F)
        v = self.null_law(t, q, zd, ref.base)
        (ux, uy), (fx, fy) = u, F
        tau = _eq16(H, h, Jb, Jdb, W, c * ux + s * uy, c * uy - s * ux, v,
                    c * fx + s * fy, c * fy - s * fx)
        tau_m = self.dyn.StE_solve(tau)
        saturated = False
        if self.torque_limits is not None:
            clipped = tuple(max(-m, min(m, x)) for x, m in zip(tau_m, self.torque_limits))
            saturated = clipped != tuple(tau_m)
            tau_m = clipped
        return ControlOutput(tau_m, u, v, saturated)  # type: ignore[arg-type]

    @staticmethod
    def decouple(tm, u: Vec, v: Sequence[float], F: Vec) -> tuple[float, float, float, float]:
        """Eq. 16 (corrected): generalized forces ``tau`` giving ``xddot = u`` and null-space
        acceleration ``Nbar v``, for the reduced-dynamics terms ``tm`` at the current state."""
        H, J = tm.H, tm.J
        L = cholesky4(H)
        a = solve4(L, J[0], J[1], J[2], J[3])  # H^-1 J^T, first column
        b = solve4(L, J[4], J[5], J[6], J[7])  # second column
        # Lambda = J H^-1 J^T (2x2, symmetric) and W = Lambda^-1
        l00 = J[0] * a[0] + J[1] * a[1] + J[2] * a[2] + J[3] * a[3]
        l01 = J[0] * b[0] + J[1] * b[1] + J[2] * b[2] + J[3] * b[3]
        l11 = J[4] * b[0] + J[5] * b[1] + J[6] * b[2] + J[7] * b[3]
        det = l00 * l11 - l01 * l01
        W = (l11 / det, -l01 / det, l00 / det)
        return _eq16(H, tm.h, J, tm.Jdz, W, u[0], u[1], v, F[0], F[1])


def _eq16(H: Sequence[float], h: Sequence[float], J: Sequence[float], Jdz: Sequence[float],
          W: Sequence[float], u0: float, u1: float, v: Sequence[float], F0: float, F1: float
          ) -> tuple[float, float, float, float]:
    """``tau = H v + h + J^T (W (u - Jdot zdot - J v) - F)``, with every vector and ``J`` in
    one frame (world or base: ``tau`` is the same), ``W`` as its upper triangle."""
    w00, w01, w11 = W
    j0, j1, j2, j3, j4, j5, j6, j7 = J
    v0, v1, v2, v3 = v
    r0 = u0 - Jdz[0] - (j0 * v0 + j1 * v1 + j2 * v2 + j3 * v3)
    r1 = u1 - Jdz[1] - (j4 * v0 + j5 * v1 + j6 * v2 + j7 * v3)
    f0 = w00 * r0 + w01 * r1 - F0
    f1 = w01 * r0 + w11 * r1 - F1
    h00, h01, h02, h03, h11, h12, h13, h22, h23, h33 = H
    return (
        h00 * v0 + h01 * v1 + h02 * v2 + h03 * v3 + h[0] + j0 * f0 + j4 * f1,
        h01 * v0 + h11 * v1 + h12 * v2 + h13 * v3 + h[1] + j1 * f0 + j5 * f1,
        h02 * v0 + h12 * v1 + h22 * v2 + h23 * v3 + h[2] + j2 * f0 + j6 * f1,
        h03 * v0 + h13 * v1 + h23 * v2 + h33 * v3 + h[3] + j3 * f0 + j7 * f1,
    )


_LAWS = ("compute", "_compute_python", "_compute_packed", "task_law", "null_law", "ee_state")


# where the packed reference's fields start (robot.kernel.REFERENCE; each 2-vector's two
# numbers and the unicycle's five are consecutive)
_X_D, _XD_D, _XDD_D, _F_D = (kernel.REFERENCE.offset(k) for k in ("x_d", "xd_d", "xdd_d", "F_d"))
_BASE = kernel.REFERENCE.base


def unpack_reference(r: Sequence[float]) -> Reference:
    """The :class:`Reference` that :func:`robot.kernel.pack_reference` packed as ``r``
    (laid out as :data:`robot.kernel.REFERENCE`)."""
    a, b, c, d = _X_D, _XD_D, _XDD_D, _F_D
    return Reference((r[a], r[a + 1]), (r[b], r[b + 1]), (r[c], r[c + 1]), (r[d], r[d + 1]),
                     Unicycle(*r[_BASE]))


def own_laws(cls: type) -> bool:
    """Whether ``cls`` computes :class:`RedundancyController`'s law unchanged (none of its law
    methods overridden), so that the compiled kernel computes it (a plugin's subclass that
    changes a law runs its own Python)."""
    return all(getattr(cls, m) is getattr(RedundancyController, m) for m in _LAWS)


# ---------------------------------------------------------------------------------- kinds
class Controller(Protocol):
    """What a robot's controller node calls, every tick: the end-effector as the controller's
    model sees it, and the motor torques for a reading and a reference."""

    def ee_state(self, q: Sequence[float], zd: Sequence[float]) -> tuple[Vec, Vec]:
        """End-effector position (m) and velocity (m/s), world frame."""
        ...

    def compute(self, t: float, q: Sequence[float], zd: Sequence[float], ref: Reference,
                F: Vec = (0.0, 0.0)) -> ControlOutput:
        """Motor torques ``[tau_R, tau_L, tau_1, tau_2]`` (N m) at time ``t`` (s) for the state
        ``q`` (7), ``zd`` (4), the reference ``ref`` and the wrist force ``F`` (N, on the
        robot)."""
        ...


class ControllerKind:
    """Base of a controller kind: a dataclass of its own parameters (its scenario keys beside
    the ``gains``, ``model`` and ``torque_limits`` every controller block has), registered in
    :data:`CONTROLLERS`. :meth:`make` builds one robot's controller from the controller's
    model of the robot (its belief of the parameters), the gains (after the strategy's
    changes) and the motor torque limits (N m; None: none)."""

    kind: str  # set by the registry

    def make(self, model: WMMParams, gains: Gains,
             torque_limits: tuple[float, float, float, float] | None) -> Controller:
        raise NotImplementedError


CONTROLLERS: Registry[type[ControllerKind]] = Registry("controller")
"""Every controller kind (the paper's ``redundancy_resolution``, and the plugins')."""


@CONTROLLERS.register("redundancy_resolution")
@dataclass(frozen=True)
class RedundancyResolution(ControllerKind):
    """The paper's dynamic redundancy resolution: impedance control of the end-effector, the
    base tracking its path in the null space."""

    def make(self, model: WMMParams, gains: Gains,
             torque_limits: tuple[float, float, float, float] | None) -> Controller:
        return RedundancyController(model, gains, torque_limits)
