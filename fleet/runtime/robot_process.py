"""One robot's controller process: its own sensors in, its motor torques out, over the bus.

:func:`main` takes a :class:`RobotConfig` (``python -m fleet.runtime.robot_process`` reads it
as JSON from standard input; ``fleet robot FILE --name R --run-id ID`` builds it from a
scenario file). The controller builds its node from its :class:`ControllerSetup` (its own
robot's compiled setup and the shared plan: nothing of the other robots), which whoever
validated the scenario compiled for it (the supervisor of ``fleet run``, ``fleet robot``), so
that this process imports neither pydantic nor the scenario schema (a third of its memory);
given the resolved scenario instead, it validates that here. Then, in this order so that the
world can trust what it sees:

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

import base64
import pickle
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from fleet.runtime.access import robot_user
from fleet.runtime.bus import Bus, Endpoints, JsonConfig, Keys, robot_digest
from fleet.runtime.messages import Sensors, Shutdown
from fleet.runtime.serving import (
    EXIT_NO_WORLD,
    EXIT_PROTOCOL,
    Answer,
    Joining,
    join_and_serve,
    shutdown_code,
)

__all__ = ["EXIT_NO_WORLD", "EXIT_PROTOCOL", "ControllerSetup", "RobotConfig", "main",
           "unpickle_setup"]


@dataclass(frozen=True)
class ControllerSetup:
    """What a controller process needs of a validated scenario for robot ``name``, compiled
    by the process that validated it: what the join says of the robot (:class:`Joining`: the
    scenario digest and the kind, which the world checks), the scenario's ``plugins`` (loaded
    here before the node is built, and fingerprinted for the join as the world's are), and its
    node's :class:`fleet.sim.node.NodeSetup`, pickled (``node``: the plugin strategies' classes
    are found in the plugins loaded first). The pickle comes from the process that starts this
    one (its standard input, or the template's socket), never from the network."""

    name: str
    kind: str
    digest: str
    plugins: tuple[str, ...]
    node: bytes

    @classmethod
    def of(cls, scenario: Any, name: str, digest: str | None = None) -> ControllerSetup:
        """Robot ``name``'s of the validated :class:`fleet.scenario.Scenario` ``scenario``
        (KeyError with the known names if it has none); ``digest``: its
        :func:`fleet.runtime.bus.robot_digest`, if made already."""
        from fleet.sim.runner import node_setup

        spec = scenario.robot(name)
        node = pickle.dumps(node_setup(scenario, name), protocol=pickle.HIGHEST_PROTOCOL)
        return cls(name, spec.kind, digest if digest is not None else
                   robot_digest(scenario, name), tuple(scenario.plugins), node)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "digest": self.digest,
                "plugins": list(self.plugins), "node": base64.b64encode(self.node).decode()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ControllerSetup:
        return cls(str(d["name"]), str(d["kind"]), str(d["digest"]),
                   tuple(map(str, d["plugins"])), base64.b64decode(d["node"]))

    @property
    def joining(self) -> Joining:
        return Joining(self.name, self.digest, self.kind)

    def loaded(self) -> str:
        """Load the scenario's plugins (and the entry points') here; their fingerprint."""
        from fleet.scenario.plugins import fingerprint

        return fingerprint(self.plugins)

    def build_node(self) -> Any:
        """The robot's controller node (its plugins loaded first), as the in-process runner
        builds it."""
        return unpickle_setup(self.node, f"robot {self.name}'s", self.loaded()).build()


def unpickle_setup(data: bytes, whose: str, loaded: str) -> Any:
    """The node setup(s) pickled in ``data`` (``whose``: "robot r1's", for the error), the
    plugins ``loaded`` (their fingerprint) first: RuntimeError saying so if it names a class
    that they do not have."""
    try:
        return pickle.loads(data)  # from our own parent (see ControllerSetup)
    except (AttributeError, ImportError) as e:  # a class the loaded plugins do not have
        raise RuntimeError(
            f"{whose} setup names a kind that the plugins loaded here do not "
            f"have ({type(e).__name__}: {e}); did a plugin file change since the scenario "
            f"was validated? (loaded: {loaded or 'none'})") from None


@dataclass
class RobotConfig(JsonConfig):
    """The robot's name, the run id, where to connect, how long (s) to wait for the world,
    and what it builds its controller from: ``setup`` (:meth:`ControllerSetup.to_dict`,
    compiled by whoever validated the scenario), else ``scenario`` (``Scenario.to_dict()``,
    the resolved scenario, validated in this process)."""

    scenario: dict[str, Any] | None
    name: str
    run_id: str
    endpoints: Endpoints = field(default_factory=Endpoints)
    join_timeout: float = 30.0
    parent_pid: int | None = None
    verbose: bool = False
    setup: dict[str, Any] | None = None

    def controller_setup(self) -> ControllerSetup:
        """The robot's :class:`ControllerSetup`: the one given, else compiled from the
        scenario (validated here unless this process was forked from the template that
        validated it); KeyError for a robot the scenario does not have."""
        if self.setup is not None:
            got = ControllerSetup.from_dict(self.setup)
            if got.name != self.name:
                raise ValueError(f"the setup of robot {got.name!r} given to robot "
                                 f"{self.name!r}")
            return got
        if self.scenario is None:
            raise ValueError("a robot's configuration needs its setup or the scenario")
        from fleet.runtime.template import compiled

        return ControllerSetup.of(compiled(self.scenario), self.name)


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

    proc.adopt_parent(cfg.parent_pid)
    setup = cfg.controller_setup()  # KeyError with the known names
    if node is None:
        node = setup.build_node()
    loaded = setup.loaded()
    name, kind = cfg.name, setup.kind
    keys = Keys(cfg.run_id)
    return join_and_serve(
        cfg, bus, [setup.joining], loaded, keys.sensors(name), keys.command(name),
        lambda inbox, pub: _serve(node, inbox, pub, name, kind),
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
