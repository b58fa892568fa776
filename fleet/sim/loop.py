"""The world loop, the same in every time mode: readings out, commands in, record, advance.

Each control tick ``k`` the loop takes every robot's reading, hands the readings to a
:class:`Link` (the controllers called in process, or the bus), collects the commands, applies
them (or a fault policy) for one control period and records the tick. The link is the only
thing that differs between modes, so ``lockstep`` and ``inprocess`` runs of a scenario record
the same bits.

With ``time.actuation_delay: 1`` the command computed from the reading of tick ``k`` is applied
in period ``k + 1`` (zero torque in period 0): the world sends the readings of tick ``k``,
steps the physics of period ``k`` with the command it already has, and only then waits for the
new commands, so physics and control computation overlap. It is as deterministic as no delay.

Per robot and tick the loop adds two fields to the world's recording: ``cmd_age`` (s of
simulation time between the reading a command was computed from and the tick it is applied
at; NaN when no controller command is applied: before the first one, or a fault policy other
than ``hold_last``) and ``cmd_status`` (:data:`STATUS_OK`, :data:`STATUS_SATURATED`,
:data:`STATUS_FAULT`, :data:`STATUS_NONE`).

It also hands the world the reference each controller tracked (recorded as ``ee_des``,
``ee_vel_des``, ``F_des``, ``axle_des``), the one it computed from the reading of
the recorded tick; NaN where no controller command is applied (faulted, before the first
command) or none was computed from that reading. With an actuation delay that reference
arrives after the tick's physics has run, so the tick's row is written only then (its state
as it was before the physics step).

With a ``channel`` block (latency, jitter, loss between the world and the controllers) the loop
hands readings and commands through a :class:`fleet.sim.channel.Channel` at three marked
points (``# channel``); it is None for an ideal channel, and the loop is then as above.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

from fleet.sim.channel import RowDelay, make_channel
from fleet.sim.exchange import make_exchange
from fleet.sim.faults import policy_torques
from fleet.sim.guard import DivergenceError
from fleet.sim.inject import Injector
from fleet.sim.node import failure_message
from fleet.sim.status import CommandStatus
from fleet.sim.timing import StepTimes
from robot.kinds.wmm import WMMKind

if TYPE_CHECKING:  # the schema (pydantic) is not the batch's to import (controller hosts)
    from fleet.scenario import Scenario

__all__ = [
    "STATUS_FAULT",
    "STATUS_NONE",
    "STATUS_OK",
    "STATUS_SATURATED",
    "Answer",
    "InProcessLink",
    "Link",
    "Monitor",
    "WorldLoop",
    "finish_run",
]

STATUS_OK = 0.0  # the controller's command, as computed
STATUS_SATURATED = 1.0  # the controller's command, clipped by its torque limits
STATUS_FAULT = 2.0  # the fault policy's torques (the controller failed)
STATUS_NONE = 3.0  # no command yet: zero torque (first period with an actuation delay)

Tau = tuple[float, ...]  # one torque a motor (N m), as many as the robot's kind has
Vec = tuple[float, float]
ZERO: Tau = (0.0,) * WMMKind.n_u


@dataclass(slots=True)
class Answer:
    """A controller's command: computed from the reading of ``tick``, motor torques ``tau``
    (N m), the reference they track (world frame: end-effector position ``x_d``, m, and
    velocity ``xd_d``, m/s; force ``F_d`` to exert, N; the base reference's axle midpoint
    ``axle_d``, m), ``status`` a :class:`fleet.runtime.messages.CommandStatus`. The fields are
    those of the wire's ``Command``, in its order. Treated as immutable (not frozen: one is made
    per robot and tick, and a frozen dataclass costs several times more to build)."""

    tick: int
    tau: Tau
    x_d: Vec
    xd_d: Vec
    F_d: Vec
    axle_d: Vec
    status: int = 0
    extra: bytes = b""  # its estimates and its message (robot.comms.encode_up; empty without)


class Link(Protocol):
    """How the world reaches the controllers of the robots that are not faulted."""

    def send(self, tick: int, readings: Mapping[str, Any], active: list[str]) -> None:
        """Hand robot ``name`` its reading of ``tick``, for every name in ``active``."""
        ...

    def gather(self, tick: int, active: list[str]) -> tuple[dict[str, Answer], dict[str, str]]:
        """The commands for ``tick`` (the newest ones, in realtime) and the robots found failed
        meanwhile, with the reason (``liveliness``, ``deadline``, ``error``)."""
        ...


class Monitor(Protocol):
    """Who watches a run from outside (telemetry, events, control); optional."""

    def event(self, tick: int, t: float, kind: str, data: dict[str, Any]) -> None: ...

    def poll(self, tick: int, faulted: Mapping[str, str]) -> str | None:
        """Called every tick: ``"pause"``, ``"stop"`` or None."""
        ...

    def wait_resume(self) -> str:
        """While paused: wait for ``"resume"`` or ``"stop"``."""
        ...


class InProcessLink:
    """The controllers called directly, in robot order (``inprocess`` mode)."""

    def __init__(self, nodes: Mapping[str, Any]) -> None:
        self.nodes = nodes
        self._answers: dict[str, Answer] = {}
        self._faults: dict[str, str] = {}

    def send(self, tick: int, readings: Mapping[str, Any], active: list[str]) -> None:
        answers: dict[str, Answer] = {}
        faults: dict[str, str] = {}
        for name in active:
            r = readings[name]
            try:
                node = self.nodes[name]
                out = (node.command(r.t, r.q, r.zd, r.F, r.extra) if r.extra
                       else node.command(r.t, r.q, r.zd, r.F))
            except Exception as e:  # a failing controller is a fault of its robot, not the run's
                print(failure_message(name, tick, r.t, e), file=sys.stderr)
                faults[name] = "error"
                continue
            status = CommandStatus.SATURATED if out.saturated else CommandStatus.OK
            answers[name] = Answer(tick, tuple(out.tau_m), out.x_d, out.xd_d, out.F_d,
                                   out.axle_d, int(status), getattr(out, "extra", b""))
        self._answers, self._faults = answers, faults

    def gather(self, tick: int, active: list[str]) -> tuple[dict[str, Answer], dict[str, str]]:
        return self._answers, self._faults


class WorldLoop:
    """Runs ``world`` through its ticks with ``link``, recording into ``rec``.

    ``progress`` (optional) has ``update(sim_t)``; ``monitor`` (optional) is told every event
    and polled for pause and stop. :meth:`run` returns the outcome: ``finished``,
    ``interrupted`` (KeyboardInterrupt: Ctrl-C or SIGTERM), or ``stopped`` (a fault with
    ``faults.on_fault: stop``, or a stop request).
    """

    def __init__(self, world: Any, rec: Any, link: Link, scenario: Scenario, *,
                 progress: Any = None, monitor: Monitor | None = None,
                 pace: Callable[[int], None] | None = None) -> None:
        self.world = world
        self.rec = rec
        self.link = link
        self.scenario = scenario
        self.progress = progress
        self.monitor = monitor
        self.pace = pace
        self.delay = scenario.time.actuation_delay
        self.period = world.control_period
        f = scenario.faults
        self.policy, self.on_fault, self.brake_gain = f.policy, f.on_fault, f.brake_gain
        self.params = {spec.name: spec.kind_params() for spec in scenario.robots}
        # every robot's zero torques, sized by its kind (ZERO: the WMM's)
        self.zeros = {name: ZERO if k is WMMKind else cast(Tau, z)
                      for name, z, k in zip(world.names, world.bank.zero_taus, world.bank.kinds)}
        self.faulted: dict[str, str] = {}
        self.active = list(world.names)
        self.last: dict[str, Answer] = {}  # the newest good command of every robot
        self.stop_reason: str | None = None
        self.diverged: DivergenceError | None = None
        self.inject = Injector(f.inject, self.period, world.n_ticks,
                               dict(zip(world.names, world.bank.kinds)))
        self.wall_time = 0.0
        self.cpu_time = 0.0  # CPU time (s) of this process over the loop, all its threads
        # wall time (s) of every tick, for the step-time statistics, in a bounded histogram
        self.step_timer = StepTimes()
        self._last_end = 0.0  # when the last tick ended (perf_counter, s)
        self.ticks_done = 0
        self.channel = make_channel(scenario, world.names, self.period)
        # the payload measurement, the robots' messages and estimates (exchange; None: none)
        self.exchange = make_exchange(scenario, world)
        world.exchange = self.exchange

    # -------------------------------------------------------------------------- events
    def event(self, at: int, kind: str, **data: Any) -> None:
        """Record (and announce) event ``kind`` at the start of tick ``at``."""
        t = at * self.period
        self.rec.event(t, kind, **data)
        if self.monitor is not None:
            self.monitor.event(at, t, kind, data)

    def fault(self, tick: int, name: str, reason: str) -> None:
        if name in self.faulted:
            return
        self.faulted[name] = reason
        self.active = [n for n in self.active if n != name]
        print(f"fault: robot {name} ({reason}) at tick {tick} (t = {tick * self.period:.3f} s);"
              f" policy {self.policy}", file=sys.stderr)
        self.event(tick, "fault", robot=name, reason=reason, policy=self.policy, tick=tick)
        if self.on_fault == "stop":
            self.stop_reason = "fault"

    # ----------------------------------------------------------------------- commands
    def applied(self, tick: int, answers: Mapping[str, Answer], readings: Mapping[str, Any]
                ) -> tuple[dict[str, Tau], dict[str, dict[str, Any]]]:
        """The torques applied in period ``tick`` and the recorded ``cmd_*`` fields."""
        taus: dict[str, Tau] = {}
        extra: dict[str, dict[str, Any]] = {}
        period = self.period
        for name in self.world.names:
            a = answers.get(name)
            if name in self.faulted:
                last = self.last.get(name)
                zero = self.zeros[name]
                if zero is not ZERO:  # another kind than the WMM: no motor rates of its own
                    tau = last.tau if (last and self.policy == "hold_last") else zero
                else:
                    tau = policy_torques(self.policy, last.tau if last else ZERO,
                                         readings[name].zd, self.params[name], self.brake_gain)
                age = (tick - last.tick) * period if (last and self.policy == "hold_last") \
                    else math.nan
                status = STATUS_FAULT
            elif a is None:
                tau, age, status = self.zeros[name], math.nan, STATUS_NONE
            else:
                tau, age = a.tau, (tick - a.tick) * period
                status = STATUS_SATURATED if a.status == CommandStatus.SATURATED else STATUS_OK
            taus[name] = tau
            extra[name] = {"cmd_age": age, "cmd_status": status}
        return taus, extra

    def references(self, tick: int, answers: Mapping[str, Answer],
                   rows: Mapping[str, dict[str, Any]]) -> None:
        """Add to each robot's ``rows[name]`` (its recorded fields of ``tick``, ``cmd_status``
        among them) the reference its controller computed from the reading of ``tick``, when a
        controller command is applied at ``tick``; the world records NaN where none is added."""
        for name, a in answers.items():
            row = rows[name]
            if a.tick == tick and name not in self.faulted and (
                    row["cmd_status"] in (STATUS_OK, STATUS_SATURATED)):
                row["ee_des"], row["ee_vel_des"] = a.x_d, a.xd_d
                row["F_des"], row["axle_des"] = a.F_d, a.axle_d

    def _with_channel(self, extra: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        """``extra`` with the channel's recorded fields of the tick added (channel)."""
        if self.channel is not None:
            for name, f in self.channel.fields().items():
                extra[name].update(f)
        return extra

    def _take(self, tick: int, answers: dict[str, Answer], faults: dict[str, str]) -> None:
        for name, reason in faults.items():
            self.fault(tick, name, reason)
        for name, a in list(answers.items()):
            if a.status == CommandStatus.ERROR:
                self.fault(tick, name, "error")
            elif not _finite_torques(a.tau):  # never applied: a fault of that controller
                del answers[name]
                self.fault(tick, name, "bad_command")
            elif name not in self.faulted:
                self.last[name] = a

    # ---------------------------------------------------------------------------- run
    def run(self) -> str:
        world, link, rec = self.world, self.link, self.rec
        self.event(0, "started", robots=list(world.names))
        outcome = "finished"
        wall0 = time.perf_counter()
        cpu0 = time.process_time()
        self._last_end = wall0
        pending: dict[str, Answer] = {}
        held: _HeldRow | None = None  # a tick's row waiting for its references (delay)
        chan = self.channel
        rows = RowDelay(chan.depth) if chan is not None else None
        # the batched tick (fleet.sim.batch): controllers in process, each asked every tick
        # with the true state, straight to the physics
        ex = self.exchange
        batched = (getattr(link, "batched", False) and not self.delay and chan is None
                   and ex is None and not self.inject and world.sensors.noiseless
                   and bool(world.names))
        kept = False  # whether the newest good commands are the link's kept ones
        blink: Any = link
        try:
            for k in range(world.n_ticks):
                if self.monitor is not None:
                    action = self.monitor.poll(k, self.faulted)
                    if action == "pause":
                        self.event(k, "paused")
                        action = self.monitor.wait_resume()
                        if action != "stop":
                            self.event(k, "resumed")
                    if action == "stop":
                        self.stop_reason = "request"
                if self.stop_reason is not None:
                    break
                gathered = None
                if batched and not self.faulted:
                    # every robot asked and answering as computed: the batched tick, arrays
                    # from the bank through the controllers to the record and the bank again
                    if blink.compute(k, world.t, *world.true_arrays()):
                        blink.keep()
                        world.record_batch(rec, blink.tau_rows, blink.saturated, blink.ref,
                                           blink.tau)
                        world.advance_array(blink.tau, checked=True)
                        kept = True
                        self._tail(k)
                        continue
                    # not regular (a fault, a bad command): this tick the general way, with
                    # the answers computed; the newest good commands first as answers
                    if kept:
                        self.last.update(blink.kept_answers())
                        kept = False
                    readings = world.readings()
                    active = self.active
                    gathered = link.gather(k, active)
                    inj = self.inject
                else:
                    readings = world.readings()
                    inj = self.inject
                    if inj:  # faults.inject: what the controllers see and who is asked
                        inj.begin(k, self)
                        sent, active = inj.readings(readings, self.active)
                    else:
                        sent, active = readings, self.active
                    if chan is not None:  # channel: the readings that arrive now, to whom
                        sent, active = chan.deliver(k, sent, active)
                    if ex is not None:  # exchange: what they hear with it
                        sent = ex.readings(k, world.t, sent, active)
                    link.send(k, sent, active)
                if self.delay:
                    if inj:
                        pending = inj.answers(pending, self.last)
                    taus, extra = self.applied(k, pending, readings)
                    if inj:
                        taus = inj.torques(taus)
                    held = _HeldRow()
                    world.record(held, taus, self._with_channel(extra))  # before the step
                    world.advance(taus)
                    answers, faults = link.gather(k, active)
                    if ex is not None:  # exchange: their messages and estimates
                        for name, f in ex.take(k, answers).items():
                            held.robots[name].update(f)
                    computed = answers
                    if chan is not None:  # channel: what the controllers computed, what arrives
                        computed, answers = chan.commands(k, k + 1, answers)
                    self._take(k, answers, faults)
                    if rows is None:
                        self.references(k, answers, held.robots)
                        held.write(rec)
                    else:
                        rows.hold(k, held)
                        held = None
                        rows.fill(computed, self.references)
                        rows.release(k, rec)
                    held = None
                    pending = {n: a for n, a in answers.items() if n not in self.faulted}
                else:
                    answers, faults = gathered if gathered is not None else link.gather(k, active)
                    said = ex.take(k, answers) if ex is not None else None  # exchange
                    computed = answers
                    if chan is not None:  # channel: what the controllers computed, what arrives
                        computed, answers = chan.commands(k, k, answers)
                    self._take(k, answers, faults)
                    if inj:
                        answers = inj.answers(answers, self.last)
                    taus, extra = self.applied(k, answers, readings)
                    if inj:
                        taus = inj.torques(taus)
                    if said is not None:
                        for name, f in said.items():
                            extra[name].update(f)
                    if rows is None:
                        self.references(k, answers, extra)
                        world.record(rec, taus, extra)
                    else:
                        held = _HeldRow()
                        world.record(held, taus, self._with_channel(extra))
                        rows.hold(k, held)
                        held = None
                        rows.fill(computed, self.references)
                        rows.release(k, rec)
                    world.advance(taus)
                self._tail(k)
            if rows is not None:
                rows.flush(rec)
            if self.stop_reason is not None:
                outcome = "stopped"
                self.event(world.tick, "stopped", reason=self.stop_reason)
            else:
                self.event(world.tick, "finished")
        except DivergenceError as d:  # the ticks before d.tick are written, d.tick is not
            outcome = "diverged"
            self.diverged = d
            if held is not None:  # the tick before the blow-up, finite; its references never came
                held.write(rec)
            print(f"diverged: {d} (t = {d.tick * self.period:.4g} s)", file=sys.stderr)
            self.event(d.tick, "diverged", **d.data())
        except KeyboardInterrupt:
            outcome = "interrupted"
            if held is not None:  # the tick's state is kept; its references never came
                held.write(rec)
            if rows is not None:
                rows.flush(rec)
            self.event(world.tick, "interrupted")
        finally:
            self.wall_time = time.perf_counter() - wall0
            self.cpu_time = time.process_time() - cpu0
            if self.progress is not None:
                self.progress.close(world.t)
        return outcome


    def _tail(self, k: int) -> None:
        """The end of tick ``k``: the physics' events, progress, pacing, the tick's time."""
        world = self.world
        for kind, data in world.pop_events():
            self.rec.event(world.t, kind, **data)
        if self.progress is not None:
            self.progress.update(world.t)
        if self.pace is not None:
            self.pace(k + 1)
        now = time.perf_counter()
        self.step_timer.add(now - self._last_end)
        self._last_end = now
        self.ticks_done = k + 1

    def outcome_fields(self, outcome: str) -> dict[str, Any]:
        """What the summary says about how the run ended: ``outcome`` and, when it did not
        finish, ``reason`` (and ``diverged``: robot, quantity, tick, t)."""
        out: dict[str, Any] = {"outcome": outcome}
        d = self.diverged
        if d is not None:
            out["diverged"] = {**d.data(), "t": d.tick * self.period}
            out["reason"] = (f"diverged: {d.quantity} of {d.robot} not finite or beyond bounds "
                             f"at tick {d.tick} (t = {d.tick * self.period:.6g} s)")
        elif outcome == "stopped":
            out["reason"] = f"stopped ({self.stop_reason})"
        elif outcome == "interrupted":
            out["reason"] = "interrupted"
        return out

    def step_times(self) -> dict[str, float | None]:
        """Wall time per tick (s): ``step_median_s``, ``step_p99_s`` (within 0.6 %:
        :mod:`fleet.sim.timing`), ``step_max_s`` (pauses included); ``loop_cpu_s``, the CPU
        time of the process running the loop (all its threads: in the distributed modes, the
        bus's too)."""
        st = self.step_timer
        return {"step_median_s": st.quantile(0.5), "step_p99_s": st.quantile(0.99),
                "step_max_s": st.max if self.ticks_done else None,
                "loop_cpu_s": self.cpu_time}


def _finite_torques(tau: Sequence[float]) -> bool:
    for x in tau:
        if not -1e300 < x < 1e300:  # False for NaN, inf
            return False
    return True


class _HeldRow:
    """A tick's recorded rows, held back (same calls as the recorder's) until the loop has
    added the references that arrive after the tick's physics step; the world's row dicts are
    its own and not touched again, so they keep the tick's state."""

    def __init__(self) -> None:
        self.robots: dict[str, dict[str, Any]] = {}
        self.tracks: list[tuple[str, float, Any]] = []
        self._t: dict[str, float] = {}

    def robot_tick(self, name: str, t: float, fields: dict[str, Any]) -> None:
        self.robots[name] = fields
        self._t[name] = t

    def track_tick(self, name: str, t: float, fields: Any) -> None:
        self.tracks.append((name, t, fields))

    def write(self, rec: Any) -> None:
        """Hand the rows to the recorder, in the order the world made them."""
        for name, fields in self.robots.items():
            rec.robot_tick(name, self._t[name], fields)
        for name, t, fields in self.tracks:
            rec.track_tick(name, t, fields)


def finish_run(out: str | Path, scenario: Scenario, mode: str, wall_time: float | None,
               complete: bool, extra: Mapping[str, Any] | None = None, live: Any = None
               ) -> tuple[dict[str, Any], Any]:
    """The run's summary, written to ``summary.json``: the metrics plus ``scenario``, ``mode``,
    ``wall_time_s``, ``real_time_factor`` (simulated seconds per wall second, over the world
    loop), ``complete`` and ``faults``. ``live`` (the recorder's
    :class:`fleet.recording.live.LiveSummary`, closed with the file) has the metrics computed
    as the run was recorded, so nothing is read back; without it (or if the recorder could
    not close the file) the recording is read a time window at a time
    (:func:`fleet.recording.summary.stream_summary`). Both give the same bits as the summary
    of the loaded recording, in memory that does not grow with the run's length. Returns the
    summary and what it came from (the live summary or the
    :class:`fleet.recording.stream.RecordingStream` read: its ``events``, ``complete``,
    ``lost``, ``problems``)."""
    from fleet.recording.summary import stream_summary, write_summary

    stream: Any
    if live is not None and live.closed:
        summary, stream = live.result(), live
    else:
        summary, stream = stream_summary(out, scenario.metrics.settle_time)
    sim_t = summary.get("duration_s") or 0.0
    summary.update({
        "scenario": scenario.name,
        "mode": mode,
        "wall_time_s": wall_time,
        "real_time_factor": sim_t / wall_time if wall_time else None,
        "complete": bool(complete and stream.complete),
    })
    if extra:
        summary.update(extra)
    write_summary(out, summary)
    return summary, stream
