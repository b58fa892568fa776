"""Every file fleet reads is opened as a regular file and read with a bound: a link to a device
that never ends, a FIFO that would block, a folder or a file over the limit is a clear error
naming it, at once (exit 2 from the CLI), never a hang or a process that grows without end."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.recording import RecordingError
from fleet.recording import load as load_recording
from fleet.scenario import ScenarioError, load
from fleet.scenario.yaml_io import MAX_BYTES
from fleet.study.spec import SweepError, load_sweep
from robot.files import UnreadableFileError, read_regular

ROOT = Path(__file__).resolve().parents[1]
TEST1 = ROOT / "scenarios" / "paper" / "test1.yaml"


@pytest.fixture
def odd(tmp_path):
    """A link to /dev/zero, a FIFO with no writer, a folder and a file one byte over the
    scenario limit, each named *.yaml."""
    (tmp_path / "zero.yaml").symlink_to("/dev/zero")
    os.mkfifo(tmp_path / "fifo.yaml")
    (tmp_path / "dir.yaml").mkdir()
    (tmp_path / "big.yaml").write_bytes(b"#" * (MAX_BYTES + 1))
    return tmp_path


@pytest.mark.parametrize("name, said", [("zero", "is a device"), ("fifo", "is a FIFO"),
                                        ("dir", "is a directory"),
                                        ("big", f"more than the limit of {MAX_BYTES}")])
def test_a_scenario_that_is_no_regular_file_or_too_big_is_refused_by_name(odd, name, said):
    with pytest.raises(ScenarioError) as e:
        load(odd / f"{name}.yaml")
    assert said in str(e.value) and f"{name}.yaml" in str(e.value)


def test_an_extends_of_a_fifo_or_a_device_is_the_files_error(odd):
    for target in ("fifo.yaml", "zero.yaml"):
        said = f"base scenario '{target}' is not a regular file"
        path = odd / "s.yaml"
        path.write_text(f"extends: {target}\nname: x\n")
        with pytest.raises(ScenarioError) as e:
            load(path)
        assert "extends" in str(e.value) and said in str(e.value), str(e.value)


def test_the_cli_says_so_with_exit_2_and_returns_at_once(odd):
    for name in ("zero", "fifo"):
        r = subprocess.run([sys.executable, "-m", "fleet.cli", "check", str(odd / f"{name}.yaml")],
                           capture_output=True, text=True, timeout=60, cwd=ROOT)
        assert r.returncode == 2, r.stderr
        assert "not a regular file" in r.stderr and "internal error" not in r.stderr


def test_a_tls_file_a_recording_and_a_sweep_file_are_read_with_a_bound(odd, tmp_path):
    z = odd / "zero.yaml"
    tls = f"zenoh.tls={{certificate: {z}, private_key: {z}, root_ca_certificate: {z}}}"
    with pytest.raises(ScenarioError) as e:
        load(TEST1, [tls])
    assert "is a device, not a regular file" in str(e.value)
    run = tmp_path / "run"
    run.mkdir()
    (run / "recording.mcap").symlink_to("/dev/zero")
    with pytest.raises(RecordingError, match="is a device"):
        load_recording(run)
    with pytest.raises(SweepError, match="is a FIFO"):
        load_sweep(odd / "fifo.yaml")


def test_read_regular_reads_a_file_to_its_size_and_names_what_it_refuses(tmp_path):
    p = tmp_path / "f.bin"
    p.write_bytes(b"abc")
    assert read_regular(p) == b"abc" and read_regular(p, 3) == b"abc"
    with pytest.raises(UnreadableFileError, match="3 bytes, more than the limit of 2"):
        read_regular(p, 2, "thing")
    with pytest.raises(UnreadableFileError) as e:
        read_regular(tmp_path / "none")
    assert e.value.missing
    for bad in ("x" * 5000, "a\0b"):
        with pytest.raises(UnreadableFileError) as e:
            read_regular(tmp_path / bad)
        assert not e.value.missing


def test_the_outputs_fleet_reads_back_are_read_with_a_bound(tmp_path):
    """A run folder's scenario.yaml and a sweep folder's results.jsonl that are links to
    /dev/zero: the recording's scenario is said to be unreadable, `fleet sweep report` is exit
    2 naming the file, at once."""
    import shutil

    from fleet.scenario import load as load_sc
    from fleet.sim.runner import run

    out = tmp_path / "run"
    run(load_sc(TEST1, ["duration=0.05", "metrics.settle_time=0"]), out, progress=False)
    (out / "scenario.yaml").unlink()
    (out / "scenario.yaml").symlink_to("/dev/zero")
    rec = load_recording(out)  # the copy inside the recording stands in
    assert any("scenario.yaml" in p and "is a device" in p for p in rec.problems), rec.problems
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "results.jsonl").symlink_to("/dev/zero")
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "sweep", "report", str(sweep)],
                       capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 2, r.stderr
    assert f"results {sweep / 'results.jsonl'} is a device, not a regular file" in r.stderr
    shutil.rmtree(sweep)
