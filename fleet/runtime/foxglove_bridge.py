"""The live Foxglove bridge of ``fleet run --foxglove [PORT]``: a process beside the run that
listens to its telemetry and serves it on Foxglove's WebSocket protocol
(:mod:`fleet.runtime.foxglove_ws`: the subprotocols ``foxglove.websocket.v1`` and
``foxglove.sdk.v1``, no page of another site let in).

Like the viewer process it only listens: the world publishes telemetry whether or not anyone
watches, so the run and its recording are the same with or without the bridge. It serves on
127.0.0.1 (``--host`` for another address) the same topics as the recording's scene channels
(:mod:`fleet.recording.scene`), with log times in simulation time, drawn from each telemetry
sample (``telemetry.rate`` per second of wall time): the frames, the forces, the traces and the
plots. The static scene is sent again every second, so that a client that connects late sees it.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

import numpy as np

from fleet.runtime.foxglove_ws import FOXGLOVE_APP_ORIGINS, ChannelSpec, FoxgloveServer
from fleet.runtime.listen import RUN_OVER, robot_rows, start_listening, subscribe
from fleet.runtime.view_process import ListenerProcess, start_beside

__all__ = ["Bridge", "BridgeProcess", "main", "sample_from_telemetry"]

DEFAULT_PORT = 8765
STATIC_EVERY = 1.0  # s of wall time between repeats of the static scene


def sample_from_telemetry(msg: Any, names: Sequence[str], plan: Any,
                          anchors: np.ndarray | None) -> Any:
    """A :class:`fleet.recording.scene.Sample` from a :class:`fleet.runtime.messages.Telemetry`
    message (None if it does not have every robot of ``names``): joint states, the pin forces
    (``pin.<name>``), the payload pose and anchors, load shares and tracking errors."""
    from fleet.recording.scene import Sample
    from fleet.sim.plans import on_body

    rows = robot_rows(msg, {n: i for i, n in enumerate(names)})
    if rows is None:
        return None
    q, ee, _ = rows
    n = len(names)
    extra = msg.extra
    force = np.array([extra.get(f"pin.{name}", (0.0, 0.0)) for name in names], float)
    ee_des, axle_des, _ = plan.at(msg.t)
    s = Sample(t=float(msg.t), q=q, force=force,
               ee_error=np.linalg.norm(ee - ee_des, axis=1))
    if anchors is not None and "payload.pose" in extra:
        pose = np.asarray(extra["payload.pose"], float)
        s.pose = pose
        s.anchors = np.array([on_body(pose, a) for a in anchors])
        mag = np.linalg.norm(force, axis=1)
        s.shares = mag / mag.sum() if mag.sum() > 0 else np.full(n, np.nan)
    return s


class Bridge:
    """Serves run ``run_id`` of ``scenario`` on Foxglove's WebSocket protocol at ``host:port``
    (port 0: any free one; :attr:`port` is the one taken), fed from ``bus``, to clients that
    are no browser page and to the pages of ``origins`` (the Foxglove web app's by default)."""

    def __init__(self, scenario: Any, bus: Any, run_id: str, host: str = "127.0.0.1",
                 port: int = DEFAULT_PORT,
                 origins: Sequence[str] = FOXGLOVE_APP_ORIGINS) -> None:
        from fleet.recording.scene import SceneEncoder
        from fleet.runtime.bus import Keys
        from fleet.sim.plans import Plan
        from fleet.sim.scene_setup import scene_setup

        self.setup = scene_setup(scenario)
        self.encoder = SceneEncoder(self.setup)
        self.plan = Plan(scenario)
        self.keys = Keys(run_id)
        self._lock = threading.Lock()
        self.server = FoxgloveServer(
            f"fleet {scenario.name} (run {run_id})",
            [ChannelSpec(topic, msg_enc, name, enc, data)
             for topic, (name, enc, data, msg_enc) in self.encoder.schemas().items()],
            host=host, port=port, origins=origins)
        self.port = self.server.port
        self.samples = 0
        self.finished = threading.Event()
        self._t = 0.0
        self.send_static()
        self._subs = subscribe(bus, self.keys, self._on_telemetry, self._on_event)

    def send_static(self) -> None:
        with self._lock:
            for topic, data in self.encoder.static(self._t):
                self.server.log(topic, data, round(self._t * 1e9))

    def _on_telemetry(self, msg: Any) -> None:
        s = sample_from_telemetry(msg, self.setup.names, self.plan, self.setup.anchors)
        if s is None or not math.isfinite(s.t):
            return
        with self._lock:
            self._t = s.t
            for topic, data in self.encoder.sample(s):
                self.server.log(topic, data, round(s.t * 1e9))
            self.samples += 1

    def _on_event(self, ev: Any) -> None:
        if ev.kind in RUN_OVER:
            self.finished.set()

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self._subs = []
        self.server.stop()


class BridgeProcess(ListenerProcess):
    """The bridge process of run ``run_id`` of ``scenario``, joining ``connect``, serving on
    127.0.0.1 at ``port``."""

    banner = "foxglove bridge"

    def __init__(self, scenario: Any, run_id: str, connect: tuple[str, ...], port: int,
                 origins: Sequence[str] = ()) -> None:
        args = ["--run-id", run_id, "--mode", scenario.zenoh.mode, "--port", str(port)]
        for origin in origins:
            args += ["--allow-origin", origin]
        for ep in connect:
            args += ["--connect", ep]
        super().__init__("fleet.runtime.foxglove_bridge", args, scenario)


def start(scenario: Any, run_id: str, port: int,
          origins: Sequence[str] = ()) -> tuple[Any, BridgeProcess | None]:
    """For ``fleet run --foxglove``: make the scenario joinable, start the bridge (its pages
    of ``origins`` let in besides the Foxglove web app's) and print its address;
    ``(scenario to run, bridge or None if it could not start)``."""
    return start_beside(scenario,
                        lambda sc, connect: BridgeProcess(sc, run_id, connect, port, origins),
                        "Foxglove bridge", "foxglove",
                        "Foxglove: Open connection, Foxglove WebSocket")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m fleet.runtime.foxglove_bridge SCENARIO --run-id ID [--connect EP ...]
    [--port P] [--host H]``: the bridge process of a run (SCENARIO ``-``: the resolved scenario
    as YAML on standard input). Prints ``foxglove bridge at ws://HOST:PORT``, then serves until
    SIGTERM or Ctrl-C."""
    from fleet.runtime.access import BRIDGE
    from fleet.runtime.bus import Endpoints, ZenohBus

    p = argparse.ArgumentParser(prog="python -m fleet.runtime.foxglove_bridge",
                                description=main.__doc__)
    p.add_argument("scenario", help="the run's resolved scenario file, or - for stdin")
    p.add_argument("--run-id", required=True)
    p.add_argument("--connect", action="append", default=[], help="Zenoh endpoint")
    p.add_argument("--mode", default="peer", choices=["peer", "client"])
    p.add_argument("--port", type=int, default=DEFAULT_PORT)
    p.add_argument("--host", default="127.0.0.1",
                   help="address to serve on (default 127.0.0.1: this machine only)")
    p.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                   help="let the pages of this site connect too (scheme://host[:port]; "
                   f"always let in: {', '.join(FOXGLOVE_APP_ORIGINS)})")
    args = p.parse_args(argv)
    scenario = start_listening(args.scenario)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    bus = ZenohBus(Endpoints.of(scenario.zenoh, connect=args.connect, mode=args.mode),
                   user=BRIDGE)
    bridge: Bridge | None = None
    try:
        bridge = Bridge(scenario, bus, args.run_id, host=args.host, port=args.port,
                        origins=(*FOXGLOVE_APP_ORIGINS, *args.allow_origin))
        print(f"foxglove bridge at ws://{args.host}:{bridge.port}", flush=True)
        sys.stdout = sys.stderr
        while not stop.wait(STATIC_EVERY):
            bridge.send_static()
    except KeyboardInterrupt:
        pass
    finally:
        if bridge is not None:
            bridge.close()
        bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
