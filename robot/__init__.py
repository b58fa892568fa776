"""The wheeled mobile manipulator (WMM) of the paper: parameters, kinematics and dynamics
(:mod:`robot.model`, the fast generated forms in :mod:`robot.dynamics`), the simulated plant
(:mod:`robot.plant`), the dynamic redundancy-resolution controller (:mod:`robot.controller`,
the base law in :mod:`robot.base_tracking`), desired paths and plans (:mod:`robot.trajectory`,
:mod:`robot.pose_path`), force-sharing strategies (:mod:`robot.sharing`,
:mod:`robot.strategies`), sensor noise (:mod:`robot.sensors`) and the compiled kernel
(:mod:`robot.kernel`). Pure: numpy and scipy, no processes, no files."""

from robot.controller import ControlOutput, Gains, RedundancyController, Reference
from robot.model import WMM, WMMParams
from robot.plant import Plant, PlantState, Wall

__all__ = ["WMM", "ControlOutput", "Gains", "Plant", "PlantState", "RedundancyController",
           "Reference", "WMMParams", "Wall"]
