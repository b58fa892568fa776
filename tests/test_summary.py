"""fleet.recording.summary: metrics against hand-computed values on small synthetic tracks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fleet.recording import Recorder, Recording, RobotTrack, load
from fleet.recording.summary import SUMMARY_FILE, compute_summary, write_summary

DT = 0.01
N = 100  # t = 0.00 .. 0.99 s


def track(**overrides: np.ndarray) -> RobotTrack:
    t = np.arange(N) * DT
    fields = {
        "q": np.zeros((N, 7)),
        "ee": np.zeros((N, 2)),
        "ee_des": np.zeros((N, 2)),
        "axle": np.zeros((N, 2)),
        "axle_des": np.zeros((N, 2)),
        "tau": np.zeros((N, 4)),
        "F_meas": np.zeros((N, 2)),
        "wall_force": np.zeros((N, 4)),  # two walls
        "wall_pen": np.zeros((N, 2)),
    }
    fields.update(overrides)
    return RobotTrack(t=t, fields=fields)


def recording(robots: dict[str, RobotTrack], events=(), complete=True) -> Recording:
    return Recording(
        scenario={},
        robots=robots,
        events=list(events),
        complete=complete,
        robot_names=list(robots),
        wall_names=["north", "east"],
    )


def test_tracking_errors():
    # ee: a constant error of 0.1 m (as (0.06, 0.08)); axle: 0.3 m before t = 0.5 s, 0 after.
    ee = np.tile([0.06, 0.08], (N, 1))
    axle = np.zeros((N, 2))
    axle[:50, 0] = 0.3
    rec = recording({"r1": track(ee=ee + 1.0, ee_des=np.ones((N, 2)), axle=axle)})
    s = compute_summary(rec, settle_time=0.5)["robots"]["r1"]
    assert s["ee_error_rms"] == pytest.approx(0.1, rel=1e-12)
    assert s["ee_error_max"] == pytest.approx(0.1, rel=1e-12)
    assert s["ee_error_rms_settled"] == pytest.approx(0.1, rel=1e-12)
    assert s["axle_error_max"] == pytest.approx(0.3)
    assert s["axle_error_rms"] == pytest.approx(0.3 * math.sqrt(0.5))  # half the ticks at 0.3
    assert s["axle_error_rms_settled"] == 0.0 and s["axle_error_max_settled"] == 0.0
    # The settled window starts at the first tick with t >= settle_time, inclusive.
    s = compute_summary(rec, settle_time=0.49)["robots"]["r1"]
    assert s["axle_error_max_settled"] == pytest.approx(0.3)
    assert s["axle_error_rms_settled"] == pytest.approx(0.3 / math.sqrt(51))
    # No tick after the settle time: no settled metrics.
    s = compute_summary(rec, settle_time=5.0)["robots"]["r1"]
    assert s["ee_error_rms_settled"] is None and s["axle_error_max_settled"] is None
    assert s["ee_error_rms"] == pytest.approx(0.1)


def test_torques_forces_and_walls():
    tau = np.zeros((N, 4))
    tau[10] = [-3.0, 2.0, 0.5, -7.0]
    tau[20] = [1.0, -2.5, 0.25, 6.0]
    f_meas = np.zeros((N, 2))
    f_meas[30] = [3.0, -4.0]  # |F| = 5
    f_meas[31] = [-4.5, 0.0]
    wall_force_1 = np.zeros((N, 4))
    wall_force_1[40] = [0.0, -6.0, 1.0, 0.0]  # north: 6 N, east: 1 N
    wall_pen_1 = np.zeros((N, 2))
    wall_pen_1[40] = [0.006, 0.001]
    wall_force_2 = np.zeros((N, 4))
    wall_force_2[60] = [0.0, -2.0, -8.0, 6.0]  # north: 2 N, east: 10 N
    wall_pen_2 = np.zeros((N, 2))
    wall_pen_2[60] = [0.002, 0.010]
    rec = recording(
        {
            "r1": track(tau=tau, F_meas=f_meas, wall_force=wall_force_1, wall_pen=wall_pen_1),
            "r2": track(wall_force=wall_force_2, wall_pen=wall_pen_2),
        }
    )
    s = compute_summary(rec, settle_time=0.0)
    assert s["robots"]["r1"]["tau_max"] == [3.0, 2.5, 0.5, 7.0]
    assert s["robots"]["r1"]["ee_force_max"] == 5.0
    assert s["robots"]["r2"]["tau_max"] == [0.0, 0.0, 0.0, 0.0]
    assert s["walls"] == {
        "north": {"max_penetration": 0.006, "peak_force": 6.0},
        "east": {"max_penetration": 0.010, "peak_force": 10.0},
    }


def test_ticks_without_a_reference_are_left_out_of_the_tracking_errors():
    # no reference (NaN: no controller command) in the first tick and after t = 0.8 s, where
    # the robot is far off; elsewhere a constant 0.1 m error
    ee, ee_des = np.tile([0.06, 0.08], (N, 1)), np.zeros((N, 2))
    ee[0] = ee[80:] = 5.0
    ee_des[0] = ee_des[80:] = np.nan
    s = compute_summary(recording({"r1": track(ee=ee, ee_des=ee_des)}), 0.5)["robots"]["r1"]
    assert s["ee_error_rms"] == pytest.approx(0.1, rel=1e-12)
    assert s["ee_error_max"] == pytest.approx(0.1, rel=1e-12)
    assert s["ee_error_max_settled"] == pytest.approx(0.1, rel=1e-12)
    assert s["axle_error_rms"] == 0.0


def test_top_level_events_and_faults():
    fault = {"t": 0.42, "kind": "fault", "robot": "r1", "reason": "deadline"}
    events = [{"t": 0.0, "kind": "started"}, fault, {"t": 1.0, "kind": "finished"}]
    short = RobotTrack(t=np.arange(10) * DT, fields={})
    rec = recording({"r1": track(), "r2": short}, events=events, complete=False)
    s = compute_summary(rec, settle_time=0.5)
    assert s["duration_s"] == 1.0  # the finished event comes after the last tick
    assert s["ticks"] == N
    assert s["complete"] is False
    assert s["events"] == events  # every event in full: which robot, why
    assert s["faults"] == [{"robot": "r1", "kind": "deadline", "reason": "deadline", "t": 0.42,
                            "tick": None, "policy": None, "source": "detected"}]
    assert s["robots"]["r2"]["ee_error_rms"] is None and s["robots"]["r2"]["tau_max"] is None
    empty = compute_summary(recording({"r1": RobotTrack(t=np.empty(0))}), settle_time=0.0)
    assert empty["duration_s"] == 0.0 and empty["ticks"] == 0
    assert empty["robots"]["r1"]["ee_error_max"] is None
    assert empty["walls"]["north"] == {"max_penetration": None, "peak_force": None}


def test_write_summary_merges_extras_and_writes_strict_json(tmp_path):
    ee = np.zeros((N, 2))
    ee[5] = np.nan  # a diverged run: JSON has no NaN, so the metric is null
    s = compute_summary(recording({"r1": track(ee=ee)}), settle_time=0.0)
    path = write_summary(tmp_path, s, {"wall_time_s": 1.5, "mode": "lockstep", "ticks": 7})
    assert path == tmp_path / SUMMARY_FILE
    text = path.read_text()
    assert text.startswith('{\n  "duration_s"')  # indent 2
    data = json.loads(text)
    assert data["wall_time_s"] == 1.5 and data["mode"] == "lockstep"
    assert data["ticks"] == 7  # extras win
    assert data["robots"]["r1"]["ee_error_rms"] is None
    assert data["robots"]["r1"]["axle_error_rms"] == 0.0


def test_summary_of_a_recorded_run(tmp_path):
    """End to end: Recorder -> load -> compute_summary."""
    with Recorder(tmp_path, {"name": "e2e"}, robots=["r1"], walls=["wall"]) as rec:
        rec.event(0.0, "started")
        for k in range(200):
            t = k * 1e-3
            rec.robot_tick(
                "r1",
                t,
                {
                    "ee": np.array([t, 0.1]),
                    "ee_des": np.array([t, 0.0]),
                    "axle": np.zeros(2),
                    "axle_des": np.zeros(2),
                    "tau": np.array([1.0, -2.0, 3.0, -4.0]) * t,
                    "F_meas": np.array([0.0, 2.0]),
                    "wall_force": np.array([0.0, -3.0 * t]),
                    "wall_pen": np.array([0.003 * t]),
                },
            )
        rec.event(0.2, "finished")
    s = compute_summary(load(tmp_path), settle_time=0.1)
    r1 = s["robots"]["r1"]
    assert r1["ee_error_rms"] == pytest.approx(0.1) and r1["ee_error_max_settled"] == 0.1
    assert r1["tau_max"] == pytest.approx([0.199, 0.398, 0.597, 0.796])
    assert s["walls"]["wall"]["peak_force"] == pytest.approx(3 * 0.199)
    assert s["walls"]["wall"]["max_penetration"] == pytest.approx(0.003 * 0.199)
    assert s["complete"] and s["duration_s"] == 0.2 and s["ticks"] == 200


def test_every_fault_injected_or_detected_is_reported_with_its_robot_kind_time_and_policy():
    events = [
        {"t": 0.0, "kind": "started"},
        {"t": 0.2, "kind": "injected", "robot": "r1", "fault": "motor_failure", "tick": 200,
         "duration": 0.3, "motor": "1"},
        {"t": 0.3, "kind": "injected", "robot": "r2", "fault": "sensor_dropout", "tick": 300,
         "duration": None, "motor": None},
        {"t": 0.4, "kind": "injected", "robot": "r2", "fault": "crash", "tick": 400,
         "duration": None, "motor": None},
        {"t": 0.4, "kind": "fault", "robot": "r2", "reason": "injected_crash",
         "policy": "brake", "tick": 400},
        {"t": 0.5, "kind": "injected_end", "robot": "r1", "fault": "motor_failure",
         "tick": 500},
        {"t": 0.7, "kind": "fault", "robot": "r1", "reason": "deadline", "policy": "brake",
         "tick": 700},
    ]
    rec = recording({"r1": track(), "r2": track()}, events=events, complete=True)
    s = compute_summary(rec, settle_time=0.5)
    got = [(f["robot"], f["kind"], f["t"], f["policy"], f["source"]) for f in s["faults"]]
    assert got == [("r1", "motor_failure", 0.2, None, "injected"),
                   ("r2", "sensor_dropout", 0.3, None, "injected"),
                   ("r2", "injected_crash", 0.4, "brake", "injected"),
                   ("r1", "deadline", 0.7, "brake", "detected")]
    assert s["faults"][0]["ended"] == 0.5 and s["faults"][0]["motor"] == "1"
    assert s["faults"][1]["ended"] is None
    # each robot whose controller was faulted says when and why
    assert s["robots"]["r1"]["fault"] == {"t": 0.7, "kind": "deadline"}
    assert s["robots"]["r2"]["fault"] == {"t": 0.4, "kind": "injected_crash"}
