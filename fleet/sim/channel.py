"""The channel between the world and the controllers: latency, jitter and loss of the sensor
and command messages, simulated by the world loop the same way in every time mode.

The world loop calls the channel at three points of a control tick ``k`` (see
:class:`fleet.sim.loop.WorldLoop`; without a ``channel`` block, or an ideal one, there is no
channel and the loop is as before):

1. :meth:`Channel.deliver`: the readings of tick ``k`` go in; out come the readings that
   *arrive* at tick ``k`` (each the newest to arrive for its robot) and the robots that get one.
   Only those robots' controllers are asked for a command at tick ``k`` (in lockstep too: the
   world sends to them and waits for them alone), so a robot without a new reading computes
   nothing and the bus carries nothing for it.
2. :meth:`Channel.commands`: the controllers' answers go in (the link stamps them with the
   tick they were asked at; the channel restamps each with the tick of the reading it was
   computed from, so ``cmd_age`` counts the whole way from the reading to the period it is
   applied in); out come the answers the controllers computed now and, per robot, the command
   that applies from the period given: the newest to have arrived, or the last one held.
3. Rows: with a sensor delay, the reference a controller computed from the reading of tick
   ``j`` is known only at tick ``j + delay``; the channel keeps each tick's rows
   (:class:`RowDelay`) until every reference computed from that tick's reading has come, so
   row ``j`` still holds the reference of reading ``j`` (as without a channel).

Delays are whole control ticks: ``latency`` plus a draw from ``0 .. jitter``; a message is lost
with probability ``loss``; a message overtaken by a newer one of the same robot is dropped
when it arrives. The draws come from the channel's own generator, seeded from the scenario's
``seed`` apart from the sensor model's (switching the channel on does not change the sensor
noise). The order of the draws (tick by tick; per tick robot by robot, the reading's then, when
its command comes, the command's) is part of the bits; the channel's state, generator
included, is :meth:`Channel.snapshot`.

Per robot and tick the channel adds to the record: ``sensor_age`` (s: how old the newest
reading its controller has is at that tick; NaN before the first), ``sensor_lost`` (1 if the
reading of that tick was lost, else 0) and ``cmd_lost`` (1 if a command computed at that tick
was lost); the summary counts the losses (``sensor_lost``, ``command_lost`` per robot).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

__all__ = ["CHANNEL_FIELDS", "Channel", "RowDelay", "make_channel"]

CHANNEL_FIELDS = ("sensor_age", "sensor_lost", "cmd_lost")
_STREAM = 0x636861  # the channel's generator: a stream of the seed apart from the sensors'


@dataclass(frozen=True)
class _Direction:
    latency: int
    jitter: int
    loss: float


class Channel:
    """The channel of robots ``names`` (robot order) with the ``sensors`` and ``commands``
    directions (each with ``latency``, ``jitter`` in ticks and ``loss``, a probability), drawing
    from a generator seeded with ``seed``; ``period`` is the control period (s)."""

    def __init__(self, names: Sequence[str], sensors: Any, commands: Any, seed: int,
                 period: float) -> None:
        self.names = list(names)
        self.up = _Direction(sensors.latency, sensors.jitter, sensors.loss)
        self.down = _Direction(commands.latency, commands.jitter, commands.loss)
        self.period = period
        self.rng = np.random.default_rng([seed, _STREAM])
        # the most a reading's age can be when a controller computes from it: rows wait so long
        self.depth = self.up.latency + self.up.jitter
        self.readings: dict[str, list[tuple[int, Any]]] = {n: [] for n in names}  # (due, r)
        self.commands_due: dict[str, list[tuple[int, Any]]] = {n: [] for n in names}
        self.newest_reading: dict[str, int] = {}  # tick of the newest reading delivered
        self.held: dict[str, Any] = {}  # the command in force, per robot
        self.asked: dict[str, dict[int, int]] = {n: {} for n in names}  # asked at -> reading
        self.lost = {n: [0, 0] for n in names}  # readings, commands lost so far
        self._row: dict[str, dict[str, float]] = {}  # this tick's recorded channel fields

    # ------------------------------------------------------------------ the draws
    def _draw(self, d: _Direction) -> int | None:
        """The delay (ticks) of one message, or None if it is lost."""
        rng = self.rng
        if d.loss and rng.random() < d.loss:
            return None
        return d.latency + (int(rng.integers(0, d.jitter + 1)) if d.jitter else 0)

    # -------------------------------------------------------------- world -> robots
    def deliver(self, tick: int, readings: Mapping[str, Any], active: Sequence[str]
                ) -> tuple[dict[str, Any], list[str]]:
        """Send the readings of ``tick`` (every robot's, robot order) into the channel; the
        readings that arrive at ``tick`` and the ``active`` robots that get one."""
        out: dict[str, Any] = {}
        row = self._row = {}
        for name in self.names:
            delay = self._draw(self.up)
            queue = self.readings[name]
            if delay is None:
                self.lost[name][0] += 1
            else:
                queue.append((tick + delay, readings[name]))
            arrived = [r for due, r in queue if due <= tick]
            if arrived:
                self.readings[name] = [(due, r) for due, r in queue if due > tick]
                newest = max(arrived, key=lambda r: r.tick)
                if newest.tick > self.newest_reading.get(name, -1):
                    self.newest_reading[name] = newest.tick
                    out[name] = newest
            seen = self.newest_reading.get(name)
            row[name] = {"sensor_age": (tick - seen) * self.period if seen is not None
                         else math.nan,
                         "sensor_lost": 1.0 if delay is None else 0.0, "cmd_lost": 0.0}
        got = [n for n in active if n in out]
        for name in got:
            self.asked[name][tick] = out[name].tick
        return out, got

    # -------------------------------------------------------------- robots -> world
    def commands(self, tick: int, at: int, answers: Mapping[str, Any]
                 ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Take the controllers' ``answers`` gathered at ``tick`` (each stamped with the tick it
        was asked at); returns the answers computed now, restamped with their reading's tick,
        and per robot the command in force in period ``at`` (absent before the first)."""
        computed: dict[str, Any] = {}
        for name in self.names:
            a = answers.get(name)
            if a is None:
                continue
            asked = self.asked[name]
            reading = asked.pop(a.tick, None)
            if reading is None:  # an answer seen before (realtime hands the newest again)
                continue
            for old in [k for k in asked if k < a.tick]:
                del asked[old]  # asked, never answered: no longer awaited
            a = replace(a, tick=reading)
            computed[name] = a
            delay = self._draw(self.down)
            if delay is None:
                self.lost[name][1] += 1
                self._row[name]["cmd_lost"] += 1.0
            else:
                self.commands_due[name].append((at + delay, a))
        for name in self.names:
            queue = self.commands_due[name]
            arrived = [a for due, a in queue if due <= at]
            if arrived:
                self.commands_due[name] = [(due, a) for due, a in queue if due > at]
                newest = max(arrived, key=lambda a: a.tick)
                held = self.held.get(name)
                if held is None or newest.tick > held.tick:
                    self.held[name] = newest
        return computed, dict(self.held)

    def fields(self) -> dict[str, dict[str, float]]:
        """The channel's recorded fields of the current tick, per robot."""
        return self._row

    def counts(self) -> dict[str, dict[str, int]]:
        """Messages lost so far, per robot."""
        return {n: {"sensor_lost": s, "command_lost": c} for n, (s, c) in self.lost.items()}

    # ---------------------------------------------------------------------- state
    def snapshot(self) -> dict[str, Any]:
        """The channel's whole state (messages in flight, commands in force, the generator),
        for :meth:`restore`."""
        return {"rng": self.rng.bit_generator.state,
                "readings": {n: list(q) for n, q in self.readings.items()},
                "commands": {n: list(q) for n, q in self.commands_due.items()},
                "newest": dict(self.newest_reading), "held": dict(self.held),
                "asked": {n: dict(a) for n, a in self.asked.items()},
                "lost": {n: list(c) for n, c in self.lost.items()}}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.rng.bit_generator.state = dict(state["rng"])
        self.readings = {n: list(q) for n, q in state["readings"].items()}
        self.commands_due = {n: list(q) for n, q in state["commands"].items()}
        self.newest_reading = dict(state["newest"])
        self.held = dict(state["held"])
        self.asked = {n: dict(a) for n, a in state["asked"].items()}
        self.lost = {n: list(c) for n, c in state["lost"].items()}


class RowDelay:
    """Tick rows (:class:`fleet.sim.loop._HeldRow`) held back ``depth`` ticks, until every
    reference computed from their reading has come."""

    def __init__(self, depth: int) -> None:
        self.depth = depth
        self.rows: dict[int, Any] = {}

    def hold(self, tick: int, row: Any) -> None:
        self.rows[tick] = row

    def fill(self, computed: Mapping[str, Any],
             add: Callable[[int, Mapping[str, Any], Mapping[str, dict[str, Any]]], None]) -> None:
        """Hand each computed answer to ``add(tick, {name: answer}, rows of tick)`` (the loop's
        references), for the row of the tick its reading is of."""
        for name, a in computed.items():
            row = self.rows.get(a.tick)
            if row is not None and name in row.robots:
                add(a.tick, {name: a}, row.robots)

    def release(self, tick: int, rec: Any) -> None:
        """Write the rows no reference can come for any more (ticks up to ``tick - depth``)."""
        for k in [k for k in self.rows if k <= tick - self.depth]:
            self.rows.pop(k).write(rec)

    def flush(self, rec: Any) -> None:
        """Write every row still held (the end of the run), in tick order."""
        for k in sorted(self.rows):
            self.rows.pop(k).write(rec)


def make_channel(scenario: Any, names: Sequence[str], period: float) -> Channel | None:
    """The channel of ``scenario`` (its ``channel`` block), or None when it is ideal."""
    spec = scenario.channel
    if spec.ideal:
        return None
    return Channel(names, spec.sensors, spec.commands, scenario.seed, period)
