"""Robot kinds beside the paper's WMM (:mod:`robot.model`), each in a folder of its own.

A kind uses the robot core (the spec convention, trajectories, the code generation machinery);
the core never imports a kind (``tests/test_layers.py``). ``docs/robot-kinds.md`` describes
each kind and what wiring one into the simulator needs.
"""

# the built-in kinds register in robot.kind.KINDS when imported
from robot.kinds import wmm  # noqa: E402
from robot.kinds.omni import kind as _omni  # noqa: E402, F401

__all__ = ["wmm"]
