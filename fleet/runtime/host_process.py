"""A controller host: several robots' controllers in one process (``time.controllers:
grouped``), one batched message each way per tick.

With one process per robot, messaging dominates a lockstep tick on few cores (each Zenoh call
costs tens of microseconds of CPU from Python, on both sides). A host serves robots ``names``
(a contiguous block of the scenario's robots, :func:`host_groups`) and gets, every tick, one
batch (:func:`fleet.runtime.messages.pack_batch`) on ``fleet/<run>/host/<host>/sensors`` holding
one :class:`~fleet.runtime.messages.Sensors` per robot of the host that is not faulted, and
answers one batch of :class:`~fleet.runtime.messages.Command` on ``.../host/<host>/command``.

Each robot's controller is its own node, built from its own robot entry and the shared plan, and
handed only its own robot's sensors, exactly as a controller process of its own would be; so
the recording is the same bit for bit in every arrangement. The join is per robot as with
:mod:`fleet.runtime.robot_process` (a ready queryable and a liveliness token
``fleet/<run>/alive/<name>`` for every robot of the host, the scenario digest of each): a host
that dies takes all its robots' tokens with it, and the world faults exactly those robots
under the scenario's policy. A controller that raises answers ERROR for its robot only.

:func:`main` takes a :class:`HostConfig` (``python -m fleet.runtime.host_process`` reads it as
JSON from standard input).
"""

from __future__ import annotations

import os
import socket
import sys
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from fleet.runtime.bus import Bus, Endpoints, JsonConfig, Keys, ZenohBus, robot_digest
from fleet.runtime.messages import (
    BATCH_TAG,
    PROTOCOL,
    Command,
    CommandStatus,
    MessageError,
    Ready,
    Sensors,
    Shutdown,
    pack_batch,
    protocol_of,
    unpack_batch,
)
from fleet.runtime.robot_process import (
    _FAILED,
    EXIT_NO_WORLD,
    close_handles,
    refuse_protocol,
)

__all__ = ["HostConfig", "host_groups", "host_name", "main"]


def host_groups(names: Sequence[str], hosts: int) -> list[list[str]]:
    """``names`` dealt to ``hosts`` hosts (at most one per robot) in scenario order, in
    contiguous blocks whose sizes differ by at most one."""
    n = len(names)
    h = max(1, min(int(hosts), n))
    return [list(names[i * n // h:(i + 1) * n // h]) for i in range(h)]


def host_name(index: int) -> str:
    """The name of host ``index`` in its keys (``fleet/<run>/host/<name>/...``)."""
    return f"host{index}"


@dataclass
class HostConfig(JsonConfig):
    """The resolved scenario (``Scenario.to_dict()``), the host's name and its robots' names
    (scenario order), the run id, where to connect, and how long (s) to wait for the world."""

    scenario: dict[str, Any]
    host: str
    names: list[str]
    run_id: str
    endpoints: Endpoints = field(default_factory=Endpoints)
    join_timeout: float = 30.0
    parent_pid: int | None = None
    verbose: bool = False


def main(cfg: HostConfig, bus: Bus | None = None, nodes: Sequence[Any] | None = None) -> int:
    """Serve the controllers of robots ``cfg.names`` until the run ends; exit codes as
    :func:`fleet.runtime.robot_process.main`. ``bus`` and ``nodes`` are for tests."""
    from fleet.runtime import proc
    from fleet.scenario import from_dict
    from fleet.sim.runner import build_nodes

    proc.adopt_parent(cfg.parent_pid)
    scenario = from_dict(cfg.scenario)
    names = list(cfg.names)
    if not names or len(names) > 255:
        raise ValueError(f"a host serves 1..255 robots, got {len(names)}")
    for name in names:
        scenario.robot(name)  # KeyError with the known names
    if nodes is None:
        built = build_nodes(scenario, names)
        nodes = [built[n] for n in names]
    keys = Keys(cfg.run_id)
    own_bus = bus is None
    if bus is None:
        bus = ZenohBus(cfg.endpoints)
    host = cfg.host
    handles: list[Any] = []
    try:
        inbox = bus.subscribe(keys.host_sensors(host))
        pub = bus.publisher(keys.host_command(host))
        world_protocol: list[int | None] = []

        def stop(reason: str) -> None:
            try:
                bus.put(keys.host_sensors(host), Shutdown(0, reason).encode(), local=True)
            except Exception:  # this process is closing its session already
                pass

        for name in names:
            ready = Ready(0, PROTOCOL, name, os.getpid(), socket.gethostname(),
                          robot_digest(scenario, name)).encode()

            def on_query(payload: bytes, ready: bytes = ready) -> bytes:
                theirs = protocol_of(payload)
                if theirs != PROTOCOL and not world_protocol:
                    world_protocol.append(theirs)
                    stop("protocol")
                return ready

            handles.append(bus.queryable(keys.ready(name), on_query))
        seen_world: list[bool] = []

        def on_world(key: str, alive: bool) -> None:
            if alive:
                seen_world.append(True)
            elif seen_world:  # the world went away: stop as if told to
                stop("world lost")

        handles.append(bus.watch_tokens(keys.world_alive, on_world))
        if not pub.wait_matching(cfg.join_timeout):
            print(f"error: controller host {host}: no world of run {cfg.run_id} found within "
                  f"{cfg.join_timeout:g} s (endpoints {list(cfg.endpoints.connect)})",
                  file=sys.stderr)
            return EXIT_NO_WORLD
        for name in names:
            handles.append(bus.declare_token(keys.alive(name)))
        if cfg.verbose:
            print(f"controller host {host} ({', '.join(names)}): joined run {cfg.run_id}",
                  file=sys.stderr)
        code = serve(nodes, names, inbox, pub)
        if world_protocol:
            return refuse_protocol(f"controller host {host}", "this host", cfg.run_id,
                                   world_protocol[0])
        return code
    except KeyboardInterrupt:
        return 130
    finally:
        close_handles(handles, bus if own_bus else None)


SENSORS_SIZE = Sensors._struct.size
COMMAND_SIZE = Command._struct.size


def serve(nodes: Sequence[Any], names: Sequence[str], inbox: Any, pub: Any) -> int:
    """Answer every batch of sensors on ``inbox`` with one batch of the nodes' commands on
    ``pub`` (robot ``i`` of the host is ``nodes[i]``, ``names[i]``), until a Shutdown."""
    recv, put = inbox.recv, pub.put
    unpack, pack = Sensors.unpack_fields, Command.pack
    ok, sat, err = int(CommandStatus.OK), int(CommandStatus.SATURATED), int(CommandStatus.ERROR)
    count = len(nodes)
    failed = [False] * count
    while True:
        _key, data = recv()
        if data[0] == BATCH_TAG:
            try:
                items = unpack_batch(data, SENSORS_SIZE, count)
            except MessageError as e:  # only the world publishes here: a bug, not an attack
                print(f"controller host: a malformed sensors batch ignored ({e})",
                      file=sys.stderr)
                continue
            out = []
            for i, msg in items:
                try:
                    tick, t, q, zd, F = unpack(msg)
                except MessageError as e:
                    print(f"controller {names[i]}: a malformed sensors message ignored ({e})",
                          file=sys.stderr)
                    continue
                if failed[i]:
                    out.append((i, pack(tick, *_FAILED, err)))
                    continue
                try:
                    o = nodes[i].command(t, q, zd, F)
                except Exception:
                    print(f"controller {names[i]} failed at tick {tick}:\n"
                          f"{traceback.format_exc()}", file=sys.stderr)
                    failed[i] = True
                    out.append((i, pack(tick, *_FAILED, err)))
                    continue
                out.append((i, pack(tick, o.tau_m, o.x_d, o.xd_d, o.F_d, o.axle_d,
                                    sat if o.saturated else ok)))
            put(pack_batch(out))
        elif data[0] == Shutdown.TAG:
            return 0


def _run_from_stdin() -> int:
    from fleet.runtime import proc

    proc.stop_on_sigterm()
    return main(HostConfig.from_json(sys.stdin.read()))


if __name__ == "__main__":
    sys.exit(_run_from_stdin())
