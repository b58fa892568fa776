"""The omnidirectional (holonomic) mobile manipulator: a Mecanum-wheeled base carrying the WMM's
planar two-link arm (``docs/robot-kinds.md``).

- :mod:`robot.kinds.omni.model`: parameters and the reference model (numpy, one method per
  matrix);
- :mod:`robot.kinds.omni.codegen`: derives the dynamics symbolically and writes the generated
  scalar terms (:mod:`robot.kinds.omni._terms`) and their C twin (``csrc/omni_terms.h``);
- :mod:`robot.kinds.omni.plant`: the simulated robot (RK4 on the generated terms);
- :mod:`robot.kinds.omni.controller`: the paper's dynamic redundancy resolution for this kind
  (end-effector impedance task, base pose tracking in the 3-D dynamically consistent null
  space).
"""

from robot.kinds.omni.controller import BasePose, OmniController, OmniGains, OmniOutput
from robot.kinds.omni.model import N_M, N_Q, N_Z, Omni, OmniParams
from robot.kinds.omni.plant import OmniPlant, OmniState

__all__ = ["N_M", "N_Q", "N_Z", "BasePose", "Omni", "OmniController", "OmniGains",
           "OmniOutput", "OmniParams", "OmniPlant", "OmniState"]
