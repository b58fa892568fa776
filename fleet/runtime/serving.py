"""What a robot's controller process (:mod:`fleet.runtime.robot_process`) and a controller
host (:mod:`fleet.runtime.host_process`) share: joining a run for some robots, answering each
robot's sensors with its controller's command, and leaving.

:func:`join_and_serve` does the join in the order the world trusts (the sensors subscriber,
the command publisher and a ready queryable per robot first, then the wait for the world's
command subscriber, then a liveliness token per robot), hands the bus over to the caller's
serve loop, and undeclares everything on the way out. :class:`Answer` is one robot's answer
to one sensors message, as both serve loops give it.
"""

from __future__ import annotations

import os
import socket
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from fleet.runtime.bus import Bus, Endpoints, Keys, ZenohBus
from fleet.runtime.messages import (
    PROTOCOL,
    REFUSED,
    Command,
    CommandStatus,
    MessageError,
    Ready,
    Sensors,
    Shutdown,
    codec,
    protocol_of,
    split,
)
from fleet.scenario.tls import join_hint
from fleet.sim.node import failure_message
from robot.kinds.wmm import WMMKind

__all__ = ["EXIT_NO_WORLD", "EXIT_PROTOCOL", "EXIT_REFUSED", "Answer", "Joining",
           "close_handles", "join_and_serve", "refuse_protocol", "shutdown_code"]

EXIT_NO_WORLD = 2
EXIT_REFUSED = 2  # the world refused this controller (another scenario, other plugins)
EXIT_PROTOCOL = 3  # the world speaks another wire protocol version


@dataclass(frozen=True)
class Joining:
    """What a controller's ready reply says of one robot it serves, which the world checks:
    its name, the digest of what its commands depend on (:func:`fleet.runtime.bus.robot_digest`
    of the scenario it was built from) and its robot kind."""

    name: str
    digest: str
    kind: str


class JoinConfig(Protocol):
    """The fields of a controller's or a host's config that the join reads."""

    run_id: str
    endpoints: Endpoints
    join_timeout: float
    verbose: bool


def join_and_serve(cfg: JoinConfig, bus: Bus | None, robots: Sequence[Joining], loaded: str,
                   sensors_key: str, command_key: str, serve: Callable[[Any, Any], int], *,
                   user: str, who: str, me: str, joined: str, no_world_hint: str = "") -> int:
    """Join run ``cfg.run_id`` for ``robots``, with the plugins ``loaded``
    (:func:`fleet.scenario.plugins.fingerprint`), listening on
    ``sensors_key`` and answering on ``command_key``, then return ``serve(inbox, publisher)``
    (the run ended: 0), or an exit code: :data:`EXIT_NO_WORLD` (no world within
    ``cfg.join_timeout`` s), :data:`EXIT_PROTOCOL` (the world speaks another protocol
    version), 130 (interrupted). ``bus`` None: a Zenoh session of this process's own as Zenoh
    user ``user`` (:mod:`fleet.runtime.access`), closed at the end. ``who`` names this
    process in its messages (``robot r1``), ``me`` in the protocol refusal (``this
    controller``), ``joined`` in the verbose join notice."""
    keys = Keys(cfg.run_id)
    own_bus = bus is None
    if bus is None:
        try:
            bus = ZenohBus(cfg.endpoints, user=user)
        except ValueError as e:  # FLEET_CREDENTIAL is not this process's
            print(f"error: {who}: {e}", file=sys.stderr)
            return EXIT_NO_WORLD
    handles: list[Any] = []
    try:
        inbox = bus.subscribe(sensors_key)
        pub = bus.publisher(command_key)
        world_protocol: list[int | None] = []  # the version of a world that speaks another

        def stop(reason: str) -> None:
            try:  # stop serving as if the world had said so
                bus.put(sensors_key, Shutdown(0, reason).encode(), local=True)
            except Exception:  # this process is closing its session already
                pass

        for r in robots:
            ready = Ready(0, PROTOCOL, r.name, os.getpid(), socket.gethostname(), r.digest,
                          loaded, r.kind).encode()

            def on_query(payload: bytes, ready: bytes = ready) -> bytes:
                theirs = protocol_of(payload)
                if theirs != PROTOCOL and not world_protocol:
                    world_protocol.append(theirs)
                    stop("protocol")  # the world refuses us too (it reads our version)
                return ready

            handles.append(bus.queryable(keys.ready(r.name), on_query))
        seen_world: list[bool] = []

        def on_world(key: str, alive: bool) -> None:
            if alive:
                seen_world.append(True)
            elif seen_world:  # the world went away: stop as if told to
                stop("world lost")

        handles.append(bus.watch_tokens(keys.world_alive, on_world))
        if not pub.wait_matching(cfg.join_timeout):
            print(f"error: {who}: no world of run {cfg.run_id} found{no_world_hint} within "
                  f"{cfg.join_timeout:g} s (endpoints {list(cfg.endpoints.connect)})"
                  f"{join_hint(cfg.endpoints.connect)}",
                  file=sys.stderr)
            return EXIT_NO_WORLD
        for r in robots:
            handles.append(bus.declare_token(keys.alive(r.name)))
        if cfg.verbose:
            print(f"{joined}: joined run {cfg.run_id}", file=sys.stderr)
        code = serve(inbox, pub)
        if world_protocol:
            return refuse_protocol(who, me, cfg.run_id, world_protocol[0])
        return code
    except KeyboardInterrupt:
        return 130
    finally:
        close_handles(handles, bus if own_bus else None)


def shutdown_code(data: bytes | memoryview, who: str) -> int:
    """The exit code of a controller told :class:`Shutdown` (``data``): 0, or
    :data:`EXIT_REFUSED` with the world's reason on standard error if the world refused it at
    the join."""
    try:
        reason = Shutdown.decode(bytes(data)).reason
    except MessageError:
        return 0
    if reason.startswith(REFUSED):
        print(f"error: {who}: the world refused this controller: {reason[len(REFUSED):]}",
              file=sys.stderr)
        return EXIT_REFUSED
    return 0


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


_FAILED = codec(WMMKind).failed  # the fields of an ERROR command (the WMM's)
_OK, _SATURATED, _ERROR = (int(CommandStatus.OK), int(CommandStatus.SATURATED),
                           int(CommandStatus.ERROR))
_unpack, _pack = Sensors.unpack_fields, Command.pack  # the messages' generated codecs
_SENSORS_SIZE = Sensors._struct.size


class Answer:
    """Robot ``name``'s controller ``node`` answering its sensors: called with a Sensors
    message's bytes, the Command's bytes with the same tick (None for a malformed message,
    said on standard error). After the node raises once (one line on standard error, see
    :func:`fleet.sim.node.failure_message`), every answer is an ERROR command for the rest of
    the run. ``kind``: the robot's kind, whose codec (:func:`fleet.runtime.messages.codec`)
    its messages use (default the WMM's)."""

    __slots__ = ("_failed", "_pack", "_size", "_unpack", "failed", "name", "node")

    def __init__(self, node: Any, name: str, kind: str = "wmm") -> None:
        self.node, self.name, self.failed = node, name, False
        if kind == "wmm":
            self._unpack, self._pack, self._size, self._failed = (_unpack, _pack,
                                                                  _SENSORS_SIZE, _FAILED)
        else:
            c = codec(kind)
            self._unpack, self._pack = c.sensors.unpack_fields, c.command.pack
            self._size, self._failed = c.sensors_size, c.failed

    def error(self, tick: int) -> bytes:
        """The ERROR command of ``tick``, what this robot answers once its node has raised."""
        return self._pack(tick, *self._failed, _ERROR)

    def __call__(self, data: bytes | memoryview) -> bytes | None:
        pack, unpack, size = self._pack, self._unpack, self._size
        try:
            if len(data) == size:
                tick, t, q, zd, F = unpack(data)
                extra = b""
            else:
                head, extra = split(data, size)
                tick, t, q, zd, F = unpack(head)
        except MessageError as e:  # only the world publishes here: a bug, not an attack
            print(f"controller {self.name}: a malformed sensors message ignored ({e})",
                  file=sys.stderr)
            return None
        if self.failed:
            return self.error(tick)
        try:
            out = self.node.command(t, q, zd, F, extra) if extra else \
                self.node.command(t, q, zd, F)
        except Exception as e:
            print(failure_message(self.name, tick, t, e), file=sys.stderr)
            self.failed = True
            return self.error(tick)
        msg = pack(tick, out.tau_m, out.x_d, out.xd_d, out.F_d, out.axle_d,
                   _SATURATED if out.saturated else _OK)
        return msg + out.extra if out.extra else msg
