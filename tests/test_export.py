"""Tables of a recorded run (``fleet export``, ``to_frame``): one row per tick or per sample,
the recording's exact values, units in the column names."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np
import pytest

from fleet.cli import main
from fleet.recording import load
from fleet.recording.export import ExportError, columns, export, sample_rows
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run

ROOT = Path(__file__).resolve().parents[1]
BEAM = ROOT / "scenarios/transport/beam_line.yaml"


@pytest.fixture(scope="module")
def beam(tmp_path_factory):
    d = tmp_path_factory.mktemp("beam")
    sc = load_scenario(BEAM, ["duration=0.6", "metrics.settle_time=0.2",
                              "recording.scene_rate=0"])
    run(sc, d, progress=False)
    return d


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(v) for v in r] for r in rows[1:]])


def test_csv_has_one_row_per_tick_and_the_recorded_values(beam, tmp_path):
    rec = load(beam)
    assert main(["export", str(beam), "--out", str(tmp_path)]) == 0
    for name, tr in rec.robots.items():
        header, data = read_csv(tmp_path / f"robot_{name}.csv")
        assert len(data) == len(tr) == 600
        assert header[:3] == ["t[s]", "q.x_c[m]", "q.y_c[m]"]
        assert "tau.R[N m]" in header and "F_pin.y[N]" in header
        assert data[:, 0].tobytes() == tr.t.tobytes()
        q = data[:, 1:8]
        assert q.tobytes() == tr.q.tobytes()  # repr of a float reads back exactly
        assert data[:, header.index("tau.2[N m]")].tobytes() == tr.tau[:, 3].copy().tobytes()
    header, data = read_csv(tmp_path / "payload.csv")
    pay = rec.tracks["payload"]
    assert header.index("anchors.left_x[m]") > 0 and "pose.theta[rad]" in header
    col = header.index("anchors.right_y[m]")
    assert data[:, col].tobytes() == pay.anchors[:, 3].copy().tobytes()


def test_rate_keeps_the_first_tick_on_or_after_each_sample_time(beam, tmp_path):
    rec = load(beam)
    files = export(beam, tmp_path, "csv", rate=50.0)
    assert [f.name for f in files] == ["robot_left.csv", "robot_right.csv", "payload.csv"]
    _, data = read_csv(tmp_path / "robot_left.csv")
    tr = rec.robots["left"]
    assert len(data) == 30  # 0, 0.02, ..., 0.58 s
    idx = [int(np.searchsorted(tr.t, k / 50.0 - 1e-9)) for k in range(30)]
    assert data[:, 0].tobytes() == tr.t[idx].tobytes()
    assert data[:, 1:8].tobytes() == tr.q[idx].tobytes()
    assert sample_rows(tr.t, None).tolist() == list(range(600))
    with pytest.raises(ValueError, match="rate"):
        sample_rows(tr.t, 0.0)


def test_parquet_and_to_frame_hold_the_same_columns(beam, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    rec = load(beam)
    export(beam, tmp_path, "parquet", rate=100.0)
    table = pq.read_table(tmp_path / "robot_right.parquet")
    want = columns(rec.robots["right"], rec.wall_names, rec.robot_names)
    rows = sample_rows(rec.robots["right"].t, 100.0)
    assert table.column_names == list(want)
    for k, v in want.items():
        assert table.column(k).to_numpy().tobytes() == v[rows].tobytes()
    frame = rec.to_frame("payload")
    assert len(frame) == 600 and frame["anchors.left_x[m]"].to_numpy().tobytes() == \
        rec.tracks["payload"].anchors[:, 0].copy().tobytes()
    assert list(rec.robots["left"].to_frame().columns)[:2] == ["t[s]", "q.x_c[m]"]
    with pytest.raises(KeyError, match="did you mean 'left'"):
        rec.to_frame("lef")


def test_parquet_carries_the_units_and_the_scenario_and_export_tells_its_progress(
        beam, tmp_path):
    import json

    import yaml

    pq = pytest.importorskip("pyarrow.parquet")
    seen = []
    files = export(beam, tmp_path, "parquet", rate=50.0,
                   progress=lambda k, n, path: seen.append((k, n, path)))
    assert [(k, n) for k, n, _ in seen] == [(k, len(files)) for k in range(1, len(files) + 1)]
    assert [p for _, _, p in seen] == files and len(files) == 3  # two robots, the payload
    schema = pq.read_schema(tmp_path / "robot_right.parquet")
    meta = {k.decode(): v.decode() for k, v in schema.metadata.items()}
    # the resolved scenario, as the run folder holds it
    assert yaml.safe_load(meta["fleet.scenario"]) == yaml.safe_load(
        (beam / "scenario.yaml").read_text())
    assert meta["fleet.table"] == "robot_right" and meta["fleet.run"] == beam.name
    assert float(meta["fleet.rate_hz"]) == 50.0
    units = json.loads(meta["fleet.units"])
    assert units["t[s]"] == "s" and units["q.phi[rad]"] == "rad" and units["tau.R[N m]"] == "N m"
    assert schema.field("F_pin.x[N]").metadata == {b"unit": b"N"}
    assert set(units) == set(schema.names)


def test_a_missing_optional_package_names_the_extra(beam, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow now fails
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(ExportError, match=r"fleet-wmm\[export\]"):
        export(beam, tmp_path, "parquet")
    assert main(["export", str(beam), "--format", "parquet", "--out", str(tmp_path)]) == 2
    assert "pip install 'fleet-wmm[export]'" in capsys.readouterr().err
