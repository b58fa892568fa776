"""The recording's Foxglove scene channels, decoded with the published Foxglove schemas, and
the live Foxglove bridge, spoken to by a client of Foxglove's WebSocket protocol."""

from __future__ import annotations

import json
import math
import os
import signal
import struct
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_protobuf.decoder import DecoderFactory

from fleet.recording import Recorder, differences, load
from fleet.scenario import load as load_scenario
from fleet.sim.runner import run
from robot.model import WMM

ROOT = Path(__file__).resolve().parents[1]
BEAM = ROOT / "scenarios/transport/beam_line.yaml"
SHORT = ["duration=1.5", "metrics.settle_time=0.5"]


@pytest.fixture(scope="module")
def beam(tmp_path_factory):
    """A short in-process transport run with the scene channels (30 Hz) and one without."""
    out = {}
    for rate in (30.0, 0.0):
        d = tmp_path_factory.mktemp(f"beam{int(rate)}")
        run(load_scenario(BEAM, [*SHORT, f"recording.scene_rate={rate}"]), d, progress=False)
        out[rate] = d
    return out


def messages(run_dir: Path, topics):
    """``(schema, channel, message, decoded)`` of ``topics``, decoded by the schema the file
    holds (mcap's protobuf decoder builds the classes from it)."""
    with open(run_dir / "recording.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return list(reader.iter_decoded_messages(topics=topics))


def raw(run_dir: Path):
    with open(run_dir / "recording.mcap", "rb") as f:
        return [(c, m) for _, c, m in make_reader(f).iter_messages()]


def compose(tfs, child: str) -> tuple[np.ndarray, np.ndarray]:
    """World position of frame ``child`` and its rotation matrix, from one FrameTransforms."""
    by_child = {t.child_frame_id: t for t in tfs.transforms}
    chain = []
    while child != "world":
        t = by_child[child]
        chain.append(t)
        child = t.parent_frame_id
    p, rot = np.zeros(3), np.eye(3)
    for t in reversed(chain):
        x, y, z, w = t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        p = p + rot @ np.array([t.translation.x, t.translation.y, t.translation.z])
        rot = rot @ r
    return p, rot


def test_scene_channels_have_foxglove_schemas_and_no_ros1_profile(beam):
    with open(beam[30.0] / "recording.mcap", "rb") as f:
        reader = make_reader(f)
        # a ros1 profile would promise ROS 1 messages on every channel; the scene is protobuf
        assert reader.get_header().profile == ""
        summary = reader.get_summary()
    schemas = {ch.topic: summary.schemas[ch.schema_id] for ch in summary.channels.values()
               if ch.schema_id}
    encodings = {ch.topic: ch.message_encoding for ch in summary.channels.values()}
    assert schemas["/tf"].name == "foxglove.FrameTransforms"
    for topic in ("/scene/robots", "/scene/static", "/scene/forces", "/scene/traces"):
        assert schemas[topic].name == "foxglove.SceneUpdate"
    for topic in ("/tf", "/scene/forces"):
        assert (schemas[topic].encoding, encodings[topic]) == ("protobuf", "protobuf")
    assert (schemas["/plot"].encoding, encodings["/plot"]) == ("jsonschema", "json")
    # the compact channels: column blocks by default (their schema names the specification);
    # ROS 1 rows with recording.layout: rows, tested in test_recording.py
    for topic in ("/robot/left/state", "/payload/state"):
        assert schemas[topic].name == encodings[topic] == "fleet.columns/1"


def test_compact_channels_are_the_same_bits_with_or_without_the_scene(beam):
    assert differences(load(beam[30.0]), load(beam[0.0])) == []
    assert not [c for c, _ in raw(beam[0.0]) if c.topic.startswith("/scene")]
    assert {c.topic for c, _ in raw(beam[30.0])} >= {"/tf", "/scene/forces", "/plot"}


def test_every_robot_has_its_frames_at_the_stated_rate(beam):
    rec = load(beam[30.0])
    tfs = [(m, d) for _, c, m, d in messages(beam[30.0], ["/tf"])]
    # the first tick on or after each multiple of 1/30 s, over 1.5 s: k = 0 .. 44
    assert len(tfs) == 45
    ticks = rec.robots["left"].t
    want = ticks[np.searchsorted(ticks, np.arange(45) / 30.0 - 1e-9)]
    assert [m.log_time for m, _ in tfs] == [round(t * 1e9) for t in want]
    for m, d in tfs:
        frames = Counter(t.child_frame_id for t in d.transforms)
        for name in rec.robot_names:
            for part in ("base", "wheel_right", "wheel_left", "link1", "link2", "ee"):
                assert frames[f"{name}/{part}"] == 1
        assert frames["payload"] == 1
        assert all(t.timestamp.seconds * 10**9 + t.timestamp.nanos == m.log_time
                   for t in d.transforms)


def test_transforms_put_each_end_effector_where_the_model_says(beam):
    rec = load(beam[30.0])
    sc = load_scenario(BEAM, SHORT)
    models = {r.name: WMM(r.plant_params()) for r in sc.robots}
    tfs = [(m, d) for _, c, m, d in messages(beam[30.0], ["/tf"])]
    for m, d in (tfs[0], tfs[7], tfs[23], tfs[-1]):
        t = m.log_time / 1e9
        for name, model in models.items():
            tr = rec.robots[name]
            k = int(np.argmin(abs(tr.t - t)))
            p, _ = compose(d, f"{name}/ee")
            assert np.allclose(p[:2], model.ee_position(tr.q[k]), atol=1e-12, rtol=0)
            base, rot = compose(d, f"{name}/base")
            assert np.allclose(base[:2], tr.q[k][:2], atol=1e-12)
            assert math.isclose(math.atan2(rot[1, 0], rot[0, 0]), tr.q[k][2], abs_tol=1e-12)
        pay = rec.tracks["payload"]
        k = int(np.argmin(abs(pay.t - t)))
        p, rot = compose(d, "payload")
        assert np.allclose(p[:2], pay.pose[k][:2], atol=1e-12)


def test_scene_decodes_with_the_published_schemas(beam):
    """The bytes parse with Foxglove's own generated classes, and say what the run did."""
    by_topic: dict[str, list] = {}
    for c, m in raw(beam[30.0]):
        by_topic.setdefault(c.topic, []).append(m.data)
    static = SceneUpdate.FromString(by_topic["/scene/static"][0])
    robots = SceneUpdate.FromString(by_topic["/scene/robots"][0])
    assert len(by_topic["/scene/static"]) == len(by_topic["/scene/robots"]) == 1
    ids = {e.id for e in robots.entities}
    assert {"left/base", "right/ee", "payload"} <= ids
    assert all(e.frame_locked for e in robots.entities)
    assert any(e.id == "plan/payload" for e in static.entities)
    rec = load(beam[30.0])
    forces = [SceneUpdate.FromString(b) for b in by_topic["/scene/forces"]]
    last = forces[-1].entities[0]
    assert len(last.arrows) == 2 and len(last.lines) == 2
    t_last = last.timestamp.seconds + last.timestamp.nanos * 1e-9
    # the arrow at each anchor is the pin force on the payload, at the scene's scale
    for arrow, name in zip(last.arrows, rec.robot_names):
        tr = rec.robots[name]
        f = tr.F_pin[int(np.argmin(abs(tr.t - t_last)))]
        assert arrow.shaft_length + arrow.head_length == pytest.approx(
            0.02 * np.linalg.norm(f), rel=1e-6)
    FrameTransforms.FromString(by_topic["/tf"][0])
    plots = [json.loads(b) for b in by_topic["/plot"]]
    assert len(plots) == 45
    assert sum(plots[-1]["robots"][n]["load_share"] for n in rec.robot_names) == \
        pytest.approx(1.0)
    assert plots[-1]["internal_force"] >= 0


class _Tap:
    def __init__(self, rate: float) -> None:
        self.rate = rate
        self.seen: list[tuple[float, list[str], list[str]]] = []

    def open(self, rec) -> None:
        self.ch = rec.channel("/count", "count", "jsonschema", b"{}", "json")

    def sample(self, t, robots, tracks) -> None:
        self.seen.append((t, sorted(robots), sorted(tracks)))


def test_the_tap_sees_every_stream_at_its_rate_and_the_rest_stays_as_recorded(tmp_path):
    tap = _Tap(rate=7.0)
    kw = dict(scenario={}, robots=["a", "b"], tracks=["payload"])
    with Recorder(tmp_path / "tap", tap=tap, **kw) as rec, Recorder(tmp_path / "plain",
                                                                    **kw) as plain:
        for k in range(1000):
            t = k * 1e-3
            for r in (rec, plain):
                r.robot_tick("a", t, {"q": [t, 1.0]})
                r.robot_tick("b", t, {"q": [t, 2.0]})
                r.track_tick("payload", t, {"pose": [t, 0.0, 0.0]})
    want = [math.ceil(k * 1000 / 7.0 - 1e-6) / 1000 for k in range(7)]
    assert [t for t, _, _ in tap.seen] == pytest.approx(want, abs=1e-12)
    assert all(r == ["a", "b"] and tr == ["payload"] for _, r, tr in tap.seen)
    assert differences(load(tmp_path / "tap"), load(tmp_path / "plain")) == []


def test_keep_every_records_every_nth_tick(tmp_path):
    with Recorder(tmp_path, {}, robots=["a"], keep_every=0.005) as rec:
        for k in range(100):
            rec.robot_tick("a", k * 1e-3, {"q": [float(k)]})
    assert load(tmp_path).robots["a"].q[:, 0].tolist() == list(range(0, 100, 5))


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_a_compressed_recording_cut_anywhere_loads_up_to_its_last_complete_chunk(
        beam, tmp_path, compression):
    sc = load_scenario(BEAM, [*SHORT, f"recording.compression={compression}"])
    run(sc, tmp_path / "full", progress=False)
    raw = (tmp_path / "full" / "recording.mcap").read_bytes()
    with open(tmp_path / "full" / "recording.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert {c.compression for c in summary.chunk_indexes} == {compression}
    assert sum(c.compressed_size for c in summary.chunk_indexes) < \
        sum(c.uncompressed_size for c in summary.chunk_indexes)
    full = load(tmp_path / "full")
    assert differences(full, load(beam[30.0])) == []
    ends = [c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes]
    # robot ticks in each chunk, in file order
    robot_ids = {i for i, c in summary.channels.items() if c.topic.startswith("/robot/")}
    with open(tmp_path / "full" / "recording.mcap", "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    # a column block holds many ticks: its row count is in its header
    counts = [sum(struct.unpack_from("<I", m.data, 4)[0] for m in breakup_chunk(c)
                  if isinstance(m, Message) and m.channel_id in robot_ids) for c in chunks]
    assert len(counts) == len(ends) and sum(counts) == sum(len(t) for t in full.robots.values())
    rng = np.random.default_rng(7)
    cuts = sorted(set(rng.integers(100, len(raw), size=12).tolist()) | {ends[0], ends[0] - 1})
    for i, cut in enumerate(cuts):
        d = tmp_path / f"cut{i}"
        d.mkdir()
        (d / "recording.mcap").write_bytes(raw[:cut])
        rec = load(d)
        complete = sum(1 for e in ends if e <= cut)
        want = sum(counts[:complete])
        assert sum(len(tr) for tr in rec.robots.values()) == want, cut
        for name, tr in rec.robots.items():
            n = len(tr)
            if n:
                assert tr.q.tobytes() == full.robots[name].q[:n].tobytes()


# -- the live bridge ------------------------------------------------------------------------


def _kill_group(p: subprocess.Popen) -> None:
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    p.wait(timeout=10)


def test_live_bridge_serves_a_lockstep_run_and_leaves_its_recording_unchanged(tmp_path):
    """A run long enough (4 s of simulation) that a client subscribed after the bridge's start
    sees its stream even when the machine is loaded (1.5 s left it two samples once). The
    client is a plain websockets client offering only ``foxglove.websocket.v1`` (the Foxglove
    app's subprotocol); the bridge ends it with a close frame as the run ends."""
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    sets = ["duration=4.0", "metrics.settle_time=0.5"]
    ref = tmp_path / "ref"
    run(load_scenario(BEAM, [*sets, "recording.scene_rate=30.0"]), ref, progress=False)
    out = tmp_path / "live"
    p = subprocess.Popen([sys.executable, "-m", "fleet.cli", "run", str(BEAM), "--headless",
                          "-q", "--mode", "lockstep", "--foxglove", "0", "--foxglove-origin",
                          "http://lab.example:3000", "--out", str(out),
                          *[a for s in sets for a in ("--set", s)]],
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        line = p.stdout.readline()
        assert line.startswith("foxglove: ws://127.0.0.1:"), line + p.stderr.read()
        url = line.split()[1]
        # --foxglove-origin: that site's pages may connect, another's may not
        from tests.test_foxglove_ws import KEY, status

        port = int(url.rsplit(":", 1)[1].strip("/"))
        ws_head = [*KEY.items(), ("Sec-WebSocket-Protocol", "foxglove.websocket.v1"),
                   ("Host", f"127.0.0.1:{port}")]
        assert status(port, [*ws_head, ("Origin", "http://lab.example:3000")]) == 101
        assert status(port, [*ws_head, ("Origin", "http://other.example:3000")]) == 403
        channels: dict[int, str] = {}
        counts: Counter = Counter()
        times: dict[str, list[int]] = {}
        closed: ConnectionClosed | None = None
        with connect(url, subprotocols=["foxglove.websocket.v1"], open_timeout=30) as ws:
            assert ws.subprotocol == "foxglove.websocket.v1"
            end = time.monotonic() + 180
            info = None
            while time.monotonic() < end:
                try:
                    m = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                except ConnectionClosed as e:  # the bridge closes as the run ends
                    closed = e
                    break
                if isinstance(m, str):
                    d = json.loads(m)
                    if d["op"] == "serverInfo":
                        info = d
                    elif d["op"] == "advertise":
                        subs = []
                        for c in d["channels"]:
                            sub = len(channels)
                            channels[sub] = c["topic"]
                            subs.append({"id": sub, "channelId": c["id"]})
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif m[0] == 1:  # message data: subscription id, log time, payload
                    sub, log_time = struct.unpack_from("<IQ", m, 1)
                    counts[channels[sub]] += 1
                    times.setdefault(channels[sub], []).append(log_time)
                    if channels[sub] == "/tf":
                        FrameTransforms.FromString(m[13:])
        assert info is not None and "fleet beam-line" in info["name"]
        assert set(channels.values()) >= {"/tf", "/scene/robots", "/scene/static",
                                          "/scene/forces", "/plot"}
        assert counts["/tf"] >= 3 and counts["/scene/robots"] >= 1, counts
        assert times["/tf"] == sorted(times["/tf"])  # simulation time, forward
        assert closed is not None and closed.rcvd is not None, "no close frame"
        assert closed.rcvd.code == 1001
        assert p.wait(timeout=120) == 0, p.stderr.read()
    finally:
        _kill_group(p)
        p.stdout.close()
        p.stderr.close()
    # lockstep records what in-process records, bridge or not
    assert differences(load(out), load(ref)) == []


def test_the_layout_in_docs_shows_the_scene_topics_and_plots_the_demo_robots():
    from fleet.recording.scene import TOPICS

    layout = json.loads((ROOT / "docs/foxglove-layout.json").read_text())
    panels = layout["configById"]
    scene = panels["3D!scene"]
    assert set(scene["topics"]) == {t for t in TOPICS if t.startswith("/scene/")}
    assert scene["followTf"] == "payload"
    demo = {r.name for r in load_scenario(ROOT / "scenarios/transport/box_corridor.yaml").robots}
    paths = [p["value"] for k, v in panels.items() if k.startswith("Plot!") for p in v["paths"]]
    assert paths and all(p.startswith("/plot.") for p in paths)
    named = {p.split(".")[2] for p in paths if p.startswith("/plot.robots.")}
    assert named == demo

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(
            node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)


def test_the_varint_table_is_every_small_number_written_the_protobuf_way():
    from fleet.recording import foxglove_pb as pb

    assert len(pb._SMALL) == 1 << 14
    assert all(pb._SMALL[i] == pb._varint_of(i) for i in range(1 << 14))
    assert pb._varint(16384) == pb._varint_of(16384) == b"\x80\x80\x01"
