"""Scenario files: the strict schema, the loader with its error messages, and the assembly
checks of a transport. The lowest layer of ``fleet``: it imports ``robot`` and ``payload`` and
nothing else of the project.

The names below are imported on first use (:pep:`562`), not with the package: a module of it
that needs no schema (:mod:`fleet.scenario.plugins`, :mod:`fleet.scenario.tls`,
:mod:`fleet.scenario.setup`) is imported without pydantic and the schema's models, which a
controller process never loads (about 19 MB of its memory)."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

# each name's module
_WHERE = {"Issue": "base", "ScenarioError": "base", "from_dict": "loader",
          "json_schema": "loader", "load": "loader", "load_plugins": "loader",
          "loads": "loader", "CONTROLLER_KINDS": "schema", "DISTURBANCE_KINDS": "schema",
          "TRAJECTORY_KINDS": "schema", "RobotSpec": "schema", "Scenario": "schema",
          "AssemblyError": "setup", "RobotSetup": "setup", "Setup": "setup", "view_of": "view"}


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{where}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
