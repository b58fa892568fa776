"""One robot's controller process: its own sensors in, its motor torques out, over the bus.

:func:`main` takes a :class:`RobotConfig` (``python -m fleet.runtime.robot_process`` reads it
as JSON from standard input; ``fleet robot FILE --name R --run-id ID`` builds it from a
scenario file). The controller builds its node from the scenario (its own robot's entry and
the shared plan: nothing of the other robots), then, in this order so that the world can
trust what it sees:

1. subscribes to ``fleet/<run>/robot/<name>/sensors`` and declares its command publisher and
   its ready queryable (the reply carries its wire protocol version and the scenario digest,
   so the world refuses a controller of another version or built from another file; a world
   whose query carries another version is answered, then this controller exits with
   :data:`EXIT_PROTOCOL`, saying so on standard error);
2. waits until the world's command subscriber is known (the world is up and connected);
3. declares its liveliness token ``fleet/<run>/alive/<name>``: the world sees it, asks the
   ready query, and starts once every robot has joined.

Then for every :class:`fleet.runtime.messages.Sensors` it answers one
:class:`fleet.runtime.messages.Command` with the same tick: the motor torques and the reference
they track, which the world records. It exits on
:class:`fleet.runtime.messages.Shutdown`, when the world's token goes away, on SIGTERM/SIGINT,
or when its parent dies (started by ``fleet run``).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from typing import Any

from fleet.runtime.access import robot_user
from fleet.runtime.bus import Bus, Endpoints, JsonConfig, Keys
from fleet.runtime.messages import Sensors, Shutdown
from fleet.runtime.serving import (
    EXIT_NO_WORLD,
    EXIT_PROTOCOL,
    Answer,
    join_and_serve,
    shutdown_code,
)

__all__ = ["EXIT_NO_WORLD", "EXIT_PROTOCOL", "RobotConfig", "main"]


@dataclass
class RobotConfig(JsonConfig):
    """The resolved scenario (``Scenario.to_dict()``), the robot's name, the run id, where to
    connect, and how long (s) to wait for the world."""

    scenario: dict[str, Any]
    name: str
    run_id: str
    endpoints: Endpoints = field(default_factory=Endpoints)
    join_timeout: float = 30.0
    parent_pid: int | None = None
    verbose: bool = False


def build_node(scenario: Any, name: str) -> Any:
    """Robot ``name``'s controller node, as the in-process runner builds it."""
    from fleet.sim.runner import build_nodes

    return build_nodes(scenario)[name]


def main(cfg: RobotConfig, bus: Bus | None = None, node: Any = None) -> int:
    """Serve robot ``cfg.name``'s controller until the run ends; returns the exit code (0 the
    run ended, 2 no world found within ``join_timeout``, 3 the world speaks another protocol
    version, 130 interrupted). ``bus`` and ``node`` (default: a Zenoh session, the scenario's
    controller) are for tests."""
    from fleet.runtime import proc
    from fleet.runtime.template import compiled

    proc.adopt_parent(cfg.parent_pid)
    scenario = compiled(cfg.scenario)
    scenario.robot(cfg.name)  # KeyError with the known names
    if node is None:
        node = build_node(scenario, cfg.name)
    name = cfg.name
    keys = Keys(cfg.run_id)
    return join_and_serve(
        cfg, bus, scenario, [name], keys.sensors(name), keys.command(name),
        lambda inbox, pub: _serve(node, inbox, pub, name, scenario.robot(name).kind),
        user=robot_user(name), who=f"robot {name}", me="this controller",
        joined=f"robot {name}",
        no_world_hint=" (or FLEET_SECRET / FLEET_CREDENTIAL is not the run's)")


def _serve(node: Any, inbox: Any, pub: Any, name: str, kind: str = "wmm") -> int:
    """Answer every Sensors on ``inbox`` with ``node``'s Command on ``pub`` until a Shutdown;
    the codecs are the messages' generated ones, of the robot's ``kind``."""
    recv, put = inbox.recv, pub.put
    s_tag = Sensors.TAG
    answer = Answer(node, name, kind)
    while True:
        _key, data = recv()
        if not data:
            continue
        if data[0] == s_tag:
            out = answer(data)
            if out is not None:
                put(out)
        elif data[0] == Shutdown.TAG:
            return shutdown_code(data, f"robot {name}")


def _run(text: str) -> int:
    """The process's work from its configuration's JSON: what ``python -m`` and a child of
    the template (:mod:`fleet.runtime.template`) both run."""
    from fleet.runtime import proc

    proc.stop_on_sigterm()
    return main(RobotConfig.from_json(text))


def _run_from_stdin() -> int:
    return _run(sys.stdin.read())


if __name__ == "__main__":
    from fleet.runtime.proc import exit_now

    exit_now(_run_from_stdin())
