"""The batched tick's record as one array of every robot's rows, filled from the bank's and
the controllers' arrays (fleet.sim.record.RecordLayout.write_batch), records the same bits as
the general path's per-robot dicts: with nothing acting on the end-effectors (the force fields
left to the row's template), with a payload, and with one robot (no array of many)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fleet.recording import Recorder, differences, load
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "three_lines": ROOT / "scenarios" / "multi" / "three_lines.yaml",  # no payload, no wall
    "triangle_arc": ROOT / "scenarios" / "transport" / "triangle_arc.yaml",  # a payload
    "test1": ROOT / "scenarios" / "paper" / "test1.yaml",  # one robot
}


@pytest.mark.parametrize("case", list(CASES))
def test_rows_from_arrays_record_what_the_general_path_records(tmp_path, monkeypatch, case):
    sc = load_scenario(CASES[case], ["duration=0.3", "metrics.settle_time=0.1"])
    taken = []
    rows = Recorder.robot_rows

    def spy(self, t, array):
        taken.append(t)
        return rows(self, t, array)

    monkeypatch.setattr(Recorder, "robot_rows", spy)
    assert run(sc, tmp_path / "rows", progress=False).complete
    assert len(taken) == round(0.3 / sc.time.control_period) - 1  # all but the first tick
    taken.clear()
    assert run(sc, tmp_path / "general", progress=False, batched=False).complete
    assert not taken
    a, b = load(tmp_path / "rows"), load(tmp_path / "general")
    assert not differences(a, b)
    assert ((tmp_path / "rows" / "recording.mcap").read_bytes()
            == (tmp_path / "general" / "recording.mcap").read_bytes())
