"""Flags of the ``fleet`` command that no other test exercised (``python bench/options_audit.py``),
each checked so that a flag that is ignored or inverted fails here: ``fleet sweep
--retry-failed`` and ``--keep all`` on real runs; ``fleet export --rate`` on a committed
recording; and where the effect needs a network, a browser or a Ray cluster (``--zenoh-mode``,
``--timeout``, ``--kernel`` of ``fleet robot``, ``--backend``/``--address``, ``--runs``,
``viewer.port``), what the command hands to the code behind it, with that code replaced by a
recorder (the code itself has its own tests: the Ray backend in test_study.py, ``--runs``'s
selection in test_web_framing.py, Zenoh modes in test_bus.py)."""

from __future__ import annotations

import csv
import json
import textwrap
from pathlib import Path
from typing import Any

import pytest

from fleet.cli import main
from fleet.study import read_rows

ROOT = Path(__file__).resolve().parents[1]
EQUAL = ROOT / "scenarios" / "transport" / "strategies" / "equal_share.yaml"
TEST1 = ROOT / "scenarios" / "paper" / "test1.yaml"
FIXTURE = Path(__file__).resolve().parent / "fixtures" / "recording" / "columns"


class Called(BaseException):  # past the command's own "internal error" handler
    """Raised by a recorder in place of the code a command hands its arguments to."""


def recorder(seen: dict[str, Any], result: Any = None):
    def record(*args: Any, **kwargs: Any) -> Any:
        seen["args"], seen["kwargs"] = args, kwargs
        if result is Called:
            raise Called
        return result
    return record


# ------------------------------------------------------------------ fleet sweep
def diverging_sweep(tmp_path: Path) -> Path:
    spec = tmp_path / "div.yaml"
    spec.write_text(textwrap.dedent(f"""\
        name: div
        scenarios: [{EQUAL}]
        set: [duration=0.3, metrics.settle_time=0.1, recording.scene_rate=0]
        grid:
          payload.mass: [12.0, 0.01]   # a 10 g payload: the coupling blows up
        metrics: [internal_force_rms]
        """))
    return spec


def test_sweep_retry_failed_runs_again_only_the_rows_not_ok(tmp_path):
    spec, out = diverging_sweep(tmp_path), tmp_path / "out"
    jsonl = out / "results.jsonl"
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "0", "-q"]) == 0
    assert [r["status"] for r in read_rows(out)] == ["ok", "diverged"]
    assert len(jsonl.read_text().splitlines()) == 2
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "0", "-q"]) == 0
    assert len(jsonl.read_text().splitlines()) == 2  # without the flag: nothing runs again
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "0", "-q",
                 "--retry-failed"]) == 0
    lines = jsonl.read_text().splitlines()
    assert len(lines) == 3 and '"diverged"' in lines[-1]  # the diverged run alone, again
    # one row per run: the new one in the old one's place (the table and the report read them)
    rows = read_rows(out)
    assert [r["status"] for r in rows] == ["ok", "diverged"]
    assert rows[1]["wall_time_s"] == json.loads(lines[-1])["wall_time_s"]
    with (out / "results.csv").open() as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["ok", "diverged"]


def test_sweep_keep_all_keeps_each_run_s_recording(tmp_path):
    spec = diverging_sweep(tmp_path)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "all"), "--jobs", "0", "-q",
                 "--keep", "all"]) == 0
    assert main(["sweep", str(spec), "--out", str(tmp_path / "some"), "--jobs", "0",
                 "-q"]) == 0
    for r in read_rows(tmp_path / "all"):
        assert (tmp_path / "all" / r["run"] / "recording.mcap").is_file()
        assert (tmp_path / "all" / r["run"] / "summary.json").is_file()
    for r in read_rows(tmp_path / "some"):  # the default: summary and scenario only
        assert not (tmp_path / "some" / r["run"] / "recording.mcap").exists()
        assert (tmp_path / "some" / r["run"] / "summary.json").is_file()


def test_sweep_backend_and_address_reach_the_sweep(tmp_path, monkeypatch):
    import fleet.study

    seen: dict[str, Any] = {}
    monkeypatch.setattr(fleet.study, "run_sweep", recorder(seen, []))
    spec = diverging_sweep(tmp_path)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--backend", "ray",
                 "--address", "ray://127.0.0.1:10001", "--jobs", "3", "-q"]) == 0
    kw = seen["kwargs"]
    assert (kw["backend"], kw["address"], kw["jobs"]) == ("ray", "ray://127.0.0.1:10001", 3)
    assert (kw["keep"], kw["retry_failed"], kw["progress"]) == ("summary", False, False)
    main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--keep", "all", "--retry-failed"])
    kw = seen["kwargs"]
    assert (kw["backend"], kw["address"], kw["jobs"]) == ("local", None, 1)
    assert (kw["keep"], kw["retry_failed"], kw["progress"]) == ("all", True, True)


# ------------------------------------------------------------------ fleet export, view
def test_export_rate_keeps_one_row_per_period(tmp_path):
    """The committed recording has ticks every 1 ms from 0 to 49 ms: at 100 Hz the rows of 0,
    10, 20, 30 and 40 ms."""
    def times(out: Path) -> list[float]:
        with (out / "robot_wmm.csv").open() as f:
            rows = list(csv.DictReader(f))
        key = next(k for k in rows[0] if k.startswith("t"))
        return [float(r[key]) for r in rows]

    assert main(["export", str(FIXTURE), "--out", str(tmp_path / "every")]) == 0
    assert main(["export", str(FIXTURE), "--rate", "100", "--out", str(tmp_path / "rate")]) == 0
    assert times(tmp_path / "every") == pytest.approx([k * 0.001 for k in range(50)], abs=1e-12)
    assert times(tmp_path / "rate") == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04], abs=1e-12)


def test_view_runs_and_layout_reach_the_view(monkeypatch):
    import web.compare

    seen: dict[str, Any] = {}
    monkeypatch.setattr(web.compare, "main", recorder(seen, 0))
    assert main(["view", str(FIXTURE), "--runs", "0,kf=10", "--layout", "grid"]) == 0
    assert seen["kwargs"]["runs"] == ["0", "kf=10"] and seen["kwargs"]["layout"] == "grid"
    assert main(["view", str(FIXTURE)]) == 0
    assert seen["kwargs"]["runs"] == [] and seen["kwargs"]["layout"] == "overlay"


# ------------------------------------------------------------------ zenoh, kernel, ports
class FakeBus:
    """A bus whose publisher finds no world: records the endpoints and the wait."""

    made: list[Any] = []
    waited: list[float] = []

    def __init__(self, endpoints: Any) -> None:
        FakeBus.made.append(endpoints)

    def publisher(self, key: str) -> FakeBus:
        return self

    def wait_matching(self, timeout: float) -> bool:
        FakeBus.waited.append(timeout)
        return False

    def close(self) -> None:
        pass


def test_control_zenoh_mode_and_timeout_reach_the_session(monkeypatch):
    import fleet.runtime.bus

    FakeBus.made, FakeBus.waited = [], []
    monkeypatch.setattr(fleet.runtime.bus, "ZenohBus", FakeBus)
    base = ["control", "run1", "stop", "--connect", "tcp/127.0.0.1:7447"]
    assert main([*base, "--zenoh-mode", "client", "--timeout", "2.5"]) == 2  # no world
    assert main(base) == 2
    assert [e.mode for e in FakeBus.made] == ["client", "peer"]
    assert FakeBus.waited == [2.5, 10.0]


def test_run_zenoh_mode_and_the_scenario_s_viewer_port_reach_the_run(tmp_path, monkeypatch):
    import fleet.runtime.launch
    import fleet.runtime.view_process

    monkeypatch.setenv("FLEET_SECRET", "0" * 32)  # fleet run would put a new one in os.environ
    seen: dict[str, Any] = {}
    monkeypatch.setattr(fleet.runtime.launch, "run_scenario", recorder(seen, Called))
    with pytest.raises(Called):
        main(["run", str(TEST1), "--headless", "--out", str(tmp_path / "o"), "--zenoh-mode",
              "client", "--connect", "tcp/127.0.0.1:7447"])
    assert seen["args"][0].zenoh.mode == "client"
    with pytest.raises(Called):
        main(["run", str(TEST1), "--headless", "--out", str(tmp_path / "o")])
    assert seen["args"][0].zenoh.mode == "peer"
    # the live view's port: the scenario's viewer.port, unless --port
    view: dict[str, Any] = {}
    monkeypatch.setattr(fleet.runtime.view_process, "start", recorder(view, Called))
    for argv, port in ((["--set", "viewer.port=8123"], 8123),
                       (["--set", "viewer.port=8123", "--port", "8124"], 8124)):
        with pytest.raises(Called):
            main(["run", str(TEST1), "--out", str(tmp_path / "o"), *argv])
        assert view["args"][2] == port


def test_robot_kernel_and_zenoh_mode_reach_the_controller(monkeypatch):
    import os

    import fleet.runtime.proc
    import fleet.runtime.robot_process
    from robot.kernel import ENV

    seen: dict[str, Any] = {}

    def controller(cfg: Any) -> int:
        seen["cfg"], seen["kernel"] = cfg, os.environ.get(ENV)
        return 0

    monkeypatch.setattr(fleet.runtime.robot_process, "main", controller)
    monkeypatch.setattr(fleet.runtime.proc, "stop_on_sigterm", lambda: None)
    monkeypatch.setenv(ENV, "c")
    base = ["robot", str(TEST1), "--name", "wmm", "--run-id", "run1", "--connect",
            "tcp/127.0.0.1:7447"]
    assert main([*base, "--kernel", "python", "--zenoh-mode", "client"]) == 0
    assert seen["kernel"] == "python" and seen["cfg"].endpoints.mode == "client"
    monkeypatch.setenv(ENV, "python")
    assert main([*base, "--kernel", "c"]) == 0
    assert seen["kernel"] == "c" and seen["cfg"].endpoints.mode == "peer"
