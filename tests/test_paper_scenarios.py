"""The paper's four tests, run from their scenario files, show what the paper describes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fleet.recording import load as load_recording
from fleet.scenario import load
from fleet.sim.runner import run

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for k in (1, 2, 3, 4):
        d = tmp_path_factory.mktemp(f"test{k}")
        res = run(load(ROOT / "scenarios" / "paper" / f"test{k}.yaml"), d, progress=False)
        assert res.complete
        out[k] = (res.summary, load_recording(d))
    return out


def _track(rec):
    return rec.robots[rec.robot_names[0]]


def test_summary_has_the_metrics(runs):
    s, _ = runs[1]
    r = s["robots"]["wmm"]
    for key in ("ee_error_rms", "ee_error_max", "axle_error_rms", "axle_error_max"):
        assert key in r and key + "_settled" in r
    assert len(r["tau_max"]) == 4
    assert s["mode"] == "inprocess" and s["wall_time_s"] > 0


def test1_end_effector_on_its_sine_and_base_on_its_line(runs):
    s, rec = runs[1]
    r = s["robots"]["wmm"]
    assert r["ee_error_max_settled"] < 5e-4
    assert r["axle_error_max_settled"] < 0.01
    # the run really moved along the sine: 10 m forward, y swinging +-0.25
    tr = _track(rec)
    assert tr.ee[-1, 0] == pytest.approx(10.0, abs=0.01)
    assert tr.ee[:, 1].max() == pytest.approx(0.25, abs=0.01)


def test2_end_effector_keeps_priority_while_base_gives_way(runs):
    s, rec = runs[2]
    r = s["robots"]["wmm"]
    tr = _track(rec)
    late = tr.t > 6.0
    axle_err = np.linalg.norm(tr.axle - tr.axle_des, axis=1)
    ee_err = np.linalg.norm(tr.ee - tr.ee_des, axis=1)
    # the base cannot reach its path once the arm is stretched: its error keeps growing ...
    assert axle_err[tr.t > 8.0].min() > 0.5
    assert axle_err[-1] > 1.0
    # ... yet the end-effector tracks as well as in test 1
    assert ee_err[late].max() < 1e-3
    assert r["ee_error_max_settled"] < 1e-3
    # and the arm stays within reach: the base followed the end-effector
    mount = tr.q[:, :2] + 0.1 * np.stack([np.cos(tr.q[:, 2]), np.sin(tr.q[:, 2])], axis=1)
    assert np.linalg.norm(tr.ee - mount, axis=1).max() < 0.876


def test3_unmeasured_disturbance_is_damped(runs):
    s, rec = runs[3]
    tr = _track(rec)
    assert np.abs(tr.F_dist[:, 1]).max() == pytest.approx(10.0, abs=0.01)
    assert np.abs(tr.F_meas).max() == 0.0  # unmeasured: the controller never sees it
    late = tr.t > 2.0
    ee_err = np.linalg.norm(tr.ee - tr.ee_des, axis=1)
    # a 10 N disturbance against kp = 400: centimetre-scale, bounded, no drift
    assert ee_err[late].max() < 0.04
    assert ee_err[late].max() > 1e-3  # it is felt


def test4_end_effector_follows_the_wall(runs):
    s, rec = runs[4]
    tr = _track(rec)
    w = s["walls"]["wall"]
    assert w["max_penetration"] < 3e-3
    assert w["peak_force"] > 0.5
    y, yd = tr.ee[:, 1], tr.ee_des[:, 1]
    blocked = (yd > 0.175) & (tr.t > 1.5)
    assert np.abs(y[blocked] - 0.125).max() < 2e-3  # on the wall, not on the path
    free = yd < 0.05
    assert np.abs(y[free & (tr.t > 3.0)] - yd[free & (tr.t > 3.0)]).max() < 0.01
