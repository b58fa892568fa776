"""Scenario files: the strict schema, the loader with its error messages, and the assembly
checks of a transport. The lowest layer of ``fleet``: it imports ``robot`` and ``payload`` and
nothing else of the project."""

from fleet.scenario.base import Issue, ScenarioError
from fleet.scenario.loader import from_dict, json_schema, load, load_plugins, loads
from fleet.scenario.schema import (
    CONTROLLER_KINDS,
    DISTURBANCE_KINDS,
    TRAJECTORY_KINDS,
    RobotSpec,
    Scenario,
)
from fleet.scenario.setup import AssemblyError, RobotSetup, Setup
from fleet.scenario.view import view_of

__all__ = ["CONTROLLER_KINDS", "DISTURBANCE_KINDS", "TRAJECTORY_KINDS", "AssemblyError", "Issue",
           "RobotSetup", "RobotSpec", "Scenario", "ScenarioError", "Setup", "from_dict",
           "json_schema", "load", "load_plugins", "loads", "view_of"]
