"""web: the drawing geometry against the recording, frames of a recorded run, the scene and
the viewer on a real viser server (no browser), the port rules and ``fleet view``."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fleet.recording import load
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run
from robot.body import BodyParams, poses, yaw_quaternions
from web import _meshes
from web.frame import RecordingFrames
from web.replay import ReplayViewer
from web.scene import FleetScene, robot_colors
from web.server import start_server, stop_server

ROOT = Path(__file__).resolve().parents[1]

TWO_ROBOTS = ROOT / "scenarios" / "multi" / "two_robots.yaml"
TWO_ROBOTS_SETS = ["name=web-two", "duration=2.0",
                   "environment.walls=[{name: wall, point: [0.0, 0.45], normal: [0.0, -1.0], "
                   "stiffness: 1000.0}]"]


@pytest.fixture(scope="module")
def two_robot_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("web") / "run"
    run(load_scenario(TWO_ROBOTS, TWO_ROBOTS_SETS), out, progress=False)
    return out


@pytest.fixture
def server():
    s = start_server(0)
    yield s
    stop_server(s)


def test_meshes_are_closed_and_face_outward():
    for v, f in (_meshes.box(), _meshes.cylinder(axis=0), _meshes.cylinder(axis=1),
                 _meshes.cylinder(axis=2), _meshes.sphere(), _meshes.cone()):
        assert v.dtype == np.float32 and f.dtype == np.uint32 and f.max() < len(v)
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        normal = np.cross(b - a, c - a)
        centre = v.mean(axis=0)  # inside each of these convex shapes
        assert (np.einsum("ij,ij->i", normal, (a + b + c) / 3 - centre) > 0).all()


def test_yaw_pitch_quaternion_matches_rotation_matrices():
    rng = np.random.default_rng(1)
    yaw, pitch = rng.uniform(-4, 4, 20), rng.uniform(-4, 4, 20)
    for qq, y, p in zip(yaw_quaternions(yaw, pitch), yaw, pitch):
        w, x, yy, z = qq
        R = np.array([
            [1 - 2 * (yy * yy + z * z), 2 * (x * yy - z * w), 2 * (x * z + yy * w)],
            [2 * (x * yy + z * w), 1 - 2 * (x * x + z * z), 2 * (yy * z - x * w)],
            [2 * (x * z - yy * w), 2 * (yy * z + x * w), 1 - 2 * (x * x + yy * yy)],
        ])
        Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
        Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
        np.testing.assert_allclose(R, Rz @ Ry, atol=1e-12)


def test_drawn_end_effector_and_axle_are_the_recorded_ones(two_robot_run):
    rec = load(two_robot_run)
    body = BodyParams.from_params([r["params"] for r in rec.scenario["robots"]])
    for i, name in enumerate(rec.robot_names):
        tr = rec.robots[name]
        sel = slice(None, None, 97)
        one = BodyParams(*(np.repeat(getattr(body, k)[i], len(tr.t[sel]))
                           for k in ("b", "d", "r", "L_a", "L1", "L2")))
        p = poses(tr.q[sel], one)
        np.testing.assert_allclose(p.ee, tr.ee[sel], atol=1e-9)
        np.testing.assert_allclose(p.axle, tr.axle[sel], atol=1e-9)
        # the wheels sit b either side of the axle midpoint, on the axle
        np.testing.assert_allclose(np.hypot(*(p.wheel_left - p.axle).T), body.b[i])


def test_recording_frames_pick_the_tick_at_or_before_t(two_robot_run):
    rec = load(two_robot_run)
    f = RecordingFrames(rec)
    assert f.names == ["r1", "r2"]
    assert f.t_start == 0.0 and f.t_end == pytest.approx(1.999)
    tr = rec.robots["r2"]
    fr = f.frame(1.2345)
    k = int(np.searchsorted(tr.t, 1.2345, side="right") - 1)
    np.testing.assert_array_equal(fr.q[1], tr.q[k])
    assert fr.wall.shape == (2, 1, 2) and fr.status == ["ok", "ok"]
    x, ys = f.window("ee_error", 1.5, span=1.0, points=50)
    assert len(x) == 50 and x[0] == pytest.approx(0.5) and x[-1] == pytest.approx(1.5)
    np.testing.assert_allclose(ys[1][-1], np.hypot(*(tr.ee[1500] - tr.ee_des[1500])))
    paths = f.path("ee", 0.0, 1.0, points=100)
    assert all(len(p) <= 101 for p in paths)
    np.testing.assert_array_equal(paths[0][0], rec.robots["r1"].ee[0])


def test_a_run_cut_short_replays_to_its_end(two_robot_run, tmp_path):
    # Cut the file in the middle of its data: what load() recovers is what the replay shows.
    cut = tmp_path / "cut"
    cut.mkdir()
    data = (two_robot_run / "recording.mcap").read_bytes()
    (cut / "recording.mcap").write_bytes(data[: len(data) // 2])
    (cut / "scenario.yaml").write_bytes((two_robot_run / "scenario.yaml").read_bytes())
    rec = load(cut)
    assert not rec.complete
    f = RecordingFrames(rec)
    end = max(rec.robots[n].t[-1] for n in rec.robot_names)
    assert 0 < f.t_end == end < 1.999
    fr = f.frame(10.0)  # past the end: each robot holds its last recorded state
    for i, n in enumerate(rec.robot_names):
        np.testing.assert_array_equal(fr.q[i], rec.robots[n].q[-1])


def test_a_drawn_reference_path_skips_the_ticks_without_one(tmp_path):
    # with a one-tick actuation delay, tick 0 has no controller command and no reference
    out = tmp_path / "delay"
    run(load_scenario(TWO_ROBOTS, [*TWO_ROBOTS_SETS, "duration=0.2", "metrics.settle_time=0.1",
                                   "time.actuation_delay=1"]), out, progress=False)
    rec = load(out)
    (path, _) = RecordingFrames(rec).path("ee_des", 0.0, 1.0, points=1000)
    ee_des = rec.robots["r1"].ee_des
    assert np.isnan(ee_des[0]).all() and len(path) == len(ee_des) - 1
    np.testing.assert_array_equal(path, ee_des[1:])


def test_colours_are_distinct():
    c = robot_colors(16).astype(int)
    assert len({tuple(x) for x in c}) == 16
    d = np.linalg.norm(c[:, None] - c[None], axis=-1) + 1000 * np.eye(16)
    assert d.min() > 40


def test_scene_moves_existing_nodes_only(server, two_robot_run):
    rec = load(two_robot_run)
    frames = RecordingFrames(rec)
    scene = FleetScene(server, frames.names, [r["params"] for r in rec.scenario["robots"]],
                       rec.scenario["environment"]["walls"])
    nodes = set(server.scene._handle_from_node_name)
    for t in (0.0, 0.5, 1.0):
        scene.update(frames.frame(t))
    assert set(server.scene._handle_from_node_name) == nodes
    # the end-effector spheres are where the recording says
    ee = scene.spheres.pos[scene.s_ee.sl, :2]
    np.testing.assert_allclose(ee, frames.frame(1.0).q[:, :2] * 0 + np.stack(
        [rec.robots[n].ee[1000] for n in frames.names]), atol=1e-6)


def test_replay_viewer_plays_seeks_and_stops(server, two_robot_run):
    rec = load(two_robot_run)
    v = ReplayViewer(server, rec)
    assert v.draw_once(force=True)
    v.seek(1.5)
    v.draw_once(force=True)
    assert v.t == 1.5 and v._slider.value == 1.5
    v.seek(99.0)
    v.current_frame()
    assert v.t == pytest.approx(1.999)
    v.seek(0.0)
    v.current_frame()
    v.play()
    time.sleep(0.05)
    v.current_frame()
    assert 0.0 < v.t < 1.0 and v.playing
    v.pause()
    t = v.t
    time.sleep(0.02)
    v.current_frame()
    assert v.t == t


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_port_in_use_serves_on_the_next_one_and_says_so(capsys):
    port = _free_port()
    with socket.socket() as blocker:
        blocker.bind(("127.0.0.1", port))
        blocker.listen()
        s = start_server(port)
        try:
            assert s.get_port() != port and s.get_host() == "127.0.0.1"
            assert f"port {port} on 127.0.0.1 is in use; serving on port {s.get_port()}" in (
                capsys.readouterr().err)
        finally:
            stop_server(s)
        with pytest.raises(OSError, match=f"port {port} on 127.0.0.1 is in use"):
            start_server(port, strict_port=True)


def test_fleet_view_serves_the_page_and_stops_on_sigint(two_robot_run):
    import signal
    import urllib.request

    proc = subprocess.Popen(
        [sys.executable, "-m", "fleet.cli", "view", str(two_robot_run), "--port", "0"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line, line + proc.stderr.read()
        url = line.split(" at ")[1].split()[0]
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read().lower()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            import os

            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_fleet_view_of_two_runs_serves_them_on_one_page(two_robot_run, tmp_path):
    import signal
    import urllib.request

    proc = subprocess.Popen(
        [sys.executable, "-m", "fleet.cli", "view", str(two_robot_run), str(two_robot_run),
         "--layout", "grid", "--port", "0"], cwd=ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        lines = [proc.stdout.readline() for _ in range(3)]
        assert lines[0].strip() == "1:run" and lines[1].strip() == "2:run", lines
        assert "2 runs (grid) at http://127.0.0.1:" in lines[2], lines + [proc.stderr.read()]
        url = lines[2].split(" at ")[1].split()[0]
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            import os

            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_fleet_view_of_a_missing_folder_is_a_clear_error(tmp_path):
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "view", str(tmp_path / "nope")],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "recording.mcap" in r.stderr
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "view", str(tmp_path),
                        str(tmp_path / "nope")], cwd=ROOT, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "neither a run" in r.stderr, r.stderr


@pytest.fixture(scope="module")
def beam_run(tmp_path_factory):
    from fleet.scenario import load as load_scenario

    out = tmp_path_factory.mktemp("web-beam") / "run"
    sc = load_scenario(ROOT / "scenarios" / "transport" / "beam_line.yaml",
                       ["duration=1.5", "metrics.settle_time=0.5"])
    run(sc, out, progress=False)
    return out


def test_replay_of_a_transport_draws_the_payload_and_plots_its_sharing(server, beam_run):
    rec = load(beam_run)
    v = ReplayViewer(server, rec)
    assert v.has_payload and "follow payload" in v._camera_dd.options
    assert {"share", "internal"} <= set(v._plots)
    v.seek(1.0)
    assert v.draw_once(force=True)
    fr = v.current_frame()
    pay = rec.tracks["payload"]
    k = int(np.searchsorted(pay.t, 1.0, side="right") - 1)
    np.testing.assert_array_equal(fr.payload.pose, pay.pose[k])
    layer = v.scene._payload
    np.testing.assert_allclose(layer.slab.position[:2], pay.pose[k, :2])
    np.testing.assert_allclose(layer.anchors.pos[:, :2], pay.anchors[k].reshape(-1, 2),
                               atol=1e-6)
    # pin forces on the payload are the opposite of the robots' pin forces
    np.testing.assert_allclose(fr.payload.forces[0], -rec.robots["left"].F_pin[k])
    assert np.nansum(fr.payload.shares) == pytest.approx(1.0)
    v._follow = "payload"
    assert v.follow_target(fr) == pytest.approx(tuple(pay.pose[k, :2]))


def test_two_runs_on_one_timeline_each_draw_their_recording(server, two_robot_run, beam_run):
    from web.compare import CompareViewer

    a, b = load(two_robot_run), load(beam_run)
    v = CompareViewer(server, [a, b], ["walls", "beam"], layout="grid")
    assert v.names == ["walls: r1", "walls: r2", "beam: left", "beam: right"]
    # the plots are the series both runs have, one line per run and robot
    assert set(v._plots) == {"force", "ee_error", "axle_error"}
    assert [ln.label for ln in v._plots["force"].lines] == v.names
    assert v._plots["force"].lines[2].dash and not v._plots["force"].lines[0].dash
    for t in (0.4, 1.2):
        v.seek(t)
        assert v.draw_once(force=True)
        for scene, rec in zip(v.group.scenes, (a, b)):
            ee = np.stack([rec.robots[n].ee[int(np.searchsorted(rec.robots[n].t, t,
                                                                 side="right") - 1)]
                           for n in rec.robot_names])
            np.testing.assert_allclose(scene.spheres.pos[scene.s_ee.sl, :2], ee, atol=1e-6)
        x, ys = v.plot_window("ee_error", 5.0)
        assert len(ys) == 4 and x[-1] == pytest.approx(t)
        tr = b.robots["left"]
        k = int(np.searchsorted(tr.t, t, side="right") - 1)
        assert ys[2][-1] == pytest.approx(np.hypot(*(tr.ee[k] - tr.ee_des[k])), abs=1e-6)
    # the grid puts the second run beside the first, clear of it
    assert v.group.offsets[1][0] > 0 and v.group.offsets[1][1] == 0
    # past the shorter run's end it holds its last state; the timeline runs to the longer's
    assert v.frames.t_end == pytest.approx(max(a.robots["r1"].t[-1], b.robots["left"].t[-1]))


def test_the_status_block_lists_every_fault_up_to_the_cursor():
    """The live view's and the replay's status block: detected faults and injected ones (the
    span of an injection once it is over), each with its robot, up to the time shown."""
    from web.frame import fault_lines

    events = [
        {"t": 0.2, "kind": "injected", "robot": "left", "fault": "motor_failure", "tick": 200,
         "duration": 0.2, "motor": "1"},
        {"t": 0.4, "kind": "injected_end", "robot": "left", "fault": "motor_failure"},
        {"t": 0.6, "kind": "fault", "robot": "left", "reason": "injected_crash",
         "policy": "zero_torque", "tick": 600},
    ]
    assert fault_lines(events, 0.1) == []
    assert fault_lines(events, 0.3) == ["left: motor_failure (motor 1) since 0.200 s"]
    assert fault_lines(events, 0.7) == ["left: motor_failure (motor 1) 0.200-0.400 s",
                                        "left: fault (injected_crash) at 0.600 s"]


@pytest.fixture(scope="module")
def long_beam_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("web-beam-long") / "run"
    sc = load_scenario(ROOT / "scenarios" / "transport" / "beam_line.yaml",
                       ["duration=6.0", "metrics.settle_time=2.0", "recording.scene_rate=0"])
    run(sc, out, progress=False)
    return out


def test_the_start_camera_of_runs_in_a_grid_frames_every_robot_over_the_whole_run(
        server, two_robot_run, long_beam_run):
    """``fleet view A B --layout grid``: the camera the page starts with shows every robot
    of both runs at every time (the beam's team travels out of its first frame's view)."""
    from web import framing
    from web.compare import CompareViewer

    v = CompareViewer(server, [load(two_robot_run), load(long_beam_run)], ["walls", "beam"],
                      layout="grid")
    w, h = int(1000 * framing.ASPECT), 1000

    def outside(cam: framing.Camera) -> list[str]:
        out = []
        for t in np.linspace(v.frames.t_start, v.frames.t_end, 13):
            fr = v.frames.frame(float(t))
            for k, (scene, f) in enumerate(zip(v.group.scenes, fr.extra["runs"])):
                xy = scene.floor_points(f) + v.group.offsets[k]
                for z in (0.0, 0.3):
                    px = cam.project(np.column_stack([xy, np.full(len(xy), z)]), w, h)
                    if not ((px >= 0) & (px <= [w, h])).all():
                        out.append(f"run {k} at t = {t:.2f} s")
                        break
        return out

    assert not outside(v.home)
    # the first frame's framing alone loses the moving run: the test can fail
    first = framing.fit(v.group.floor_points(v.frames.frame(v.frames.t_start)))
    assert outside(first)
