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

import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from fleet.runtime.access import host_user
from fleet.runtime.bus import Bus, Endpoints, JsonConfig, Keys
from fleet.runtime.messages import (
    BATCH_TAG,
    Command,
    MessageError,
    Sensors,
    Shutdown,
    codec,
    pack_batch,
    unpack_batch,
)
from fleet.runtime.serving import Answer, join_and_serve, joining, shutdown_code
from fleet.scenario.plugins import fingerprint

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
    from fleet.runtime.template import compiled
    from fleet.sim.runner import build_nodes

    proc.adopt_parent(cfg.parent_pid)
    scenario = compiled(cfg.scenario)
    names = list(cfg.names)
    if not names or len(names) > 255:
        raise ValueError(f"a host serves 1..255 robots, got {len(names)}")
    for name in names:
        scenario.robot(name)  # KeyError with the known names
    if nodes is None:
        built = build_nodes(scenario, names)
        nodes = [built[n] for n in names]
    served = nodes
    keys = Keys(cfg.run_id)
    host = cfg.host
    return join_and_serve(
        cfg, bus, joining(scenario, names), fingerprint(scenario.plugins),
        keys.host_sensors(host), keys.host_command(host),
        lambda inbox, pub: serve(served, names, inbox, pub,
                                 [scenario.robot(n).kind for n in names]),
        user=host_user(host), who=f"controller host {host}", me="this host",
        joined=f"controller host {host} ({', '.join(names)})")


SENSORS_SIZE = Sensors._struct.size
COMMAND_SIZE = Command._struct.size


def serve(nodes: Sequence[Any], names: Sequence[str], inbox: Any, pub: Any,
          kinds: Sequence[str] | None = None) -> int:
    """Answer every batch of sensors on ``inbox`` with one batch of the nodes' commands on
    ``pub`` (robot ``i`` of the host is ``nodes[i]``, ``names[i]``, of kind ``kinds[i]``,
    default the WMM), until a Shutdown."""
    recv, put = inbox.recv, pub.put
    count = len(nodes)
    kinds = list(kinds) if kinds is not None else ["wmm"] * count
    answers = [Answer(node, name, kind) for node, name, kind in zip(nodes, names, kinds)]
    # each item is checked by its robot's own codec; the batch by the smallest message
    sensors_size = min([SENSORS_SIZE] + [codec(k).sensors_size for k in kinds])
    while True:
        _key, data = recv()
        if data[0] == BATCH_TAG:
            try:
                items = unpack_batch(data, sensors_size, count)
            except MessageError as e:  # only the world publishes here: a bug, not an attack
                print(f"controller host: a malformed sensors batch ignored ({e})",
                      file=sys.stderr)
                continue
            out = []
            for i, msg in items:
                answer = answers[i](msg)
                if answer is not None:
                    out.append((i, answer))
            put(pack_batch(out))
        elif data[0] == Shutdown.TAG:
            return shutdown_code(data, "controller host")


def _run(text: str) -> int:
    """The process's work from its configuration's JSON: what ``python -m`` and a child of
    the template (:mod:`fleet.runtime.template`) both run."""
    from fleet.runtime import proc

    proc.stop_on_sigterm()
    return main(HostConfig.from_json(text))


def _run_from_stdin() -> int:
    return _run(sys.stdin.read())


if __name__ == "__main__":
    from fleet.runtime.proc import exit_now

    exit_now(_run_from_stdin())
