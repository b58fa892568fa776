"""Studies (fleet.study, ``fleet sweep``): a sweep of strategies x grasp errors x seeds gives
one row per run with its parameters and metrics, is resumable, survives a diverging run, gives
the same table on Ray as on local workers, and override paths with * and robot names resolve
to the same scenarios as the indexed form."""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import fleet
from fleet.cli import main
from fleet.output.compare import compare, format_csv, format_json
from fleet.scenario import ScenarioError, load
from fleet.study import SweepError, load_sweep, read_rows, run_sweep
from fleet.study.metrics import columns, extract
from fleet.study.sweep import metric_columns
from tests.ray_private import private_ray

ROOT = Path(__file__).resolve().parents[1]
STRAT = ROOT / "scenarios" / "transport" / "strategies"
EQUAL = STRAT / "equal_share.yaml"
SHORT = "duration: 0.6\nmetrics.settle_time: 0.3"
METRICS = ["internal_force_rms", "max(robots.*.force_error_rms)", "robots.*.load_share_mean"]


def sweep_file(tmp_path: Path, extra: str = "", seeds: int = 2, name: str = "grasp") -> Path:
    """2 strategies x 3 grasp errors (the rear robot believes its anchor is off by it), with
    sensor noise so that the seeds matter."""
    text = textwrap.dedent(f"""\
        name: {name}
        scenarios: [{EQUAL}]
        set: [duration=0.6, metrics.settle_time=0.3, "robots.rear.anchor_belief=[-0.7, 0.0]",
              "robots.*.sensors=[{{kind: wrist_noise, std: [0.5, 0.5]}}]"]
        grid:
          robots.*.strategy.kind: [equal_share, motion]
          grasp_error: {{path: robots.rear.anchor_belief.0, relative: true,
                        values: [0.0, 0.005, 0.01]}}
        seeds: {seeds}
        metrics: {json.dumps(METRICS)}
        """) + extra
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The 12-run sweep on two local workers."""
    tmp = tmp_path_factory.mktemp("sweep")
    spec = sweep_file(tmp)
    rows = run_sweep(load_sweep(spec), tmp / "out", jobs=2, progress=False)
    return spec, tmp / "out", rows


def test_a_sweep_gives_one_row_per_run_with_its_parameters_and_metrics(local):
    spec, out, rows = local
    assert len(rows) == 12 and all(r["status"] == "ok" for r in rows)
    assert {(r["robots.*.strategy.kind"], r["grasp_error"], r["seed"]) for r in rows} == {
        (k, g, s) for k in ("equal_share", "motion") for g in (0.0, 0.005, 0.01)
        for s in (0, 1)}
    with (out / "results.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == 12
    cols = set(table[0])
    assert {"point", "seed", "robots.*.strategy.kind", "grasp_error", "internal_force_rms",
            "max(robots.*.force_error_rms)", "robots.rear.load_share_mean",
            "robots.front.load_share_mean", "status", "error", "wall_time_s", "digest"} <= cols
    import pandas as pd

    frame = pd.read_parquet(out / "results.parquet")
    assert len(frame) == 12 and list(frame.columns) == list(table[0])
    # each row's metrics are those of its own run's summary
    for r in rows:
        summary = json.loads((out / r["run"] / "summary.json").read_text())
        assert r["internal_force_rms"] == summary["internal_force_rms"]
        assert r["max(robots.*.force_error_rms)"] == max(
            v["force_error_rms"] for v in summary["robots"].values())
        scenario = load(out / r["run"] / "scenario.yaml")
        assert scenario.seed == r["seed"]
        assert {x.strategy.kind for x in scenario.robots} == {r["robots.*.strategy.kind"]}
        assert scenario.robot("rear").anchor_belief[0] == pytest.approx(-0.7 + r["grasp_error"])
        assert not (out / r["run"] / "recording.mcap").exists()  # --keep summary
    # the physics: a grasp error squeezes the payload; equal_share adapts, motion does not
    by = {(r["robots.*.strategy.kind"], r["grasp_error"], r["seed"]): r for r in rows}
    for s in (0, 1):
        assert by["motion", 0.01, s]["internal_force_rms"] > 3 * by[
            "equal_share", 0.01, s]["internal_force_rms"]
    # other seeds, other noise: the same point differs between seeds
    assert by["motion", 0.0, 0]["internal_force_rms"] != by["motion", 0.0, 1]["internal_force_rms"]


def test_a_sweep_run_again_runs_nothing_and_adds_only_new_seeds(local, tmp_path, capsys):
    spec, out, rows = local
    before = (out / "results.jsonl").read_text()
    capsys.readouterr()
    again = run_sweep(load_sweep(spec), out, jobs=2, progress=True)
    assert (out / "results.jsonl").read_text() == before  # nothing ran
    assert again == rows
    # and it says so
    err = capsys.readouterr().err
    assert "skipping 12 of 12 runs done before" in err and "nothing left to run" in err, err
    more = sweep_file(spec.parent, seeds=3, name="grasp3")
    grown = run_sweep(load_sweep(more), out, jobs=0, progress=True)
    err = capsys.readouterr().err
    assert "skipping 12 of 18 runs done before" in err and "running the other 6" in err, err
    assert len(grown) == 18
    assert len((out / "results.jsonl").read_text().splitlines()) == 18  # 6 new runs only
    assert [r for r in grown if r["seed"] < 2] == rows


def test_a_diverging_run_is_a_row_that_says_why_and_the_sweep_finishes(tmp_path):
    spec = tmp_path / "div.yaml"
    spec.write_text(textwrap.dedent(f"""\
        name: div
        scenarios: [{EQUAL}]
        set: [duration=0.4, metrics.settle_time=0.2]
        grid:
          payload.mass: [12.0, 0.01, 6.0]   # a 10 g payload: the coupling blows up
        metrics: [internal_force_rms]
        """))
    rc = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--jobs", "1", "-q"])
    assert rc == 0
    rows = read_rows(tmp_path / "out")
    assert [r["payload.mass"] for r in rows] == [12.0, 0.01, 6.0]
    # the world's guard stops the run: a row that says which robot and quantity diverged
    assert [r["status"] for r in rows] == ["ok", "diverged", "ok"]
    said = re.match(r"diverged: (\w+) of (\w+) not finite or beyond bounds at tick \d+",
                    rows[1]["error"])
    assert said is not None, rows[1]["error"]
    assert said[1] in ("tau", "q", "zd", "F_pin") and said[2] in ("rear", "front")
    assert rows[0]["internal_force_rms"] is not None


def test_every_resolved_scenario_is_validated_before_the_first_run(tmp_path, capsys):
    spec = tmp_path / "bad.yaml"
    spec.write_text(textwrap.dedent(f"""\
        name: bad
        scenarios: [{EQUAL}]
        grid:
          robots.*.controller.gains.kf: [1.0, -2.0]
        """))
    with pytest.raises(SweepError) as e:
        load_sweep(spec)
    msg = str(e.value)
    assert str(spec) in msg and "point 1" in msg and "robots[0].controller.gains.kf" in msg
    assert "must be >= 0" in msg
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists()  # nothing ran
    assert "point 1" in capsys.readouterr().err
    spec.write_text(f"name: bad\nscenarios: [{EQUAL}]\ngrid: {{robots.rea.anchor: [[0, 0]]}}\n")
    with pytest.raises(SweepError, match="no item named 'rea'.*did you mean 'rear'"):
        load_sweep(spec)
    spec.write_text(f"name: bad\nscenarios: [{EQUAL}]\ngird: {{}}\n")
    with pytest.raises(SweepError, match="gird"):
        load_sweep(spec)


def test_random_parameters_are_drawn_per_seed_the_same_for_every_point(tmp_path):
    spec = sweep_file(tmp_path, "random:\n  payload.mass: {normal: {mean: 10.0, std: 0.5}}\n"
                      "  robots.front.anchor_belief: {uniform: {low: [0.69, -0.01], "
                      "high: [0.71, 0.01]}}\n", seeds=3)
    sw = load_sweep(spec)
    import numpy as np

    for r in sw.runs:
        rng = np.random.default_rng([0, r.seed])
        assert r.params["payload.mass"] == rng.normal(10.0, 0.5)
        assert r.params["robots.front.anchor_belief"] == list(rng.uniform([0.69, -0.01],
                                                                          [0.71, 0.01]))
        assert r.scenario["payload"]["mass"] == r.params["payload.mass"]
    masses = {r.seed: r.params["payload.mass"] for r in sw.runs}
    assert len(set(masses.values())) == 3


ray_tmp = pytest.fixture(private_ray, name="ray_tmp")


def test_ray_gives_the_same_table_as_local_workers(local, tmp_path, ray_tmp):
    """On a private local Ray instance (its own temporary folder, whatever another left in
    Ray's default one); tests/test_ray.py has the clusters."""
    spec, _, rows = local
    got = run_sweep(load_sweep(spec), tmp_path / "ray", backend="ray", jobs=2, progress=False)
    keys = [c for c in metric_columns(load_sweep(spec)) if c in rows[0]]

    def table(rs):
        return [(r["point"], r["seed"], r["status"], r["digest"], *[r[k] for k in keys])
                for r in rs]

    assert table(got) == table(rows)  # bit for bit in the metrics
    import ray

    assert not ray.is_initialized()  # the local instance was stopped


def test_override_paths_with_star_and_names_resolve_to_the_indexed_form():
    star = load(EQUAL, ["robots.*.controller.gains.kf=3", "robots.rear.anchor_belief=[-0.69, 0]",
                        "robots[*].pin.damping=80", "robots.front.strategy.kind=motion"])
    indexed = load(EQUAL, ["robots.0.controller.gains.kf=3", "robots.1.controller.gains.kf=3",
                           "robots.0.anchor_belief=[-0.69, 0]", "robots.0.pin.damping=80",
                           "robots.1.pin.damping=80", "robots.1.strategy.kind=motion"])
    assert star.to_dict() == indexed.to_dict()
    assert [r.name for r in star.robots] == ["rear", "front"]
    with pytest.raises(ScenarioError, match=r"robots\[1\].controller.gains.kf.*set by override "
                       r"'robots.\*.controller.gains.kf=-1'"):
        load(EQUAL, ["robots.*.controller.gains.kf=-1"])


def test_fleet_run_and_compare_take_the_same_override_paths(tmp_path, capsys):
    assert main(["run", str(EQUAL), "--headless", "-q", "--mode", "inprocess", "--out",
                 str(tmp_path / "run"), "--set", "duration=0.3", "--set",
                 "metrics.settle_time=0.1", "--set", "robots.*.strategy.kind=motion"]) == 0
    sc = load(tmp_path / "run" / "scenario.yaml")
    assert [r.strategy.kind for r in sc.robots] == ["motion", "motion"]
    sets = ["duration=0.5", "metrics.settle_time=0.2", "robots.rear.anchor_belief=[-0.69,0.0]"]
    rows = compare([EQUAL, STRAT / "motion.yaml"], tmp_path / "cmp", sets)
    capsys.readouterr()
    args = ["compare", str(EQUAL), str(STRAT / "motion.yaml"), "--out", str(tmp_path / "cmp")]
    assert main([*args, *[x for s in sets for x in ("--set", s)], "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got == json.loads(format_json(rows))
    assert [g["internal_force_rms_settled"] for g in got] == [
        r["internal_force_rms_settled"] for r in rows]
    assert main([*args, *[x for s in sets for x in ("--set", s)], "--csv"]) == 0
    text = capsys.readouterr().out
    assert text.strip() == format_csv(rows)
    table = list(csv.DictReader(text.splitlines()))
    assert float(table[0]["load_share_mean_settled.rear"]) == rows[0]["load_share_mean_settled"][0]
    assert (float(table[1]["force_error_rms_settled.front"])
            == rows[1]["force_error_rms_settled"][1])


def test_metrics_are_paths_into_the_summary():
    summary = {"internal_force_rms": 2.5, "robots": {"a": {"f": 1.0, "tau": [1, 5]},
                                                     "b": {"f": 3.0, "tau": [2, None]}}}
    cols = columns(["internal_force_rms", "robots.*.f", "max(robots.*.f)", "mean(robots.*.f)",
                    "robots.a.tau.1"], ["a", "b"])
    assert cols == ["internal_force_rms", "robots.a.f", "robots.b.f", "max(robots.*.f)",
                    "mean(robots.*.f)", "robots.a.tau.1"]
    assert [extract(summary, c) for c in cols] == [2.5, 1.0, 3.0, 3.0, 2.0, 5.0]
    assert extract(summary, "max(robots.*.tau.1)") is None  # b's is not finite
    assert extract(summary, "payload.position_error_max") is None
    with pytest.raises(ValueError, match="needs a \\*"):
        columns(["max(internal_force_rms)"], [])


def test_sweep_report_draws_a_metric_against_a_parameter_per_strategy(local, tmp_path, capsys):
    _, out, _ = local
    rows = read_rows(out)  # every run in the folder (another test may have added seeds)
    assert main(["sweep", "report", str(out)]) == 0
    text = capsys.readouterr().out
    figure = out / "report" / "internal_force_rms-vs-grasp_error.png"
    assert figure.exists() and figure.stat().st_size > 10_000
    assert f"figure {figure}" in text
    head, *body = [line for line in (out / "report" / "summary.md").read_text().splitlines()
                   if line.startswith("|") and not line.startswith("|---")]
    assert len(body) == 6  # 2 strategies x 3 grasp errors, the seeds pooled
    seeds = len({r["seed"] for r in rows})
    assert "runs" in head and "internal_force_rms mean" in head
    motion = [r["internal_force_rms"] for r in rows
              if r["robots.*.strategy.kind"] == "motion" and r["grasp_error"] == 0.01]
    import numpy as np

    line = next(b for b in body if b.startswith("| motion | 0.01 |"))
    assert line.startswith(f"| motion | 0.01 | {seeds} |") and len(motion) == seeds
    assert f"{np.mean(motion):.4g}" in line
    assert main(["sweep", "report", str(out), "--metric", "nope"]) == 2


def test_the_python_api_runs_a_scenario_and_a_sweep(local, tmp_path):
    out = fleet.run(EQUAL, overrides=["duration=0.3", "metrics.settle_time=0.1"],
                    out=tmp_path / "one")
    assert out.complete and out.summary["mode"] == "inprocess"
    assert out.recording.robots["rear"].tau.shape == (300, 4)
    spec, folder, rows = local
    table = fleet.sweep(spec, out=folder, jobs=2)
    assert len(table) == 12 and list(table["internal_force_rms"]) == [
        r["internal_force_rms"] for r in rows]


def test_importing_fleet_is_cheap():
    code = ("import sys, fleet; heavy = [m for m in ('numpy', 'pydantic', 'pymunk', "
            "'fleet.sim', 'fleet.study') if m in sys.modules]; print(heavy)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       timeout=60, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stderr


def test_the_readme_example_runs(tmp_path):
    """The README's Python API example, as a user pastes it at the top of the project (here a
    copy of it, the worked sweep shortened)."""
    text = (ROOT / "README.md").read_text()
    start = text.index("```python\nimport fleet\n")
    code = text[start + len("```python\n"): text.index("```", start + 10)]
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    (tmp_path / "docs" / "studies").mkdir(parents=True)
    spec = (ROOT / "docs" / "studies" / "grasp.yaml").read_text()
    short = spec.replace("duration=6", "duration=0.4").replace("settle_time=3", "settle_time=0.2")
    assert short != spec
    (tmp_path / "docs" / "studies" / "grasp.yaml").write_text(short.replace("seeds: 3",
                                                                          "seeds: 1"))
    long = '"duration=4", "metrics.settle_time=2"'
    assert long in code
    code = code.replace(long, '"duration=0.3", "metrics.settle_time=0.1"')
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       cwd=tmp_path, timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 0, r.stderr
    assert "internal force rms" in r.stdout and "motion" in r.stdout
    assert len(read_rows(tmp_path / "runs" / "grasp")) == 10


def test_a_report_of_several_scenarios_draws_one_line_each_for_a_part_of_the_runs(tmp_path,
                                                                                   capsys):
    """A sweep of two scenarios over loss and latency: ``file`` is a parameter (a scenario by
    its file's name), ``--where`` draws a part of the runs (the table keeps all of them)."""
    import yaml

    from fleet.cli import main as cli
    from fleet.study.report import _groups, _where, parameters_and_metrics

    rows = [{"point": i, "seed": 0, "file": f"../s/{f}.yaml", "comms.latency": lat,
             "comms.loss": loss, "err": base + loss + 10 * lat, "status": "ok"}
            for i, (f, base, lat, loss) in enumerate(
                (f, b, lat, loss) for f, b in (("a", 0.0), ("b", 1.0))
                for lat in (0.0, 0.1) for loss in (0.0, 0.5))]
    sweep = {"grid": {"comms.latency": [0.0, 0.1], "comms.loss": [0.0, 0.5]}}
    params, metrics = parameters_and_metrics(rows, sweep)
    assert params == ["file", "comms.latency", "comms.loss"] and metrics == ["err"]
    part = _where(rows, params, ["comms.latency=0.1"], tmp_path)
    assert {r["comms.latency"] for r in part} == {0.1} and len(part) == 4
    assert len(_where(rows, params, ["file=b"], tmp_path)) == 4
    groups = _groups(part, "comms.loss", "file", "err")
    assert groups == {"a": {0.0: [1.0], 0.5: [1.5]}, "b": {0.0: [2.0], 0.5: [2.5]}}
    with pytest.raises(ValueError, match="comms.latency takes 0.0, 0.1"):
        _where(rows, params, ["comms.latency=7"], tmp_path)
    with pytest.raises(ValueError, match="PARAM one of file, comms.latency, comms.loss"):
        _where(rows, params, ["nothing=1"], tmp_path)
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(sweep))
    assert cli(["sweep", "report", str(tmp_path), "--x", "comms.loss", "--by", "file",
                "--where", "comms.latency=0.0"]) == 0
    assert (tmp_path / "report" / "err-vs-comms.loss-comms.latency_0.0.png").exists()
    table = (tmp_path / "report" / "summary.md").read_text()
    assert table.count("../s/") == 8  # every run's combination, the part or not


def test_a_report_draws_a_vector_parameter_and_its_axes_carry_units(tmp_path):
    """A sweep over an anchor (a vector): one figure, each anchor a place on the x axis in
    the order of its components; the units of the axes come from the scenario schema (the
    key a parameter sets, through its ``path``) and the metric's name."""
    import yaml

    from fleet.study.report import (
        _groups,
        default_figures,
        metric_unit,
        parameter_unit,
        parameters_and_metrics,
        write_report,
    )

    anchors = [[-0.68, 0.0], [-0.7, 0.0], [-0.69, 0.0]]
    rows = [{"point": i, "seed": s, "robots.rear.anchor": a, "internal_force_rms": 1.0 + i + s,
             "status": "ok"} for i, a in enumerate(anchors) for s in (0, 1)]
    sweep = {"grid": {"robots.rear.anchor": anchors,
                      "grasp_error": {"path": "robots.rear.anchor_belief.0", "values": [0]}}}
    params, metrics = parameters_and_metrics(rows, sweep)
    assert default_figures(rows, params, metrics) == [
        ("internal_force_rms", "robots.rear.anchor", None)]
    # ranked by their components: -0.7 first
    assert _groups(rows, "robots.rear.anchor", None, "internal_force_rms") == {
        "internal_force_rms": {0.0: [2.0, 3.0], 1.0: [3.0, 4.0], 2.0: [1.0, 2.0]}}
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(sweep))
    paths, _, _ = write_report(tmp_path)
    assert [p.name for p in paths] == ["internal_force_rms-vs-robots.rear.anchor.png"]
    # units: the schema's words for the keys, SI from the metrics' names
    assert parameter_unit("robots.rear.anchor", sweep) == "m"
    assert parameter_unit("grasp_error", sweep) == "m"  # by its path
    assert parameter_unit("comms.latency") == "s" and parameter_unit("payload.mass") == "kg"
    assert parameter_unit("comms.loss") == "-"
    assert parameter_unit("robots.*.strategy.kind") is None
    assert [metric_unit(m) for m in ("internal_force_rms", "payload.heading_error_max",
                                     "max(robots.*.ee_error_rms)", "robots.rear.tau_max.2",
                                     "robots.rear.load_share_mean")] == [
        "N", "rad", "m", "N m", "-"]
