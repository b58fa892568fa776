"""One function runs a scenario in whichever time mode it names (fleet.runtime.launch): in
process and in lockstep it records the same run and ends it the same way, and ``fleet run``,
``fleet.run`` and a sweep's workers all start their runs through it."""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest

import fleet
from fleet import cli
from fleet.recording import differences
from fleet.recording import load as load_recording
from fleet.runtime import launch
from fleet.runtime.launch import LaunchError, LaunchResult, run_scenario
from fleet.scenario import load
from fleet.sim.outcomes import EXIT_DIVERGED, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK
from fleet.study.worker import run_task

ROOT = Path(__file__).resolve().parents[1]
TEST4 = ROOT / "scenarios" / "paper" / "test4.yaml"
SHORT = ["duration=0.3", "metrics.settle_time=0.1", "time.deadline=30"]  # none by accident
INPROCESS = [*SHORT, "time.mode=inprocess"]  # the scenario's own mode is lockstep
DIVERGING = ["robots.0.controller.gains.kv=1e9"]  # the guard stops it at its first tick


@pytest.mark.parametrize("sets, outcome, code", [
    ((), "finished", EXIT_OK),
    (DIVERGING, "diverged", EXIT_DIVERGED),
], ids=["finished", "diverged"])
def test_in_process_and_lockstep_runs_of_one_scenario_record_the_same_and_end_alike(
        tmp_path, sets, outcome, code):
    results = {}
    for mode in ("inprocess", "lockstep"):
        sc = load(TEST4, [*SHORT, *sets, f"time.mode={mode}"])
        results[mode] = run_scenario(sc, tmp_path / mode, progress=False)
    a, b = results["inprocess"], results["lockstep"]
    assert (a.outcome, a.exit_code, a.complete) == (b.outcome, b.exit_code, b.complete) == (
        outcome, code, outcome == "finished")
    assert a.summary["mode"] == "inprocess" and b.summary["mode"] == "lockstep"
    assert a.out_dir == tmp_path / "inprocess" and b.run_id  # a distributed run has an id
    rec_a, rec_b = load_recording(a.out_dir), load_recording(b.out_dir)
    assert differences(rec_a, rec_b) == []
    assert a.events == rec_a.events and b.events == rec_b.events


def test_robots_left_to_external_commands_are_refused_in_process_before_anything_runs(
        tmp_path):
    with pytest.raises(LaunchError, match="needs a distributed mode"):
        run_scenario(load(TEST4, INPROCESS), tmp_path / "run", external=["wmm"],
                     progress=False)
    assert not (tmp_path / "run").exists()


class StopAt:
    """A listener's side of an in-process run (the live view's pause and stop) that asks the
    run to stop at tick 100."""

    def __init__(self, world) -> None:
        pass

    def event(self, tick, t, kind, data) -> None:
        pass

    def poll(self, tick, faulted) -> str | None:
        return "stop" if tick == 100 else None

    def wait_resume(self) -> str:
        return "stop"


def test_an_in_process_run_with_listeners_takes_their_control_and_ends_stopped(
        monkeypatch, tmp_path):
    asked = []

    @contextlib.contextmanager
    def monitor(listened, scenario, run_id):  # the bus session the live view listens on
        asked.append((listened, run_id))
        yield StopAt if listened else None

    monkeypatch.setattr(launch, "monitor", monitor)
    sc = load(TEST4, INPROCESS)
    alone = run_scenario(sc, tmp_path / "alone", progress=False)
    watched = run_scenario(sc, tmp_path / "watched", progress=False, telemetry=True,
                           run_id="t1")
    assert asked == [(False, None), (True, "t1")]
    assert (alone.outcome, alone.exit_code, alone.complete) == ("finished", EXIT_OK, True)
    assert (watched.outcome, watched.exit_code, watched.complete, watched.run_id) == (
        "stopped", EXIT_FAILED, False, "t1")
    assert len(load_recording(watched.out_dir).robots["wmm"]) == 100  # ticks 0 to 99


class Spy:
    """``run_scenario`` that keeps what each call was given and then runs it (or returns
    ``canned``)."""

    def __init__(self, canned: LaunchResult | None = None) -> None:
        self.calls: list[tuple[str, dict]] = []
        self.canned = canned

    def __call__(self, scenario, out_dir, **kw) -> LaunchResult:
        self.calls.append((scenario.time.mode, kw))
        return self.canned or run_scenario(scenario, out_dir, **kw)


@pytest.fixture
def spy(monkeypatch):
    s = Spy()
    monkeypatch.setattr(launch, "run_scenario", s)
    # fleet run puts a run secret in the environment when there is none: this test's own
    monkeypatch.setenv("FLEET_SECRET", "launch-test-secret")
    return s


def test_fleet_run_goes_through_it(spy, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", str(TEST4), "--headless", "-q", "--mode", "inprocess", "--out", str(out)]
    assert cli.main([*args, *(x for s in SHORT for x in ("--set", s))]) == EXIT_OK
    assert [(mode, kw["telemetry"], kw["progress"]) for mode, kw in spy.calls] == [
        ("inprocess", False, False)]
    assert f"wrote {out}/" in capsys.readouterr().out


@pytest.mark.parametrize("summary, code, says", [
    ({"reason": "diverged at tick 3"}, EXIT_DIVERGED, "run diverged: diverged at tick 3; "),
    ({}, EXIT_INTERRUPTED, "run interrupted before it started; nothing recorded"),
], ids=["diverged", "not started"])
def test_fleet_run_exits_with_the_code_of_the_result_and_says_why(
        spy, tmp_path, capsys, summary, code, says):
    """Whatever the mode: the result carries the exit code (here a distributed scenario whose
    run is made up, so no process starts)."""
    outcome = "diverged" if code == EXIT_DIVERGED else "interrupted"
    spy.canned = LaunchResult(tmp_path, summary, outcome, code, False)
    args = ["run", str(TEST4), "--headless", "-q", "--mode", "lockstep", "--out", str(tmp_path)]
    assert cli.main(args) == code
    assert [mode for mode, _ in spy.calls] == ["lockstep"]
    assert says in capsys.readouterr().err


def test_the_python_api_goes_through_it(spy, tmp_path):
    out = fleet.run(TEST4, SHORT, out=tmp_path / "run")
    assert [(mode, kw["progress"]) for mode, kw in spy.calls] == [("inprocess", False)]
    assert out.complete and out.recording.complete


def test_a_sweep_worker_goes_through_it(spy, tmp_path):
    data = load(TEST4, INPROCESS).to_dict()
    row = run_task({"index": 0, "scenario": data, "out": str(tmp_path / "run"),
                    "keep": "all", "columns": ["ticks"]})
    assert [(mode, kw["progress"]) for mode, kw in spy.calls] == [("inprocess", False)]
    assert row["status"] == "ok" and row["ticks"] == 300
