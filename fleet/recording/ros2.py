"""A run in ROS 2's terms: standard message types, CDR-encoded, for the ROS 2 recording
(:func:`export`, ``fleet export DIR --format ros2``) and the live ROS 2 topics
(:mod:`fleet.runtime.ros2_publisher`, ``fleet run --ros2``).

The message types, their ``ros2msg`` definitions, their CDR encoding and their type hashes
(REP 2011, ``RIHS01_<sha256 hex>``) come from the typestore of a ROS 2 distribution in
``rosbags`` (:data:`DISTRO`; the ``ros2`` extra: ``pip install 'fleet-wmm[ros2]'``).

Topics (SI units; frame ``world`` unless named otherwise; the stamp is the simulation time of
the tick):

- ``/robot/<name>/joint_states`` (``sensor_msgs/msg/JointState``): the wheel angles and the
  arm's absolute link angles ``theta_R, theta_L, theta_1, theta_2`` (rad, as ``q[3:]`` of the
  recording), their rates ``zd`` (rad/s) and the motor torques ``tau`` (N m);
- ``/robot/<name>/wrist_wrench`` and ``/robot/<name>/pin_wrench``
  (``geometry_msgs/msg/WrenchStamped``): the measured wrist force ``F_meas`` and the pin force
  ``F_pin`` on the robot (N; no moment: a pin transmits none);
- ``/robot/<name>/ee_des`` (``geometry_msgs/msg/PointStamped``): the end-effector reference;
- ``/payload/pose`` and ``/payload/pose_des`` (``geometry_msgs/msg/PoseStamped``): the
  payload's pose and its planned pose (``x, y`` and the heading as a rotation about ``z``);
- ``/payload/twist`` (``geometry_msgs/msg/TwistStamped``): ``vx, vy`` and ``omega``;
- ``/payload/pin_wrench`` (``geometry_msgs/msg/WrenchStamped``): the pins' resultant on the
  payload (``Fx, Fy``, N; ``Mz``, N m);
- ``/tf`` (``tf2_msgs/msg/TFMessage``): ``world`` to ``payload`` and to each
  ``<name>/base_link`` (the axle midpoint, heading ``phi``);
- ``/events`` (``std_msgs/msg/String``): each run event as the JSON of the recording's
  ``/events`` channel.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Collection, Iterator, Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["DISTRO", "FILE", "Encoder", "Ros2Error", "definition", "dds_type", "export",
           "type_hash", "typestore"]

DISTRO = "ROS2_JAZZY"  # the rosbags typestore the definitions and hashes come from
FILE = "ros2.mcap"  # the ROS 2 recording's name in its folder
WORLD = "world"
JOINTS = ("theta_R", "theta_L", "theta_1", "theta_2")  # q[3:], zd and tau, in this order

JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH = "geometry_msgs/msg/WrenchStamped"
POINT = "geometry_msgs/msg/PointStamped"
POSE = "geometry_msgs/msg/PoseStamped"
TWIST = "geometry_msgs/msg/TwistStamped"
TF = "tf2_msgs/msg/TFMessage"
STRING = "std_msgs/msg/String"

# The QoS a rosbag2 recording offers for each topic (rosbag2's YAML of one profile: keep last
# 10, reliable, volatile, automatic liveliness; zero durations are the defaults).
_QOS = """- history: 1
  depth: 10
  reliability: 1
  durability: 2
  deadline:
    sec: 0
    nsec: 0
  lifespan:
    sec: 0
    nsec: 0
  liveliness: 1
  liveliness_lease_duration:
    sec: 0
    nsec: 0
  avoid_ros_namespace_conventions: false"""


class Ros2Error(RuntimeError):
    """What the ROS 2 side cannot do (e.g. ``rosbags`` is not installed)."""


@cache
def typestore() -> Any:
    """The message types of :data:`DISTRO` (``rosbags``' typestore)."""
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise Ros2Error("ROS 2 messages need the 'rosbags' package: install the ros2 extra, "
                        "pip install 'fleet-wmm[ros2]'") from None
    return get_typestore(getattr(Stores, DISTRO))


def definition(typename: str) -> str:
    """The ``ros2msg`` definition of ``typename`` (e.g. ``sensor_msgs/msg/JointState``) with
    its dependencies, as rosbag2 writes it into an MCAP schema record."""
    return str(typestore().generate_msgdef(typename, ros_version=2)[0])


def type_hash(typename: str) -> str:
    """The type hash of REP 2011 (``RIHS01_`` and the SHA-256 of the type description)."""
    return str(typestore().hash_rihs01(typename))


def dds_type(typename: str) -> str:
    """The DDS name of a ROS 2 type, as ``rmw_zenoh`` puts it in key expressions:
    ``sensor_msgs/msg/JointState`` -> ``sensor_msgs::msg::dds_::JointState_``."""
    pkg, kind, name = typename.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def _yaw(theta: float) -> tuple[float, float, float, float]:
    """The quaternion ``(x, y, z, w)`` of a rotation by ``theta`` (rad) about ``z``."""
    return (0.0, 0.0, math.sin(0.5 * theta), math.cos(0.5 * theta))


class Encoder:
    """The CDR messages of a run's ticks for robots ``robots`` (scenario order).

    Each method takes one tick's values (SI units, world frame, as recorded) and its
    simulation time ``ns`` and returns ``(topic, bytes)`` pairs; :meth:`topics` names every
    topic's type.
    """

    def __init__(self, robots: Sequence[str],
                 joints: Mapping[str, Sequence[tuple[str, int, int, int]]] | None = None
                 ) -> None:
        ts = typestore()
        self.robots = tuple(robots)
        # a robot of another kind than the WMM: its kind's joints (robot.kind.RobotKind.joints)
        self.joints = {n: tuple(j) for n, j in (joints or {}).items()}
        self._ts = ts
        t = ts.types
        self._time, self._header = t["builtin_interfaces/msg/Time"], t["std_msgs/msg/Header"]
        self._js, self._v3 = t[JOINT_STATE], t["geometry_msgs/msg/Vector3"]
        self._wrench, self._wrench_s = t["geometry_msgs/msg/Wrench"], t[WRENCH]
        self._point, self._point_s = t["geometry_msgs/msg/Point"], t[POINT]
        self._pose, self._pose_s = t["geometry_msgs/msg/Pose"], t[POSE]
        self._quat = t["geometry_msgs/msg/Quaternion"]
        self._twist, self._twist_s = t["geometry_msgs/msg/Twist"], t[TWIST]
        self._tf, self._tf_s = t[TF], t["geometry_msgs/msg/TransformStamped"]
        self._transform = t["geometry_msgs/msg/Transform"]
        self._string = t[STRING]
        self._zero3 = self._v3(x=0.0, y=0.0, z=0.0)

    def topics(self, payload: bool = True, events: bool = True,
               fields: Mapping[str, Collection[str]] | None = None) -> dict[str, str]:
        """Every topic and its type: the robots' (and, with ``payload``, the payload's); with
        ``fields`` (each robot's recorded field names) only the topics they fill."""
        out: dict[str, str] = {}
        for r in self.robots:
            have = None if fields is None else set(fields[r])
            out[f"/robot/{r}/joint_states"] = JOINT_STATE
            for key, topic, typename in (("F_meas", "wrist_wrench", WRENCH),
                                         ("F_pin", "pin_wrench", WRENCH),
                                         ("ee_des", "ee_des", POINT)):
                if have is None or key in have:
                    out[f"/robot/{r}/{topic}"] = typename
        if payload:
            out |= {"/payload/pose": POSE, "/payload/pose_des": POSE, "/payload/twist": TWIST,
                    "/payload/pin_wrench": WRENCH}
        out["/tf"] = TF
        if events:
            out["/events"] = STRING
        return out

    # -- pieces ----------------------------------------------------------------------------

    def _head(self, ns: int, frame: str = WORLD) -> Any:
        sec, nsec = divmod(int(ns), 1_000_000_000)
        return self._header(stamp=self._time(sec=sec, nanosec=nsec), frame_id=frame)

    def _cdr(self, msg: Any, typename: str) -> bytes:
        return bytes(self._ts.serialize_cdr(msg, typename))

    def _v(self, x: float, y: float, z: float = 0.0) -> Any:
        return self._v3(x=float(x), y=float(y), z=float(z))

    def _pose_of(self, x: float, y: float, theta: float) -> Any:
        qx, qy, qz, qw = _yaw(float(theta))
        return self._pose(position=self._point(x=float(x), y=float(y), z=0.0),
                          orientation=self._quat(x=qx, y=qy, z=qz, w=qw))

    def wrench(self, ns: int, fx: float, fy: float, mz: float = 0.0) -> bytes:
        """A ``WrenchStamped`` of the force ``(fx, fy)`` (N) and moment ``mz`` (N m)."""
        return self._cdr(self._wrench_s(header=self._head(ns), wrench=self._wrench(
            force=self._v(fx, fy), torque=self._v(0.0, 0.0, mz))), WRENCH)

    def joint_state(self, ns: int, q: np.ndarray, zd: np.ndarray | None = None,
                    tau: np.ndarray | None = None,
                    joints: Sequence[tuple[str, int, int, int]] | None = None) -> bytes:
        """A ``JointState`` of ``q[3:]`` (rad) and, if given, the rates ``zd`` (rad/s) and the
        torques ``tau`` (N m); the frame is empty, as for joint states. ``joints``: a robot of
        another kind's (label, index in ``q``, ``zd``, ``tau``) each (None: the WMM's)."""
        empty = np.empty(0, dtype=np.float64)
        if joints is not None:
            msg = self._js(
                header=self._head(ns, ""), name=[j[0] for j in joints],
                position=np.array([q[j[1]] for j in joints], dtype=np.float64),
                velocity=empty if zd is None else np.array([zd[j[2]] for j in joints],
                                                           dtype=np.float64),
                effort=empty if tau is None else np.array([tau[j[3]] for j in joints],
                                                          dtype=np.float64))
            return self._cdr(msg, JOINT_STATE)
        msg = self._js(
            header=self._head(ns, ""), name=list(JOINTS),
            position=np.array(q[3:], dtype=np.float64),
            velocity=empty if zd is None else np.array(zd, dtype=np.float64),
            effort=empty if tau is None else np.array(tau, dtype=np.float64))
        return self._cdr(msg, JOINT_STATE)

    def point(self, ns: int, x: float, y: float) -> bytes:
        return self._cdr(self._point_s(header=self._head(ns),
                                       point=self._point(x=float(x), y=float(y), z=0.0)), POINT)

    def pose(self, ns: int, pose: Sequence[float] | np.ndarray) -> bytes:
        """A ``PoseStamped`` of the planar pose ``(x, y, theta)`` (m, rad)."""
        return self._cdr(self._pose_s(header=self._head(ns), pose=self._pose_of(*pose[:3])),
                         POSE)

    def twist(self, ns: int, vel: Sequence[float] | np.ndarray) -> bytes:
        """A ``TwistStamped`` of ``(vx, vy, omega)`` (m/s, rad/s)."""
        return self._cdr(self._twist_s(header=self._head(ns), twist=self._twist(
            linear=self._v(vel[0], vel[1]), angular=self._v(0.0, 0.0, vel[2]))), TWIST)

    def tf(self, ns: int, bases: Mapping[str, Sequence[float]],
           payload: Sequence[float] | np.ndarray | None) -> bytes:
        """A ``TFMessage``: ``world`` to each robot's ``<name>/base_link`` (``bases[name]`` =
        ``(x_c, y_c, phi)``) and to ``payload`` (its ``(x, y, theta)``)."""
        head = self._head(ns)
        frames: list[tuple[str, Sequence[float] | np.ndarray]] = [
            (f"{name}/base_link", pose) for name, pose in bases.items()]
        if payload is not None:
            frames.append(("payload", payload))
        transforms = []
        for child, (x, y, theta) in frames:
            qx, qy, qz, qw = _yaw(float(theta))
            transforms.append(self._tf_s(header=head, child_frame_id=child,
                                         transform=self._transform(
                                             translation=self._v(x, y),
                                             rotation=self._quat(x=qx, y=qy, z=qz, w=qw))))
        return self._cdr(self._tf(transforms=transforms), TF)

    def string(self, text: str) -> bytes:
        return self._cdr(self._string(data=text), STRING)

    # -- a tick ----------------------------------------------------------------------------

    def robot(self, ns: int, name: str, fields: Mapping[str, np.ndarray]
              ) -> list[tuple[str, bytes]]:
        """Robot ``name``'s messages of a recorded tick (its fields: ``q``, ``zd``, ``tau``,
        ``F_meas``, ``F_pin``, ``ee_des``; those missing are left out)."""
        at = f"/robot/{name}/"
        out = [(at + "joint_states", self.joint_state(ns, fields["q"], fields.get("zd"),
                                                      fields.get("tau"),
                                                      self.joints.get(name)))]
        for key, topic in (("F_meas", "wrist_wrench"), ("F_pin", "pin_wrench")):
            if key in fields:
                f = fields[key]
                out.append((at + topic, self.wrench(ns, f[0], f[1])))
        if "ee_des" in fields:
            out.append((at + "ee_des", self.point(ns, *fields["ee_des"][:2])))
        return out

    def payload(self, ns: int, fields: Mapping[str, np.ndarray]) -> list[tuple[str, bytes]]:
        """The payload's messages of a recorded tick (``pose``, ``pose_des``, ``vel``,
        ``pin_wrench``; those missing are left out)."""
        out = []
        if "pose" in fields:
            out.append(("/payload/pose", self.pose(ns, fields["pose"])))
        if "pose_des" in fields:
            out.append(("/payload/pose_des", self.pose(ns, fields["pose_des"])))
        if "vel" in fields:
            out.append(("/payload/twist", self.twist(ns, fields["vel"])))
        if "pin_wrench" in fields:
            w = fields["pin_wrench"]
            out.append(("/payload/pin_wrench", self.wrench(ns, w[0], w[1], w[2])))
        return out


def _ns(t: float) -> int:
    return round(float(t) * 1e9)


def _ticks(rec: Any, enc: Encoder) -> Iterator[tuple[int, list[tuple[str, bytes]]]]:
    """Every recorded tick's messages, in time order: ``(ns, [(topic, bytes), ...])``, each
    serialized by rosbags (the reference of :func:`_ticks_fast`; any recording)."""
    robots = [(name, rec.robots[name]) for name in enc.robots]
    payload = rec.tracks.get("payload")
    streams = [tr for _, tr in robots] + ([payload] if payload is not None else [])
    events = _events(rec, enc)
    ev = 0
    n = max((len(tr) for tr in streams), default=0)
    keys = {id(tr): [k for k in tr.keys()] for tr in streams}
    for i in range(n):
        here = [tr for tr in streams if i < len(tr)]
        ns = min(_ns(tr.t[i]) for tr in here)
        msgs: list[tuple[str, bytes]] = []
        while ev < len(events) and events[ev][0] <= ns:
            msgs.append(events[ev][1])
            ev += 1
        bases: dict[str, Sequence[float]] = {}
        for name, tr in robots:
            if i < len(tr):
                fields = {k: tr[k][i] for k in keys[id(tr)]}
                msgs += enc.robot(_ns(tr.t[i]), name, fields)
                bases[name] = tuple(fields["q"][:3])
        pose = None
        if payload is not None and i < len(payload):
            fields = {k: payload[k][i] for k in keys[id(payload)]}
            msgs += enc.payload(_ns(payload.t[i]), fields)
            pose = fields.get("pose")
        msgs.append(("/tf", enc.tf(ns, bases, pose)))
        yield ns, msgs
    for at, msg in events[ev:]:
        yield at, [msg]


class _Layout:
    """The CDR bytes of a message whose size does not depend on its values (its strings and
    array lengths fixed): the constant bytes, and where each value goes. :meth:`fill` writes
    the messages of many ticks at once, the bytes rosbags' serializer gives message by message
    (XCDR1, little-endian, every value aligned to its size from the end of the 4-byte
    encapsulation header, no padding at the end)."""

    def __init__(self) -> None:
        self.buf = bytearray(b"\x00\x01\x00\x00")
        self.slots: list[tuple[int, str, str]] = []  # offset, dtype, column name

    def _align(self, k: int) -> None:
        self.buf += bytes((-(len(self.buf) - 4)) % k)

    def _slot(self, dtype: str, name: str | None) -> None:
        size = np.dtype(dtype).itemsize
        self._align(size)
        if name is not None:
            self.slots.append((len(self.buf), dtype, name))
        self.buf += bytes(size)  # a constant 0 (+0.0) where no column is named

    def count(self, n: int) -> None:
        self._align(4)
        self.buf += int(n).to_bytes(4, "little")

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.count(len(data))
        self.buf += data

    def header(self, frame: str, stamp: str = "") -> None:
        self._slot("<i4", stamp + "sec")
        self._slot("<u4", stamp + "nsec")
        self.string(frame)

    def f64(self, *names: str | None) -> None:
        for name in names:
            self._slot("<f8", name)

    def fill(self, n: int, cols: Mapping[str, np.ndarray]) -> np.ndarray:
        """``(n, size)`` bytes: the messages of ``n`` ticks, ``cols[name]`` (n,) each."""
        out = np.tile(np.frombuffer(bytes(self.buf), dtype=np.uint8), (n, 1))
        for at, dtype, name in self.slots:
            size = np.dtype(dtype).itemsize
            out[:, at:at + size] = np.ascontiguousarray(cols[name], dtype=dtype).view(
                np.uint8).reshape(n, size)
        return out


def _pose_layout(frame: str = WORLD) -> _Layout:
    lay = _Layout()
    lay.header(frame)
    lay.f64("x", "y", None, None, None, "qz", "qw")
    return lay


def _wrench_layout() -> _Layout:
    lay = _Layout()
    lay.header(WORLD)
    lay.f64("fx", "fy", None, None, None, "mz")
    return lay


def _half_angles(theta: np.ndarray) -> dict[str, np.ndarray]:
    """``qz, qw`` of a rotation by each ``theta`` about ``z``, by :func:`_yaw`'s arithmetic."""
    return {"qz": np.array([math.sin(0.5 * float(t)) for t in theta]),
            "qw": np.array([math.cos(0.5 * float(t)) for t in theta])}


_ROBOT_KEYS = ("q", "zd", "tau")  # and F_meas, F_pin, ee_des where recorded
_PAYLOAD_KEYS = ("pose", "pose_des", "vel", "pin_wrench")


def _ticks_fast(rec: Any, enc: Encoder) -> Iterator[tuple[int, list[tuple[str, bytes]]]] | None:
    """:func:`_ticks` for the usual recording (every stream at the same ticks, every field the
    messages take, four joints), every topic's messages of the whole run laid out at once: the
    same messages, bit for bit. None where it does not apply."""
    robots = [(name, rec.robots[name]) for name in enc.robots]
    payload = rec.tracks.get("payload")
    streams = [tr for _, tr in robots] + ([payload] if payload is not None else [])
    if not robots or any(not np.array_equal(tr.t, robots[0][1].t) for tr in streams):
        return None
    if any(k not in tr.keys() for _, tr in robots for k in _ROBOT_KEYS) or (
            payload is not None and any(k not in payload.keys() for k in _PAYLOAD_KEYS)):
        return None
    if enc.joints or any(tr.q.shape[1] != 3 + len(JOINTS) or tr.zd.shape[1] != len(JOINTS)
                         or tr.tau.shape[1] != len(JOINTS) for _, tr in robots):
        return None
    t = robots[0][1].t
    n = len(t)
    ns = [_ns(v) for v in t]
    sec, nsec = zip(*(divmod(v, 1_000_000_000) for v in ns)) if n else ((), ())
    stamp = {"sec": np.array(sec, dtype=np.int64), "nsec": np.array(nsec, dtype=np.int64)}

    js = _Layout()
    js.header("")
    js.count(len(JOINTS))
    for j in JOINTS:
        js.string(j)
    for part in ("p", "v", "e"):
        js.count(len(JOINTS))
        js.f64(*(f"{part}{i}" for i in range(len(JOINTS))))
    wrench, point = _wrench_layout(), _Layout()
    point.header(WORLD)
    point.f64("x", "y", None)
    twist = _Layout()
    twist.header(WORLD)
    twist.f64("vx", "vy", None, None, None, "wz")
    tf = _Layout()
    children = [f"{name}/base_link" for name, _ in robots] + (["payload"]
                                                                if payload is not None else [])
    tf.count(len(children))
    for i, child in enumerate(children):
        tf.header(WORLD, stamp="")
        tf.string(child)
        tf.f64(f"x{i}", f"y{i}", None, None, None, f"qz{i}", f"qw{i}")

    topics: list[tuple[str, np.ndarray]] = []
    tf_cols: dict[str, np.ndarray] = dict(stamp)
    for i, (name, tr) in enumerate(robots):
        at = f"/robot/{name}/"
        cols = dict(stamp)
        for part, arr in (("p", tr.q[:, 3:]), ("v", tr.zd), ("e", tr.tau)):
            cols |= {f"{part}{j}": arr[:, j] for j in range(len(JOINTS))}
        topics.append((at + "joint_states", js.fill(n, cols)))
        for key, topic in (("F_meas", "wrist_wrench"), ("F_pin", "pin_wrench")):
            if key in tr.keys():
                topics.append((at + topic, wrench.fill(n, stamp | {
                    "fx": tr[key][:, 0], "fy": tr[key][:, 1], "mz": np.zeros(n)})))
        if "ee_des" in tr.keys():
            topics.append((at + "ee_des", point.fill(n, stamp | {"x": tr.ee_des[:, 0],
                                                                 "y": tr.ee_des[:, 1]})))
        half = _half_angles(tr.q[:, 2])
        tf_cols |= {f"x{i}": tr.q[:, 0], f"y{i}": tr.q[:, 1], f"qz{i}": half["qz"],
                    f"qw{i}": half["qw"]}
    if payload is not None:
        pose = _pose_layout()
        for key, topic in (("pose", "/payload/pose"), ("pose_des", "/payload/pose_des")):
            v = payload[key]
            topics.append((topic, pose.fill(n, stamp | {"x": v[:, 0], "y": v[:, 1]}
                                            | _half_angles(v[:, 2]))))
        v = payload.vel
        topics.append(("/payload/twist", twist.fill(n, stamp | {
            "vx": v[:, 0], "vy": v[:, 1], "wz": v[:, 2]})))
        w = payload.pin_wrench
        topics.append(("/payload/pin_wrench", wrench.fill(n, stamp | {
            "fx": w[:, 0], "fy": w[:, 1], "mz": w[:, 2]})))
        i = len(robots)
        half = _half_angles(payload.pose[:, 2])
        tf_cols |= {f"x{i}": payload.pose[:, 0], f"y{i}": payload.pose[:, 1],
                    f"qz{i}": half["qz"], f"qw{i}": half["qw"]}
    topics.append(("/tf", tf.fill(n, tf_cols)))
    return _merged(rec, enc, ns, topics)


def _merged(rec: Any, enc: Encoder, ns: Sequence[int], topics: Sequence[tuple[str, np.ndarray]]
            ) -> Iterator[tuple[int, list[tuple[str, bytes]]]]:
    """The ticks of :func:`_ticks_fast`: each tick's events, then its messages in topic order."""
    events = _events(rec, enc)
    ev = 0
    for i, at in enumerate(ns):
        msgs: list[tuple[str, bytes]] = []
        while ev < len(events) and events[ev][0] <= at:
            msgs.append(events[ev][1])
            ev += 1
        msgs += [(topic, rows[i].tobytes()) for topic, rows in topics]
        yield at, msgs
    for at, msg in events[ev:]:
        yield at, [msg]


def _events(rec: Any, enc: Encoder) -> list[tuple[int, tuple[str, bytes]]]:
    """The run's events as ``/events`` messages, in time order."""
    events = sorted(((_ns(e["t"]), json.dumps(e, sort_keys=True)) for e in rec.events
                     if isinstance(e.get("t"), float | int) and math.isfinite(e["t"])),
                    key=lambda e: e[0])
    return [(at, ("/events", enc.string(text))) for at, text in events]


def export(run_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str] | None = None,
           ) -> Path:
    """Write the ROS 2 recording of the run in ``run_dir`` as ``out_dir/ros2.mcap`` (default
    ``run_dir/ros2.mcap``): MCAP with the ``ros2`` profile, one ``ros2msg`` schema per type and
    ``cdr`` messages at every recorded tick, no ``metadata.yaml`` (``ros2 bag info FILE``).
    The same recording always gives the same bytes. Returns the file written."""
    from mcap.writer import CompressionType, Writer

    from fleet.recording import load  # the package's: mcap_file imports this package

    enc = Encoder(())  # fails early, before the recording is read, without rosbags
    rec = load(run_dir)
    from fleet.recording.export import robot_kinds

    enc = Encoder(rec.robot_names, {n: k.joints for n, k in robot_kinds(rec.scenario).items()
                                    if k is not None and k.kind != "wmm"})
    out = Path(out_dir) if out_dir is not None else Path(run_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / FILE
    tmp = path.with_name(path.name + ".part")
    topics = enc.topics(payload="payload" in rec.tracks,
                        fields={n: rec.robots[n].keys() for n in rec.robot_names})
    with open(tmp, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD, chunk_size=1 << 20)
        w.start(profile="ros2", library="fleet")
        # what rosbag2's MCAP storage writes and `ros2 bag info` shows as the distribution
        w.add_metadata("rosbag2", {"ROS_DISTRO": DISTRO.removeprefix("ROS2_").lower()})
        w.add_metadata("fleet", {"robots": json.dumps(list(rec.robot_names)),
                                 "scenario": yaml.safe_dump(rec.scenario, sort_keys=False)})
        schema_ids: dict[str, int] = {}
        channel_ids: dict[str, int] = {}
        for topic, typename in topics.items():
            if typename not in schema_ids:
                schema_ids[typename] = w.register_schema(
                    name=typename, encoding="ros2msg", data=definition(typename).encode())
            channel_ids[topic] = w.register_channel(
                topic=topic, message_encoding="cdr", schema_id=schema_ids[typename],
                metadata={"offered_qos_profiles": _QOS, "topic_type_hash": type_hash(typename)})
        seq: dict[str, int] = dict.fromkeys(topics, 0)
        for ns, msgs in _ticks_fast(rec, enc) or _ticks(rec, enc):
            for topic, data in msgs:
                w.add_message(channel_ids[topic], log_time=ns, data=data, publish_time=ns,
                              sequence=seq[topic])
                seq[topic] += 1
        w.finish()
    os.replace(tmp, path)
    return path
