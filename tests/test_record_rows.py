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


def test_the_tap_s_fields_from_all_robots_rows_are_each_robot_s_own():
    """ColumnRows._rows_fields against each row cut on its own, with robots of two layouts
    (scalars, vectors, matrices and an empty field), values NaN, infinite and signed zero."""
    import math as _math

    import numpy as np

    from fleet.recording.column_rows import ColumnRows

    a = [("x", ()), ("q", (7,)), ("F", (2,)), ("walls", (0, 2)), ("m", (2, 2))]
    b = [("q", (7,)), ("x", ()), ("m", (2, 2)), ("F", (2,)), ("walls", (0, 2))]
    names = ("r1", "r2", "r3", "r4")
    layouts = {"r1": a, "r2": b, "r3": a, "r4": b}
    width = 1 + 14
    rng = np.random.default_rng(5)
    rows = rng.standard_normal((4, width))
    rows[0, 3], rows[1, 5], rows[2, 8], rows[3, 1] = np.nan, np.inf, -0.0, -np.inf
    cr = ColumnRows.__new__(ColumnRows)
    cr.robot_names, cr._layouts = names, layouts
    got = cr._rows_fields(rows)
    assert list(got) == list(names)
    for i, name in enumerate(names):
        want, at = {}, 1
        for key, shape in layouts[name]:
            size = _math.prod(shape)
            want[key] = rows[i, at:at + size].reshape(shape).tolist()
            at += size
        assert list(got[name]) == list(want)
        assert repr(got[name]) == repr(want)  # NaN compares unequal, -0.0 equal; reprs not
