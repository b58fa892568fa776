"""Runs a scenario and writes its folder: resolved scenario, recording, summary.

``inprocess`` mode calls every robot's controller node directly, in one process, in a
deterministic order. The world, the nodes and the recording are the same objects the
distributed modes use.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from fleet.recording import RECORDING_FILE, RecordingError, write_error
from fleet.scenario import Scenario
from fleet.sim.batch import BatchLink, KindsLink
from fleet.sim.loop import InProcessLink, Monitor, WorldLoop, finish_run
from fleet.sim.node import NodeSetup, RobotNode, TransportNode
from fleet.sim.progress import RunProgress
from fleet.sim.world import World

__all__ = ["RunResult", "build_nodes", "node_setup", "run"]


@dataclass
class RunResult:
    """Where a run was written, its summary and whether it finished."""

    out_dir: Path
    summary: dict
    complete: bool
    events: list = field(default_factory=list)
    outcome: str = ""  # finished, stopped, interrupted, diverged (fleet.sim.outcomes)


def node_setup(scenario: Scenario, name: str) -> NodeSetup:
    """What robot ``name``'s controller node is built from (:class:`fleet.sim.node.NodeSetup`),
    of the scenario's compiled setup; KeyError for a robot it does not have."""
    for r in scenario.setup.robots:
        if r.name == name:
            sensing = scenario.payload.sensors if scenario.payload is not None else None
            return NodeSetup.of(r, relays=sensing is not None and sensing.to == r.name)
    raise KeyError(name)


def build_nodes(scenario: Scenario, names: Sequence[str] | None = None
                ) -> dict[str, RobotNode | TransportNode]:
    """One controller node per robot (of ``names`` only, if given), each with its own belief
    of its parameters."""
    setup = scenario.setup
    nodes: dict[str, RobotNode | TransportNode] = {}
    for r in setup.robots:
        if names is not None and r.name not in names:
            continue
        nodes[r.name] = node_setup(scenario, r.name).build()
    return nodes


def run(scenario: Scenario, out_dir: str | Path, progress: bool = True,
        monitor_for: Callable[[World], Monitor] | None = None, *,
        batched: bool = True) -> RunResult:
    """Run ``scenario`` in process and write ``out_dir``; Ctrl-C stops it cleanly (the
    recording and summary are written up to that point and ``complete`` is False).
    ``monitor_for(world)``, if given, makes the run's :class:`fleet.sim.loop.Monitor` (telemetry,
    events, pause/resume/stop: the live view's link). ``batched``: the controllers as one batch
    (:class:`fleet.sim.batch.BatchLink`, the loop's batched tick, when it takes the nodes; in
    a fleet of several kinds :class:`fleet.sim.batch.KindsLink`, the WMMs as one batch and the
    others one by one) or called one by one (:class:`fleet.sim.loop.InProcessLink`, the
    general path); the same bits."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    world = World(scenario)
    nodes = build_nodes(scenario)
    bar = RunProgress(scenario.duration, scenario.name, enabled=progress)
    try:
        with world.open_recorder(out) as rec:
            monitor = monitor_for(world) if monitor_for is not None else None
            link = (BatchLink(nodes, world.names) if batched and BatchLink.takes(nodes)
                    else KindsLink(nodes, world.names) if batched and KindsLink.takes(nodes)
                    else InProcessLink(nodes))
            loop = WorldLoop(world, rec, link, scenario, progress=bar,
                             monitor=monitor)
            outcome = loop.run()
    except OSError as e:  # a write of the recording failed: say which file
        if e.filename is None and e.errno is not None:
            e = OSError(e.errno, e.strerror, str(out / RECORDING_FILE))
        if (out / RECORDING_FILE).is_file():
            # the recording ends at its last complete chunk: its summary, as a distributed
            # run's supervisor writes one, if there is room for it
            try:
                finish_run(out, scenario, "inprocess", None, False,
                           {"error": write_error(e, out / RECORDING_FILE)})
            except (RecordingError, OSError):
                pass  # nothing readable, or no room: no summary (never a partial one)
        raise e from None
    complete = outcome == "finished"
    summary, stream = finish_run(out, scenario, "inprocess", loop.wall_time, complete,
                                 {**loop.step_times(), **loop.outcome_fields(outcome)},
                                 live=rec.sink)
    return RunResult(out, summary, complete, stream.events, outcome)
