"""``fleet run`` in the distributed modes, as a user runs it: real processes over Zenoh on
loopback (scouting off, free ports), each test's processes in their own session, every one of
them killed in a finally, and a check that none is left."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from fleet.recording import differences
from fleet.recording import load as load_recording
from fleet.runtime.bus import free_tcp_port
from robot import kernel

ROOT = Path(__file__).resolve().parents[1]
TEST4 = str(ROOT / "scenarios" / "paper" / "test4.yaml")
THREE = str(ROOT / "scenarios" / "multi" / "three_lines.yaml")


def sets(duration: float, *more: str) -> list[str]:
    # A generous deadline: on a loaded machine a healthy controller must never be faulted
    # (the tests that want a deadline set their own, later overrides win).
    out = ["--set", f"duration={duration}", "--set", f"metrics.settle_time={duration / 2}",
           "--set", "time.deadline=30"]
    for m in more:
        out += ["--set", m]
    return out


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, session id) of a process, None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return fields[0], int(fields[3])


def session_pids(sid: int) -> list[int]:
    """Live (not zombie) processes of session ``sid``."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None and st[1] == sid and st[0] != "Z":
                out.append(int(entry))
    return out


def cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode()
    except FileNotFoundError:
        return ""


class Procs:
    """Subprocesses of a test, each the leader of its own session; they share one run secret
    (``FLEET_SECRET``), as the commands of one run on several terminals or hosts do."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []
        self.env = {**os.environ, "FLEET_SECRET": uuid.uuid4().hex}

    def start(self, *args: str) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, "-m", "fleet.cli", *args], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True, env=self.env)
        self.procs.append(p)
        return p

    def run(self, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
        p = self.start(*args)
        out, err = p.communicate(timeout=timeout)
        return subprocess.CompletedProcess(p.args, p.returncode, out, err)

    def left(self) -> list[int]:
        return [pid for p in self.procs for pid in session_pids(p.pid)]

    def assert_none_left(self, timeout: float = 15.0) -> None:
        end = time.monotonic() + timeout
        while self.left() and time.monotonic() < end:
            time.sleep(0.05)  # polling the process table: there is no event for "gone"
        left = self.left()
        assert not left, [cmdline(p) for p in left]

    def kill_all(self) -> None:
        for p in self.procs:
            for pid in session_pids(p.pid):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            if p.poll() is None:
                p.kill()
            p.wait()


@pytest.fixture
def procs():
    ps = Procs()
    try:
        yield ps
        ps.assert_none_left()
    finally:
        ps.kill_all()


def wait_line(stream, needle: str, timeout: float = 60.0) -> str:
    """Read ``stream`` until a line holds ``needle`` (the run's own progress and fault lines:
    events, not time)."""
    end = time.monotonic() + timeout
    seen = []
    while time.monotonic() < end:
        line = stream.readline()
        if not line:
            break
        seen.append(line)
        if needle in line:
            return line
    raise AssertionError(f"no line with {needle!r} in:\n{''.join(seen)}")


def same_bits(a, b) -> None:
    """Two recordings hold the same ticks, bit for bit, and the same events."""
    assert not differences(a, b)
    assert all(len(a.robots[n]) > 0 for n in a.robot_names)


def comm(pid: int) -> str:
    """The process's name (``top``): a process forked from the run's template is named so,
    ``robot r1`` (15 bytes at most), its command line being the template's."""
    try:
        with open(f"/proc/{pid}/comm") as f:
            return f.read().strip()
    except FileNotFoundError:
        return ""


def process_of(sid: int, title: str, module: str, *args: str) -> int:
    """The process of session ``sid`` named ``title`` (forked from the template) or started
    as ``python -m module args`` (``FLEET_FORK=0``)."""
    for pid in session_pids(sid):
        line = cmdline(pid) + " "
        if comm(pid) == title[:15] or (module in line and " ".join(args) + " " in line):
            return pid
    raise AssertionError(f"no process {title}")


def robot_pid(sid: int, name: str) -> int:
    return process_of(sid, f"robot {name}", "fleet.runtime.robot_process", "--name", name)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """In-process runs to compare with (the same overrides as the distributed runs)."""
    out = {}
    for key, file, dur in (("test4", TEST4, 1.0), ("three", THREE, 0.5)):
        d = tmp_path_factory.mktemp(key)
        r = subprocess.run([sys.executable, "-m", "fleet.cli", "run", file, "--headless",
                            "-q", "--mode", "inprocess", "--out", str(d), *sets(dur)],
                           cwd=ROOT, capture_output=True, text=True, timeout=120,
                           start_new_session=True)
        assert r.returncode == 0, r.stderr
        out[key] = load_recording(d)
    return out


@pytest.mark.parametrize("key, file, dur", [("test4", TEST4, 1.0), ("three", THREE, 0.5)])
def test_lockstep_over_zenoh_equals_inprocess_bit_for_bit(procs, reference, tmp_path, key,
                                                          file, dur):
    r = procs.run("run", file, "--headless", "-q", "--mode", "lockstep", "--out",
                  str(tmp_path), *sets(dur))
    assert r.returncode == 0, r.stderr
    rec = load_recording(tmp_path)
    assert rec.complete
    same_bits(rec, reference[key])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["mode"] == "lockstep" and summary["faults"] == []
    assert summary["wall_time_s"] > 0 and summary["real_time_factor"] > 0
    assert len(summary["robots_joined"]) == len(rec.robot_names)


def test_lockstep_on_the_compiled_kernel_equals_inprocess_on_python(procs, tmp_path):
    """Every process of a lockstep run on the compiled kernel (``--kernel c``, which the
    supervisor's children inherit) against the reference Python path in process."""
    if not kernel.available():
        pytest.skip("compiled kernel not built")
    runs = {}
    for mode, k in (("inprocess", "python"), ("lockstep", "c")):
        r = procs.run("run", TEST4, "--headless", "-q", "--mode", mode, "--kernel", k, "--out",
                      str(tmp_path / k), *sets(1.0))
        assert r.returncode == 0, r.stderr
        runs[k] = load_recording(tmp_path / k)
    assert runs["c"].complete
    same_bits(runs["c"], runs["python"])
    assert runs["c"].robots["wmm"]["wall_pen"].max() > 0  # the wall was touched


def test_two_runs_at_once_record_what_each_records_alone(procs, reference, tmp_path):
    a = procs.start("run", THREE, "--headless", "-q", "--mode", "lockstep", "--out",
                    str(tmp_path / "a"), *sets(0.5))
    b = procs.start("run", THREE, "--headless", "-q", "--mode", "lockstep", "--out",
                    str(tmp_path / "b"), *sets(0.5))
    for p in (a, b):
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    for d in ("a", "b"):
        same_bits(load_recording(tmp_path / d), reference["three"])


def test_a_killed_controller_is_a_fault_and_the_run_finishes(procs, tmp_path):
    p = procs.start("run", THREE, "--headless", "--mode", "lockstep", "--out", str(tmp_path),
                    *sets(3.0, "faults.policy=brake"))
    wait_line(p.stderr, "real time")  # the first progress line: the run is under way
    victim = robot_pid(p.pid, "r2")
    os.kill(victim, signal.SIGKILL)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert "fault: robot r2 (liveliness)" in err
    rec = load_recording(tmp_path)
    assert rec.complete and len(rec.robots["r2"]) == 3000
    (fault,) = [e for e in rec.events if e["kind"] == "fault"]
    assert fault["robot"] == "r2" and fault["reason"] == "liveliness"
    assert fault["policy"] == "brake"
    k = fault["tick"]
    assert 0 < k < 3000
    assert (rec.robots["r2"].cmd_status[k:] == 2.0).all()
    assert (rec.robots["r1"].cmd_status == 0.0).all()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] and summary["faults"][0]["robot"] == "r2"


def test_a_stalled_controller_misses_its_deadline(procs, tmp_path):
    p = procs.start("run", TEST4, "--headless", "--mode", "lockstep", "--out", str(tmp_path),
                    *sets(3.0, "time.deadline=0.3"))
    wait_line(p.stderr, "real time")
    victim = robot_pid(p.pid, "wmm")
    os.kill(victim, signal.SIGSTOP)
    try:
        wait_line(p.stderr, "fault: robot wmm (deadline)")
    finally:
        os.kill(victim, signal.SIGCONT)  # it goes on, sees the run end, and exits
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    rec = load_recording(tmp_path)
    (fault,) = [e for e in rec.events if e["kind"] == "fault"]
    assert fault["reason"] == "deadline"
    assert (rec.robots["wmm"].tau[fault["tick"]:] == 0.0).all()


def test_sigint_stops_everything_and_keeps_a_readable_recording(procs, tmp_path):
    p = procs.start("run", THREE, "--headless", "--mode", "lockstep", "--out", str(tmp_path),
                    *sets(10.0))
    wait_line(p.stderr, "real time")
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    rec = load_recording(tmp_path)
    assert not rec.complete and rec.events[-1]["kind"] == "interrupted"
    assert len(rec.robots["r1"]) > 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] is False


def test_a_killed_supervisor_takes_its_children_with_it(procs, tmp_path):
    p = procs.start("run", THREE, "--headless", "--mode", "lockstep", "--out", str(tmp_path),
                    *sets(10.0))
    wait_line(p.stderr, "real time")
    # supervisor, the template, the world and the controller template it forks, and the
    # three controllers the controller template forks
    assert len(session_pids(p.pid)) == 7
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    procs.assert_none_left()
    rec = load_recording(tmp_path)  # the world was told (SIGTERM) and closed the file
    assert rec.events[-1]["kind"] == "interrupted"


def test_fleet_robot_started_separately_joins_the_run(procs, reference, tmp_path):
    port = free_tcp_port()
    run_id = f"ext{os.getpid()}"
    world = procs.start("run", TEST4, "--headless", "-q", "--mode", "lockstep", "--out",
                        str(tmp_path), "--external", "wmm", "--run-id", run_id, "--listen",
                        f"tcp/127.0.0.1:{port}", *sets(1.0))
    hint = wait_line(world.stderr, "waiting for robot wmm")
    assert hint
    robot = procs.start("robot", TEST4, "--name", "wmm", "--run-id", run_id, "--connect",
                        f"tcp/127.0.0.1:{port}", *sets(1.0))
    _, err = world.communicate(timeout=120)
    assert world.returncode == 0, err
    _, rerr = robot.communicate(timeout=30)
    assert robot.returncode == 0, rerr
    same_bits(load_recording(tmp_path), reference["test4"])


def test_a_robot_built_from_another_scenario_is_refused(procs, tmp_path):
    port = free_tcp_port()
    run_id = f"bad{os.getpid()}"
    world = procs.start("run", TEST4, "--headless", "-q", "--out", str(tmp_path), "--mode",
                        "lockstep", "--external", "wmm", "--run-id", run_id, "--listen",
                        f"tcp/127.0.0.1:{port}", *sets(1.0))
    wait_line(world.stderr, "waiting for robot wmm")
    robot = procs.start("robot", TEST4, "--name", "wmm", "--run-id", run_id, "--connect",
                        f"tcp/127.0.0.1:{port}", *sets(1.0, "robots.0.controller.gains.kv=11"))
    _, err = world.communicate(timeout=60)
    assert world.returncode == 2 and "different scenario" in err
    _, rerr = robot.communicate(timeout=30)
    assert robot.returncode == 2, rerr  # told why it was refused, and says so
    assert "the world refused this controller" in rerr and "different scenario" in rerr


def test_realtime_run_over_zenoh(procs, tmp_path):
    r = procs.run("run", TEST4, "--headless", "-q", "--mode", "realtime", "--out",
                  str(tmp_path), *sets(0.5))
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["mode"] == "realtime" and 0.5 < summary["real_time_factor"] < 1.05
    tr = load_recording(tmp_path).robots["wmm"]
    assert len(tr) == 500 and (tr.cmd_age[50:] >= 0).all()


def test_fleet_control_pauses_resumes_and_stops_a_run(procs, tmp_path):
    port = free_tcp_port()
    run_id = f"ctl{os.getpid()}"
    ep = f"tcp/127.0.0.1:{port}"
    p = procs.start("run", TEST4, "--headless", "--mode", "lockstep", "--out", str(tmp_path),
                    "--run-id", run_id, "--listen", ep, *sets(30.0))
    wait_line(p.stderr, "real time")
    for action in ("pause", "resume", "stop"):
        r = procs.run("control", run_id, action, "--connect", ep, timeout=60)
        assert r.returncode == 0, r.stderr
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1, err  # stopped before the end
    kinds = [e["kind"] for e in load_recording(tmp_path).events]
    assert kinds[0] == "started" and kinds[-1] == "stopped"
    assert "paused" in kinds and "resumed" in kinds


def test_noise_and_a_channel_over_zenoh_record_what_inprocess_records(procs, tmp_path):
    """The same seed, the same bits: sensor noise of every kind and a lossy, late channel."""
    more = ["seed=3", "robots.*.sensors=[{kind: wrist_noise, std: [0.2, 0.2], bandwidth: 50}, "
            "{kind: joint_encoders, std: 1e-5, resolution: 1e-4}, "
            "{kind: base_pose_noise, std: [1e-4, 1e-4, 1e-4]}]",
            "channel.sensors.latency=1", "channel.sensors.jitter=1", "channel.sensors.loss=0.1",
            "channel.commands.latency=2", "channel.commands.loss=0.1"]
    runs = {}
    for mode in ("lockstep", "inprocess"):
        r = procs.run("run", THREE, "--headless", "-q", "--mode", mode, "--out",
                      str(tmp_path / mode), *sets(0.5, *more))
        assert r.returncode == 0, r.stderr
        runs[mode] = load_recording(tmp_path / mode)
    same_bits(runs["lockstep"], runs["inprocess"])
    summary = json.loads((tmp_path / "lockstep" / "summary.json").read_text())
    assert all(r["command_lost"] > 0 for r in summary["robots"].values())
