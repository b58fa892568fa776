"""The payload plans against their closed forms, in a whole run: the arc's recorded plan is
the ramped circle written out here, and the payload follows it; the waypoint plan passes
through its waypoints, at speeds and turn rates within its limits."""

from __future__ import annotations

import math

import numpy as np

from fleet.recording import load
from fleet.scenario import from_dict
from fleet.sim.runner import run

BEAM = {
    "name": "plans", "duration": 3.0, "metrics": {"settle_time": 1.0},
    "payload": {"shape": {"kind": "box", "size": [1.6, 0.2]}, "mass": 10.0},
    "robots": [{"name": n, "slot": [x - 0.2, -0.55, 0.0], "anchor": [x, 0.0],
                "strategy": {"kind": "equal_share"},
                "controller": {"gains": {"kv": 20, "kp": 100, "kf": 0.2}}}
               for n, x in (("left", -0.7), ("right", 0.7))],
}


def ramped(t: np.ndarray, T: float) -> np.ndarray:
    """The distance along a path at unit speed reached from rest by a smoothstep of the speed
    over ``T`` s: ``T (u^3 - u^4 / 2)`` with ``u = t / T`` during the ramp, ``t - T / 2``
    after."""
    u = np.clip(t / T, 0.0, 1.0)
    return np.where(t < T, T * (u**3 - 0.5 * u**4), t - T / 2)


def run_plan(tmp_path, plan, duration: float = 3.0):
    d = dict(BEAM, plan=plan, duration=duration)
    assert run(from_dict(d), tmp_path, progress=False).complete
    return load(tmp_path).tracks["payload"]


def test_the_arc_plan_is_the_ramped_circle_and_the_payload_follows_it(tmp_path):
    R, w, T = 3.0, 0.1, 1.0
    pay = run_plan(tmp_path, {"kind": "arc", "center": [0.0, 3.0], "radius": R,
                              "start_angle": -math.pi / 2, "angular_speed": w, "rotate": True,
                              "ramp": T})
    a = -math.pi / 2 + w * ramped(pay.t, T)
    want = np.column_stack([R * np.cos(a), 3.0 + R * np.sin(a), a + math.pi / 2])
    np.testing.assert_allclose(pay.pose_des, want, rtol=0, atol=1e-12)
    assert np.abs(pay.pose_des[-1, 2]) > 0.2  # it turned
    # the payload on it: within a millimetre and a milliradian once under way
    err = np.hypot(*(pay.pose[:, :2] - pay.pose_des[:, :2]).T)
    assert err.max() < 1e-3 and np.abs(pay.pose[:, 2] - pay.pose_des[:, 2]).max() < 1e-3


def test_the_waypoint_plan_passes_its_waypoints_within_its_limits(tmp_path):
    poses = [[0.0, 0.0, 0.0], [0.6, 0.1, 0.1], [1.0, 0.2, 0.2]]
    vmax, wmax = 0.4, 0.3
    pay = run_plan(tmp_path, {"kind": "waypoints", "poses": poses, "max_speed": vmax,
                              "max_turn_rate": wmax}, duration=4.5)
    des = pay.pose_des
    np.testing.assert_allclose(des[-1], poses[-1], atol=1e-12)  # at rest at the end
    for p in poses:
        d = np.hypot(des[:, 0] - p[0], des[:, 1] - p[1])
        k = int(np.argmin(d))
        assert d[k] < vmax * 1e-3  # within a tick's travel
        assert abs(des[k, 2] - p[2]) < wmax * 1e-3 + 1e-9
    dt = np.diff(pay.t)
    speed = np.hypot(*np.diff(des[:, :2], axis=0).T) / dt
    turn = np.abs(np.diff(des[:, 2])) / dt
    assert speed.max() <= vmax * (1 + 1e-6) and turn.max() <= wmax * (1 + 1e-6)
    err = np.hypot(*(pay.pose[:, :2] - des[:, :2]).T)
    assert err.max() < 5e-3
