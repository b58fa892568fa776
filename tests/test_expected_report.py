"""The report's figures checked for what they draw: each figure's line data, read from the
matplotlib Figure as it is saved, against the recording's arrays and against values derived
here (the floor friction mu m g while the beam cruises, the squeeze setpoint's smoothstep, the
load shares of the recorded pin forces), not only that a file exists."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from fleet.output.report import make_report
from fleet.recording import load
from fleet.scenario import from_dict
from fleet.sim.runner import run

MU, MASS, G = 0.3, 10.0, 9.81
SQUEEZE, RAMP = 20.0, 1.0


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """A squeezed beam towed on a rough floor, its report drawn: the recording and, per file
    name, the figure's axes as they were saved."""
    out = tmp_path_factory.mktemp("report")
    d = {
        "name": "drawn", "duration": 3.0, "metrics": {"settle_time": 1.0},
        "payload": {"shape": {"kind": "box", "size": [1.6, 0.2]}, "mass": MASS,
                    "friction": {"mu": MU}},
        "plan": {"kind": "line", "start": [0.0, 0.0, 0.0], "velocity": [0.3, 0.0], "ramp": 1.0},
        "robots": [{"name": n, "slot": [x - 0.2, -0.55, 0.0], "anchor": [x, 0.0],
                    "strategy": {"kind": "squeeze", "internal_force": SQUEEZE, "ramp": RAMP},
                    "controller": {"gains": {"kv": 20, "kp": 100, "kf": 0.2}}}
                   for n, x in (("left", -0.7), ("right", 0.7))],
    }
    assert run(from_dict(d), out, progress=False).complete
    saved: dict[str, list] = {}
    original = Figure.savefig

    def capture(self, fname, *args, **kwargs):
        saved[Path(fname).name] = self.axes
        return original(self, fname, *args, **kwargs)

    mp = pytest.MonkeyPatch()
    mp.setattr(Figure, "savefig", capture)
    try:
        files = make_report(out)
    finally:
        mp.undo()
    assert {f.name for f in files} == set(saved)
    return load(out), saved


def line(ax, label: str):
    (found,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return np.asarray(found.get_xdata(), float), np.asarray(found.get_ydata(), float)


def test_the_friction_figure_draws_the_recorded_friction_which_is_mu_m_g(drawn):
    rec, saved = drawn
    pay = rec.tracks["payload"]
    force, moment = saved["payload_friction.png"]
    for label, col in (("F_x", 0), ("F_y", 1)):
        t, y = line(force, label)
        np.testing.assert_array_equal(t, pay.t)
        np.testing.assert_array_equal(y, pay.friction[:, col])
    t, mag = line(force, "|F|")
    cruise = t > 1.5
    np.testing.assert_allclose(mag[cruise], MU * MASS * G, rtol=1e-8)  # 29.43 N (it hardly turns)
    np.testing.assert_array_equal(line(moment, "M_z")[1], pay.friction[:, 2])
    assert force.get_ylabel() == "force [N]" and moment.get_ylabel() == "moment [N m]"


def test_the_wrist_and_share_figures_draw_the_pin_forces_and_their_shares(drawn):
    rec, saved = drawn
    t = rec.tracks["payload"].t
    mags = {k: np.linalg.norm(rec.robots[k].F_pin, axis=1) for k in ("left", "right")}
    total = mags["left"] + mags["right"]
    wrist, _ = saved["payload_wrist.png"]
    shares, total_ax = saved["payload_shares.png"]
    for k in ("left", "right"):
        x, y = line(wrist, k)
        np.testing.assert_array_equal(x, t)
        np.testing.assert_allclose(y, mags[k], rtol=1e-12)
        x, y = line(shares, k)
        shown = np.isfinite(y)
        assert shown[t > 0.5].all()  # the pins carry force from early on
        np.testing.assert_allclose(y[shown], (mags[k] / total)[shown], rtol=1e-12)
    np.testing.assert_allclose(line(total_ax, "sum_j |F_j|")[1], total, rtol=1e-12)


def test_the_internal_force_figure_draws_the_squeeze_setpoint_and_the_grip(drawn):
    rec, saved = drawn
    (ax,) = saved["payload_internal.png"]
    (setpoint,) = [ln for ln in ax.get_lines() if ln.get_label().startswith("squeeze setpoint")]
    t = np.asarray(setpoint.get_xdata(), float)
    u = np.clip(t / RAMP, 0.0, 1.0)
    np.testing.assert_allclose(setpoint.get_ydata(), SQUEEZE * (3 * u**2 - 2 * u**3),
                               rtol=1e-12, atol=1e-12)
    x, internal = line(ax, "internal |(I - G+ G) f|")
    # the grip: the setpoint less what the pins' compliance takes (tests/test_transport.py)
    late = x > 2.0
    np.testing.assert_allclose(internal[late], SQUEEZE / (1 + 100 / (0.2 * 5e4)), rtol=2e-3)


def test_the_tracking_figures_draw_the_recorded_errors(drawn):
    rec, saved = drawn
    pay = rec.tracks["payload"]
    pos, head = saved["payload_tracking.png"]
    e = pay.pose[:, :2] - pay.pose_des[:, :2]
    np.testing.assert_allclose(line(pos, "|e|")[1], 1e3 * np.hypot(e[:, 0], e[:, 1]),
                               rtol=1e-12)
    assert pos.get_ylabel() == "error [mm]" and head.get_ylabel() == "error [deg]"
    dth = pay.pose[:, 2] - pay.pose_des[:, 2]
    np.testing.assert_allclose(line(head, "e_theta (wrapped)")[1], np.degrees(dth), atol=1e-12)
    tr = rec.robots["left"]
    ee_ax, axle_ax = saved["left_errors.png"]
    err = tr.ee - tr.ee_des
    x, y = line(ee_ax, "|e|")
    np.testing.assert_array_equal(x, tr.t)
    np.testing.assert_allclose(y, np.hypot(err[:, 0], err[:, 1]), rtol=1e-12)
    assert math.isclose(float(np.max(x)), rec.tracks["payload"].t[-1])
