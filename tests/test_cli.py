"""The ``fleet`` command as a user runs it: subprocesses, own process group, always reaped."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fleet.recording import load as load_recording

ROOT = Path(__file__).resolve().parents[1]
TEST1 = ROOT / "scenarios" / "paper" / "test1.yaml"


def fleet(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fleet.cli", *args], cwd=ROOT, capture_output=True, text=True,
        timeout=timeout, start_new_session=True,
    )


def test_help_lists_subcommands():
    r = fleet("--help")
    assert r.returncode == 0
    for cmd in ("run", "check", "schema", "report"):
        assert cmd in r.stdout


def test_check_accepts_the_paper_scenarios():
    files = [str(p) for p in sorted((ROOT / "scenarios" / "paper").glob("*.yaml"))]
    r = fleet("check", *files)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("ok:") == 4


def test_check_rejects_bad_file_with_file_key_and_hint(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TEST1.read_text().replace("kp: 25", "kpp: 25"))
    r = fleet("check", str(bad))
    assert r.returncode == 2
    assert str(bad) in r.stderr
    assert "robots[0].controller.gains.kpp" in r.stderr
    assert "did you mean 'kp'" in r.stderr
    r = fleet("check", str(tmp_path / "missing.yaml"))
    assert r.returncode == 2 and "missing.yaml" in r.stderr


def test_schema_is_json():
    r = fleet("schema")
    assert r.returncode == 0
    schema = json.loads(r.stdout)
    assert "robots" in schema["properties"]


def test_run_headless_writes_the_run_folder_and_report(tmp_path):
    out = tmp_path / "run"
    r = fleet("run", str(TEST1), "--headless", "--out", str(out), "--set", "duration=1.0",
              "--set", "metrics.settle_time=0.5")
    assert r.returncode == 0, r.stderr
    for f in ("recording.mcap", "scenario.yaml", "summary.json"):
        assert (out / f).is_file()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["ticks"] == 1000
    assert "real time" in r.stderr  # the progress bar
    rec = load_recording(out)
    assert rec.complete and rec.robots["wmm"].t.shape == (1000,)
    r = fleet("report", str(out))
    assert r.returncode == 0, r.stderr
    pngs = list((out / "report").glob("*.png"))
    assert pngs and all(p.stat().st_size > 10_000 for p in pngs)


def test_a_transport_run_prints_its_transport_metrics_as_the_summary_names_them(tmp_path):
    out = tmp_path / "run"
    r = fleet("run", str(ROOT / "scenarios" / "transport" / "beam_line.yaml"), "--headless",
              "--mode", "inprocess", "-q", "--out", str(out), "--set", "duration=1.0",
              "--set", "metrics.settle_time=0.5")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    share = s["robots"]["left"]["load_share_mean_settled"]
    assert f"left: load share mean {s['robots']['left']['load_share_mean']:.4g} (settled " \
           f"{share:.4g})" in r.stdout
    assert f"internal force rms {s['internal_force_rms']:.4g} N" in r.stdout


def test_run_rejects_bad_override_before_running(tmp_path):
    out = tmp_path / "never"
    r = fleet("run", str(TEST1), "--headless", "--out", str(out), "--set",
              "robots.0.params.m1=-1")
    assert r.returncode == 2
    assert "robots[0].params.m1" in r.stderr
    assert not out.exists()


def test_sigint_stops_the_run_and_keeps_a_readable_recording(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "fleet.cli", "run", str(TEST1), "--headless", "--out", str(out),
         "--set", "duration=120"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )
    try:
        # wait for the first progress line (10 % of the run) rather than for a fixed time
        assert proc.stderr is not None
        deadline = time.monotonic() + 60
        line = ""
        while "real time" not in line and time.monotonic() < deadline:
            line = proc.stderr.readline()
        assert "real time" in line
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert rc == 130
    rec = load_recording(out)
    assert not rec.complete
    assert rec.robots["wmm"].t[-1] > 5.0
    assert any(e["kind"] == "interrupted" for e in rec.events)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False


@pytest.mark.parametrize("args", [["run"], ["report"], ["nosuchcommand"]])
def test_usage_errors(args):
    r = fleet(*args)
    assert r.returncode == 2
    assert "usage" in r.stderr
