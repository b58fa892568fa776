"""The simulated omnidirectional mobile manipulator: its dynamics stepped with RK4.

The same stepping as the WMM's plant (:mod:`robot.plant`): motor torques held over a step
(zero-order hold), an external end-effector force (a pin) held too, and the compliant walls and
scripted disturbances of :mod:`robot.plant` re-evaluated at every RK4 stage. Without the
nonholonomic constraints the state is ``q`` (5) and its rates ``zd = qdot`` (5). Python on the
generated terms (:mod:`robot.kinds.omni._terms`); a compiled step is left for the kind's wiring
(``docs/robot-kinds.md``).

Pure: :meth:`OmniPlant.step` returns a new :class:`OmniState`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robot.kinds.omni import _terms
from robot.kinds.omni.model import N_M, N_Q, PARAMS, OmniParams
from robot.plant import Disturbance, EEForces, Wall, env_force, split_ee_forces

__all__ = ["OmniPlant", "OmniState"]

Vec = tuple[float, float]


@dataclass(frozen=True)
class OmniState:
    """State of one robot at time ``t`` (s): ``q`` (5,) and ``zd`` (5,), numpy arrays."""

    t: float
    q: np.ndarray
    zd: np.ndarray

    @staticmethod
    def at_rest(q: Sequence[float], t: float = 0.0) -> OmniState:
        q0 = np.asarray(q, float).copy()
        if q0.shape != (N_Q,):
            raise ValueError(f"q must have {N_Q} entries [x_c, y_c, phi, theta_1, theta_2], "
                             f"got shape {q0.shape}")
        return OmniState(float(t), q0, np.zeros(N_Q))


class OmniPlant:
    """One simulated omnidirectional mobile manipulator with its true parameters, walls and
    disturbances."""

    def __init__(self, params: OmniParams | None = None, walls: Sequence[Wall] = (),
                 disturbances: Sequence[Disturbance] = ()) -> None:
        self.params = params if params is not None else OmniParams()
        self.fns = _terms.bind(tuple(float(getattr(self.params, n)) for n in PARAMS))
        self._accel = self.fns.plant_accel
        self.walls = tuple(walls)
        self.disturbances = tuple(disturbances)

    # ------------------------------------------------------------------ forces
    def env_force(self, t: float, ee: Vec, ee_vel: Vec) -> Vec:
        """The walls' and disturbances' force (N, world frame, on the end-effector)."""
        return env_force(self.walls, self.disturbances, t, ee, ee_vel)

    def ee_forces(self, state: OmniState) -> EEForces:
        """The end-effector forces at ``state``, split into what the robot measures and not
        (:meth:`robot.plant.Plant.ee_forces`)."""
        ee, v = self.ee_state(state.q.tolist(), state.zd.tolist())
        return split_ee_forces(self.walls, self.disturbances, state.t, ee, v)

    def axle_midpoint(self, q: Sequence[float]) -> Vec:
        """The base's reference point (what a base reference steers, the recording's
        ``axle``): its centre C, ``q[0:2]`` (m)."""
        return (float(q[0]), float(q[1]))

    def ee_state(self, q: Sequence[float], zd: Sequence[float]) -> tuple[Vec, Vec]:
        """End-effector position (m) and velocity ``J qdot`` (m/s), world frame."""
        p = self.params
        phi, t1, t2 = q[2], q[3], q[4]
        c, s = math.cos(phi), math.sin(phi)
        c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
        la, l1, l2 = p.L_a, p.L1, p.L2
        return ((q[0] + la * c + l1 * c1 + l2 * c2, q[1] + la * s + l1 * s1 + l2 * s2),
                (zd[0] - la * s * zd[2] - l1 * s1 * zd[3] - l2 * s2 * zd[4],
                 zd[1] + la * c * zd[2] + l1 * c1 * zd[3] + l2 * c2 * zd[4]))

    # ------------------------------------------------------------------ dynamics
    def derivatives(self, t: float, q: Sequence[float], zd: Sequence[float],
                    tau_m: Sequence[float], F_ext: Vec = (0.0, 0.0)
                    ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``(qdot, zddot)`` at one state under the motor torques ``tau_m`` (6) and an extra
        end-effector force ``F_ext`` (on the robot), walls and disturbances included."""
        fx, fy = F_ext
        if self.walls or self.disturbances:
            ex, ey = self.env_force(t, *self.ee_state(q, zd))
            fx += ex
            fy += ey
        zdd = self._accel(q[2], q[3], q[4], zd[0], zd[1], zd[2], zd[3], zd[4], *tau_m, fx, fy)
        return tuple(zd), zdd

    def step(self, state: OmniState, tau_m: Sequence[float], dt: float,
             F_ext: Vec = (0.0, 0.0)) -> OmniState:
        """Advance one step of ``dt`` (s) with RK4, motor torques ``tau_m`` (N m) and ``F_ext``
        (N, on the end-effector) held constant."""
        qn, zn = self.step_lists(state.t, state.q.tolist(), state.zd.tolist(), tau_m, dt, F_ext)
        return OmniState(state.t + dt, np.array(qn), np.array(zn))

    def step_lists(self, t0: float, q0: list[float], z0: list[float], tau_m: Sequence[float],
                   dt: float, F_ext: Vec = (0.0, 0.0)) -> tuple[list[float], list[float]]:
        """:meth:`step` on plain lists ``q`` (5) and ``zd`` (5) of floats."""
        if len(tau_m) != N_M:
            raise ValueError(f"tau_m must have {N_M} entries, got {len(tau_m)}")
        tau = [float(x) for x in tau_m]
        F = (float(F_ext[0]), float(F_ext[1]))
        q0, z0 = [float(x) for x in q0], [float(x) for x in z0]
        h2 = dt / 2
        _, a1 = self.derivatives(t0, q0, z0, tau, F)
        q1 = [x + h2 * v for x, v in zip(q0, z0)]
        z1 = [x + h2 * a for x, a in zip(z0, a1)]
        _, a2 = self.derivatives(t0 + h2, q1, z1, tau, F)
        q2 = [x + h2 * v for x, v in zip(q0, z1)]
        z2 = [x + h2 * a for x, a in zip(z0, a2)]
        _, a3 = self.derivatives(t0 + h2, q2, z2, tau, F)
        q3 = [x + dt * v for x, v in zip(q0, z2)]
        z3 = [x + dt * a for x, a in zip(z0, a3)]
        _, a4 = self.derivatives(t0 + dt, q3, z3, tau, F)
        k = dt / 6
        qn = [x + k * (v0 + 2.0 * v1 + 2.0 * v2 + v3)
              for x, v0, v1, v2, v3 in zip(q0, z0, z1, z2, z3)]
        zn = [x + k * (b0 + 2.0 * b1 + 2.0 * b2 + b3)
              for x, b0, b1, b2, b3 in zip(z0, a1, a2, a3, a4)]
        return qn, zn

    def kick(self, q: Sequence[float], zd: Sequence[float], F: Vec, dt: float) -> list[float]:
        """Rates after the impulse ``F dt`` (N s) at the end-effector, the configuration held:
        ``zd + dt M^-1 J^T F``."""
        d = self._accel(q[2], q[3], q[4], 0.0, 0.0, 0.0, 0.0, 0.0,
                        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, F[0], F[1])
        return [z + dt * a for z, a in zip(zd, d)]

    def kinetic_energy(self, q: Sequence[float], zd: Sequence[float]) -> float:
        """``1/2 zd^T M zd`` (J), from the generated ``M``."""
        M = self.fns.terms(q[2], q[3], q[4], *zd)[0]
        it = iter(M)
        out = 0.0
        for i in range(N_Q):
            for j in range(i, N_Q):
                m = next(it)
                out += (0.5 if i == j else 1.0) * m * zd[i] * zd[j]
        return out

    def energy(self, state: OmniState) -> float:
        """Kinetic energy of the robot plus the elastic energy stored in its walls (J)."""
        q, zd = state.q.tolist(), state.zd.tolist()
        e = self.kinetic_energy(q, zd)
        ee = self.ee_state(q, zd)[0]
        for w in self.walls:
            pen = (w.point[0] - ee[0]) * w.normal[0] + (w.point[1] - ee[1]) * w.normal[1]
            if pen > 0.0:
                e += 0.5 * w.stiffness * pen * pen
        return e
