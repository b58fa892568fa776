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

import os
import socket
import sys
import traceback
from dataclasses import dataclass, field
from typing import Any

from fleet.runtime.bus import Bus, Endpoints, JsonConfig, Keys, ZenohBus, robot_digest
from fleet.runtime.messages import (
    PROTOCOL,
    Command,
    CommandStatus,
    MessageError,
    Ready,
    Sensors,
    Shutdown,
    protocol_of,
)

__all__ = ["EXIT_NO_WORLD", "EXIT_PROTOCOL", "RobotConfig", "main"]

EXIT_NO_WORLD = 2
EXIT_PROTOCOL = 3  # the world speaks another wire protocol version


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
    from fleet.scenario import from_dict

    proc.adopt_parent(cfg.parent_pid)
    scenario = from_dict(cfg.scenario)
    scenario.robot(cfg.name)  # KeyError with the known names
    if node is None:
        node = build_node(scenario, cfg.name)
    digest = robot_digest(scenario, cfg.name)
    keys = Keys(cfg.run_id)
    own_bus = bus is None
    if bus is None:
        bus = ZenohBus(cfg.endpoints)
    name = cfg.name
    handles: list[Any] = []
    try:
        inbox = bus.subscribe(keys.sensors(name))
        pub = bus.publisher(keys.command(name))
        ready = Ready(0, PROTOCOL, name, os.getpid(), socket.gethostname(), digest).encode()
        world_protocol: list[int | None] = []  # the version of a world that speaks another

        def on_query(payload: bytes) -> bytes:
            theirs = protocol_of(payload)
            if theirs != PROTOCOL and not world_protocol:
                world_protocol.append(theirs)
                try:  # stop serving; the world refuses this controller too (it reads ours)
                    bus.put(keys.sensors(name), Shutdown(0, "protocol").encode(), local=True)
                except Exception:  # this process is closing its session already
                    pass
            return ready

        handles.append(bus.queryable(keys.ready(name), on_query))
        seen_world = []

        def on_world(key: str, alive: bool) -> None:
            if alive:
                seen_world.append(True)
            elif seen_world:  # the world went away: stop as if told to
                try:
                    bus.put(keys.sensors(name), Shutdown(0, "world lost").encode(), local=True)
                except Exception:  # this process is closing its session already
                    pass

        handles.append(bus.watch_tokens(keys.world_alive, on_world))
        if not pub.wait_matching(cfg.join_timeout):
            print(f"error: robot {name}: no world of run {cfg.run_id} found (or FLEET_SECRET "
                  f"is not the run's secret) within "
                  f"{cfg.join_timeout:g} s (endpoints {list(cfg.endpoints.connect)})",
                  file=sys.stderr)
            return EXIT_NO_WORLD
        handles.append(bus.declare_token(keys.alive(name)))
        if cfg.verbose:
            print(f"robot {name}: joined run {cfg.run_id}", file=sys.stderr)
        code = _serve(node, inbox, pub, name)
        if world_protocol:
            return refuse_protocol(f"robot {name}", "this controller", cfg.run_id,
                                   world_protocol[0])
        return code
    except KeyboardInterrupt:
        return 130
    finally:
        close_handles(handles, bus if own_bus else None)


def refuse_protocol(who: str, me: str, run_id: str, theirs: int | None) -> int:
    """Say that the world of ``run_id`` speaks another wire protocol (``theirs``; None: none
    at all) than ``me``, and return :data:`EXIT_PROTOCOL`."""
    print(f"error: {who}: the world of run {run_id} speaks wire protocol version "
          f"{'none' if theirs is None else theirs}, {me} speaks version {PROTOCOL}; start the "
          "world and every controller from the same version of fleet", file=sys.stderr)
    return EXIT_PROTOCOL


def close_handles(handles: list[Any], bus: Any = None) -> None:
    """Undeclare ``handles`` (newest first) and close ``bus`` (if given, the process's own),
    whatever fails on the way: the process is ending."""
    for h in reversed(handles):
        try:
            h.undeclare()
        except Exception:
            pass
    if bus is not None:
        bus.close()


_NAN2 = (float("nan"), float("nan"))
_FAILED = ((0.0, 0.0, 0.0, 0.0), _NAN2, _NAN2, _NAN2, _NAN2)  # the fields of an ERROR command


def _serve(node: Any, inbox: Any, pub: Any, name: str) -> int:
    """Answer every Sensors on ``inbox`` with ``node``'s Command on ``pub`` until a Shutdown;
    the codecs are the messages' generated ones."""
    recv, put = inbox.recv, pub.put
    s_tag, unpack = Sensors.TAG, Sensors.unpack_fields
    pack = Command.pack
    ok, sat, err = int(CommandStatus.OK), int(CommandStatus.SATURATED), int(CommandStatus.ERROR)
    failed = False
    while True:
        _key, data = recv()
        if not data:
            continue
        if data[0] == s_tag:
            try:
                tick, t, q, zd, F = unpack(data)
            except MessageError as e:  # only the world publishes here: a bug, not an attack
                print(f"controller {name}: a malformed sensors message ignored ({e})",
                      file=sys.stderr)
                continue
            if failed:
                put(pack(tick, *_FAILED, err))
                continue
            try:
                out = node.command(t, q, zd, F)
            except Exception:
                print(f"controller {name} failed at tick {tick}:\n{traceback.format_exc()}",
                      file=sys.stderr)
                failed = True
                put(pack(tick, *_FAILED, err))
                continue
            put(pack(tick, out.tau_m, out.x_d, out.xd_d, out.F_d, out.axle_d,
                     sat if out.saturated else ok))
        elif data[0] == Shutdown.TAG:
            return 0


def _run_from_stdin() -> int:
    from fleet.runtime import proc

    proc.stop_on_sigterm()
    return main(RobotConfig.from_json(sys.stdin.read()))


if __name__ == "__main__":
    sys.exit(_run_from_stdin())
