"""What the world adds to the robots' readings and takes from their commands besides sensors
and torques: the common payload measurement (``payload.sensors``), the messages of the
network between the robots (``comms``, :mod:`fleet.sim.network`) and the strategies' online
estimates (``Strategy.estimates``). The bytes are :mod:`robot.comms`'s, the same in every time
mode.

The world loop calls :meth:`Exchange.readings` with the readings it hands the controllers at
tick ``k`` (after the channel, if any: only the robots that get a reading hear anything) and
:meth:`Exchange.take` with the commands it gathered at ``k``, which returns the recorded fields
of the tick per robot: the network's (:data:`fleet.sim.network.NETWORK_FIELDS`) and, for a
robot whose strategy estimates, ``belief`` (its estimates computed from the reading the world
got its command for at that tick; NaN when none came).

The payload is measured once every tick (its noise drawn whoever gets it, so the bits do not
depend on who is asked), for every robot (``to: all``) or for the one that relays it
(``to: NAME``), whose node adds it to its message.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from fleet.sim.network import Network
from fleet.sim.sensors import PayloadSensor
from robot.comms import decode_up, encode_down

__all__ = ["Exchange", "make_exchange"]


class Exchange:
    """The exchange of ``scenario``'s robots ``names`` (robot order) in a world of control
    ``period`` (s); ``truth()`` the payload's true ``x, y, theta, vx, vy, omega``."""

    def __init__(self, scenario: Any, names: list[str], period: float, truth: Any) -> None:
        setup = scenario.setup
        self.names = names
        self.truth = truth
        self.network = (Network(names, setup.graph, scenario.comms, scenario.seed, period)
                        if scenario.comms is not None else None)
        ps = scenario.payload.sensors if scenario.payload is not None else None
        self.sensor = (PayloadSensor([n.build() for n in ps.noise], scenario.seed)
                       if ps is not None else None)
        self.to = ps.to if ps is not None else None
        self.estimates = {r.name: len(r.strategy.estimates) for r in setup.robots
                          if r.strategy is not None and r.strategy.estimates}
        self.taken: dict[str, int] = {}  # the tick of the newest command taken, per robot
        self.final: dict[str, tuple[float, ...]] = {}  # the newest estimates, per robot
        # the network's traffic since the live telemetry last took it (telemetry)
        self._heard: dict[str, list[float]] = {}
        self._lost: dict[str, list[float]] = {}

    def readings(self, tick: int, t: float, readings: Mapping[str, Any],
                 active: list[str]) -> dict[str, Any]:
        """``readings`` with what robots ``active`` hear at ``tick`` (time ``t``) added."""
        payload = (self.sensor.measure(t, self.truth()) if self.sensor is not None else None)
        net = self.network
        out = dict(readings)
        for name in active:
            mine = payload if (self.to == "all" or self.to == name) else None
            delivered = net.deliver(tick, name) if net is not None else []
            extra = encode_down(mine, delivered)
            if extra:
                out[name] = replace(out[name], extra=extra)
        return out

    def take(self, tick: int, answers: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
        """Take the commands gathered at ``tick`` (each once: realtime hands the newest again);
        the tick's recorded fields, per robot."""
        net = self.network
        beliefs: dict[str, tuple[float, ...]] = {}
        for name in self.names:
            a = answers.get(name)
            if a is None or not a.extra or a.tick <= self.taken.get(name, -1):
                continue
            self.taken[name] = a.tick
            est, msg = decode_up(a.extra)
            if name in self.estimates and len(est) == self.estimates[name]:
                beliefs[name] = est
                self.final[name] = est
            if msg is not None and net is not None:
                net.post(tick, name, msg)
        fields: dict[str, dict[str, Any]] = {name: {} for name in self.names}
        if net is not None:
            net.step(tick)
            fields = net.fields()
            for name, f in fields.items():
                for key, acc in (("msg_heard", self._heard), ("msg_lost", self._lost)):
                    old = acc.get(name)
                    new = f[key]
                    acc[name] = list(new) if old is None else [a + b for a, b in zip(old, new)]
        for name, n in self.estimates.items():
            fields[name]["belief"] = beliefs.get(name, (math.nan,) * n)
        return fields

    def telemetry(self) -> dict[str, tuple[float, ...]]:
        """For the live view: every robot's newest estimates (``belief.<robot>``) and, with
        comms, the messages delivered to it (``heard.<robot>``, per sender) and lost from it
        (``lost.<robot>``, per receiver) since the last call."""
        out: dict[str, tuple[float, ...]] = {f"belief.{n}": e for n, e in self.final.items()}
        for name, v in self._heard.items():
            out[f"heard.{name}"] = tuple(v)
        for name, v in self._lost.items():
            out[f"lost.{name}"] = tuple(v)
        self._heard, self._lost = {}, {}
        return out

    def snapshot(self) -> dict[str, Any]:
        return {"network": self.network.snapshot() if self.network is not None else None,
                "sensor": self.sensor.snapshot() if self.sensor is not None else None,
                "taken": dict(self.taken), "final": dict(self.final),
                "heard": {n: list(v) for n, v in self._heard.items()},
                "lost": {n: list(v) for n, v in self._lost.items()}}

    def restore(self, state: Mapping[str, Any]) -> None:
        if self.network is not None:
            self.network.restore(state["network"])
        if self.sensor is not None:
            self.sensor.restore(state["sensor"])
        self.taken = dict(state["taken"])
        self.final = dict(state["final"])
        self._heard = {n: list(v) for n, v in state["heard"].items()}
        self._lost = {n: list(v) for n, v in state["lost"].items()}


def make_exchange(scenario: Any, world: Any) -> Exchange | None:
    """The exchange of ``scenario`` run in ``world``, or None when there is nothing to
    exchange (no comms, no payload sensors, no strategy that estimates)."""
    setup = scenario.setup
    ps = scenario.payload.sensors if scenario.payload is not None else None
    estimates = any(r.strategy is not None and r.strategy.estimates for r in setup.robots)
    if scenario.comms is None and ps is None and not estimates:
        return None
    truth = getattr(world.coupling, "payload_truth", None)
    return Exchange(scenario, list(world.names), world.control_period, truth)
