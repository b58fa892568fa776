"""Null-space task: the base axle midpoint tracks a virtual unicycle (Eqs. 20-23 of the paper).

The kinematic tracking law of Canudas de Wit et al. gives set-point forward and yaw rates
``(v_s, w_s)``; the wheel-rate loop (Eq. 23) turns their errors into the null-space
acceleration ``v = [v_R, v_L, v_1, v_2]`` (rad/s^2, in the independent coordinates), which the
redundancy-resolution law filters through the dynamically consistent null space.

Erratum E4 (docs/paper-errata.md): Eq. 23 prints the transpose of the wheel Jacobian (the map
from a base force and moment to wheel TORQUES, ``[[r/2, r/2b], [r/2, -r/2b]]``), but ``v``
enters Eq. 16 as an acceleration (``Nbar^T H v``); the wheel accelerations that produce base
accelerations ``(a_v, a_w)`` are ``[[1/r, b/r], [1/r, -b/r]] [a_v, a_w]``.
"""

from __future__ import annotations

import math

from robot.trajectory import Unicycle

__all__ = ["tracking_errors", "unicycle_setpoints", "wheel_rate_loop", "wrap_angle"]


def wrap_angle(a: float) -> float:
    """Wrap an angle into ``(-pi, pi]``."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def tracking_errors(x: float, y: float, phi: float, ref: Unicycle
                    ) -> tuple[float, float, float]:
    """Eq. 20: the pose error of the reference in the robot's moving frame ``(e1, e2, e3)``."""
    dx, dy = ref.x - x, ref.y - y
    c, s = math.cos(phi), math.sin(phi)
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(ref.phi - phi)


def unicycle_setpoints(
    x: float, y: float, phi: float, ref: Unicycle, t: float,
    k2: float, xi: float, k5: float = 0.0, k6: float = 0.0,
) -> tuple[float, float]:
    """Eqs. 21-22: forward and yaw rate set-points ``(v_s, w_s)`` (m/s, rad/s).

    ``k1 = 2 xi sqrt(w_r^2 + k2 v_r^2)`` and ``k2`` (the paper's ``b``) are the gains of
    Eq. 21; ``k5, k6`` modify the reference speed for point stabilisation (Eq. 22), which is
    used everywhere in Eq. 21.
    """
    e1, e2, e3 = tracking_errors(x, y, phi, ref)
    v_r = ref.v
    if k5 or k6:
        e_sq = e1 * e1 + e2 * e2 + e3 * e3
        v_r = v_r - k5 * math.hypot(ref.x - x, ref.y - y) + k6 * e_sq * math.sin(t)
    w_r = ref.w
    k1 = 2.0 * xi * math.sqrt(w_r * w_r + k2 * v_r * v_r)
    sinc = math.sin(e3) / e3 if abs(e3) > 1e-9 else 1.0 - e3 * e3 / 6.0
    v_s = v_r * math.cos(e3) + k1 * e1
    w_s = w_r + k2 * v_r * sinc * e2 + k1 * e3
    return v_s, w_s


def wheel_rate_loop(v_s: float, w_s: float, v: float, w: float,
                    kpv: float, kpw: float, r: float, b: float) -> tuple[float, float]:
    """Eq. 23 (corrected): wheel accelerations ``(v_R, v_L)`` (rad/s^2) from the base speed
    errors, ``a_v = kpv (v_s - v)``, ``a_w = kpw (w_s - w)``."""
    a_v = kpv * (v_s - v)
    a_w = kpw * (w_s - w)
    return (a_v + b * a_w) / r, (a_v - b * a_w) / r
