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
    (["schema", "--out", "/dev/full"], 1, "/dev/full: No space left on device (the disk is full)"),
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


def _whole_records(path: Path) -> list[int]:
    """The opcodes of the MCAP file's records, read by their lengths: it must consist of whole
    records, from its magic to its last byte (or to the closing magic after a footer)."""
    import struct

    data = path.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n"
    pos, opcodes = 8, []
    while pos < len(data):
        if opcodes and opcodes[-1] == 0x02:  # the footer: the closing magic follows
            assert data[pos:] == data[:8]
            break
        opcode, length = struct.unpack_from("<BQ", data, pos)
        pos += 9 + length
        assert pos <= len(data), f"a record cut short at {pos - 9 - length}"
        opcodes.append(opcode)
    return opcodes


def _file_size_limit(limit: int):
    """For a child process: files it writes may grow to ``limit`` bytes (past it, a write fails
    with EFBIG, as on a full disk, and the signal that would kill it is ignored)."""
    import resource
    import signal

    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_a_disk_that_fills_during_the_run_leaves_the_recording_cut_at_its_last_chunk(tmp_path):
    """The recording's file may not grow past 300 kB (the file size limit; a full disk is the
    same write error): in process and in lockstep the run stops with exit 1 and one line naming
    the file and the cause; the recording ends at its last complete chunk, with its summary
    section (every MCAP reader opens it, nothing is said to be unreadable); summary.json is
    whole and says why the run ended; the two modes recorded the same ticks, bit for bit; no
    process is left."""
    from mcap.opcode import Opcode
    from mcap.reader import make_reader

    from fleet.recording import load
    from tests.test_distributed import session_pids

    limit = 300_000
    runs = {}
    for mode in ("inprocess", "lockstep"):
        out = tmp_path / mode
        p = subprocess.Popen(
            [sys.executable, "-m", "fleet.cli", "run", TEST1, "--headless", "-q", "--mode",
             mode, "--out", str(out), "--set", "duration=30", "--set", "time.deadline=30"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            start_new_session=True, preexec_fn=_file_size_limit(limit))
        try:
            _, err = p.communicate(timeout=240)
        finally:
            if p.poll() is None:
                os.killpg(p.pid, 9)
                p.wait()
        path = out / "recording.mcap"
        assert p.returncode == 1, err
        assert f"cannot write the recording {path}: File too large" in err, err
        assert "Traceback" not in err and "internal error" not in err, err
        assert session_pids(p.pid) == []
        assert 0 < path.stat().st_size <= limit
        opcodes = _whole_records(path)
        assert opcodes.count(Opcode.CHUNK) > 1
        if opcodes[-1] == Opcode.FOOTER:  # the summary found room after the cut
            with open(path, "rb") as f:
                assert make_reader(f).get_summary().statistics.chunk_count > 1
        else:  # it ends with the last complete chunk's message indexes
            assert opcodes[-1] == Opcode.MESSAGE_INDEX
        rec = load(out)
        assert rec.problems == [] and not rec.complete
        summary = json.loads((out / "summary.json").read_text())
        assert summary["error"] == f"cannot write the recording {path}: File too large"
        assert summary["complete"] is False and 0 < summary["duration_s"] < 30
        runs[mode] = rec
    a, b = (runs[m].robots for m in ("inprocess", "lockstep"))
    n = min(len(a["wmm"].t), len(b["wmm"].t))
    assert n > 100
    for name in a:
        assert a[name].q[:n].tobytes() == b[name].q[:n].tobytes()


def test_a_reader_that_goes_away_is_no_error():
    """`fleet schema | head -1`: the pipe's reader closes it; the command stops quietly (exit
    1, nothing on standard error), not 'error: Broken pipe'."""
    p = subprocess.Popen([sys.executable, "-m", "fleet.cli", "schema"], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout.read(1) == b"{"
    p.stdout.close()  # before the rest of the schema is written
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 1 and err == "", err
