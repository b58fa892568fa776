"""Inputs at the edges are errors of the input (exit 2, one line naming it), a write that fails
is exit 1 naming the file and the cause, never "internal error": a key path deeper than any
scenario, a negative job count, paths too long for the file system, a full disk; summary.json
is written whole or not at all."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path
from unittest import mock

import pytest

from fleet.recording.summary import write_summary

ROOT = Path(__file__).resolve().parents[1]
TEST1 = str(ROOT / "scenarios" / "paper" / "test1.yaml")
LONG = "x" * 5000


def fleet(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fleet.cli", *args], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)


@pytest.mark.parametrize("args, code, said", [
    (["check", TEST1, "--set", ".".join(["a"] * 5000) + "=1"], 2, "more than a scenario's"),
    (["sweep", "docs/studies/grasp.yaml", "--jobs", "-3"], 2, "expected a whole number >= 0"),
    (["view", LONG], 2, "File name too long"),
    (["export", LONG], 2, "File name too long"),
    (["schema", "--out", "/dev/full"], 1, "No space left on device (the disk is full)"),
])
def test_edge_inputs_and_a_full_disk_are_errors_not_internal_ones(args, code, said):
    r = fleet(*args)
    assert r.returncode == code, r.stderr
    assert said in r.stderr and "internal error" not in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr) < 1000  # a long name is cut in the message


def test_summary_json_is_whole_or_not_written(tmp_path):
    write_summary(tmp_path, {"a": 1})

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    with mock.patch("os.fsync", full), pytest.raises(OSError):
        write_summary(tmp_path, {"a": 2})
    assert json.loads((tmp_path / "summary.json").read_text()) == {"a": 1}
    assert sorted(os.listdir(tmp_path)) == ["summary.json"]  # no temporary file left


@pytest.mark.parametrize("mode", ["inprocess", "lockstep"])
def test_a_recording_that_cannot_be_written_is_a_clean_exit_1_naming_it(tmp_path, mode):
    """The run folder's recording.mcap a link to /dev/full (every write: ENOSPC): exit 1, one
    line naming the file and the full disk, no traceback, no summary.json (none could be made
    of nothing), at once (the supervisor never reads the device), no process left."""
    from tests.test_distributed import session_pids

    out = tmp_path / "run"
    out.mkdir()
    (out / "recording.mcap").symlink_to("/dev/full")
    p = subprocess.Popen([sys.executable, "-m", "fleet.cli", "run", TEST1, "--headless", "-q",
                          "--mode", mode, "--out", str(out), "--set", "duration=3",
                          "--set", "time.deadline=30"], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, 9)
            p.wait()
    assert p.returncode == 1, err
    assert f"{out / 'recording.mcap'}: No space left on device (the disk is full)" in err \
        or f"cannot write the recording {out / 'recording.mcap'}" in err, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert not (out / "summary.json").exists()
    assert session_pids(p.pid) == []


def test_a_world_killed_by_a_signal_is_said_to_be(tmp_path):
    """SIGKILL to the world process of a lockstep run: the run says the world was killed by
    SIGKILL (not "exited with 1"), on the terminal and in summary.json, exit 1, and nothing
    of the run is left."""
    import signal
    import time

    from tests.test_distributed import process_of, session_pids, wait_line

    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "fleet.cli", "run", TEST1, "--headless",
                          "--mode", "lockstep", "--out", str(out), "--set", "duration=60",
                          "--set", "time.deadline=30"], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_line(p.stderr, "real time", timeout=120)  # running: its progress line
        world = process_of(p.pid, "fleet world", "fleet.runtime.world_process")
        os.kill(world, signal.SIGKILL)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 1, err
    assert "the world process was killed by SIGKILL" in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"] == "the world process was killed by SIGKILL"
    deadline = time.monotonic() + 20
    while session_pids(p.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert session_pids(p.pid) == []
