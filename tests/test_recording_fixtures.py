"""Recordings committed in the repository (``tests/fixtures/recording/``), decoded to values
written here: a change to the reader or to the file format that alters what an existing
recording reads back fails here, whichever code wrote the file.

The two files are the paper's test 1 (``scenarios/paper/test1.yaml``) cut to 4 ticks, in process,
with no scene channels: ``columns/`` in the column layout with zstd chunks, ``rows/`` in the row
layout (a ROS 1 message per tick) with uncompressed chunks. They were written by
``python -m tests.test_recording_fixtures OUT`` (``make``) and must not be rewritten to make this
test pass: a recording that reads differently is the change to explain."""

from __future__ import annotations

import hashlib
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from fleet.recording import RECORDING_FILE, load
from fleet.recording.columns import ENCODING as COLUMNS

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "recording"
LAYOUTS = {"columns": ("zstd", COLUMNS), "rows": ("", "ros1")}
FIELDS = {"q": 7, "zd": 4, "ee": 2, "ee_vel": 2, "ee_des": 2, "ee_vel_des": 2, "axle": 2,
          "axle_des": 2, "tau": 4, "F_meas": 2, "F_dist": 2, "F_des": 2, "wall_force": 0,
          "wall_pen": 0}
# the last tick, as the files hold it (written when the fixtures were made)
LAST = {
    "q": [0.11601942419085776, -7.601033671815615e-07, -6.552062847032317e-06,
          0.0003588920848351718, 0.0004058399367312301, 2.514577296401133, 5.298573275053556],
    "zd": [0.23971172792931345, 0.27050174515895187, 0.012834221027375808, 0.06853049391793159],
    "tau": [2.1590136507659694, 2.705427292813211, -0.832873753440881, 2.2949050496302092],
    "ee": [4.4786131306234767e-05, 1.121563961764549e-05],
}
# sha256 over every field's name and its float64 little-endian bytes, fields in sorted order
DIGEST = "38c9106b87d646954d084832933c263ca645196438eb6dd3cc4dc3fc7b18189c"


def digest(track) -> str:
    h = hashlib.sha256()
    for k in sorted(track.keys()):
        h.update(k.encode())
        h.update(np.ascontiguousarray(track[k], "<f8").tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_a_committed_recording_is_in_its_layout_and_compression(layout):
    """What the test below decodes is what its name says: the chunks' compression and the
    robot channel's message encoding, read with mcap's own reader."""
    compression, encoding = LAYOUTS[layout]
    with open(FIXTURES / layout / RECORDING_FILE, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert {c.compression for c in summary.chunk_indexes} == {compression}
    state = next(ch for ch in summary.channels.values() if ch.topic == "/robot/wmm/state")
    assert state.message_encoding == encoding


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_a_committed_recording_decodes_to_its_known_values(layout):
    rec = load(FIXTURES / layout)
    assert rec.complete and not rec.problems and not rec.lost
    assert rec.robot_names == ["wmm"] and rec.wall_names == [] and dict(rec.tracks) == {}
    assert rec.scenario["name"] == "fixture" and rec.scenario["duration"] == 0.004
    assert rec.events == [{"t": 0.0, "kind": "started", "robots": ["wmm"]},
                          {"t": 0.004, "kind": "finished"}]
    r = rec.robots["wmm"]
    assert r.t.tolist() == [0.0, 0.001, 0.002, 0.003]  # tick k at k * control_period
    assert {k: r[k].shape for k in FIELDS} == {k: (4, n) for k, n in FIELDS.items()}
    assert r.cmd_age.tolist() == [0.0] * 4 and r.cmd_status.tolist() == [0.0] * 4
    # the task, independently: end-effector on y = 0.25 sin(x), x = t; axle on y = 0, x = t
    for k, t in enumerate(r.t):
        assert r.ee_des[k, 0] == pytest.approx(t, abs=1e-15)
        assert r.ee_des[k, 1] == pytest.approx(0.25 * math.sin(t), rel=1e-12, abs=1e-18)
        assert r.axle_des[k].tolist() == pytest.approx([t, 0.0], abs=1e-15)
    np.testing.assert_array_equal(r.F_meas, 0.0)  # no wall, no payload: nothing on the wrist
    for key, want in LAST.items():
        assert r[key][-1].tolist() == want, key  # exactly, bit for bit
    assert digest(r) == DIGEST


def make(out: Path) -> None:
    """Write the two fixtures into ``out/columns`` and ``out/rows`` (how they were made)."""
    from fleet.scenario import load as load_scenario
    from fleet.sim.runner import run

    test1 = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "test1.yaml"
    for layout, (compression, _) in LAYOUTS.items():
        run(load_scenario(test1, [
            "name=fixture", "duration=0.004", "metrics.settle_time=0.002", "time.mode=inprocess",
            f"recording.layout={layout}", f"recording.compression={compression or 'none'}",
            "recording.scene_rate=0"]), out / layout, progress=False)


if __name__ == "__main__":
    make(Path(sys.argv[1]))
