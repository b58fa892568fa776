"""The run in ROS 2's terms: the ROS 2 recording (``fleet export DIR --format ros2``) read back
with rosbags' ``AnyReader`` and a ROS 2 distribution's typestore, value for value against
:func:`fleet.recording.load`; the type hashes against ones ROS 2 itself published."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from mcap.reader import make_reader  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from fleet.cli import main  # noqa: E402
from fleet.recording import load  # noqa: E402
from fleet.recording import ros2 as fleet_ros2  # noqa: E402
from fleet.scenario import load as load_scenario  # noqa: E402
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
    import json

    rec = load(corridor)
    events = [json.loads(m.data) for _, m in read_all(exported)["/events"]]
    assert [e["kind"] for e in events] == [e["kind"] for e in rec.events]
    assert main(["export", str(corridor), "--format", "ros2", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "ros2.mcap").read_bytes() == exported.read_bytes()


def test_export_refuses_a_rate_and_a_missing_run(corridor, tmp_path, capsys):
    assert main(["export", str(corridor), "--format", "ros2", "--rate", "10"]) == 2
    assert "--rate" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "none"), "--format", "ros2"]) == 2
    assert "no recording" in capsys.readouterr().err
