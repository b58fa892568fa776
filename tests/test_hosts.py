"""Controller hosts (``time.controllers: grouped``): several robots' controllers in one process,
one batch each way per tick. The batch framing refuses what is not one; every scenario records
in lockstep with grouped controllers what it records in process, bit for bit; a killed host
faults exactly its robots and the others go on."""

from __future__ import annotations

import json
import os
import signal
import tempfile

import pytest
from golden.digests import digest, key, scenario_files, short
from hypothesis import given
from hypothesis import strategies as st
from test_distributed import process_of, procs, sets, wait_line  # noqa: F401

from fleet.recording import load as load_recording
from fleet.runtime import messages as m
from fleet.runtime.host_process import COMMAND_SIZE, SENSORS_SIZE, host_groups
from fleet.runtime.supervisor import run_distributed
from fleet.scenario import load
from fleet.sim.runner import run

THREE = "scenarios/multi/three_lines.yaml"


@given(st.integers(1, 40), st.integers(1, 50))
def test_hosts_get_contiguous_blocks_of_the_robots_as_even_as_possible(n, hosts):
    names = [f"r{i}" for i in range(n)]
    groups = host_groups(names, hosts)
    assert len(groups) == min(n, hosts)
    assert [x for g in groups for x in g] == names  # every robot once, in scenario order
    sizes = [len(g) for g in groups]
    assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 1


def test_a_batch_carries_each_robots_own_message_and_refuses_what_is_not_one():
    a = m.Sensors.pack(7, 0.007, (1.0,) * 7, (2.0,) * 4, (3.0, -0.0))
    b = m.Sensors.pack(7, 0.007, (4.0,) * 7, (5.0,) * 4, (6.0, 7.0))
    data = m.pack_batch([(2, b), (0, a)])
    assert m.unpack_batch(data, SENSORS_SIZE, 3) == [(2, b), (0, a)]
    assert m.Sensors.unpack_fields(m.unpack_batch(data, SENSORS_SIZE, 3)[1][1])[4] == (3.0, -0.0)
    assert m.unpack_batch(m.pack_batch([]), SENSORS_SIZE, 3) == []
    for bad, count in ((data[:-1], 3), (data, 2), (m.pack_batch([(1, a), (1, b)]), 3),
                       (a, 3), (b"", 3)):
        with pytest.raises(m.MessageError):
            m.unpack_batch(bad, SENSORS_SIZE, count)
    c = m.Command.pack(3, (1.0, 2.0, 3.0, 4.0), (0.1, 0.2), (0.3, 0.4), (0.5, 0.6), (0.7, 0.8), 0)
    assert m.unpack_batch(m.pack_batch([(0, c)]), COMMAND_SIZE, 1) == [(0, c)]


@pytest.mark.parametrize("path", scenario_files(), ids=key)
def test_grouped_controllers_in_lockstep_record_what_inprocess_records(path, tmp_path):
    """Every scenario, two controller hosts (one for a single robot) over Zenoh."""
    sc = load(path, short(path, ("duration=0.3", "metrics.settle_time=0.1", "time.deadline=30",
                                 "time.controllers=grouped", "time.hosts=2")))
    res = run_distributed(sc, tmp_path / "lockstep", mode="lockstep", progress=False)
    assert res.exit_code == 0
    with tempfile.TemporaryDirectory() as d:
        ref = run(sc, d, progress=False)
        want = digest(load_recording(d))
    # no fault but those the scenario injects, the same as in process
    assert res.summary["faults"] == ref.summary["faults"]
    assert all(f["source"] == "injected" for f in res.summary["faults"])
    got = digest(load_recording(tmp_path / "lockstep"))
    changed = sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k))
    assert not changed, f"{key(path)}: grouped lockstep differs in {', '.join(changed)}"


def host_pid(sid: int, host: str) -> int:
    return process_of(sid, f"fleet {host}", "fleet.runtime.host_process", "--host", host)


def test_a_killed_host_faults_exactly_its_robots_and_the_others_go_on(procs, tmp_path):  # noqa: F811
    p = procs.start("run", THREE, "--headless", "--mode", "lockstep", "--out", str(tmp_path),
                    *sets(3.0, "faults.policy=brake", "time.controllers=grouped",
                          "time.hosts=2"))
    wait_line(p.stderr, "real time")  # the first progress line: the run is under way
    os.kill(host_pid(p.pid, "host1"), signal.SIGKILL)  # host1 serves r2 and r3
    _, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    rec = load_recording(tmp_path)
    assert rec.complete and all(len(rec.robots[n]) == 3000 for n in rec.robot_names)
    faults = [e for e in rec.events if e["kind"] == "fault"]
    assert sorted(f["robot"] for f in faults) == ["r2", "r3"]
    assert all(f["reason"] == "liveliness" and f["policy"] == "brake" for f in faults)
    for f in faults:
        k = f["tick"]
        assert 0 < k < 3000
        assert (rec.robots[f["robot"]].cmd_status[k:] == 2.0).all()
    assert (rec.robots["r1"].cmd_status == 0.0).all()  # its host went on serving it
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] and sorted(f["robot"] for f in summary["faults"]) == ["r2", "r3"]
