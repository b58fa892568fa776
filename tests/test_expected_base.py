"""The base's tracking law (Eqs. 20-23) against what it should do, derived here: its unicycle
error dynamics in closed form (erratum E5: the gain of Eq. 21 is ``k2``, not the half-track
``b``, and ``k1`` serves the heading error too), and the wheel-rate loop's estimate of the base's
forward and turn rates from the wheels (``v = r (R + L) / 2``, ``w = r (R - L) / (2 b)``)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from robot import kernel
from robot.base_tracking import unicycle_setpoints
from robot.controller import ControlOutput, Gains, RedundancyController, Reference
from robot.model import WMMParams
from robot.trajectory import Unicycle

K2, XI = 5.0, 2.0


def track(e0: float, v_r: float, k2: float, xi: float, T: float = 4.0, dt: float = 1e-3
          ) -> tuple[np.ndarray, np.ndarray]:
    """A kinematic unicycle driven by the law at its set-points (v = v_s, w = w_s, RK4),
    following a reference along x at ``v_r`` from ``e0`` (m) to its left: times and the
    lateral error."""
    def f(t: float, s: np.ndarray) -> np.ndarray:
        ref = Unicycle(v_r * t, 0.0, 0.0, v_r, 0.0)
        v, w = unicycle_setpoints(s[0], s[1], s[2], ref, t, k2, xi)
        return np.array((v * math.cos(s[2]), v * math.sin(s[2]), w))

    s = np.array((0.0, -e0, 0.0))
    ts, es = [0.0], [e0]
    t = 0.0
    for _ in range(int(round(T / dt))):
        k1 = f(t, s)
        k2_ = f(t + dt / 2, s + dt / 2 * k1)
        k3 = f(t + dt / 2, s + dt / 2 * k2_)
        k4 = f(t + dt, s + dt * k3)
        s = s + dt / 6 * (k1 + 2 * k2_ + 2 * k3 + k4)
        t += dt
        ts.append(t)
        es.append(-s[1])  # the reference is at y = 0: the error is -y
    return np.array(ts), np.array(es)


def second_order(t: np.ndarray, e0: float, wn: float, zeta: float) -> np.ndarray:
    """``e'' + 2 zeta wn e' + wn^2 e = 0`` from ``e(0) = e0``, ``e'(0) = 0``."""
    if zeta > 1:
        q = math.sqrt(zeta * zeta - 1)
        s1, s2 = wn * (-zeta + q), wn * (-zeta - q)
        return e0 * (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s2 - s1)
    wd = wn * math.sqrt(1 - zeta * zeta)
    return e0 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))


@pytest.mark.parametrize("v_r, k2, xi", [(0.5, K2, XI), (0.3, 20.0, 0.5), (-0.4, 5.0, 0.7)])
def test_lateral_error_follows_its_linearised_second_order_dynamics(v_r, k2, xi):
    """Linearised about the reference (w_r = 0), Eq. 21 gives ``e2' = v_r e3`` and
    ``e3' = -k2 v_r e2 - k1 e3``: ``e2'' + k1 e2' + k2 v_r^2 e2 = 0``, natural frequency
    ``sqrt(k2) |v_r|`` and damping ratio ``k1 / (2 wn) = xi`` with ``k1 = 2 xi sqrt(k2 v_r^2)``.
    (With the half-track b = 0.25 m of Table 1 in place of ``k2``, or a heading gain other
    than ``k1``, the error would follow another curve.)"""
    e0 = 1e-3  # small: the linear regime
    t, e = track(e0, v_r, k2, xi)
    want = second_order(t, e0, math.sqrt(k2) * abs(v_r), xi)
    assert np.abs(e - want).max() < 0.01 * e0
    assert np.abs(want).max() == pytest.approx(e0)  # and the curve is not trivially zero


def test_point_stabilisation_speed_replaces_v_r_in_k1_too():
    """E5: the reference speed of Eq. 22 is used everywhere in Eq. 21, k1 included."""
    ref = Unicycle(1.0, 0.5, 0.3, 0.4, 0.1)
    x, y, phi, t, k5, k6 = 0.8, 0.45, 0.25, 0.7, 0.6, 0.9
    v, w = unicycle_setpoints(x, y, phi, ref, t, K2, XI, k5, k6)
    c, s = math.cos(phi), math.sin(phi)
    e1 = c * (ref.x - x) + s * (ref.y - y)
    e2 = -s * (ref.x - x) + c * (ref.y - y)
    e3 = ref.phi - phi
    v_r = ref.v - k5 * math.hypot(ref.x - x, ref.y - y) + k6 * (e1**2 + e2**2 + e3**2) * math.sin(t)
    k1 = 2 * XI * math.sqrt(ref.w**2 + K2 * v_r**2)
    assert v == pytest.approx(v_r * math.cos(e3) + k1 * e1, rel=1e-12)
    assert w == pytest.approx(ref.w + K2 * v_r * math.sin(e3) / e3 * e2 + k1 * e3, rel=1e-12)


def controllers() -> list[tuple[str, RedundancyController, Callable[..., ControlOutput]]]:
    """The Python law, and the compiled one where it is built."""
    p = WMMParams()
    g = Gains(kpv=4.0, kpw=8.0)
    out: list[tuple[str, RedundancyController, Callable[..., ControlOutput]]] = []
    py = RedundancyController(p, g)
    out.append(("python", py, py._compute_python))
    if kernel.mode() == "c":
        c = RedundancyController(p, g)
        out.append(("c", c, c.compute))
    return out


@pytest.mark.parametrize("which", [c[0] for c in controllers()])
@pytest.mark.parametrize("dv, dw", [(0.0, 0.0), (0.05, 0.0), (0.0, 0.2), (-0.03, -0.1)])
def test_wheel_rate_loop_sees_the_base_rates_the_wheels_give(which, dv, dw):
    """A base on its reference (axle midpoint and heading) whose wheels turn at the rates of a
    unicycle moving at ``(v_r + dv, w_r + dw)``: the law's null-space acceleration is the
    wheel-rate loop's answer to exactly that speed error, ``a_v = -kpv dv``, ``a_w = -kpw dw``
    as wheel accelerations ``(a_v +- b a_w) / r``: zero on the reference."""
    _, ctrl, compute = next(c for c in controllers() if c[0] == which)
    p, g = ctrl.params, ctrl.gains
    phi = 0.6
    q = [0.4, 0.9, phi, 0.0, 0.0, phi + 0.3, phi + 1.5]  # x_C, y_C, phi, wheels, links
    axle = (q[0] - p.d * math.cos(phi), q[1] - p.d * math.sin(phi))
    v_r, w_r = 0.35, 0.25
    base = Unicycle(axle[0], axle[1], phi, v_r, w_r)
    v, w = v_r + dv, w_r + dw
    zd = [(v + p.b * w) / p.r, (v - p.b * w) / p.r, 0.1, -0.2]
    ref = Reference((0.4, 0.9), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), base)
    out = compute(0.0, q, zd, ref, (0.0, 0.0))
    a_v, a_w = -g.kpv * dv, -g.kpw * dw
    want = ((a_v + p.b * a_w) / p.r, (a_v - p.b * a_w) / p.r, 0.0, 0.0)
    assert out.v == pytest.approx(want, abs=1e-9)
