"""The live ROS 2 topics of ``fleet run --ros2 [DOMAIN]``: a process beside the run that
listens to its telemetry and publishes it as ROS 2 messages over Zenoh the way ``rmw_zenoh``
does, so that a ROS 2 machine whose nodes use ``rmw_zenoh`` sees the run (``ros2 topic list``,
``ros2 topic echo /payload/pose``).

Like the Foxglove bridge (:mod:`fleet.runtime.foxglove_bridge`) it only listens: the run and
its recording are the same with or without it. It opens a second Zenoh session, apart from the
run's bus, on the ROS 2 side: a peer that connects to ``rmw_zenoh``'s router
(``tcp/127.0.0.1:7447`` unless ``--connect`` says otherwise, e.g. ``ros2 run rmw_zenoh_cpp
rmw_zenohd`` on this machine) and listens on 127.0.0.1 only.

What it puts on Zenoh, after ``rmw_zenoh``'s design (``docs/design.md`` of ros2/rmw_zenoh):

- one ROS 2 node, ``/fleet`` (its name from ``--node``), declared by the liveliness token
  ``@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/%/%/<node>`` (the enclave and the namespace ``/`` as
  ``%``; ``<zid>`` the session's Zenoh id, lowercase hex; ids count from 0);
- per topic a publisher token ``@ros2_lv/<domain>/<zid>/<nid>/<id>/MP/%/%/<node>/<topic>/
  <type>/<type hash>/<qos>``: the topic with every ``/`` as ``%`` (``%payload%pose``), the DDS
  type name (``geometry_msgs::msg::dds_::PoseStamped_``), the REP 2011 hash
  (``RIHS01_<sha256 hex>``) and the QoS ``::,10:,:,:,,`` (reliable, volatile, keep last 10: the
  defaults left empty, the depth written);
- the messages on ``<domain>/<topic without its leading />/<type>/<type hash>``, CDR with its
  encapsulation header, each with ``rmw_zenoh``'s 33-byte attachment: the sequence number
  (int64, little-endian, from 1 per publisher), the wall-clock time of sending (int64 ns since
  the UNIX epoch), then the publisher's id as a sequence of 16 bytes (the length 16 as one
  LEB128 byte, then the XXH3-128 of its liveliness token: low 64 bits, then high, each
  little-endian).

The topics are the ROS 2 recording's (:mod:`fleet.recording.ros2`) that telemetry carries, at
the telemetry rate (``telemetry.rate`` per second of wall time), stamped with simulation time:
``/robot/<name>/joint_states`` (positions only), ``/robot/<name>/pin_wrench``,
``/robot/<name>/ee_des``, ``/payload/pose``, ``/payload/pose_des``, ``/tf``, ``/events``, and
``/clock`` (``rosgraph_msgs/msg/Clock``, for nodes with ``use_sim_time``).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from fleet.runtime.listen import RUN_OVER, robot_rows, start_listening, subscribe
from fleet.runtime.view_process import ListenerProcess, start_beside

__all__ = ["DEFAULT_CONNECT", "Ros2Process", "Ros2Publisher", "attachment", "gid",
           "liveliness_node", "liveliness_publisher", "main", "topic_key"]

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"  # rmw_zenoh's router on this machine
NODE = "fleet"
QOS = "::,10:,:,:,,"  # rmw_zenoh's QoS chunk: reliable, volatile, keep last, depth 10
CLOCK = "rosgraph_msgs/msg/Clock"
ROUTER_WAIT = 5.0  # s to wait for the router (or a peer) before publishing anyway


def _mangle(name: str) -> str:
    """A name in a liveliness token: every ``/`` as ``%`` (``rmw_zenoh``'s ``mangle_name``)."""
    return name.replace("/", "%")


def topic_key(domain: int, topic: str, typename: str, type_hash: str) -> str:
    """The key expression of ``topic``'s messages: ``<domain>/<topic>/<dds type>/<hash>``."""
    from fleet.recording.ros2 import dds_type

    return f"{domain}/{topic.strip('/')}/{dds_type(typename)}/{type_hash}"


def liveliness_node(domain: int, zid: str, nid: int, node: str) -> str:
    """The liveliness token of node ``node`` (in the namespace ``/``, no enclave)."""
    return f"@ros2_lv/{domain}/{zid}/{nid}/{nid}/NN/%/%/{_mangle(node)}"


def liveliness_publisher(domain: int, zid: str, nid: int, eid: int, node: str, topic: str,
                         typename: str, type_hash: str, qos: str = QOS) -> str:
    """The liveliness token of publisher ``eid`` of node ``nid`` on ``topic``."""
    from fleet.recording.ros2 import dds_type

    return (f"@ros2_lv/{domain}/{zid}/{nid}/{eid}/MP/%/%/{_mangle(node)}/{_mangle(topic)}/"
            f"{_mangle(dds_type(typename))}/{type_hash}/{qos}")


def gid(token: str) -> bytes:
    """A publisher's 16-byte id: the XXH3-128 of its liveliness token, as ``rmw_zenoh`` keeps
    it (the low 64 bits, then the high, each little-endian)."""
    import xxhash

    return int(xxhash.xxh3_128_intdigest(token.encode())).to_bytes(16, "little")


def attachment(seq: int, stamp_ns: int, publisher_gid: bytes) -> bytes:
    """``rmw_zenoh``'s attachment of a sample: sequence number, source time (ns), the gid."""
    return (int(seq).to_bytes(8, "little", signed=True)
            + int(stamp_ns).to_bytes(8, "little", signed=True)
            + bytes([len(publisher_gid)]) + publisher_gid)


class _Topic:
    def __init__(self, session: Any, domain: int, zid: str, nid: int, eid: int, node: str,
                 topic: str, typename: str) -> None:
        from fleet.recording.ros2 import type_hash

        h = type_hash(typename)
        self.key = topic_key(domain, topic, typename, h)
        self.token_key = liveliness_publisher(domain, zid, nid, eid, node, topic, typename, h)
        self.gid = gid(self.token_key)
        self.seq = 0
        self.publisher = session.declare_publisher(self.key)
        self.token = session.liveliness().declare_token(self.token_key)

    def put(self, data: bytes) -> None:
        self.seq += 1
        self.publisher.put(data, attachment=attachment(self.seq, time.time_ns(), self.gid))

    def close(self) -> None:
        self.token.undeclare()
        self.publisher.undeclare()


class Ros2Publisher:
    """Publishes run ``run_id`` of ``scenario``, fed from ``bus``, on ROS 2 ``domain`` through
    the Zenoh ``session`` (the ROS 2 side's), as node ``node``."""

    def __init__(self, scenario: Any, bus: Any, run_id: str, session: Any, domain: int = 0,
                 node: str = NODE) -> None:
        from fleet.recording.ros2 import Encoder, typestore
        from fleet.runtime.bus import Keys
        from fleet.sim.plans import Plan
        from fleet.sim.scene_setup import scene_setup

        self.setup = scene_setup(scenario)
        self.names = tuple(self.setup.names)
        self._index = {n: i for i, n in enumerate(self.names)}
        self.plan = Plan(scenario)
        self.encoder = Encoder(self.names, {r.name: r.robot_kind.joints for r in
                                            scenario.setup.robots if r.kind != "wmm"})
        self._ts = typestore()
        self._clock = self._ts.types[CLOCK]
        self._time = self._ts.types["builtin_interfaces/msg/Time"]
        self.domain = domain
        self.zid = str(session.info.zid())
        self.session = session
        self._lock = threading.Lock()
        nid = 0
        self.node_token = session.liveliness().declare_token(
            liveliness_node(domain, self.zid, nid, node))
        # what telemetry carries: no wrist force, no twist, pin forces only of a transport
        wanted = {topic: typename for topic, typename
                  in self.encoder.topics(payload=bool(self.plan.transport)).items()
                  if not topic.endswith(("/wrist_wrench", "/twist"))
                  and topic != "/payload/pin_wrench"
                  and (self.plan.transport or not topic.endswith("/pin_wrench"))}
        wanted["/clock"] = CLOCK
        self.topics = {topic: _Topic(session, domain, self.zid, nid, eid, node, topic, typename)
                       for eid, (topic, typename) in enumerate(wanted.items(), start=nid + 1)}
        self.samples = 0
        self.finished = threading.Event()
        self._subs = subscribe(bus, Keys(run_id), self._on_telemetry, self._on_event)

    def _on_telemetry(self, msg: Any) -> None:
        rows = robot_rows(msg, self._index)
        if rows is None or not np.isfinite(msg.t):
            return
        q, _, _ = rows
        ns = round(float(msg.t) * 1e9)
        enc, extra = self.encoder, msg.extra
        ee_des, _, pose_des = self.plan.at(msg.t)
        out: list[tuple[str, bytes]] = []
        for i, name in enumerate(self.names):
            at = f"/robot/{name}/"
            out.append((at + "joint_states", enc.joint_state(ns, q[i],
                                                             joints=enc.joints.get(name))))
            if f"pin.{name}" in extra:
                f = extra[f"pin.{name}"]
                out.append((at + "pin_wrench", enc.wrench(ns, f[0], f[1])))
            out.append((at + "ee_des", enc.point(ns, *ee_des[i][:2])))
        pose = extra.get("payload.pose")
        if pose is not None and "/payload/pose" in self.topics:
            out.append(("/payload/pose", enc.pose(ns, pose)))
        if pose_des is not None and "/payload/pose_des" in self.topics:
            out.append(("/payload/pose_des", enc.pose(ns, pose_des)))
        out.append(("/tf", enc.tf(ns, {n: tuple(q[i, :3]) for i, n in enumerate(self.names)},
                                  pose)))
        sec, nsec = divmod(ns, 1_000_000_000)
        clock = self._clock(clock=self._time(sec=sec, nanosec=nsec))
        out.append(("/clock", bytes(self._ts.serialize_cdr(clock, CLOCK))))
        with self._lock:
            for topic, data in out:
                if topic in self.topics:  # all of them until closed
                    self.topics[topic].put(data)
            self.samples += 1

    def _on_event(self, ev: Any) -> None:
        text = json.dumps({"t": ev.t, "kind": ev.kind, **ev.fields}, sort_keys=True)
        with self._lock:
            if "/events" in self.topics:  # not yet closed
                self.topics["/events"].put(self.encoder.string(text))
        if ev.kind in RUN_OVER:
            self.finished.set()

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self._subs = []
        with self._lock:
            for t in self.topics.values():
                t.close()
            self.topics = {}
            self.node_token.undeclare()


def ros2_session(connect: Sequence[str]) -> Any:
    """The Zenoh session of the ROS 2 side: a peer that connects to ``connect`` (``rmw_zenoh``'s
    router) and listens on 127.0.0.1 only; multicast scouting off, as ``rmw_zenoh``'s."""
    import zenoh

    from fleet.runtime.bus import Endpoints

    ep = Endpoints(mode="peer", listen=("tcp/127.0.0.1:0",), connect=tuple(connect),
                   lowlatency=False)
    return zenoh.open(ep.to_config())


def _wait_for_others(session: Any, timeout: float) -> bool:
    """Whether a router or a peer joined ``session`` within ``timeout`` s."""
    end = time.monotonic() + timeout
    while True:
        info = session.info
        if list(info.routers_zid()) or list(info.peers_zid()):
            return True
        if time.monotonic() >= end:
            return False
        time.sleep(0.05)


class Ros2Process(ListenerProcess):
    """The ROS 2 publisher process of run ``run_id`` of ``scenario``, joining ``connect`` (the
    run's bus), publishing on ROS 2 ``domain`` through ``ros2_connect``."""

    banner = "ros2 publisher"

    def __init__(self, scenario: Any, run_id: str, connect: tuple[str, ...], domain: int,
                 ros2_connect: Sequence[str]) -> None:
        args = ["--run-id", run_id, "--mode", scenario.zenoh.mode, "--domain", str(domain)]
        for ep in connect:
            args += ["--connect", ep]
        for ep in ros2_connect:
            args += ["--ros2-connect", ep]
        super().__init__("fleet.runtime.ros2_publisher", args, scenario)


def start(scenario: Any, run_id: str, domain: int, ros2_connect: Sequence[str]
          ) -> tuple[Any, Ros2Process | None]:
    """For ``fleet run --ros2``: make the scenario joinable, start the publisher and print
    where it publishes; ``(scenario to run, publisher or None if it could not start)``."""
    return start_beside(
        scenario, lambda sc, connect: Ros2Process(sc, run_id, connect, domain, ros2_connect),
        "ROS 2 publisher", "ROS 2", "RMW_IMPLEMENTATION=rmw_zenoh_cpp, ros2 topic list")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m fleet.runtime.ros2_publisher SCENARIO --run-id ID [--connect EP ...]
    [--domain D] [--ros2-connect EP ...]``: the ROS 2 publisher of a run (SCENARIO ``-``: the
    resolved scenario as YAML on standard input). Prints ``ros2 publisher at <domain> via
    <endpoints>`` once its session has met a router or peer (or after 5 s without), then
    publishes until SIGTERM or Ctrl-C."""
    from fleet.runtime.access import BRIDGE
    from fleet.runtime.bus import Endpoints, ZenohBus

    p = argparse.ArgumentParser(prog="python -m fleet.runtime.ros2_publisher",
                                description=main.__doc__, allow_abbrev=False)
    p.add_argument("scenario", help="the run's resolved scenario file, or - for stdin")
    p.add_argument("--run-id", required=True)
    p.add_argument("--connect", action="append", default=[], help="Zenoh endpoint of the run")
    p.add_argument("--mode", default="peer", choices=["peer", "client"])
    p.add_argument("--domain", type=int, default=0, help="ROS 2 domain id")
    p.add_argument("--ros2-connect", action="append", default=[],
                   help=f"Zenoh endpoint of the ROS 2 side (default {DEFAULT_CONNECT})")
    p.add_argument("--node", default=NODE, help="the ROS 2 node's name")
    args = p.parse_args(argv)
    scenario = start_listening(args.scenario)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    ros2_connect = args.ros2_connect or [DEFAULT_CONNECT]
    bus = ZenohBus(Endpoints.of(scenario.zenoh, connect=args.connect, mode=args.mode),
                   user=BRIDGE)
    session = ros2_session(ros2_connect)
    pub: Ros2Publisher | None = None
    try:
        pub = Ros2Publisher(scenario, bus, args.run_id, session, args.domain, args.node)
        if not _wait_for_others(session, ROUTER_WAIT):
            print(f"warning: no ROS 2 router or peer at {', '.join(ros2_connect)} yet; "
                  "publishing anyway", file=sys.stderr, flush=True)
        print(f"ros2 publisher at domain {args.domain} via {', '.join(ros2_connect)}",
              flush=True)
        sys.stdout = sys.stderr
        stop.wait()
    except KeyboardInterrupt:
        pass
    finally:
        if pub is not None:
            pub.close()
        session.close()
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
