"""The summary a run computes while it records (fleet.recording.live.LiveSummary, fed by the
recorder) equals, bit for bit, the summary of its loaded recording, in every time mode and on
every path of the loop (the batched tick, the general one, an actuation delay, a channel,
faults, the row layout, a sparse recording, parts and chunks cut mid-tick), and the end of the
run reads nothing back."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import fleet.recording.live as live
import fleet.recording.summary as summary_mod
from fleet.recording import load
from fleet.recording.summary import SUMMARY_FILE, _finite, compute_summary
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run
from tests.test_runtime import Misbehaving, run_memory

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "scenarios" / "multi" / "three_lines.yaml"  # 3 robots, no payload
TRIANGLE = ROOT / "scenarios" / "transport" / "triangle_arc.yaml"  # 3 robots and a payload
PASSIVE = ROOT / "scenarios" / "transport" / "passive_disc.yaml"  # a payload, no robot
SHORT = ["duration=0.4", "metrics.settle_time=0.15", "time.deadline=30"]


@pytest.fixture
def no_reread(monkeypatch):
    """The end of a run may not read its recording back for the summary."""
    def refuse(*_a, **_k):
        raise AssertionError("the summary was computed by reading the recording back")

    monkeypatch.setattr(summary_mod, "stream_summary", refuse)


def plain(s: dict) -> dict:
    return json.loads(json.dumps(_finite(s)))


def same_as_loaded(folder: Path, settle: float) -> dict:
    """summary.json's metrics are those of the loaded recording; returns the latter."""
    written = json.loads((folder / SUMMARY_FILE).read_text())
    rec = load(folder)
    whole = plain(compute_summary(rec, settle))
    assert {k: written[k] for k in whole} == whole
    assert written["complete"] == rec.complete
    return whole


CASES = {
    "batched": (THREE, []),
    "transport": (TRIANGLE, []),
    "delay": (TRIANGLE, ["time.actuation_delay=1"]),
    "channel": (THREE, ["channel.sensors.latency=2", "channel.commands.loss=0.1"]),
    "rows": (TRIANGLE, ["recording.layout=rows"]),
    "sparse": (THREE, ["recording.every=3"]),
    "passive": (PASSIVE, []),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("part_bytes", [None, 3000])  # one part, or many cut mid-chunk
def test_in_process_the_live_summary_is_the_loaded_recordings(tmp_path, no_reread,
                                                              monkeypatch, case, part_bytes):
    path, sets = CASES[case]
    if part_bytes is not None:
        monkeypatch.setattr(live, "PART_BYTES", part_bytes)
    sc = load_scenario(path, [*SHORT, *sets])
    res = run(sc, tmp_path, progress=False)
    assert res.complete
    whole = same_as_loaded(tmp_path, sc.metrics.settle_time)
    assert res.events == load(tmp_path).events
    if case == "transport":
        assert whole["internal_force_rms"] is not None
    if case == "channel":
        assert any(r.get("command_lost") for r in whole["robots"].values())


def test_the_general_path_and_small_chunks_split_mid_tick(tmp_path, no_reread, monkeypatch):
    import fleet.sim.scene_setup as scene_setup

    options = scene_setup.recorder_options
    monkeypatch.setattr(scene_setup, "recorder_options", lambda sc: {
        **options(sc), "chunk_interval": 0.03, "chunk_size": 5000})
    monkeypatch.setattr(live, "PART_BYTES", 7000)
    sc = load_scenario(TRIANGLE, SHORT)
    assert run(sc, tmp_path, progress=False, batched=False).complete
    same_as_loaded(tmp_path, sc.metrics.settle_time)


def test_a_faulted_and_a_stopped_run(tmp_path, no_reread):
    from fleet.sim.loop import InProcessLink, WorldLoop, finish_run
    from fleet.sim.runner import build_nodes
    from fleet.sim.world import World

    for name, extra in (("hold", []), ("stop", ["faults.on_fault=stop"])):
        sc = load_scenario(THREE, [*SHORT, *extra])
        nodes = build_nodes(sc)
        first = sc.robots[0].name

        def fail():
            raise ValueError("boom")

        nodes[first] = Misbehaving(nodes[first], sc.time.control_period, 120, fail)
        world = World(sc)
        out = tmp_path / name
        with world.open_recorder(out) as rec:
            outcome = WorldLoop(world, rec, InProcessLink(nodes), sc).run()
        finish_run(out, sc, "inprocess", 1.0, outcome == "finished", live=rec.sink)
        whole = same_as_loaded(out, sc.metrics.settle_time)
        assert whole["faults"] and whole["robots"][first]["fault"]["kind"] == "error"
        assert whole["complete"] == (name == "hold")


@pytest.mark.parametrize("mode, sets", [("lockstep", []), ("lockstep", ["time.actuation_delay=1"]),
                                        ("realtime", ["time.deadline=30"])])
def test_the_world_process_summarises_what_it_recorded(tmp_path, no_reread, monkeypatch, mode,
                                                       sets):
    monkeypatch.setattr(live, "PART_BYTES", 5000)
    sc = load_scenario(TRIANGLE, [*SHORT, *sets])
    rc, codes, _ = run_memory(sc, tmp_path, mode=mode)
    assert rc == 0 and set(codes.values()) == {0}
    same_as_loaded(tmp_path, sc.metrics.settle_time)


def test_a_recorder_that_could_not_close_leaves_the_summary_to_the_file(tmp_path):
    """No footer written: the live summary is not closed, and finish_run reads the file."""
    sink = live.LiveSummary(0.1)
    assert not sink.closed
    with pytest.raises(RuntimeError, match="still open"):
        sink.result()


def test_the_exact_sums_folded_exponents_stay_exact_at_their_limits():
    """Many values with the largest mantissas, both signs, on exponents that straddle the
    fold's windows of payload.running._FOLD bins: still math.fsum of them all."""
    import math

    import numpy as np

    from payload.running import _FOLD, ExactSum

    rng = np.random.default_rng(11)
    mant = (2.0**53 - 1) * rng.choice([-1.0, 1.0], 200_000)
    x = np.ldexp(mant, rng.integers(-60, -60 + 3 * _FOLD, len(mant)))
    s = ExactSum()
    s.add(x)
    assert s.value() == math.fsum(x.tolist())
