"""The lockstep world on the batched tick (fleet.runtime.world_process.BusLink.compute): the
sensors packed from the bank's arrays, the commands gathered into arrays, the batched record
and step; it records what the general tick records and what in process records, bit for bit,
with a payload, and with a fault that sends a tick back the general way."""

from __future__ import annotations

from pathlib import Path

import pytest

from fleet.recording import load as load_recording
from fleet.runtime.robot_process import build_node
from fleet.runtime.world_process import BusLink
from fleet.scenario import load
from fleet.sim.runner import run
from tests.test_runtime import Misbehaving, run_memory, same_bits

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "scenarios" / "multi" / "three_lines.yaml"
TRIANGLE = ROOT / "scenarios" / "transport" / "triangle_arc.yaml"
SHORT = ["duration=0.3", "metrics.settle_time=0.1", "time.deadline=30"]


@pytest.fixture
def regular(monkeypatch) -> list[bool]:
    """What BusLink.compute returned at each tick it was asked."""
    said: list[bool] = []
    compute = BusLink.compute

    def spy(self, *args):
        said.append(compute(self, *args))
        return said[-1]

    monkeypatch.setattr(BusLink, "compute", spy)
    return said


@pytest.mark.parametrize("path", [THREE, TRIANGLE])
def test_the_batched_lockstep_tick_records_what_in_process_records(tmp_path, regular, path):
    sc = load(path, SHORT)
    rc, codes, _ = run_memory(sc, tmp_path / "lock")
    assert rc == 0 and set(codes.values()) == {0}
    ticks = round(0.3 / sc.time.control_period)
    assert len(regular) == ticks and all(regular)  # every tick on the batched path
    assert run(sc, tmp_path / "inp", progress=False).complete
    a, b = load_recording(tmp_path / "lock"), load_recording(tmp_path / "inp")
    assert a.complete
    same_bits(a, b)


def test_the_general_path_records_the_same_as_the_batched_one(tmp_path, regular,
                                                              monkeypatch):
    sc = load(TRIANGLE, SHORT)
    assert run_memory(sc, tmp_path / "batched")[0] == 0
    assert all(regular) and regular
    monkeypatch.setattr(BusLink, "batched", property(lambda self: False))
    regular.clear()
    assert run_memory(sc, tmp_path / "general")[0] == 0
    assert not regular
    same_bits(load_recording(tmp_path / "batched"), load_recording(tmp_path / "general"))


@pytest.mark.parametrize("policy", ["hold_last", "brake"])
def test_a_fault_sends_the_tick_the_general_way_and_records_what_in_process_does(
        tmp_path, regular, policy):
    sc = load(THREE, [*SHORT, f"faults.policy={policy}"])
    first = sc.robots[0].name

    def fail():
        raise ValueError("boom")

    def node():
        return Misbehaving(build_node(sc, first), sc.time.control_period, 120, fail)

    rc, _, _ = run_memory(sc, tmp_path / "lock", nodes={first: node()})
    assert rc == 0
    assert regular[:120] == [True] * 120 and regular[120] is False  # then the general tick
    from fleet.sim.loop import InProcessLink, WorldLoop
    from fleet.sim.runner import build_nodes
    from fleet.sim.world import World

    nodes = build_nodes(sc)
    nodes[first] = node()
    world = World(sc)
    with world.open_recorder(tmp_path / "inp") as rec:
        WorldLoop(world, rec, InProcessLink(nodes), sc).run()
    a, b = load_recording(tmp_path / "lock"), load_recording(tmp_path / "inp")
    same_bits(a, b)
    (fault,) = [e for e in a.events if e["kind"] == "fault"]
    assert fault["reason"] == "error" and fault["tick"] == 120


def test_a_mixed_fleet_runs_the_general_lockstep_tick(tmp_path, regular):
    """The batched tick's arrays and commands are the WMM's: with an omni robot in the fleet
    the world never calls compute(), and still records what in process records."""
    sc = load(ROOT / "scenarios" / "transport" / "mixed_team.yaml", SHORT)
    assert {r.kind for r in sc.robots} == {"wmm", "omni"}
    rc, codes, _ = run_memory(sc, tmp_path / "lock")
    assert rc == 0 and set(codes.values()) == {0}
    assert regular == []
    assert run(sc, tmp_path / "inp", progress=False).complete
    same_bits(load_recording(tmp_path / "lock"), load_recording(tmp_path / "inp"))
