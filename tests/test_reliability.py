"""Reliability: input limits, the divergence guard, checked messages, damaged recordings,
injected faults and the live view's origin checks (issue: no tracebacks on any input,
divergence caught)."""

from __future__ import annotations

import http.client
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from fleet.cli import main as cli
from fleet.recording import load
from fleet.scenario import ScenarioError, loads
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run

ROOT = Path(__file__).resolve().parents[1]
TEST1 = ROOT / "scenarios" / "paper" / "test1.yaml"
TEST2 = ROOT / "scenarios" / "paper" / "test2.yaml"
BEAM = ROOT / "scenarios" / "transport" / "beam_line.yaml"


def _error(text: str) -> str:
    with pytest.raises(ScenarioError) as e:
        loads(text, source="x.yaml")
    return str(e.value)


# ----------------------------------------------------------------------------- YAML limits
def test_an_alias_bomb_is_refused_at_once():
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 12)]
    msg = _error("\n".join(lines) + "\nname: x\n")  # 9^12 values once expanded
    assert "aliases are expanded" in msg


def test_deep_nesting_binary_and_recursive_aliases_are_yaml_errors():
    assert "nested too deeply" in _error("name: " + "[" * 5000 + "]" * 5000)
    assert "nested too deeply" in _error("name: " + "[" * 70 + "]" * 70)
    assert "YAML error" in _error("name: a\x00b\n")
    assert "recursive alias" in _error("a: &a [1, *a]\nname: x\n")
    assert "bytes, more than the limit" in _error("name: x\n#" + "x" * (1 << 20))


def test_an_override_value_has_the_same_limits():
    with pytest.raises(ScenarioError, match="nested too deeply"):
        load_scenario(TEST1, ["description=" + "[" * 100 + "]" * 100])


# ------------------------------------------------------------------------- value bounds
@pytest.mark.parametrize("override, path, what", [
    ("time.physics_dt=5e-324", "time.physics_dt", ">= 1e-06"),
    ("duration=1e15", "duration", "magnitude"),
    ("duration=1e7", "duration", "ticks, more than the limit"),
    ("robots.0.controller.gains.kp=1e300", "robots[0].controller.gains.kp", "magnitude"),
])
def test_values_beyond_what_the_physics_or_memory_allow_name_their_key(override, path, what):
    with pytest.raises(ScenarioError) as e:
        load_scenario(TEST1, [override])
    issue = e.value.issues[0]
    assert issue.path == path and what in issue.message


def test_a_control_period_longer_than_the_run_is_refused():
    with pytest.raises(ScenarioError) as e:
        load_scenario(TEST1, ["duration=3", "metrics.settle_time=0", "time.physics_dt=1",
                              "time.control_period=4"])
    assert any(i.path in ("time.control_period", "time.physics_dt") for i in e.value.issues)


@pytest.mark.parametrize("override, path", [
    ("payload.shape.size=[1e6, 0.2]", "payload.shape"),
    ("payload.inertia=1e-300", "payload.inertia"),
    ("payload.mass=1e-12", "payload.mass"),
])
def test_payload_bounds(override, path):
    with pytest.raises(ScenarioError) as e:
        load_scenario(BEAM, [override])
    assert e.value.issues[0].path == path


def test_the_stability_check_is_safe_for_zero_pin_damping():
    """With D = 0 the margin is k_v T_c alone: a large k_v is refused by its own bound (the
    k_f bound would divide by D)."""
    with pytest.raises(ScenarioError) as e:
        load_scenario(BEAM, ["robots.0.pin.damping=0", "robots.0.controller.gains.kv=3000"])
    issue = e.value.issues[0]
    assert issue.path == "robots[0].controller.gains.kv" and "k_v < 2e+03" in issue.message
    load_scenario(BEAM, ["robots.0.pin.damping=0", "robots.0.controller.gains.kf=1e6"])


# ------------------------------------------------------------------------------ the CLI
def test_cli_arguments_are_checked_without_a_traceback(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert cli(["view", str(tmp_path), "--port", "70000"]) == 2
    assert cli(["control", "bad id", "stop", "--connect", "tcp/127.0.0.1:1"]) == 2
    assert cli(["control", "abc", "stop", "--connect", "nonsense"]) == 2
    assert cli(["run", str(TEST1), "--headless", "--out", str(f)]) == 2
    assert cli(["run", str(TEST1), "--headless", "--run-id", "a b"]) == 2
    assert cli(["report", str(tmp_path)]) == 2
    (tmp_path / "recording.mcap").write_text("not mcap")
    assert cli(["report", str(tmp_path)]) == 2
    (tmp_path / "recording.mcap").write_bytes(b"\x89MCAP0\r\n")
    assert cli(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error" not in err
    assert "no ticks" in err and "not an MCAP file" in err and "is a file" in err


# --------------------------------------------------------------------------- divergence
def _diverged(summary: dict) -> None:
    assert summary["complete"] is False and summary["outcome"] == "diverged"
    d = summary["diverged"]
    assert d["robot"] == "wmm" and d["quantity"] in ("q", "zd", "tau") and d["tick"] >= 0
    assert "diverged" in summary["reason"]


def test_huge_gains_stop_the_run_as_diverged_with_finite_metrics(tmp_path):
    sc = load_scenario(TEST2, ["robots.0.controller.gains.kv=1e9"])
    res = run(sc, tmp_path / "run", progress=False)
    assert res.outcome == "diverged"
    _diverged(res.summary)
    rec = load(tmp_path / "run")
    track = rec.robots["wmm"]
    assert len(track) >= 1
    for key in ("q", "zd", "tau"):
        assert np.all(np.isfinite(track[key]))
    assert res.summary["robots"]["wmm"]["ee_error_rms"] is not None
    assert [e["kind"] for e in rec.events][-1] == "diverged"


def test_a_tiny_link_mass_diverges_and_exits_with_the_diverged_code(tmp_path):
    out = tmp_path / "run"
    code = cli(["run", str(TEST2), "--mode", "inprocess", "--headless", "-q", "--out", str(out),
                "--set", "robots.0.params.m2=1e-9", "--set", "robots.0.params.I2=1e-12",
                "--set", "robots.0.controller.gains.kv=1e6"])
    assert code == 4
    import json

    _diverged(json.loads((out / "summary.json").read_text()))


# ------------------------------------------------------------------------- injected faults
def _beam(tmp_path, name, inject, mode="inprocess"):
    sc = load_scenario(BEAM, ["duration=1.0", "metrics.settle_time=0",
                              f"faults.inject={inject}"])
    res = run(sc, tmp_path / name, progress=False)
    return res, load(tmp_path / name)


@pytest.fixture(scope="module")
def beam_base(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("beam")
    return _beam(tmp, "base", "[]")[1]


def _tick(rec, t):
    return int(round(t / 0.001))


def test_an_injected_crash_is_a_fault_under_the_policy(tmp_path, beam_base):
    res, rec = _beam(tmp_path, "crash", "[{robot: left, t: 0.4, kind: crash}]")
    k = _tick(rec, 0.4)
    kinds = [(e["kind"], e.get("robot"), e.get("reason")) for e in rec.events]
    assert ("injected", "left", None) in kinds and ("fault", "left", "injected_crash") in kinds
    left = rec.robots["left"]
    assert np.all(left.cmd_status[:k] != 2) and np.all(left.cmd_status[k:] == 2)
    assert np.all(left.tau[k:] == 0.0)  # zero_torque
    assert left.q[:k].tobytes() == beam_base.robots["left"].q[:k].tobytes()


def test_a_frozen_controller_keeps_its_last_command(tmp_path, beam_base):
    _, rec = _beam(tmp_path, "freeze", "[{robot: right, t: 0.3, kind: freeze, duration: 0.2}]")
    a, b = _tick(rec, 0.3), _tick(rec, 0.5)
    r = rec.robots["right"]
    assert np.all(r.tau[a:b] == r.tau[a - 1])  # the command of the tick before, held
    assert np.allclose(r.cmd_age[a:b], (np.arange(a, b) - (a - 1)) * 0.001)
    assert np.all(np.isnan(r.ee_des[a:b])) and np.all(np.isfinite(r.ee_des[b:]))
    assert np.all(r.cmd_age[b:] == 0.0)
    assert any(e["kind"] == "injected_end" for e in rec.events)


def test_a_stuck_sensor_and_a_force_dropout_change_the_run_from_their_tick(tmp_path, beam_base):
    for kind in ("sensor_stuck", "sensor_dropout"):
        _, rec = _beam(tmp_path, kind, f"[{{robot: left, t: 0.3, kind: {kind}}}]")
        k = _tick(rec, 0.3)
        base, got = beam_base.robots["left"], rec.robots["left"]
        assert got.tau[:k].tobytes() == base.tau[:k].tobytes()
        assert not np.array_equal(got.tau[k + 1:], base.tau[k + 1:])


def test_a_failed_motor_delivers_no_torque(tmp_path, beam_base):
    _, rec = _beam(tmp_path, "motor", "[{robot: left, t: 0.2, kind: motor_failure, motor: '1'}]")
    k = _tick(rec, 0.2)
    tau = rec.robots["left"].tau
    assert np.all(tau[k:, 2] == 0.0) and np.any(tau[k:, 3] != 0.0)
    assert np.any(tau[:k, 2] != 0.0)


def test_an_injection_names_a_known_robot():
    with pytest.raises(ScenarioError) as e:
        load_scenario(BEAM, ["faults.inject=[{robot: nobody, t: 0.1, kind: crash}]"])
    assert e.value.issues[0].path == "faults.inject[0].robot"


# ------------------------------------------------------------------------ damaged recordings
@pytest.fixture(scope="module")
def short_recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec") / "run"
    run(load_scenario(TEST1, ["duration=2.5", "metrics.settle_time=0"]), out, progress=False)
    return out


@pytest.mark.parametrize("kind", ["flip", "zero"])
def test_damage_loses_only_the_damaged_chunks_and_says_which(short_recording, tmp_path, kind):
    ref = load(short_recording)
    t_ref = ref.robots["wmm"].t
    raw = (short_recording / "recording.mcap").read_bytes()
    for frac in np.linspace(0.02, 0.97, 12):
        d = tmp_path / f"d{frac:.2f}"
        shutil.copytree(short_recording, d)
        b = bytearray(raw)
        p = int(frac * len(b))
        if kind == "flip":
            b[p] ^= 0x20
        else:
            b[p:p + 256] = bytes(256)
        (d / "recording.mcap").write_bytes(bytes(b))
        rec = load(d)
        t = rec.robots["wmm"].t if "wmm" in rec.robots else np.empty(0)
        # every tick read is the reference's, bit for bit
        idx = np.searchsorted(t_ref, t)
        assert np.array_equal(t_ref[idx], t)
        assert rec.robots["wmm"].q.tobytes() == ref.robots["wmm"].q[idx].tobytes()
        # every tick missing lies in a range the reader names as lost
        missing = np.setdiff1d(t_ref, t)
        for tm in missing:
            assert any(a <= tm <= (b_ if b_ is not None else math.inf) for a, b_ in rec.lost), \
                (frac, tm, rec.lost)
        if len(missing):
            assert rec.damage_report() and not rec.complete


# ------------------------------------------------------------------------------ live view
def test_the_live_view_refuses_other_hosts_and_origins():
    from web.server import start_server, stop_server

    server = start_server(0)
    port = server.get_port()

    def status(headers):
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        c.putrequest("GET", "/", skip_host=True)
        for k, v in headers.items():
            c.putheader(k, v)
        c.endheaders()
        return c.getresponse().status

    ws = {"Upgrade": "websocket", "Connection": "Upgrade", "Sec-WebSocket-Version": "13",
          "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==", "Sec-WebSocket-Protocol": "viser-v1"}
    try:
        assert status({"Host": f"127.0.0.1:{port}"}) == 200
        assert status({"Host": f"localhost:{port}"}) == 200
        assert status({"Host": f"evil.example:{port}"}) == 403  # DNS rebinding
        assert status({**ws, "Host": f"127.0.0.1:{port}", "Origin": "http://evil.example"}) == 403
        assert status({**ws, "Host": f"127.0.0.1:{port}",
                       "Origin": f"http://127.0.0.1:{port}"}) == 101
    finally:
        stop_server(server)


@pytest.mark.parametrize("mode", ["inprocess", "lockstep"])
def test_every_injected_fault_is_in_the_summary_and_on_the_terminal(tmp_path, mode):
    """A motor failure, a sensor fault and a crash: each in summary.json's faults with its
    robot, kind, time and policy, said on the terminal as it happens and listed at the end;
    the crashed robot's metrics say where its controller stopped; fleet compare counts them."""
    import json
    import subprocess
    import sys

    inject = ("[{robot: left, t: 0.2, kind: motor_failure, motor: '1', duration: 0.2}, "
              "{robot: right, t: 0.3, kind: sensor_dropout}, {robot: left, t: 0.6, kind: crash}]")
    out = tmp_path / mode
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "run", str(BEAM), "--headless", "-q",
                        "--mode", mode, "--out", str(out), "--set", "duration=1.0",
                        "--set", "metrics.settle_time=0.5", "--set", "time.deadline=30",
                        "--set", f"faults.inject={inject}"], cwd=ROOT, capture_output=True,
                       text=True, timeout=180)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    got = [(f["robot"], f["kind"], f["t"], f["policy"], f["source"]) for f in summary["faults"]]
    assert got == [("left", "motor_failure", 0.2, None, "injected"),
                   ("right", "sensor_dropout", 0.3, None, "injected"),
                   ("left", "injected_crash", 0.6, "zero_torque", "injected")]
    assert summary["faults"][0]["ended"] == pytest.approx(0.4)
    assert summary["robots"]["left"]["fault"] == {"t": 0.6, "kind": "injected_crash"}
    assert summary["robots"]["left"]["tracked_until"] == pytest.approx(0.599)
    assert summary["robots"]["right"]["tracked_until"] == pytest.approx(0.999)
    # as it happens (stderr, from whichever process runs the world) ...
    assert ("fault: robot left (motor_failure, motor 1, for 0.2 s) injected at tick 200 "
            "(t = 0.200 s); its controller runs on") in r.stderr
    assert "fault: robot right (sensor_dropout) injected at tick 300" in r.stderr
    assert "fault: robot left (injected_crash) at tick 600 (t = 0.600 s); policy zero_torque" \
        in r.stderr
    # ... and at the end
    assert ("fault: robot left (motor_failure, motor 1, injected) at t = 0.200 s to t = 0.400 "
            "s; its controller ran on") in r.stdout
    assert "fault: robot left (injected_crash) at t = 0.600 s, policy zero_torque" in r.stdout
    if mode == "inprocess":
        c = subprocess.run([sys.executable, "-m", "fleet.cli", "compare", str(BEAM), "--json",
                            "--out", str(tmp_path / "cmp"), "--set", "duration=1.0",
                            "--set", "metrics.settle_time=0.5",
                            "--set", f"faults.inject={inject}"], cwd=ROOT, capture_output=True,
                           text=True, timeout=180)
        assert c.returncode == 0, c.stderr
        assert json.loads(c.stdout)[0]["faults"] == 3
