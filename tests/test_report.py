"""fleet.output.report: the figures are written, for a whole and for a cut-short recording."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from fleet.output.report import REPORT_DIR, _walls, make_report
from fleet.recording import RECORDING_FILE, SCENARIO_FILE, Recorder, load
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run

PNG = b"\x89PNG\r\n\x1a\n"
SCENARIO = {
    "name": "wall test (paper Fig. 9)",
    "walls": [{"name": "wall", "point": [0.0, 0.125], "normal": [0.0, -1.0], "stiffness": 1000.0}],
}


def paper_like_run(out_dir, robots=("r1", "r2"), n=2000, dt=2e-3, finish=True) -> None:
    """Robots with the base along y = 0 (y = -1, ...), the end-effector on 0.25 sin(x) capped by
    a compliant wall at y = 0.125: the shape of the paper's fourth test."""
    with Recorder(out_dir, SCENARIO, robots=list(robots), walls=["wall"]) as rec:
        rec.event(0.0, "started")
        for k in range(n):
            t = k * dt
            for i, name in enumerate(robots):
                y0 = -1.0 * i
                x = 0.8 * t
                ee_des = np.array([x + 0.6, y0 + 0.25 * np.sin(x + 0.6)])
                pen = max(0.0, ee_des[1] - 0.125) * 0.02 if i == 0 else 0.0
                ee = ee_des - [0.0, 50 * pen] + 0.003 * np.sin(7 * t)
                axle = np.array([x - 0.116, y0 + 0.01 * np.sin(3 * t)])
                rec.robot_tick(
                    name,
                    t,
                    {
                        "q": np.array([x, axle[1], 0.05 * np.sin(3 * t), 0, 0, 0.3, 1.0]),
                        "ee": ee,
                        "ee_des": ee_des,
                        "axle": axle,
                        "axle_des": np.array([x - 0.116, y0]),
                        "tau": np.array([1.0, -1.0, 0.5, 0.2]) * np.sin(t),
                        "F_meas": np.array([0.0, -1000 * pen]),
                        "F_dist": np.array([0.0, 10 * np.sin(4 * x)]),
                        "F_des": np.zeros(2),
                        "wall_force": np.array([0.0, -1000 * pen]),
                        "wall_pen": np.array([pen]),
                    },
                )
            if k == n // 2:
                rec.event(t, "fault", robot="r2", reason="synthetic")
        if finish:
            rec.event(n * dt, "finished")


def check_pngs(files, expected_names) -> None:
    assert sorted(f.name for f in files) == sorted(expected_names)
    for f in files:
        data = f.read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000, f


def test_report_figures(tmp_path):
    paper_like_run(tmp_path)
    files = make_report(tmp_path)
    kinds = ("plane", "errors", "forces", "torques")
    check_pngs(files, [f"{r}_{kind}.png" for r in ("r1", "r2") for kind in kinds] + ["plane.png"])
    assert all(f.parent == tmp_path / REPORT_DIR for f in files)


def test_report_of_a_cut_short_recording(tmp_path):
    paper_like_run(tmp_path / "full", robots=["r1"], n=1500, finish=False)
    cut = tmp_path / "cut"
    cut.mkdir()
    shutil.copy(tmp_path / "full" / SCENARIO_FILE, cut / SCENARIO_FILE)
    raw = (tmp_path / "full" / RECORDING_FILE).read_bytes()
    (cut / RECORDING_FILE).write_bytes(raw[: len(raw) * 2 // 3])
    assert 0 < len(load(cut).robots["r1"]) < 1500
    files = make_report(cut)
    check_pngs(files, [f"r1_{kind}.png" for kind in ("plane", "errors", "forces", "torques")])
    # Cut right after the header: nothing to draw, and no error.
    (cut / RECORDING_FILE).write_bytes(raw[:100])
    assert make_report(cut) == []


def test_walls_found_in_the_scenario():
    walls = _walls(
        {"walls": {"north": {"point": [0, 1], "normal": [0, -2]}}, "other": {"point": [1, 1]}},
        ["north"],
    )
    assert list(walls) == ["north"] and np.allclose(walls["north"][1], [0, -1])
    walls = _walls({"env": [{"point": [0, 1], "normal": [1, 0]}]}, ["w1"])  # unnamed: in order
    assert list(walls) == ["w1"]


TRANSPORT_KINDS = ("path", "wrist", "shares", "internal", "tracking", "friction")
BEAM_LINE = Path(__file__).parent.parent / "scenarios" / "transport" / "beam_line.yaml"


def test_transport_report(tmp_path):
    """A short run of the beam scenario (squeeze, obstacles of every kind out of its way): the
    per-robot figures, the fleet plane and the five transport figures."""
    path = BEAM_LINE
    squeeze = "{kind: squeeze, internal_force: 5.0, ramp: 0.5}"
    obstacles = ("[{kind: box, name: block, center: [1.5, 0.8], size: [0.4, 0.3], angle: 0.3},"
                 " {kind: polygon, name: tri, vertices: [[-0.5, 0.6], [0.0, 0.6], [-0.2, 1.0]]},"
                 " {kind: segment, name: kerb, a: [-1.0, -1.1], b: [2.0, -1.1], radius: 0.03}]")
    scenario = load_scenario(path, overrides=[
        "duration=1.0", "metrics.settle_time=0.5", f"robots.0.strategy={squeeze}",
        f"robots.1.strategy={squeeze}", f"environment.obstacles={obstacles}"])
    assert run(scenario, tmp_path, progress=False).complete
    files = make_report(tmp_path)
    per_robot = [f"{r}_{k}.png" for r in ("left", "right")
                 for k in ("plane", "errors", "forces", "torques")]
    check_pngs(files, per_robot + ["plane.png"] + [f"payload_{k}.png" for k in TRANSPORT_KINDS])


def test_transport_report_of_a_cut_short_recording(tmp_path):
    path = BEAM_LINE
    scenario = load_scenario(path, overrides=["duration=1.0", "metrics.settle_time=0.5"])
    run(scenario, tmp_path / "full", progress=False)
    cut = tmp_path / "cut"
    cut.mkdir()
    shutil.copy(tmp_path / "full" / SCENARIO_FILE, cut / SCENARIO_FILE)
    raw = (tmp_path / "full" / RECORDING_FILE).read_bytes()
    with open(tmp_path / "full" / RECORDING_FILE, "rb") as f:
        first = make_reader(f).get_summary().chunk_indexes[0]
    # cut just after the first chunk: the payload's first half second is there, no more
    (cut / RECORDING_FILE).write_bytes(raw[: first.chunk_start_offset + first.chunk_length + 5])
    assert 0 < len(load(cut).tracks["payload"]) < 1000
    names = {f.name for f in make_report(cut)}
    assert {f"payload_{k}.png" for k in TRANSPORT_KINDS} <= names
