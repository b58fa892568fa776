"""Recordings committed in the repository (``tests/fixtures/recording/``), decoded to values
written here: a change to the reader or to the file format that alters what an existing
recording reads back fails here, whichever code wrote the file.

The two files are the paper's test 1 (``scenarios/paper/test1.yaml``) cut to 50 ticks (enough
for the column codec to pick prediction orders 0, 1, 2 and 4), in process, with no scene
channels: ``columns/`` in the column layout with zstd chunks, ``rows/`` in the row layout (a ROS 1
message per tick) with uncompressed chunks. They were written by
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
    "q": [0.12134508022683653, -0.00011636368643559873, -0.0009771949395340393,
          0.10171825161316236, 0.10872019960509917, 2.518019761145017, 5.319748022287791],
    "zd": [4.262119386694492, 4.450112727163271, 0.1091081611587236, 0.7451065541517558],
    "tau": [2.7087249888960154, 3.3202234443753733, -2.451035806395689, 1.7142933682911747],
    "ee": [0.010674918123208227, 0.002671516887941705],
}
# sha256 over every field's name and its float64 little-endian bytes, fields in sorted order
DIGEST = "bfdb87fb86bb9fc2f74baa72bafdf4ba4e88b02a456b4153a17673d6a52afc8c"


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
    assert rec.scenario["name"] == "fixture" and rec.scenario["duration"] == 0.05
    assert rec.events == [{"t": 0.0, "kind": "started", "robots": ["wmm"]},
                          {"t": 0.05, "kind": "finished"}]
    r = rec.robots["wmm"]
    assert r.t.tolist() == [k * 0.001 for k in range(50)]  # tick k at k * control_period
    assert {k: r[k].shape for k in FIELDS} == {k: (50, n) for k, n in FIELDS.items()}
    assert r.cmd_age.tolist() == [0.0] * 50 and r.cmd_status.tolist() == [0.0] * 50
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
            "name=fixture", "duration=0.05", "metrics.settle_time=0.02", "time.mode=inprocess",
            f"recording.layout={layout}", f"recording.compression={compression or 'none'}",
            "recording.scene_rate=0"]), out / layout, progress=False)


if __name__ == "__main__":
    make(Path(sys.argv[1]))
