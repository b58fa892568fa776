"""fleet.recording: exact round trips, valid MCAP, cut-short files and a killed writer."""

from __future__ import annotations

import json
import os
import selectors
import shutil
import signal
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import zstandard
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from fleet.recording import RECORDING_FILE, SCENARIO_FILE, Recorder, differences, load
from fleet.recording.columns import ENCODING as COLUMNS
from fleet.recording.columns import decode_blocks

REPO = Path(__file__).resolve().parents[1]
DT = 1e-3
ROBOTS = ["r1", "r2"]
WALLS = ["wall"]
SCENARIO = {
    "name": "synthetic",
    "dt": DT,
    "robots": [{"name": "r1", "start": [0.0, 0.0, 0.0]}, {"name": "r2", "start": [0.0, 1.0, 0.0]}],
    "walls": [{"name": "wall", "point": [0.0, 0.125], "normal": [0.0, -1.0]}],
}
SHAPES = {
    "q": (7,),
    "zd": (4,),
    "ee": (2,),
    "ee_vel": (2,),
    "ee_des": (2,),
    "ee_vel_des": (2,),
    "axle": (2,),
    "axle_des": (2,),
    "tau": (4,),
    "F_meas": (2,),
    "F_dist": (2,),
    "F_des": (2,),
    "wall_force": (2 * len(WALLS),),
    "wall_pen": (len(WALLS),),
}
# Floats that a lossy encoding would get wrong: signed zero, subnormals, NaN with a payload...
SPECIAL = np.array(
    [-0.0, 5e-324, 1.0 + 2**-52, np.pi, -np.inf, np.inf, 1e308, np.nan], dtype=np.float64
)
SPECIAL[-1:] = np.frombuffer(np.uint64(0x7FF8_0000_DEAD_BEEF).tobytes(), dtype=np.float64)


def synthetic(n: int, seed: int = 0) -> dict[str, dict[str, np.ndarray]]:
    """Per robot, every field as an (n, *shape) array of random doubles and special values."""
    rng = np.random.default_rng(seed)
    out = {}
    for name in ROBOTS:
        arrays = {}
        for key, shape in SHAPES.items():
            a = rng.normal(size=(n, *shape)) * 10.0 ** rng.integers(-12, 12, size=(n, *shape))
            flat = a.reshape(n, -1)
            flat[rng.integers(0, n, size=8), 0] = SPECIAL  # a few special values per field
            arrays[key] = a
        out[name] = arrays
    return out


def write(out_dir: Path, data: dict, n: int, close: bool = True, **kwargs) -> Recorder:
    rec = Recorder(out_dir, scenario=SCENARIO, robots=ROBOTS, walls=WALLS, **kwargs)
    rec.event(0.0, "started", seed=7)
    for k in range(n):
        t = k * DT
        for name in ROBOTS:
            rec.robot_tick(name, t, {key: v[k] for key, v in data[name].items()})
        if k == n // 2:
            rec.event(t, "collision", robot="r1", wall="wall", force=[1.5, -0.25])
    if close:
        rec.event(n * DT, "finished", ticks=n)
        rec.close()
    return rec


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.uint64)


def assert_prefix(track, arrays: dict[str, np.ndarray]) -> None:
    """The track holds exactly the first len(track) ticks of ``arrays``, bit for bit."""
    n = len(track)
    assert np.array_equal(bits(track.t), bits(np.arange(n) * DT))
    assert set(track.keys()) == set(arrays)
    for key, a in arrays.items():
        assert track[key].shape == (n, *SHAPES[key])
        assert track[key].dtype == np.float64
        assert np.array_equal(bits(track[key]), bits(a[:n])), key


@pytest.fixture(scope="module", params=["columns", "rows"])
def full(tmp_path_factory, request) -> tuple[Path, dict, int, str]:
    """One complete recording: 2 robots, 1 wall, 3000 ticks (3 s), 0.25 s chunks, in each
    layout."""
    n = 3000
    out = tmp_path_factory.mktemp("full")
    data = synthetic(n)
    write(out, data, n, chunk_interval=0.25, layout=request.param)
    return out, data, n, request.param


def test_round_trip_is_exact(full):
    out, data, n, layout = full
    rec = load(out)
    assert rec.complete
    assert rec.scenario == SCENARIO
    assert rec.robot_names == ROBOTS and rec.wall_names == WALLS
    assert list(rec.robots) == ROBOTS
    for name in ROBOTS:
        track = rec.robots[name]
        assert len(track) == n
        assert_prefix(track, data[name])
        assert track.q is track["q"]
    assert rec.events == [
        {"t": 0.0, "kind": "started", "seed": 7},
        {"t": (n // 2) * DT, "kind": "collision", "robot": "r1", "wall": "wall",
         "force": [1.5, -0.25]},
        {"t": n * DT, "kind": "finished", "ticks": n},
    ]  # fmt: skip
    assert (out / SCENARIO_FILE).exists()


def test_file_is_valid_mcap(full):
    """mcap's own readers accept the file: CRCs, indexes, summary, and ROS 1 message bytes."""
    out, data, n, layout = full
    path = out / RECORDING_FILE
    with open(path, "rb") as f:
        records = list(StreamReader(f, validate_crcs=True).records)
    assert type(records[-1]).__name__ == "Footer"
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        topics = {ch.topic: ch for ch in summary.channels.values()}
        assert set(topics) == {"/events", "/robot/r1/state", "/robot/r2/state"}
        assert topics["/events"].message_encoding == "json"
        assert summary.schemas[topics["/events"].schema_id].encoding == "jsonschema"
        state = topics["/robot/r1/state"]
        assert json.loads(state.metadata["fleet.fields"])[0] == ["q", [7]]
        # Chunks close every 0.25 s of simulation time.
        spans = [(c.message_start_time, c.message_end_time) for c in summary.chunk_indexes]
        assert len(spans) >= 3.0 / 0.25
        assert all(end - start < 0.25e9 for start, end in spans)
        expected = [np.concatenate([[k * DT]] + [data["r1"][key][k].ravel() for key in SHAPES])
                    for k in range(n)]
        if layout == "rows":
            schema = summary.schemas[state.schema_id]
            assert (state.message_encoding, schema.encoding) == ("ros1", "ros1msg")
            assert b"float64[7] q\n" in schema.data and b"float64 t\n" in schema.data
            assert summary.statistics.message_count == 2 * n + 3
            k = 0
            for _, _channel, message in reader.iter_messages(topics=["/robot/r1/state"]):
                t = k * DT
                assert message.log_time == message.publish_time == round(t * 1e9)
                assert message.data == expected[k].tobytes()  # ROS 1: raw little-endian doubles
                k += 1
            assert k == n
        else:
            # one self-describing column block per channel and chunk, logged at its first tick
            schema = summary.schemas[state.schema_id]
            assert state.message_encoding == COLUMNS
            assert (schema.name, schema.encoding) == ("fleet.columns/1", "fleet.columns")
            spec = json.loads(schema.data)
            assert (spec["specification"], spec["version"]) == ("fleet.columns", 1)
            blocks = list(reader.iter_messages(topics=["/robot/r1/state"]))
            assert summary.statistics.message_count == 2 * len(blocks) + 3
            mine = [(c.message_start_time, c.message_end_time) for c in summary.chunk_indexes
                    if state.id in c.message_index_offsets]
            assert len(blocks) == len(mine) >= 3.0 / 0.25
            k = 0
            for (_, _channel, message), (start, end) in zip(blocks, mine, strict=True):
                rows = decode_blocks([message.data], len(expected[0]))
                assert message.log_time == start == round(k * DT * 1e9)
                assert end >= round((k + len(rows) - 1) * DT * 1e9)  # the chunk spans its rows
                assert rows.tobytes() == np.array(expected[k : k + len(rows)]).tobytes()
                k += len(rows)
            assert k == n
    # Every chunk's message indexes sit where its chunk index says, and point at messages with
    # the indexed log times (readers seek with them; mcap's iterator above does not need them).
    raw = path.read_bytes()
    with open(path, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    indexed = 0
    for index, chunk in zip(summary.chunk_indexes, chunks, strict=True):
        body = zstandard.ZstdDecompressor().decompress(chunk.data, chunk.uncompressed_size)
        for channel_id, offset in index.message_index_offsets.items():
            opcode, length, cid, entries_len = struct.unpack_from("<BQHI", raw, offset)
            assert (opcode, cid) == (Opcode.MESSAGE_INDEX, channel_id)
            entries = np.frombuffer(raw, "<u8", entries_len // 8, offset + 15).reshape(-1, 2)
            for log_time, rec_offset in entries.tolist():
                op, _, mcid, _, mlog = struct.unpack_from("<BQHIQ", body, rec_offset)
                assert (op, mcid, mlog) == (Opcode.MESSAGE, channel_id, log_time)
            indexed += len(entries)
    assert indexed == summary.statistics.message_count


def test_recordings_are_deterministic(tmp_path, full):
    """The same ticks give the same file, byte for byte (nothing from the wall clock)."""
    out, data, n, layout = full
    write(tmp_path, data, n, chunk_interval=0.25, layout=layout)
    assert (tmp_path / RECORDING_FILE).read_bytes() == (out / RECORDING_FILE).read_bytes()


def truncated_copy(src: Path, dst: Path, size: int) -> Path:
    dst.mkdir(parents=True, exist_ok=True)
    shutil.copy(src / SCENARIO_FILE, dst / SCENARIO_FILE)
    with open(src / RECORDING_FILE, "rb") as f:
        (dst / RECORDING_FILE).write_bytes(f.read(size))
    return dst


def test_truncated_file_loads_up_to_its_last_complete_chunk(full, tmp_path):
    out, data, n, layout = full
    raw_size = (out / RECORDING_FILE).stat().st_size
    with open(out / RECORDING_FILE, "rb") as f:
        summary = make_reader(f).get_summary()
    chunks = summary.chunk_indexes
    robot_ids = {cid for cid, ch in summary.channels.items() if ch.topic.startswith("/robot/")}
    # (end offset of a chunk record, robot ticks in it and all the chunks before it: a row
    # message is one, a column block says how many rows it holds)
    def ticks(m: Message) -> int:
        return 1 if layout == "rows" else struct.unpack_from("<I", m.data, 4)[0]

    with open(out / RECORDING_FILE, "rb") as f:
        chunk_records = [
            r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)
        ]
    assert len(chunk_records) == len(chunks)
    messages_before, total = [], 0
    for index, chunk in zip(chunks, chunk_records, strict=True):
        msgs = [r for r in breakup_chunk(chunk) if isinstance(r, Message)]
        total += sum(ticks(m) for m in msgs if m.channel_id in robot_ids)
        messages_before.append((index.chunk_start_offset + index.chunk_length, total))

    rng = np.random.default_rng(1)
    offsets = {0, 3, 8, 20, 60, raw_size - 1, raw_size - 8, raw_size - 30}
    for c in chunks:
        end = c.chunk_start_offset + c.chunk_length
        offsets |= {c.chunk_start_offset + 1, end - 1, end}
    offsets |= set(rng.integers(0, raw_size, size=10).tolist())
    last = -1
    for i, size in enumerate(sorted(offsets)):
        cut = truncated_copy(out, tmp_path / f"cut{i}", size)
        rec = load(cut)
        assert not rec.complete
        got = sum(len(tr) for tr in rec.robots.values())
        expected = max([m for end, m in messages_before if end <= size], default=0)
        assert got == expected, size
        assert got >= last
        last = got
        if size >= 200:  # past the header and the fleet metadata record
            assert rec.robot_names == ROBOTS and rec.wall_names == WALLS
        assert rec.scenario == SCENARIO
        for name, track in rec.robots.items():
            if len(track):
                assert_prefix(track, data[name])


def test_garbage_tail_and_bad_magic(full, tmp_path):
    out, data, n, layout = full
    raw = (out / RECORDING_FILE).read_bytes()
    cut = truncated_copy(out, tmp_path / "garbage", len(raw) // 2)
    with open(cut / RECORDING_FILE, "ab") as f:
        f.write(b"\x06" + b"\xff" * 7 + os.urandom(500))  # a chunk opcode and a huge length
    rec = load(cut)
    assert not rec.complete and 0 < len(rec.robots["r1"]) < n
    assert_prefix(rec.robots["r1"], data["r1"])
    (cut / RECORDING_FILE).write_bytes(b"not an mcap file")
    with pytest.raises(ValueError, match="not an MCAP"):
        load(cut)
    with pytest.raises(FileNotFoundError):
        load(tmp_path / "nothing")


def test_open_file_is_readable_and_loses_at_most_one_chunk(tmp_path):
    """While the writer runs, the file on disk already holds all but the open chunk."""
    n, interval = 2500, 0.3
    data = synthetic(n, seed=2)
    rec = Recorder(tmp_path, scenario=SCENARIO, robots=ROBOTS, walls=WALLS, chunk_interval=interval)
    for k in range(n):
        for name in ROBOTS:
            rec.robot_tick(name, k * DT, {key: v[k] for key, v in data[name].items()})
        if k % 400 == 399:
            now = k * DT
            loaded = load(tmp_path)
            assert not loaded.complete
            for name in ROBOTS:
                track = loaded.robots[name]
                assert len(track) and track.t[-1] >= now - interval - DT
                assert_prefix(track, data[name])
    rec.event(n * DT, "fault", robot="r2", reason="deadline missed")  # a fault is flushed at once
    assert load(tmp_path).events[-1]["kind"] == "fault"
    rec.close()
    assert not load(tmp_path).complete  # a proper end, but no "finished" event


CHILD = """
import sys
import numpy as np
from fleet.recording import Recorder

dt = 1e-3
rec = Recorder(sys.argv[1], scenario={"name": "killed"}, robots=["r1", "r2"], walls=["wall"])
rec.event(0.0, "started")
for k in range(120_000):  # far longer than the test waits; the parent kills it
    t = k * dt
    for i, name in enumerate(("r1", "r2")):
        rec.robot_tick(name, t, {"q": np.full(7, k + i * 0.5), "wall_pen": np.array([t])})
    if k == 1500:
        print("ready", t, flush=True)
"""


def test_killed_writer_leaves_a_readable_recording(tmp_path):
    script = tmp_path / "child.py"
    script.write_text(textwrap.dedent(CHILD))
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen(
        [sys.executable, str(script), str(out)],
        stdout=subprocess.PIPE,
        env=env,
        cwd=REPO,
        start_new_session=True,  # its own process group, killed as a whole below
    )
    try:
        with selectors.DefaultSelector() as sel:
            sel.register(proc.stdout, selectors.EVENT_READ)
            assert sel.select(timeout=30), "the writer did not report in time"
        line = proc.stdout.readline().decode().split()
        assert line[0] == "ready", line
        ready_t = float(line[1])
        os.killpg(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait(timeout=10)
        proc.stdout.close()
    rec = load(out)
    assert not rec.complete
    assert rec.events[0]["kind"] == "started"
    for i, name in enumerate(("r1", "r2")):
        track = rec.robots[name]
        n = len(track)
        assert track.t[-1] >= ready_t - 0.5 - DT  # at most the open 0.5 s chunk is lost
        k = np.arange(n)
        assert np.array_equal(track.t, k * DT)
        assert np.array_equal(track.q, np.repeat(k + i * 0.5, 7).reshape(n, 7).astype(float))
        assert np.array_equal(track.wall_pen[:, 0], k * DT)


def test_scalars_zero_size_fields_and_multi_dim_shapes(tmp_path):
    with Recorder(tmp_path, scenario={}, robots=["solo"], walls=[]) as rec:
        for k in range(50):
            rec.robot_tick(
                "solo",
                k * DT,
                {
                    "x": float(k),  # a Python float: converted at every tick, still exact
                    "i": np.array([k, -k]),  # ints too (exactly, below 2**53)
                    "wall_force": np.zeros(0),
                    "wall_pen": np.zeros(0),
                    "m": np.arange(6.0).reshape(2, 3) * k,
                    "s": np.float64(-k),
                },
            )
        rec.event(50 * DT, "finished")
    track = load(tmp_path).robots["solo"]
    assert track.x.shape == (50,) and np.array_equal(track.x, np.arange(50.0))
    assert track.wall_force.shape == (50, 0) and track.wall_pen.shape == (50, 0)
    assert track.m.shape == (50, 2, 3) and np.array_equal(
        track.m[7], np.arange(6.0).reshape(2, 3) * 7
    )
    assert np.array_equal(track.s, -np.arange(50.0))
    assert track.i.dtype == np.float64 and np.array_equal(track.i[:, 1], -np.arange(50.0))
    assert load(tmp_path).complete


def test_recorder_refuses_what_it_cannot_record_exactly(tmp_path):
    rec = Recorder(tmp_path, scenario={}, robots=["r1", "r2"])
    good = {"q": np.zeros(7), "tau": np.zeros(4)}
    with pytest.raises(ValueError, match="did you mean 'r1'"):
        rec.robot_tick("r11", 0.0, good)
    with pytest.raises(ValueError, match="not numeric"):
        rec.robot_tick("r2", 0.0, {"q": "seven"})
    with pytest.raises(ValueError, match="field name"):
        rec.robot_tick("r2", 0.0, {"bad-name": np.zeros(1)})
    rec.robot_tick("r1", 0.0, good)
    with pytest.raises(ValueError, match="shape"):
        rec.robot_tick("r1", DT, {"q": np.zeros(6), "tau": np.zeros(4)})
    with pytest.raises(ValueError, match="keys"):
        rec.robot_tick("r1", DT, {"q": np.zeros(7)})
    with pytest.raises(ValueError, match="keys"):
        rec.robot_tick("r1", DT, {**good, "extra": np.zeros(1)})
    with pytest.raises(ValueError, match=">= 0"):
        rec.robot_tick("r1", -1.0, good)
    rec.robot_tick("r1", DT, {"q": list(range(7)), "tau": np.zeros(4)})  # converted, not refused
    rec.close()
    rec.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        rec.robot_tick("r1", 2 * DT, good)
    with pytest.raises(RuntimeError, match="closed"):
        rec.event(2 * DT, "late")
    track = load(tmp_path).robots["r1"]
    assert np.array_equal(track.q[1], np.arange(7.0)) and len(track) == 2
    assert len(load(tmp_path).robots["r2"]) == 0  # the refused first ticks left no channel
    with pytest.raises(ValueError, match="duplicate robot"):
        Recorder(tmp_path / "dup", scenario={}, robots=["a", "a"])


def test_context_manager_closes_on_error(tmp_path):
    with pytest.raises(ZeroDivisionError), Recorder(tmp_path, {}, robots=["r1"]) as rec:
        rec.robot_tick("r1", 0.0, {"q": np.ones(7)})
        1 / 0  # noqa: B018
    with open(tmp_path / RECORDING_FILE, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == 1
    rec = load(tmp_path)
    assert not rec.complete and len(rec.robots["r1"]) == 1


def test_empty_recording(tmp_path):
    Recorder(tmp_path, {"a": 1}, robots=["r1"], walls=["w"]).close()
    rec = load(tmp_path)
    assert rec.robot_names == ["r1"] and len(rec.robots["r1"]) == 0 and rec.events == []
    assert not rec.complete


def test_extra_tracks_round_trip(tmp_path):
    """Non-robot streams (the payload) are recorded per tick and read back bit for bit."""
    rng = np.random.default_rng(3)
    poses = rng.normal(size=(300, 3))
    with Recorder(tmp_path, scenario={"name": "x"}, robots=["r1"], tracks=["payload"]) as rec:
        for k in range(300):
            rec.robot_tick("r1", k * 1e-3, {"q": rng.normal(size=7)})
            rec.track_tick("payload", k * 1e-3, {"pose": poses[k]})
        rec.event(0.3, "finished")
    out = load(tmp_path)
    assert list(out.tracks) == ["payload"]
    assert np.array_equal(out.tracks["payload"].pose, poses)
    assert out.robot_names == ["r1"]
    with pytest.raises(ValueError, match="unknown robot"):
        Recorder(tmp_path / "b", scenario={}, robots=["r1"]).track_tick("payload", 0.0, {})


def test_differences_finds_one_changed_bit(tmp_path):
    """The determinism check itself: equal runs give nothing, one flipped bit is named."""
    rng = np.random.default_rng(5)
    q = rng.normal(size=(50, 7))

    def write(d, q):
        with Recorder(d, scenario={"name": "x"}, robots=["r1"], tracks=["payload"]) as rec:
            for k in range(50):
                rec.robot_tick("r1", k * 1e-3, {"q": q[k]})
                rec.track_tick("payload", k * 1e-3, {"pose": q[k, :3]})
            rec.event(0.05, "finished")
        return load(d)

    a, b = write(tmp_path / "a", q), write(tmp_path / "b", q)
    assert differences(a, b) == []
    q2 = q.copy()
    q2[17, 4] = np.nextafter(q2[17, 4], np.inf)
    c = write(tmp_path / "c", q2)
    assert differences(a, c) == ["robot r1: field 'q' differs"]


def test_robot_rows_write_the_same_file_as_robot_tick(tmp_path):
    """Every robot's rows of a tick at once (the batched tick's path) give the same file, byte
    for byte, as a tick per robot, however the two take turns, across chunks and with a
    track between."""
    n = 1200
    data = synthetic(n, seed=5)
    keys = list(SHAPES)

    def row(name: str, k: int) -> np.ndarray:
        return np.concatenate([[k * DT]] + [data[name][key][k].ravel() for key in keys])

    files, batched = {}, 0
    for kind in ("ticks", "mixed"):
        with Recorder(tmp_path / kind, SCENARIO, robots=ROBOTS, walls=WALLS, tracks=["payload"],
                      chunk_interval=0.1) as rec:
            for k in range(n):
                t = k * DT
                width = rec.takes_rows(t)
                if kind == "mixed" and width and (k // 37) % 3 != 1:
                    assert width == len(row(ROBOTS[0], k))
                    rec.robot_rows(t, np.stack([row(name, k) for name in ROBOTS]))
                    batched += 1
                else:
                    for name in ROBOTS:
                        rec.robot_tick(name, t, {key: data[name][key][k] for key in keys})
                rec.track_tick("payload", t, {"pose": np.array([t, -t, 0.5 * t])})
        files[kind] = (tmp_path / kind / RECORDING_FILE).read_bytes()
    assert n / 2 < batched < n
    assert files["mixed"] == files["ticks"]
    with pytest.raises(ValueError, match="shape"):
        with Recorder(tmp_path / "bad", SCENARIO, robots=ROBOTS, walls=WALLS) as rec:
            for name in ROBOTS:
                rec.robot_tick(name, 0.0, {key: data[name][key][0] for key in keys})
            rec.robot_rows(DT, np.zeros((len(ROBOTS), 3)))
    with Recorder(tmp_path / "rows", SCENARIO, robots=ROBOTS, layout="rows") as rec:
        for name in ROBOTS:
            rec.robot_tick(name, 0.0, {key: data[name][key][0] for key in keys})
        assert rec.takes_rows(DT) == 0  # one message per tick: nothing to gain
