"""The live view of a running scenario: telemetry from the bus, control back to the world.

The viewer subscribes to ``fleet/<run>/telemetry`` and ``fleet/<run>/events`` and publishes
:class:`fleet.runtime.messages.Control` on ``fleet/<run>/control`` (pause, resume, stop). The world
never waits for it: a telemetry sample only replaces the newest one kept (a viewer that falls
behind draws the newest and skips the rest), and the subscription callback does nothing but
decode and append. Browsers may come and go; the run does not notice.

The references drawn and used for the error plots come from the scenario itself (the plan of
each robot, or the payload plan with each robot's slot and anchor on it).

Run as its own process (``python -m web.live``) or inside another (:class:`LiveViewer`).
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

import numpy as np

from fleet.runtime.listen import RUN_OVER, robot_rows, start_listening, subscribe
from fleet.sim.plans import Plan
from fleet.sim.plans import on_body as _on_body
from robot.body import BodyParams, poses
from web.frame import (
    ESTIMATE_UNITS,
    SERIES,
    TRANSPORT_SERIES,
    Frame,
    PayloadFrame,
    estimate_series,
    fault_lines,
    link_states,
    obstacle_outlines,
    payload_outlines,
    setpoint_lines,
)
from web.framing import arrow_scale
from web.server import start_server, url
from web.viewer import Viewer

__all__ = ["LiveViewer", "Plan", "main", "open_live"]

STALE_AFTER = 2.0  # s of wall time without telemetry before the view says so


class _History:
    """Telemetry samples kept for the plots (a sliding window) and the traces (all, thinned)."""

    def __init__(self, n_lines: dict[str, int], window: int = 4000, trace: int = 4000) -> None:
        self.lock = threading.Lock()
        self.t: deque[float] = deque(maxlen=window)
        self.series: dict[str, deque[np.ndarray]] = {k: deque(maxlen=window) for k in n_lines}
        self.trace_max = trace
        self.trace_stride = 1
        self._trace_count = 0
        self.ee: list[np.ndarray] = []
        self.axle: list[np.ndarray] = []
        self.payload: list[np.ndarray] = []

    def add(self, t: float, values: dict[str, np.ndarray], ee: np.ndarray, axle: np.ndarray,
            payload: np.ndarray | None) -> None:
        with self.lock:
            if self.t and t < self.t[-1]:  # a new run on the same key: start again
                self.t.clear()
                for d in self.series.values():
                    d.clear()
                self.ee, self.axle, self.payload = [], [], []
                self._trace_count = 0
            self.t.append(t)
            for k, v in values.items():
                self.series[k].append(v)
            self._trace_count += 1
            if self._trace_count % self.trace_stride == 0:
                self.ee.append(ee)
                self.axle.append(axle)
                if payload is not None:
                    self.payload.append(payload)
                if len(self.ee) >= self.trace_max:  # keep every other one: still the whole run
                    self.ee, self.axle = self.ee[::2], self.axle[::2]
                    self.payload = self.payload[::2]
                    self.trace_stride *= 2

    def window(self, key: str, t_end: float, span: float, points: int = 200
               ) -> tuple[np.ndarray, list[np.ndarray]] | None:
        with self.lock:
            if not self.t:
                return None
            t = np.fromiter(self.t, float, len(self.t))
            v = np.array(self.series[key])
        keep = t >= t_end - span
        t, v = t[keep], v[keep]
        if len(t) > points:
            idx = np.linspace(0, len(t) - 1, points).round().astype(int)
            t, v = t[idx], v[idx]
        if len(t) < 2:
            return None
        return t, [v[:, i] for i in range(v.shape[1])]

    def traces(self, points: int = 200
               ) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray | None] | None:
        """The travelled paths, at most ``points`` per path (the newest always kept)."""
        with self.lock:
            if not self.ee:
                return None
            step = max(1, int(np.ceil(len(self.ee) / points)))
            idx = list(range(0, len(self.ee) - 1, step)) + [len(self.ee) - 1]
            ee = np.array([self.ee[i] for i in idx])
            axle = np.array([self.axle[i] for i in idx])
            pay = None
            if self.payload:
                k = list(range(0, len(self.payload) - 1, step)) + [len(self.payload) - 1]
                pay = np.array([self.payload[i] for i in k])
        return ([ee[:, i] for i in range(ee.shape[1])], [axle[:, i] for i in range(ee.shape[1])],
                pay)


class LiveViewer(Viewer):
    """The live view of run ``run_id`` of ``scenario`` (a :class:`fleet.scenario.Scenario`),
    on ``server``, through ``bus`` (a :class:`fleet.runtime.bus.Bus` session the viewer may use
    alone or share)."""

    def __init__(self, server: Any, scenario: Any, bus: Any, run_id: str,
                 title: str | None = None) -> None:
        from fleet.runtime.bus import Keys

        self.keys = Keys(run_id)
        self.bus = bus
        self.scenario_model = scenario
        self.plan = Plan(scenario)
        names = self.plan.names
        self._index = {n: i for i, n in enumerate(names)}
        data = scenario.to_dict()
        params = [asdict(r.kind_params()) | ({} if r.kind == "wmm" else {"kind": r.kind})
                  for r in scenario.robots]
        self.body = BodyParams.from_params(params)
        env = data.get("environment") or {}
        view = scenario.setup.view()
        plans, pay_plan = self.plan.paths(view)
        outline = payload_outlines(view)
        self._com = (np.asarray(scenario.setup.payload.center_of_mass(), float)
                     if self.plan.transport else None)
        series = dict(SERIES)
        labels: dict[str, list[str]] = dict.fromkeys(SERIES, names)
        self._setpoints = setpoint_lines(view)  # what the strategies declare, over the run
        if self.plan.transport:
            series.update(TRANSPORT_SERIES)
            labels.update({"share": names,
                           "internal": ["internal", *(s[0] for s in self._setpoints)]})
        # a plot per estimated quantity: each robot's estimate, the truth
        est = view.get("estimates") or {}
        self._estimates: list[tuple[str, list[tuple[str, int]], list[float]]] = []
        for name, robots, truth in estimate_series(view):
            truths = truth if isinstance(truth, dict) else {"": truth} if truth is not None \
                else {}
            key = f"est:{name}"
            series[key] = (f"estimate: {name}", ESTIMATE_UNITS.get(name, "-"))
            labels[key] = [*robots, *(f"truth {w}".strip() for w in truths)]
            self._estimates.append((key, [(r, list(est[r]).index(name)) for r in robots],
                                    [float(v) for v in truths.values()]))
        # A plot window's worth of samples, twice over (at the scenario's telemetry rate).
        keep = int(max(200, 2 * self.plot_span * float(scenario.telemetry.rate)))
        self.history = _History({k: len(v) for k, v in labels.items()}, window=keep)
        self._latest: Frame | None = None
        self._latest_wall = 0.0
        self._telemetry: Any = None  # the newest fleet.runtime.messages.Telemetry
        self.samples = 0
        self.events: list[dict[str, Any]] = []
        self._faults: dict[str, str] = {}
        self.finished = threading.Event()
        super().__init__(server, names, params, env.get("walls") or [], plans,
                         title=title or f"live: {scenario.name} (run {run_id})",
                         series=series, series_labels=labels, payload=outline,
                         payload_plan=pay_plan, obstacles=obstacle_outlines(view),
                         first=_start_frame(scenario.setup, self.plan),
                         force_scale=arrow_scale(expected_force(scenario.setup)),
                         settle_time=float(scenario.metrics.settle_time))
        self._control = bus.publisher(self.keys.control)
        self._subs = subscribe(bus, self.keys, self._on_telemetry, self._on_event)

    def _setpoints_at(self, t: float) -> list[float]:
        """Each declared internal-force setpoint (N) at simulation time ``t`` (s)."""
        return [float(np.interp(t, ts, y)) for _, ts, y in self._setpoints]

    # -- panel -------------------------------------------------------------------------------

    def _build_controls(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Run"):
            self._time = gui.add_html("waiting for the world...")
            self._pause_btn = gui.add_button("Pause")
            self._resume_btn = gui.add_button("Resume")
            self._stop_btn = gui.add_button("Stop", color="red")
        self._pause_btn.on_click(lambda _: self.send_control("pause"))
        self._resume_btn.on_click(lambda _: self.send_control("resume"))
        self._stop_btn.on_click(lambda _: self.send_control("stop"))

    def send_control(self, action: str) -> None:
        """Ask the world to ``pause``, ``resume`` or ``stop``."""
        from fleet.runtime.messages import Control, ControlAction

        tick = self._telemetry.tick if self._telemetry is not None else 0
        self._control.put(Control(tick=tick, action=ControlAction[action.upper()]).encode())

    # -- from the bus (a bus thread: quick, no drawing) --------------------------------------

    def _on_telemetry(self, msg: Any) -> None:
        rows = robot_rows(msg, self._index)
        if rows is None:
            return  # another scenario on this key, or a partial sample: not ours to draw
        q, ee, faulted = rows
        n = len(self.names)
        status = ["fault" if f else "ok" for f in faulted]
        extra = msg.extra
        ee_des, axle_des, pose_des = self.plan.at(msg.t)
        axle = poses(q, self.body).axle
        wrist = np.full((n, 2), np.nan)
        for i, name in enumerate(self.names):
            for k in (f"wrist.{name}", f"pin.{name}"):
                if k in extra and len(extra[k]) == 2:
                    wrist[i] = extra[k]
                    break
        values = {
            "force": np.hypot(wrist[:, 0], wrist[:, 1]),
            "ee_error": np.hypot(*(ee - ee_des).T),
            "axle_error": np.hypot(*(axle - axle_des).T),
        }
        payload: PayloadFrame | None = None
        pay_xy = None
        if self.plan.transport and "payload.pose" in extra:
            pose = np.asarray(extra["payload.pose"], float)
            anchors = np.array([_on_body(pose, a) for a in self.plan.anchors])
            # pins measured on the robots; the payload feels the opposite
            forces = -np.nan_to_num(wrist)
            mag = np.hypot(forces[:, 0], forces[:, 1])
            tot = mag.sum()
            shares = mag / tot if tot > 0 else np.full(n, np.nan)
            payload = PayloadFrame(pose=pose, anchors=anchors, forces=forces, shares=shares)
            values["share"] = shares
            values["internal"] = np.array([_internal(anchors, forces, pose, self._com),
                                           *self._setpoints_at(msg.t)])
            pay_xy = pose[:2]
        elif self.plan.transport:
            values["share"] = np.full(n, np.nan)
            values["internal"] = np.array([np.nan, *self._setpoints_at(msg.t)])
        for key, who, truths in self._estimates:
            row = [extra.get(f"belief.{r}", ())[j] if len(extra.get(f"belief.{r}", ())) > j
                   else np.nan for r, j in who]
            values[key] = np.array([*row, *truths], float)
        links = None
        if any(k.startswith("heard.") for k in extra):
            heard, lost = np.zeros((n, n)), np.zeros((n, n))
            for i, name in enumerate(self.names):
                for k, m in ((f"heard.{name}", heard), (f"lost.{name}", lost)):
                    if len(extra.get(k, ())) == n:
                        m[i] = extra[k]
            links = link_states(heard, lost)
        for i, st in enumerate(status):
            if st == "ok" and self.names[i] in self._faults:
                status[i] = "fault"
        frame = Frame(t=msg.t, q=q, wrist=np.nan_to_num(wrist), ee_des=ee_des,
                      axle_des=axle_des, status=status, payload=payload, links=links,
                      extra={"tick": msg.tick, "rtf": msg.rtf, "paused": msg.paused,
                             "pose_des": pose_des})
        self.history.add(msg.t, values, ee, axle, pay_xy)
        self._telemetry = msg
        self._latest = frame  # one assignment: the draw thread sees the old or the new
        self._latest_wall = time.monotonic()
        self.samples += 1

    def _on_event(self, ev: Any) -> None:
        try:
            data = json.loads(ev.data) if ev.data else {}
        except ValueError:
            data = {}
        entry = {"t": ev.t, "kind": ev.kind, **(data if isinstance(data, dict) else {})}
        self.events.append(entry)
        if ev.kind == "fault":
            robot = entry.get("robot") or entry.get("name")
            if robot:
                self._faults[str(robot)] = str(entry.get("reason", "fault"))
        if ev.kind in RUN_OVER:
            self.finished.set()
        self._redraw()

    # -- what the draw loop asks -------------------------------------------------------------

    def current_frame(self) -> Frame | None:
        return self._latest

    def plot_window(self, key: str, span: float) -> tuple[np.ndarray, list[np.ndarray]] | None:
        frame = self._latest
        if frame is None:
            return None
        return self.history.window(key, frame.t, span)

    def trace_paths(self) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray | None] | None:
        return self.history.traces()

    def status_html(self, frame: Frame) -> str:
        ex = frame.extra
        state = "paused" if ex.get("paused") else "running"
        if self.finished.is_set():
            state = "ended"
        if time.monotonic() - self._latest_wall > STALE_AFTER and not self.finished.is_set():
            state += ", <b>no telemetry</b>"
        text = (f"sim time {frame.t:.3f} s of {self.scenario_model.duration:g} s<br>"
                f"real-time factor {ex.get('rtf', 0.0):.2f}<br>{state}")
        self._time.content = text
        return "".join(f"{line}<br>" for line in fault_lines(list(self.events), frame.t))

    def stop(self) -> None:
        for s in getattr(self, "_subs", []):
            try:
                s.undeclare()
            except Exception:
                pass
        self._subs = []
        super().stop()


def _start_frame(setup: Any, plan: Plan) -> Frame:
    """The run's first frame as its setup has it: every robot at rest at its start, the
    payload at its start pose."""
    q = np.array([r.q0 for r in setup.robots], float)
    payload = None
    if setup.payload is not None and setup.pose0 is not None:
        pose = np.asarray(setup.pose0, float)
        n = len(setup.robots)
        payload = PayloadFrame(pose=pose, anchors=np.array([_on_body(setup.pose0, a)
                                                            for a in plan.anchors]),
                               forces=np.zeros((n, 2)), shares=np.full(n, np.nan))
    return Frame(t=0.0, q=q, payload=payload)


def expected_force(setup: Any) -> float | None:
    """A typical pin force (N) of a transport: each robot's share of the floor friction
    ``mu m g`` (and of the viscous drag at the plan's mean speed); None without a payload or
    without friction."""
    if setup.payload is None or setup.friction is None:
        return None
    fr = setup.friction
    f = fr.mu * setup.payload.mass * fr.g
    if setup.plan is not None and fr.viscous > 0 and setup.duration > 0:
        p0, p1 = setup.plan.sample(0.0)[0], setup.plan.sample(setup.duration)[0]
        f += fr.viscous * float(np.hypot(p1[0] - p0[0], p1[1] - p0[1])) / setup.duration
    return f / max(len(setup.robots), 1) if f > 0 else None


def _internal(anchors: np.ndarray, forces: np.ndarray, pose: np.ndarray,
              com_body: np.ndarray | None) -> float:
    """Norm of the internal (squeeze) part of the pin forces on the payload (N)."""
    from robot.sharing import grasp_matrix

    com = _on_body(pose, com_body if com_body is not None else (0.0, 0.0))
    G = grasp_matrix(anchors - com)
    f = forces.reshape(-1)
    manip = np.linalg.pinv(G) @ (G @ f)
    return float(np.linalg.norm(f - manip))


def open_live(scenario: Any, bus: Any, run_id: str, port: int | None = None,
              host: str = "127.0.0.1") -> LiveViewer:
    """Serve the live view of run ``run_id`` and start drawing; the caller stops it."""
    server = start_server(port, host=host)
    try:
        viewer = LiveViewer(server, scenario, bus, run_id)
    except BaseException:
        server.stop()
        raise
    viewer.start()
    return viewer


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m web.live SCENARIO --run-id ID [--connect ENDPOINT ...] [--port P]``: the
    viewer process of a run (SCENARIO ``-``: the resolved scenario as YAML on standard input).
    Prints ``live view at URL``, then serves until SIGTERM or Ctrl-C; SIGUSR1 turns the view
    into the replay of ``--replay-dir``."""
    import signal

    from fleet.runtime.bus import Endpoints, ZenohBus

    p = argparse.ArgumentParser(prog="python -m web.live", description=main.__doc__)
    p.add_argument("scenario", help="the run's resolved scenario file, or - for stdin")
    p.add_argument("--run-id", required=True)
    p.add_argument("--connect", action="append", default=[], help="Zenoh endpoint")
    p.add_argument("--mode", default="peer", choices=["peer", "client"])
    p.add_argument("--port", type=int)
    p.add_argument("--replay-dir", help="the run's folder, replayed on SIGUSR1")
    args = p.parse_args(argv)
    scenario = start_listening(args.scenario)
    stop = threading.Event()
    to_replay = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    def _on_usr1(*_: Any) -> None:
        to_replay.set()
        stop.set()

    signal.signal(signal.SIGUSR1, _on_usr1)
    bus = ZenohBus(Endpoints.of(scenario.zenoh, connect=args.connect, mode=args.mode))
    viewer: Viewer | None = None
    try:
        viewer = open_live(scenario, bus, args.run_id, port=args.port)
        print(f"live view at {url(viewer.server)}", flush=True)
        # nobody reads our standard output after that line: say anything else on stderr
        sys.stdout = sys.stderr
        while not stop.wait(0.5):
            pass
        if to_replay.is_set() and args.replay_dir:
            viewer = _to_replay(viewer, args.replay_dir)
            stop.clear()
            while not stop.wait(0.5):
                pass
    except KeyboardInterrupt:
        pass
    finally:
        if viewer is not None:
            viewer.stop()
        bus.close()
    return 0


def _to_replay(live: LiveViewer, run_dir: str) -> Viewer:
    """The same server, now replaying the recording in ``run_dir``."""
    from fleet.recording import load
    from web.replay import ReplayViewer

    server = live.server
    live.stop_drawing()
    for s in live._subs:
        s.undeclare()
    live._subs = []
    server.gui.reset()
    server.scene.reset()
    replay = ReplayViewer(server, load(run_dir))
    replay.seek(replay.frames.t_end)
    return replay.start()


if __name__ == "__main__":
    sys.exit(main())
