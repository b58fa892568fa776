"""The run in ROS 2's terms: the ROS 2 recording (``fleet export DIR --format ros2``) read back
with rosbags' ``AnyReader`` and a ROS 2 distribution's typestore, value for value against
:func:`fleet.recording.load`; the type hashes against ones ROS 2 itself published."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from mcap.reader import make_reader  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from fleet.cli import main  # noqa: E402
from fleet.recording import differences, load  # noqa: E402
from fleet.recording import ros2 as fleet_ros2  # noqa: E402
from fleet.scenario import load as load_scenario  # noqa: E402
from fleet.scenario import loads as load_scenario_text_  # noqa: E402
from fleet.sim.runner import run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CORRIDOR = ROOT / "scenarios/transport/box_corridor.yaml"

# Type hashes as ROS 2 (rosidl, REP 2011) computes them, seen on the wire of real ROS 2 Jazzy
# graphs: std_msgs/String in rmw_zenoh's design document (the talker's key expression),
# JointState and TFMessage in the key expressions of a robot's rmw_zenoh graph.
PUBLISHED = {
    "std_msgs/msg/String":
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    "sensor_msgs/msg/JointState":
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
    "tf2_msgs/msg/TFMessage":
        "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
}


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    d = tmp_path_factory.mktemp("corridor")
    sc = load_scenario(CORRIDOR, ["duration=0.8", "metrics.settle_time=0.2"])
    run(sc, d, progress=False)
    return d


@pytest.fixture(scope="module")
def exported(corridor):
    assert main(["export", str(corridor), "--format", "ros2"]) == 0
    return corridor / "ros2.mcap"


def load_scenario_text(text: str) -> dict:
    return load_scenario_text_(text, source="<fleet metadata>").to_dict()


def read_all(path: Path) -> dict[str, list[tuple[int, object]]]:
    """Every message of the ROS 2 recording by topic, decoded by rosbags with the definitions
    the file carries (checked against the distribution's hashes by AnyReader)."""
    out: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for conn, t, raw in r.messages():
            out.setdefault(conn.topic, []).append((t, r.deserialize(raw, conn.msgtype)))
    return out


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def same(a, b) -> None:
    """Equal bit for bit (NaN included)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape and a.tobytes() == b.tobytes(), (a, b)


def test_type_hashes_are_the_ones_ros2_publishes():
    for typename, want in PUBLISHED.items():
        assert fleet_ros2.type_hash(typename) == want
    assert fleet_ros2.dds_type("sensor_msgs/msg/JointState") == \
        "sensor_msgs::msg::dds_::JointState_"


def test_the_file_is_a_ros2_mcap_of_standard_types_without_metadata_yaml(exported):
    assert not (exported.parent / "metadata.yaml").exists()
    with open(exported, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        schemas = summary.schemas.values()
        assert {s.encoding for s in schemas} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        for c in summary.channels.values():
            name = summary.schemas[c.schema_id].name
            assert c.metadata["topic_type_hash"] == fleet_ros2.type_hash(name)
            assert "offered_qos_profiles" in c.metadata
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert metadata["rosbag2"] == {"ROS_DISTRO": "jazzy"}
        assert load_scenario(exported.parent / "scenario.yaml").to_dict() == \
            load_scenario_text(metadata["fleet"]["scenario"])
        names = {s.name for s in schemas}
        assert {"sensor_msgs/msg/JointState", "geometry_msgs/msg/WrenchStamped",
                "geometry_msgs/msg/PoseStamped", "geometry_msgs/msg/TwistStamped",
                "tf2_msgs/msg/TFMessage"} <= names


def test_every_joint_position_wrench_and_pose_equals_the_fleet_recording(exported, corridor):
    rec = load(corridor)
    msgs = read_all(exported)
    n = len(rec.robots["front_left"])
    assert n == 800
    for name, tr in rec.robots.items():
        ns = [round(float(t) * 1e9) for t in tr.t]
        js = msgs[f"/robot/{name}/joint_states"]
        assert len(js) == n
        assert [t for t, _ in js] == ns and [stamp_ns(m) for _, m in js] == ns
        assert list(js[0][1].name) == ["theta_R", "theta_L", "theta_1", "theta_2"]
        same([m.position for _, m in js], tr.q[:, 3:])
        same([m.velocity for _, m in js], tr.zd)
        same([m.effort for _, m in js], tr.tau)
        for topic, key in (("wrist_wrench", "F_meas"), ("pin_wrench", "F_pin")):
            ws = [m for _, m in msgs[f"/robot/{name}/{topic}"]]
            assert [m.header.frame_id for m in ws[:1]] == ["world"]
            same([[m.wrench.force.x, m.wrench.force.y] for m in ws], tr[key])
            same([[m.wrench.force.z, m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z]
                  for m in ws], np.zeros((n, 4)))
        same([[m.point.x, m.point.y] for _, m in msgs[f"/robot/{name}/ee_des"]], tr.ee_des)
    pl = rec.tracks["payload"]
    for topic, key in (("/payload/pose", "pose"), ("/payload/pose_des", "pose_des")):
        ps = [m.pose for _, m in msgs[topic]]
        same([[p.position.x, p.position.y] for p in ps], pl[key][:, :2])
        # the heading as a rotation about z: the quaternion of the recorded angle, and back
        theta = pl[key][:, 2]
        same([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
              for p in ps], [[0.0, 0.0, math.sin(th / 2), math.cos(th / 2)] for th in theta])
        back = [2 * math.atan2(p.orientation.z, p.orientation.w) for p in ps]
        np.testing.assert_allclose(back, theta, rtol=0, atol=1e-15)
    tw = [m.twist for _, m in msgs["/payload/twist"]]
    same([[v.linear.x, v.linear.y, v.angular.z] for v in tw], pl.vel)
    pw = [m.wrench for _, m in msgs["/payload/pin_wrench"]]
    same([[w.force.x, w.force.y, w.torque.z] for w in pw], pl.pin_wrench)


def test_tf_puts_each_base_and_the_payload_where_the_recording_has_them(exported, corridor):
    rec = load(corridor)
    tfs = read_all(exported)["/tf"]
    assert len(tfs) == len(rec.robots["front_left"])
    for i in (0, len(tfs) // 2, len(tfs) - 1):
        frames = {tf.child_frame_id: tf for tf in tfs[i][1].transforms}
        assert set(frames) == {f"{n}/base_link" for n in rec.robot_names} | {"payload"}
        for child, (x, y, th) in [(f"{n}/base_link", rec.robots[n].q[i, :3])
                                  for n in rec.robot_names] + \
                [("payload", rec.tracks["payload"].pose[i])]:
            tf = frames[child]
            assert tf.header.frame_id == "world"
            assert (tf.transform.translation.x, tf.transform.translation.y) == (x, y)
            assert tf.transform.rotation.z == math.sin(th / 2)


def test_events_are_the_recordings_and_the_same_recording_gives_the_same_bytes(
        exported, corridor, tmp_path):
    rec = load(corridor)
    events = [json.loads(m.data) for _, m in read_all(exported)["/events"]]
    assert [e["kind"] for e in events] == [e["kind"] for e in rec.events]
    assert main(["export", str(corridor), "--format", "ros2", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "ros2.mcap").read_bytes() == exported.read_bytes()


def test_the_messages_laid_out_at_once_are_rosbags_messages_bit_for_bit(corridor):
    """The export's fast path against its reference (every message serialized by rosbags)."""
    rec = load(corridor)
    enc = fleet_ros2.Encoder(rec.robot_names)
    fast = fleet_ros2._ticks_fast(rec, enc)
    assert fast is not None
    assert list(fast) == list(fleet_ros2._ticks(rec, enc))


def test_a_run_without_a_payload_has_the_topics_it_fills(tmp_path):
    sc = load_scenario(ROOT / "scenarios/paper/test2.yaml", ["duration=0.3",
                                                             "metrics.settle_time=0.1"])
    run(sc, tmp_path, progress=False)
    rec = load(tmp_path)
    enc = fleet_ros2.Encoder(rec.robot_names)
    fast = fleet_ros2._ticks_fast(rec, enc)
    assert fast is not None and list(fast) == list(fleet_ros2._ticks(rec, enc))
    msgs = read_all(fleet_ros2.export(tmp_path))
    (name,) = rec.robot_names
    assert set(msgs) == {f"/robot/{name}/joint_states", f"/robot/{name}/wrist_wrench",
                         f"/robot/{name}/ee_des", "/tf", "/events"}
    same([m.wrench.force.x for _, m in msgs[f"/robot/{name}/wrist_wrench"]],
         rec.robots[name].F_meas[:, 0])


def test_export_refuses_a_rate_and_a_missing_run(corridor, tmp_path, capsys):
    assert main(["export", str(corridor), "--format", "ros2", "--rate", "10"]) == 2
    assert "--rate" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "none"), "--format", "ros2"]) == 2
    assert "no recording" in capsys.readouterr().err


# -- the live topics -----------------------------------------------------------------------

KEY = re.compile(r"^(?P<domain>\d+)/(?P<topic>.+)/(?P<type>[a-z0-9_]+::msg::dds_::[A-Za-z0-9]+_)"
                 r"/(?P<hash>RIHS01_[0-9a-f]{64})$")
# rmw_zenoh's grammar: @ros2_lv/<domain>/<zid>/<nid>/<id>/<entity>/<enclave>/<namespace>/<node>
# and, for a publisher, /<topic>/<type>/<type hash>/<qos> (every / of a name as %)
NODE_TOKEN = re.compile(r"^@ros2_lv/(?P<domain>\d+)/(?P<zid>[0-9a-f]{1,32})/(?P<nid>\d+)/"
                        r"(?P<id>\d+)/NN/%/%/(?P<node>[A-Za-z0-9_]+)$")
PUB_TOKEN = re.compile(r"^@ros2_lv/(?P<domain>\d+)/(?P<zid>[0-9a-f]{1,32})/(?P<nid>\d+)/"
                       r"(?P<id>\d+)/MP/%/%/(?P<node>[A-Za-z0-9_]+)/(?P<topic>%[^/]+)/"
                       r"(?P<type>[a-z0-9_]+::msg::dds_::[A-Za-z0-9]+_)/"
                       r"(?P<hash>RIHS01_[0-9a-f]{64})/(?P<qos>[^/]*)$")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _ros_type(dds: str) -> str:
    pkg, kind, _, name = dds.split("::")
    return f"{pkg}/{kind}/{name[:-1]}"


def _kill_group(p: subprocess.Popen) -> None:
    try:
        os.killpg(p.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    p.wait(timeout=10)


def test_a_ros2_run_publishes_rmw_zenoh_keys_and_tokens_that_rosbags_decodes(tmp_path):
    """A plain Zenoh session (no ROS 2 anywhere) in the place of rmw_zenoh's router: what the
    run puts on it decodes with rosbags, equals the recording at each message's tick, carries
    rmw_zenoh's attachment, and is announced by tokens of rmw_zenoh's grammar."""
    import xxhash
    import zenoh

    port = _free_port()
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    lock = threading.Lock()
    samples: dict[str, list[tuple[bytes, bytes | None]]] = {}
    tokens: list[tuple[str, str]] = []

    def on_sample(s) -> None:
        with lock:
            samples.setdefault(str(s.key_expr), []).append(
                (bytes(s.payload.to_bytes()),
                 None if s.attachment is None else bytes(s.attachment.to_bytes())))

    def on_token(s) -> None:
        with lock:
            tokens.append((str(s.kind).rsplit(".", 1)[-1], str(s.key_expr)))

    session = zenoh.open(c)
    out = tmp_path / "live"
    before = time.time_ns()
    try:
        session.declare_subscriber("7/**", on_sample)
        session.liveliness().declare_subscriber("@ros2_lv/7/**", on_token, history=True)
        p = subprocess.Popen(
            [sys.executable, "-m", "fleet.cli", "run", str(CORRIDOR), "--headless", "-q",
             "--mode", "inprocess", "--out", str(out), "--ros2", "7", "--ros2-connect",
             f"tcp/127.0.0.1:{port}", "--set", "duration=3", "--set", "metrics.settle_time=1"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            start_new_session=True)
        peers: set[str] = set()  # who joined our session while the run went on
        try:
            end = time.monotonic() + 300
            while p.poll() is None and time.monotonic() < end:
                peers |= {str(z) for z in session.info.peers_zid()}
                time.sleep(0.05)
            stdout, stderr = p.communicate(timeout=60)
        finally:
            _kill_group(p)
        assert p.returncode == 0, stderr
        assert f"ROS 2: domain 7 via tcp/127.0.0.1:{port}" in stdout
        # the publisher leaves: every token it declared is withdrawn (wait on the deletes)
        end = time.monotonic() + 30
        while time.monotonic() < end:
            with lock:
                kinds = [k for k, _ in tokens]
            if kinds and kinds.count("DELETE") == kinds.count("PUT"):
                break
            time.sleep(0.05)
    finally:
        session.close()
    after = time.time_ns()

    rec = load(out)
    ts = get_typestore(Stores.ROS2_JAZZY)
    puts = [key for kind, key in tokens if kind == "PUT"]
    assert sorted(puts) == sorted(key for kind, key in tokens if kind == "DELETE")
    nodes = [m for m in map(NODE_TOKEN.match, puts) if m]
    pubs = [m for m in map(PUB_TOKEN.match, puts) if m]
    assert len(nodes) == 1 and len(nodes) + len(pubs) == len(puts), puts
    node = nodes[0]
    assert node["id"] == node["nid"] and node["node"] == "fleet" and node["domain"] == "7"
    zids = {m["zid"] for m in [node, *pubs]}
    assert len(zids) == 1 and zids <= peers  # the publisher's own session id, as zenoh says it
    assert len({m["id"] for m in pubs}) == len(pubs)
    by_topic = {}
    for m in pubs:
        assert m["nid"] == node["nid"] and m["node"] == "fleet" and m["qos"] == "::,10:,:,:,,"
        assert m["hash"] == ts.hash_rihs01(_ros_type(m["type"]))
        by_topic[m["topic"].replace("%", "/")] = m

    topics = {}
    for key, got in samples.items():
        k = KEY.match(key)
        assert k is not None and k["domain"] == "7", key
        topic = "/" + k["topic"]
        tok = by_topic[topic]  # every key is announced by its publisher's token
        assert (tok["type"], tok["hash"]) == (k["type"], k["hash"])
        gid = xxhash.xxh3_128_intdigest(tok.group(0).encode()).to_bytes(16, "little")
        seqs = []
        for _, att in got:
            assert att is not None and len(att) == 33 and att[16] == 16 and att[17:] == gid
            seqs.append(int.from_bytes(att[:8], "little", signed=True))
            assert before <= int.from_bytes(att[8:16], "little", signed=True) <= after
        assert seqs == sorted(set(seqs)) and seqs[0] >= 1
        topics[topic] = [ts.deserialize_cdr(payload, _ros_type(k["type"])) for payload, _ in got]

    names = rec.robot_names
    assert set(topics) >= {f"/robot/{n}/joint_states" for n in names} | {
        "/payload/pose", "/tf", "/clock", "/events"}
    # each message holds the recorded values of the tick it is stamped with
    for n in names:
        tr = rec.robots[n]
        row = {round(float(t) * 1e9): i for i, t in enumerate(tr.t)}
        for m in topics[f"/robot/{n}/joint_states"]:
            i = row[stamp_ns(m)]
            same(m.position, tr.q[i, 3:])
            assert list(m.name) == ["theta_R", "theta_L", "theta_1", "theta_2"]
        for m in topics[f"/robot/{n}/pin_wrench"]:
            same([m.wrench.force.x, m.wrench.force.y], tr.F_pin[row[stamp_ns(m)]])
    pl = rec.tracks["payload"]
    row = {round(float(t) * 1e9): i for i, t in enumerate(pl.t)}
    for m in topics["/payload/pose"]:
        same([m.pose.position.x, m.pose.position.y], pl.pose[row[stamp_ns(m)], :2])
    kinds = [json.loads(m.data)["kind"] for m in topics["/events"]]
    assert "finished" in kinds
    clock = [m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in topics["/clock"]]
    assert clock == sorted(clock) and clock[-1] > 0
    # it only listens: the run records what it records without it
    ref = tmp_path / "ref"
    run(load_scenario(CORRIDOR, ["duration=3", "metrics.settle_time=1"]), ref, progress=False)
    assert differences(rec, load(ref)) == []


def test_a_bad_domain_is_an_input_error_before_anything_starts(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("ROS_DOMAIN_ID", "999")
    assert main(["run", str(CORRIDOR), "--headless", "--ros2", "--out",
                 str(tmp_path / "r")]) == 2
    assert "ROS_DOMAIN_ID" in capsys.readouterr().err
    assert not (tmp_path / "r" / "recording.mcap").exists()
    assert main(["run", str(CORRIDOR), "--headless", "--ros2", "233"]) == 2
    assert "0 to 232" in capsys.readouterr().err
