"""docs/recording-format.md is enough to read a recording: a column-block reader written from
that page alone (plain Python floats, no fleet code) decodes the page's own example and every
per-tick channel of a real recording to the bits fleet.recording.load gives."""

from __future__ import annotations

import json
import math
import re
import struct
from pathlib import Path

import pytest
from mcap.reader import make_reader

from fleet.recording import load
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs/recording-format.md"
COEFFS = [(0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (2.0, -1.0, 0.0, 0.0),
          (3.0, -3.0, 1.0, 0.0), (4.0, -6.0, 4.0, -1.0)]


def _bits(x: float) -> int:
    return int(struct.unpack("<Q", struct.pack("<d", x))[0])


def _float(u: int) -> float:
    return float(struct.unpack("<d", struct.pack("<Q", u))[0])


def decode(block: bytes) -> list[list[float]]:
    """The rows of a column block, as the page says."""
    magic, n, width = struct.unpack_from("<4sII", block, 0)
    assert magic == b"FCB1" and len(block) == 12 + width + 8 * n * width
    orders = block[12:12 + width]
    cols = []
    for j in range(width):
        c = COEFFS[orders[j]]
        base = 12 + width + j * 8 * n
        values: list[float] = []
        for k in range(n):
            r = sum(block[base + b * n + k] << (8 * b) for b in range(8))
            h = [values[k - i] if k - i >= 0 else 0.0 for i in (1, 2, 3, 4)]
            p = ((c[0] * h[0] + c[1] * h[1]) + c[2] * h[2]) + c[3] * h[3]
            if not math.isfinite(p):
                p = 0.0
            values.append(_float(_bits(p) ^ r))
        cols.append(values)
    return [[cols[j][k] for j in range(width)] for k in range(n)]


def test_the_pages_example_decodes_to_the_rows_it_names():
    text = DOC.read_text(encoding="utf-8")
    example = text[text.index("Example: the rows"):]
    hexes = re.search(r"```\n(.*?)```", example, re.S)
    assert hexes is not None
    rows = decode(bytes.fromhex("".join(hexes.group(1).split())))
    assert rows[:2] == [[0.0, 1.0], [0.001, 1.5]]
    assert rows[2][0] == 0.002 and math.isnan(rows[2][1])


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    d = tmp_path_factory.mktemp("format")
    sc = load_scenario(ROOT / "scenarios/transport/box_corridor.yaml",
                       ["duration=1.2", "metrics.settle_time=0.2"])
    run(sc, d, progress=False)
    return d


def test_every_per_tick_channel_reads_back_as_fleet_reads_it(recording):
    rec = load(recording)
    seen = 0
    with open(recording / "recording.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        streams = {}
        for ch in summary.channels.values():
            if ch.message_encoding != "fleet.columns/1":
                continue
            schema = summary.schemas[ch.schema_id]
            assert (schema.name, schema.encoding) == ("fleet.columns/1", "fleet.columns")
            spec = json.loads(schema.data)
            assert (spec["specification"], spec["version"]) == ("fleet.columns", 1)
            fields = json.loads(ch.metadata["fleet.fields"])
            track = (rec.robots[ch.metadata["fleet.robot"]] if "fleet.robot" in ch.metadata
                     else rec.tracks[ch.metadata["fleet.track"]])
            streams[ch.id] = (fields, track, [])
        for _, ch, msg in reader.iter_messages(log_time_order=True):
            if ch.id in streams:
                streams[ch.id][2].append((msg.log_time, decode(msg.data)))
    for fields, track, blocks in streams.values():
        assert len(blocks) >= 2  # several chunks: blocks are joined in log-time order
        rows = [row for log_time, b in blocks for row in b]
        assert all(lt == round(b[0][0] * 1e9) for lt, b in blocks)  # logged at its first row
        assert [r[0] for r in rows] == track.t.tolist()
        at = 1
        for key, shape in fields:
            size = math.prod(shape)
            want = track[key].reshape(len(track), -1)
            got = [r[at:at + size] for r in rows]
            assert struct.pack(f"<{len(rows) * size}d", *[v for g in got for v in g]) == \
                want.tobytes(), key
            at += size
            seen += 1
        assert at == len(rows[0])
    assert seen > 50
