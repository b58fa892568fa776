"""Scenario files: the strict schema, the loader with its error messages, and the assembly
checks of a transport. The lowest layer of ``fleet``: it imports ``robot`` and ``payload`` and
nothing else of the project."""

from fleet.scenario.schema import *  # noqa: F403 - the public names, listed in schema.__all__
from fleet.scenario.schema import __all__  # noqa: F401
