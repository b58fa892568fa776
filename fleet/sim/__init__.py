"""The simulation core: the world and its parts (robot bank, payload coupling, sensor model,
record layout, collisions; built from a scenario in ``parts``), the world loop shared by every
time mode, the controller nodes, fault policies and the in-process runner. Imports
``fleet.scenario`` and ``fleet.recording``, never the distributed runtime.

The names below are imported on first use (:pep:`562`): a module of it that a controller
process needs (:mod:`fleet.sim.node`, :mod:`fleet.sim.status`) comes without the world, the
runner and the scenario schema."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from fleet.sim.loop import Answer, InProcessLink, Link, Monitor, WorldLoop, finish_run
    from fleet.sim.node import RobotNode, TransportNode
    from fleet.sim.runner import RunResult, build_nodes, run
    from fleet.sim.sensors import Reading
    from fleet.sim.world import World

__all__ = ["Answer", "InProcessLink", "Link", "Monitor", "Reading", "RobotNode", "RunResult",
           "TransportNode", "World", "WorldLoop", "build_nodes", "finish_run", "run"]

_WHERE = {"Answer": "loop", "InProcessLink": "loop", "Link": "loop", "Monitor": "loop",
          "WorldLoop": "loop", "finish_run": "loop", "RobotNode": "node",
          "TransportNode": "node", "RunResult": "runner", "build_nodes": "runner",
          "run": "runner", "Reading": "sensors", "World": "world"}


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{where}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
