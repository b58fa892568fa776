"""The simulation core: the world and its parts (robot bank, payload coupling, sensor model,
record layout, collisions; built from a scenario in ``parts``), the world loop shared by every
time mode, the controller nodes, fault policies and the in-process runner. Imports
``fleet.scenario`` and ``fleet.recording``, never the distributed runtime."""

from fleet.sim.loop import Answer, InProcessLink, Link, Monitor, WorldLoop, finish_run
from fleet.sim.node import RobotNode, TransportNode
from fleet.sim.runner import RunResult, build_nodes, run
from fleet.sim.sensors import Reading
from fleet.sim.world import World

__all__ = ["Answer", "InProcessLink", "Link", "Monitor", "Reading", "RobotNode", "RunResult",
           "TransportNode", "World", "WorldLoop", "build_nodes", "finish_run", "run"]
