"""The summary of a part whose robots are alike (same ticks, same fields: what the batched
tick records), every field stacked over the robots once (fleet.recording.summary._add_alike),
gives the summary of each robot added on its own, bit for bit: on a real 16-robot run in
process, and on made-up parts with NaN and infinite values, ticks without a reference, parts
before and after the settle time, and parts that are not alike (which go robot by robot)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fleet.recording import summary as summary_module
from fleet.recording.reader import Recording, RobotTrack

FIELDS = {"ee": (2,), "ee_des": (2,), "axle": (2,), "axle_des": (2,), "tau": (4,),
          "F_meas": (2,), "q": (7,)}


def part(robots: int, t: np.ndarray, rng: np.random.Generator, *, holes: bool = False,
         odd: bool = False) -> Recording:
    tracks = {}
    for i in range(robots):
        f = {k: rng.standard_normal((len(t), *shape)) for k, shape in FIELDS.items()}
        if holes and i % 3 == 1:  # ticks without a controller's reference
            f["ee_des"][: len(t) // 3] = np.nan
            f["axle_des"][-2:] = np.nan
        if odd and i % 4 == 2 and len(t) > 3:
            f["tau"][1, 2] = np.nan
            f["F_meas"][3, 0] = np.inf
            f["ee"][0, 1] = -np.inf
        tracks[f"r{i}"] = RobotTrack(t=t.copy(), fields=f)
    return Recording(scenario={}, robots=tracks, events=[], complete=False,
                     robot_names=list(tracks), wall_names=[], tracks={}, view=None)


def summaries(parts: list[Recording], monkeypatch, alike: bool) -> str:
    monkeypatch.setattr(summary_module, "ALIKE_FROM", 2 if alike else 10**9)
    stats = summary_module.SummaryStats(settle_time=0.5)
    for p in parts:
        stats.add(p)
    return json.dumps(stats.result([], True), sort_keys=True)


def calls(monkeypatch) -> list[int]:
    seen: list[int] = []
    add = summary_module._add_alike

    def spy(stats, tracks, settle_time):
        seen.append(len(tracks))
        return add(stats, tracks, settle_time)

    monkeypatch.setattr(summary_module, "_add_alike", spy)
    return seen


@pytest.mark.parametrize("holes, odd", [(False, False), (True, False), (False, True),
                                        (True, True)])
def test_alike_robots_together_equal_each_on_its_own(monkeypatch, holes, odd):
    rng = np.random.default_rng(7)
    seen = calls(monkeypatch)
    ts = [np.arange(0, 40) * 0.01, np.arange(40, 90) * 0.01, np.arange(90, 91) * 0.01]
    parts = [part(12, t, np.random.default_rng(rng.integers(1 << 30)), holes=holes, odd=odd)
             for t in ts]
    together = summaries(parts, monkeypatch, alike=True)
    assert seen == [12, 12, 12]  # every part took the path
    seen.clear()
    assert together == summaries(parts, monkeypatch, alike=False)
    assert seen == []


def test_parts_not_alike_go_robot_by_robot(monkeypatch):
    rng = np.random.default_rng(3)
    seen = calls(monkeypatch)
    t = np.arange(30) * 0.02
    a = part(10, t, rng)
    shifted = part(10, t, rng)
    shifted.robots["r4"] = RobotTrack(t=t + 1e-3, fields=shifted.robots["r4"].fields)
    fewer = part(10, t, rng)
    del fewer.robots["r7"].fields["tau"]
    own = part(10, t, rng)
    own.robots["r0"].fields["msg_sent"] = np.zeros((30, 10))
    for p in (shifted, fewer, own):
        seen.clear()
        assert summaries([a, p], monkeypatch, alike=True) == \
            summaries([a, p], monkeypatch, alike=False)
        assert seen == [10]  # the first part alike, the second not


def test_a_16_robot_run_summarises_alike_as_robot_by_robot(tmp_path, monkeypatch):
    from fleet.recording import load as load_recording
    from fleet.recording.summary import compute_summary
    from fleet.sim.runner import run
    from tests.test_host_batch import sixteen

    sc = sixteen(0.3)
    run(sc, tmp_path, progress=False)
    rec = load_recording(tmp_path)
    seen = calls(monkeypatch)
    monkeypatch.setattr(summary_module, "ALIKE_FROM", 8)
    a = compute_summary(rec, 0.15)
    assert seen and set(seen) == {16}
    monkeypatch.setattr(summary_module, "ALIKE_FROM", 10**9)
    b = compute_summary(rec, 0.15)
    a.pop("wall_time_s", None), b.pop("wall_time_s", None)
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
