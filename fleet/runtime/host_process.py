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

A host builds its nodes from its :class:`HostSetup` (its robots' compiled node setups, what
their joins say, the scenario's plugins), which the supervisor compiled from the scenario it
validated: like a controller process (:mod:`fleet.runtime.robot_process`), a host imports
neither pydantic nor the scenario schema, and is forked from the controller template
(:mod:`fleet.runtime.template`). Given the resolved scenario instead, it validates that here.

:func:`main` takes a :class:`HostConfig` (``python -m fleet.runtime.host_process`` reads it as
JSON from standard input).
"""

from __future__ import annotations

import base64
import pickle
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from fleet.runtime.access import host_user
from fleet.runtime.bus import Bus, Endpoints, JsonConfig, Keys, robot_digests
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
from fleet.runtime.robot_process import unpickle_setup
from fleet.runtime.serving import Answer, Joining, join_and_serve, shutdown_code

__all__ = ["HostConfig", "HostSetup", "host_groups", "host_name", "main"]


def host_groups(names: Sequence[str], hosts: int) -> list[list[str]]:
    """``names`` dealt to ``hosts`` hosts (at most one per robot) in scenario order, in
    contiguous blocks whose sizes differ by at most one."""
    n = len(names)
    h = max(1, min(int(hosts), n))
    return [list(names[i * n // h:(i + 1) * n // h]) for i in range(h)]


def host_name(index: int) -> str:
    """The name of host ``index`` in its keys (``fleet/<run>/host/<name>/...``)."""
    return f"host{index}"


@dataclass(frozen=True)
class HostSetup:
    """What a controller host needs of a validated scenario for its robots, compiled by the
    process that validated it, as :class:`fleet.runtime.robot_process.ControllerSetup` is for
    one robot: what each robot's join says (``robots``: :class:`Joining`, the scenario digest
    and kind the world checks, in the host's order), the scenario's ``plugins`` (loaded here
    before the nodes are built, and fingerprinted for the join), and the robots'
    :class:`fleet.sim.node.NodeSetup` list, pickled at once (``nodes``): what they share in
    the scenario (a transport's plan) they share here as in the in-process runner's nodes,
    which the batch groups by (:class:`robot.ref_batch.ReferenceBatch`). The pickle comes
    from the process that starts this one, never from the network."""

    robots: tuple[Joining, ...]
    plugins: tuple[str, ...]
    nodes: bytes

    @classmethod
    def of(cls, scenario: Any, names: Sequence[str],
           digests: Mapping[str, str] | None = None) -> HostSetup:
        """Robots ``names``' of the validated :class:`fleet.scenario.Scenario` ``scenario``
        (KeyError with the known names for a robot it has not); ``digests``: their
        :func:`fleet.runtime.bus.robot_digest`, if made already."""
        from fleet.sim.runner import node_setup

        specs = [scenario.robot(n) for n in names]  # KeyError with the known names
        if digests is None:
            digests = robot_digests(scenario, names)
        nodes = pickle.dumps([node_setup(scenario, n) for n in names],
                             protocol=pickle.HIGHEST_PROTOCOL)
        return cls(tuple(Joining(s.name, digests[s.name], s.kind) for s in specs),
                   tuple(scenario.plugins), nodes)

    @property
    def names(self) -> list[str]:
        return [r.name for r in self.robots]

    @property
    def kinds(self) -> list[str]:
        return [r.kind for r in self.robots]

    def to_dict(self) -> dict[str, Any]:
        return {"robots": [[r.name, r.digest, r.kind] for r in self.robots],
                "plugins": list(self.plugins), "nodes": base64.b64encode(self.nodes).decode()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> HostSetup:
        return cls(tuple(Joining(str(n), str(g), str(k)) for n, g, k in d["robots"]),
                   tuple(map(str, d["plugins"])), base64.b64decode(d["nodes"]))

    def loaded(self) -> str:
        """Load the scenario's plugins (and the entry points') here; their fingerprint."""
        from fleet.scenario.plugins import fingerprint

        return fingerprint(self.plugins)

    def build_nodes(self, loaded: str) -> list[Any]:
        """The robots' controller nodes in the host's order, as the in-process runner builds
        them, with the plugins ``loaded`` (:meth:`loaded`)."""
        setups = unpickle_setup(self.nodes, f"controller host ({', '.join(self.names)})'s",
                                loaded)
        if [s.name for s in setups] != self.names:
            raise ValueError("a host's node setups are not those of its robots")
        return [s.build() for s in setups]


@dataclass
class HostConfig(JsonConfig):
    """The host's name and its robots' names (scenario order), the run id, where to connect,
    how long (s) to wait for the world, and what it builds its controllers from: ``setup``
    (:meth:`HostSetup.to_dict`, compiled by whoever validated the scenario), else
    ``scenario`` (``Scenario.to_dict()``, the resolved scenario, validated in this process)."""

    scenario: dict[str, Any] | None
    host: str
    names: list[str]
    run_id: str
    endpoints: Endpoints = field(default_factory=Endpoints)
    join_timeout: float = 30.0
    parent_pid: int | None = None
    verbose: bool = False
    setup: dict[str, Any] | None = None

    def host_setup(self) -> HostSetup:
        """The host's :class:`HostSetup`: the one given (it must be of robots ``names``),
        else compiled from the scenario (validated here unless this process was forked from
        the template that validated it); KeyError for a robot the scenario does not have."""
        names = list(self.names)
        if not names or len(names) > 255:
            raise ValueError(f"a host serves 1..255 robots, got {len(names)}")
        if self.setup is not None:
            got = HostSetup.from_dict(self.setup)
            if got.names != names:
                raise ValueError(f"the setup of robots {got.names} given to host {self.host} "
                                 f"of robots {names}")
            return got
        if self.scenario is None:
            raise ValueError("a host's configuration needs its setup or the scenario")
        from fleet.runtime.template import compiled

        return HostSetup.of(compiled(self.scenario), names)


def main(cfg: HostConfig, bus: Bus | None = None, nodes: Sequence[Any] | None = None) -> int:
    """Serve the controllers of robots ``cfg.names`` until the run ends; exit codes as
    :func:`fleet.runtime.robot_process.main`. ``bus`` and ``nodes`` are for tests."""
    from fleet.runtime import proc

    proc.adopt_parent(cfg.parent_pid)
    setup = cfg.host_setup()  # KeyError with the known names
    loaded = setup.loaded()
    if nodes is None:
        nodes = setup.build_nodes(loaded)
    served = nodes
    names, kinds = setup.names, setup.kinds
    keys = Keys(cfg.run_id)
    host = cfg.host
    return join_and_serve(
        cfg, bus, setup.robots, loaded, keys.host_sensors(host), keys.host_command(host),
        lambda inbox, pub: serve(served, names, inbox, pub, kinds),
        user=host_user(host), who=f"controller host {host}", me="this host",
        joined=f"controller host {host} ({', '.join(names)})")


SENSORS_SIZE = Sensors._struct.size
COMMAND_SIZE = Command._struct.size
_unpack_sensors, _pack_command = Sensors.unpack_fields, Command.pack
# a host of this many robots or more computes a regular tick as one batch (HostBatch): at 8
# robots a host, 16 robots on 2 hosts, the run's CPU over all processes fell about 65 us a
# tick; with 1 or 2 robots a host the batch cost more than robot by robot (grouped 3 on 2
# hosts slower), as the in-process reference batch does below 8 (robot.ref_batch)
BATCH_FROM = 8


def serve(nodes: Sequence[Any], names: Sequence[str], inbox: Any, pub: Any,
          kinds: Sequence[str] | None = None) -> int:
    """Answer every batch of sensors on ``inbox`` with one batch of the nodes' commands on
    ``pub`` (robot ``i`` of the host is ``nodes[i]``, ``names[i]``, of kind ``kinds[i]``,
    default the WMM), until a Shutdown. A tick where every robot of the host is asked with
    plain sensors of one time is computed as one batch (:class:`HostBatch`) where the nodes
    allow it; any other robot by robot."""
    recv, put = inbox.recv, pub.put
    count = len(nodes)
    kinds = list(kinds) if kinds is not None else ["wmm"] * count
    answers = [Answer(node, name, kind) for node, name, kind in zip(nodes, names, kinds)]
    batch = HostBatch.of(nodes, names, kinds, answers)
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
            out = batch(items) if batch is not None else None
            if out is None:  # not a regular tick: each robot's own answer
                out = []
                for i, msg in items:
                    answer = answers[i](msg)
                    if answer is not None:
                        out.append((i, answer))
            put(pack_batch(out))
        elif data[0] == Shutdown.TAG:
            return shutdown_code(data, "controller host")


class HostBatch:
    """A host's robots computed as one batch (:class:`fleet.sim.batch.BatchLink`: the
    references in array form where built in, the compiled law for all at once), answering
    what each robot's :class:`~fleet.runtime.serving.Answer` would, bit for bit: the same
    commands, an ERROR command (and that robot failed for the rest of the run) for a robot
    whose controller raised, with the same line on standard error."""

    def __init__(self, link: Any, answers: Sequence[Any]) -> None:
        self.link, self.answers = link, list(answers)
        self.names = list(link.names)

    @classmethod
    def of(cls, nodes: Sequence[Any], names: Sequence[str], kinds: Sequence[str],
           answers: Sequence[Any], least: int | None = None) -> HostBatch | None:
        """The batch of a host of at least ``least`` robots (default :data:`BATCH_FROM`),
        all WMMs with nodes the batch computes as their own ``command`` would
        (:meth:`BatchLink.takes`), else None."""
        from fleet.sim.batch import BatchLink

        least = BATCH_FROM if least is None else least
        if not nodes or len(nodes) < least or any(k != "wmm" for k in kinds):
            return None
        by_name = dict(zip(names, nodes))
        if not BatchLink.takes(by_name):
            return None
        return cls(BatchLink(by_name, names), answers)

    def __call__(self, items: Sequence[tuple[int, bytes]]) -> list[tuple[int, bytes]] | None:
        """The commands of ``items`` (``(index, Sensors)`` pairs), or None if the tick is not
        one for the batch (not every robot asked in order, a message with more than the
        sensors, of another tick or time, malformed, a robot failed before): nothing is
        computed then."""
        answers = self.answers
        n = len(answers)
        if len(items) != n:
            return None
        size, unpack = SENSORS_SIZE, _unpack_sensors
        qs, zs, Fs = [], [], []
        tick = t = None
        try:
            for j, (i, msg) in enumerate(items):
                if i != j or len(msg) != size or answers[i].failed:
                    return None
                k, tk, q, zd, F = unpack(msg)
                if tick is None:
                    tick, t = k, tk
                elif k != tick or tk != t:
                    return None
                qs.append(q)
                zs.append(zd)
                Fs.append(F)
        except MessageError:  # each robot's own answer says so
            return None
        assert tick is not None and t is not None
        link = self.link
        link.compute(tick, t, qs, zs, Fs)
        done, faults = link.gather(tick, self.names)
        pack, out = _pack_command, []
        for i, name in enumerate(self.names):
            a = done.get(name)
            if a is None:  # its controller raised (said on standard error): ERROR from now
                answers[i].failed = True
                out.append((i, answers[i].error(tick)))
            else:
                out.append((i, pack(tick, a.tau, a.x_d, a.xd_d, a.F_d, a.axle_d, a.status)))
        return out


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
