"""Fast evaluation of the reduced dynamics (Eq. 10) for the simulation loop.

The same equations as :meth:`robot.model.WMM.reduced`, evaluated from the generated scalar forms
of :mod:`robot._terms` (in the base frame, rotated into the world frame here) and solved with an
unrolled Cholesky factorisation. Plain Python floats: for 4x4 systems this is several times
faster than numpy, whose per-call overhead dominates such small arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from robot import _terms
from robot._params import PARAMS
from robot.model import WMMParams

__all__ = ["Terms", "FastDynamics", "cholesky4", "solve4"]


class Terms(NamedTuple):
    """Reduced-dynamics terms at one state (world frame), as flat tuples.

    ``H``: upper triangle of the 4x4 inertia matrix, row-major (10); ``h = C zdot + g`` (4);
    ``J``: the 2x4 end-effector Jacobian, row-major (8); ``Jdz = Jdot zdot`` (2); ``ee``: the
    end-effector position (2); ``ee_vel = J zdot`` (2).
    """

    H: tuple[float, ...]
    h: tuple[float, ...]
    J: tuple[float, ...]
    Jdz: tuple[float, float]
    ee: tuple[float, float]
    ee_vel: tuple[float, float]


def cholesky4(H: tuple[float, ...]) -> tuple[float, ...]:
    """Cholesky factor ``L`` (lower, row-major packed: l00 l10 l11 l20 l21 l22 l30 l31 l32 l33)
    of a symmetric positive-definite 4x4 matrix given by its upper triangle."""
    h00, h01, h02, h03, h11, h12, h13, h22, h23, h33 = H
    l00 = math.sqrt(h00)
    l10 = h01 / l00
    l20 = h02 / l00
    l30 = h03 / l00
    l11 = math.sqrt(h11 - l10 * l10)
    l21 = (h12 - l20 * l10) / l11
    l31 = (h13 - l30 * l10) / l11
    l22 = math.sqrt(h22 - l20 * l20 - l21 * l21)
    l32 = (h23 - l30 * l20 - l31 * l21) / l22
    l33 = math.sqrt(h33 - l30 * l30 - l31 * l31 - l32 * l32)
    return (l00, l10, l11, l20, l21, l22, l30, l31, l32, l33)


def solve4(L: tuple[float, ...], b0: float, b1: float, b2: float, b3: float
           ) -> tuple[float, float, float, float]:
    """Solve ``H x = b`` given the packed Cholesky factor of ``H`` from :func:`cholesky4`."""
    l00, l10, l11, l20, l21, l22, l30, l31, l32, l33 = L
    y0 = b0 / l00
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    y3 = (b3 - l30 * y0 - l31 * y1 - l32 * y2) / l33
    x3 = y3 / l33
    x2 = (y2 - l32 * x3) / l22
    x1 = (y1 - l21 * x2 - l31 * x3) / l11
    x0 = (y0 - l10 * x1 - l20 * x2 - l30 * x3) / l00
    return (x0, x1, x2, x3)


class FastDynamics:
    """Reduced dynamics of one WMM with fixed parameters, on plain floats."""

    def __init__(self, params: WMMParams) -> None:
        self.params = params
        #: the generated base-frame functions of these parameters (:func:`robot._terms.bind`):
        #: ``terms``, ``control_terms`` and ``plant_accel``
        self.base_frame = _terms.bind(tuple(float(getattr(params, n)) for n in PARAMS))
        p = params
        self._c = p.r / (2.0 * p.b)

    def terms(self, q: tuple[float, ...] | list[float], zd: tuple[float, ...] | list[float]
              ) -> Terms:
        """All reduced-dynamics terms at ``(q, zdot)``."""
        phi, t1, t2 = q[2], q[5], q[6]
        z0, z1, z2, z3 = zd
        H, h, Jb, Jdb, (ex, ey, vx, vy) = self.base_frame.terms(t1 - phi, t2 - phi,
                                                                z0, z1, z2, z3)
        c, s = math.cos(phi), math.sin(phi)
        a0, a1, a2, a3, b0, b1, b2, b3 = Jb
        J = (
            c * a0 - s * b0, c * a1 - s * b1, c * a2 - s * b2, c * a3 - s * b3,
            s * a0 + c * b0, s * a1 + c * b1, s * a2 + c * b2, s * a3 + c * b3,
        )
        Jdz = (c * Jdb[0] - s * Jdb[1], s * Jdb[0] + c * Jdb[1])
        ee = (q[0] + c * ex - s * ey, q[1] + s * ex + c * ey)
        ee_vel = (c * vx - s * vy, s * vx + c * vy)
        return Terms(H, h, J, Jdz, ee, ee_vel)

    def ee_state(self, q: Sequence[float], zd: Sequence[float]
                 ) -> tuple[tuple[float, float], tuple[float, float]]:
        """End-effector position (m) and velocity ``Jq S zdot`` (m/s), world frame, without the
        dynamics terms."""
        p = self.params
        phi, t1, t2 = q[2], q[5], q[6]
        c, s = math.cos(phi), math.sin(phi)
        c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
        v = 0.5 * p.r * (zd[0] + zd[1])
        w = self._c * (zd[0] - zd[1])
        dw = p.d * w
        la, l1, l2 = p.L_a, p.L1, p.L2
        return ((q[0] + la * c + l1 * c1 + l2 * c2, q[1] + la * s + l1 * s1 + l2 * s2),
                (v * c - dw * s - la * s * w - l1 * s1 * zd[2] - l2 * s2 * zd[3],
                 v * s + dw * c + la * c * w + l1 * c1 * zd[2] + l2 * c2 * zd[3]))

    def qdot(self, q: tuple[float, ...] | list[float], zd: tuple[float, ...] | list[float]
             ) -> tuple[float, ...]:
        """Extended velocities ``qdot = S(q) zdot`` (7)."""
        p = self.params
        phi = q[2]
        z0, z1, z2, z3 = zd
        c = self._c
        v = c * p.b * (z0 + z1)
        w = c * (z0 - z1)
        cp, sp = math.cos(phi), math.sin(phi)
        return (v * cp - p.d * w * sp, v * sp + p.d * w * cp, w, z0, z1, z2, z3)

    def StE_apply(self, tau_m: tuple[float, ...] | list[float]) -> tuple[float, ...]:
        """Independent generalized forces ``tau = S^T E tau_m`` (4)."""
        tR, tL, t1, t2 = tau_m
        c = self._c
        return (tR - c * t1, tL + c * t1, t1 - t2, t2)

    def StE_solve(self, tau: tuple[float, ...] | list[float]) -> tuple[float, ...]:
        """Motor torques ``tau_m = (S^T E)^-1 tau`` (4)."""
        g0, g1, g2, g3 = tau
        t2 = g3
        t1 = g2 + g3
        c = self._c
        return (g0 + c * t1, g1 - c * t1, t1, t2)

    def kinetic_energy(self, q: tuple[float, ...] | list[float],
                       zd: tuple[float, ...] | list[float]) -> float:
        """Kinetic energy ``1/2 zdot^T H zdot`` (J)."""
        H = self.terms(q, zd).H
        return _quad4(H, zd)


def _quad4(H: tuple[float, ...], z: tuple[float, ...] | list[float]) -> float:
    h00, h01, h02, h03, h11, h12, h13, h22, h23, h33 = H
    z0, z1, z2, z3 = z
    return 0.5 * (
        h00 * z0 * z0 + h11 * z1 * z1 + h22 * z2 * z2 + h33 * z3 * z3
    ) + (
        h01 * z0 * z1 + h02 * z0 * z2 + h03 * z0 * z3
        + h12 * z1 * z2 + h13 * z1 * z3 + h23 * z2 * z3
    )
