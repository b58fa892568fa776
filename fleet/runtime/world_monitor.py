"""The world process's pacing and its window on the outside: the realtime mode's wall clock,
and the monitor that sends telemetry and events and takes pause, resume and stop
(:class:`fleet.sim.loop.Monitor`)."""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from typing import Any

from fleet.runtime.bus import Bus, Keys
from fleet.runtime.messages import (
    Control,
    ControlAction,
    Event,
    MessageError,
    RobotTelemetry,
    Telemetry,
)

__all__ = ["BusMonitor", "RealtimeClock"]


# --------------------------------------------------------------------------------- clock
class RealtimeClock:
    """Wall-clock pacing of the realtime mode: tick ``k`` starts at ``T0 + k * period`` (s);
    its commands are taken ``margin`` s before the next tick starts, ``margin`` being 1.5 times
    the world's own step time (measured) plus 100 us. A world that falls more than a period
    behind re-anchors ``T0`` (the run slows down instead of catching up in a burst) and counts
    an overrun."""

    def __init__(self, period: float) -> None:
        self.period = period
        self.t0 = time.perf_counter()
        self.work = 0.0  # EMA of the world's time from applying commands to the next send
        self._applied_at = 0.0
        self.overruns = 0

    def start(self, tick: int = 0) -> None:
        self.t0 = time.perf_counter() - tick * self.period

    def _sleep_to(self, target: float) -> float:
        now = time.perf_counter()
        if target > now:
            time.sleep(target - now)
            now = time.perf_counter()
        return now

    def sleep_until(self, tick: int) -> None:
        """Until tick ``tick`` starts (when its sensors go out)."""
        target = self.t0 + tick * self.period
        if self._applied_at:
            work = time.perf_counter() - self._applied_at
            self.work = work if not self.work else 0.9 * self.work + 0.1 * work
        now = self._sleep_to(target)
        if now - target > self.period:
            self.overruns += 1
            self.t0 = now - tick * self.period

    def sleep_until_apply(self, tick: int) -> None:
        """Until the commands for period ``tick`` must be taken."""
        margin = min(self.period, 1.5 * self.work + 1e-4)
        self._sleep_to(self.t0 + (tick + 1) * self.period - margin)
        self._applied_at = time.perf_counter()


# ------------------------------------------------------------------------------- monitor
class BusMonitor:
    """Telemetry out, events out, control in (see :class:`fleet.sim.loop.Monitor`)."""

    def __init__(self, bus: Bus, keys: Keys, world: Any, rate: float,
                 clock: RealtimeClock | None = None) -> None:
        self.world = world
        self.events = bus.publisher(keys.events)
        self.telemetry = bus.publisher(keys.telemetry, drop=True)
        self.control = bus.subscribe(keys.control)
        self.interval = 1.0 / rate
        self.clock = clock
        self._next = 0.0
        self._start = time.perf_counter()
        self._faulted: Mapping[str, str] = {}

    def event(self, tick: int, t: float, kind: str, data: dict[str, Any]) -> None:
        self.events.put(Event(tick, t, kind, json.dumps(data, default=str)).encode())

    def publish(self, tick: int, paused: bool = False) -> None:
        w = self.world
        wall = time.perf_counter() - self._start
        robots, extra = w.snapshot()
        msg = Telemetry(
            tick, w.t, w.t / wall if wall > 0 else 0.0, paused,
            tuple(RobotTelemetry(n, tuple(q), tuple(ee), n in self._faulted)
                  for n, (q, ee) in robots.items()),
            extra)
        self.telemetry.put(msg.encode())

    def _actions(self, block: bool) -> str | None:
        while True:
            item = self.control.recv() if block else self.control.try_recv()
            if item is None:
                return None
            try:
                msg = Control.decode(item[1])
            except MessageError:
                continue
            return {ControlAction.PAUSE: "pause", ControlAction.RESUME: "resume",
                    ControlAction.STOP: "stop"}[msg.action]

    def poll(self, tick: int, faulted: Mapping[str, str]) -> str | None:
        now = time.perf_counter()
        if now < self._next:
            return None
        self._next = now + self.interval
        self._faulted = faulted
        self.publish(tick)
        action = self._actions(block=False)
        return action if action in ("pause", "stop") else None

    def wait_resume(self) -> str:
        self.publish(self.world.tick, paused=True)
        while True:
            action = self._actions(block=True)
            if action in ("resume", "stop"):
                if self.clock is not None:
                    self.clock.start(self.world.tick)
                return action
