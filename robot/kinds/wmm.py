"""The paper's wheeled mobile manipulator as a robot kind (:class:`robot.kind.RobotKind`).

The WMM's code stays where it is (:mod:`robot.model`, :mod:`robot.plant`,
:mod:`robot.controller`, :mod:`robot.kernel`, :mod:`robot.body`, :mod:`robot.ik`); this module
declares it: its sizes, labels and units, the packed reference's layout
(:data:`robot.kernel.REFERENCE`), what its controller senses and the parts a view draws
(:data:`robot.body.PARTS`). Whatever sizes an array or a message after a WMM reads it here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from robot import body, kernel, model
from robot.controller import Gains, RedundancyController
from robot.ik import initial_q
from robot.kind import KINDS, Field, Layout, RobotKind
from robot.plant import Plant

__all__ = ["WMMKind"]


@KINDS.register("wmm")
class WMMKind(RobotKind):
    """A differential-drive base with a planar two-link arm (:mod:`robot.model`)."""

    params_class = model.WMMParams
    n_q = model.N_Q
    n_z = model.N_Z
    n_u = model.N_U
    q_labels = ("x_c", "y_c", "phi", "theta_R", "theta_L", "theta_1", "theta_2")
    q_units = ("m", "m", "rad", "rad", "rad", "rad", "rad")
    z_labels = ("thetadot_R", "thetadot_L", "thetadot_1", "thetadot_2")
    z_units = ("rad/s",) * 4
    u_labels = ("tau_R", "tau_L", "tau_1", "tau_2")
    reference_layout = kernel.REFERENCE
    sensed = Layout("sensed", (
        Field("q", model.N_Q, q_units, q_labels, "joint state (base pose included)"),
        Field("zd", model.N_Z, z_units, z_labels, "independent velocities"),
        Field("F", model.N_X, "N", ("Fx", "Fy"), "wrist force on the robot, world frame"),
    ))
    parts = body.PARTS
    wired = True

    @classmethod
    def plant(cls, params: Any = None, walls: Sequence[Any] = (),
              disturbances: Sequence[Any] = ()) -> Plant:
        return Plant(params if params is not None else model.WMMParams(), walls, disturbances)

    @classmethod
    def controller(cls, params: Any = None, gains: Gains | None = None,
                   torque_limits: Sequence[float] | None = None) -> RedundancyController:
        return RedundancyController(params if params is not None else model.WMMParams(),
                                    gains if gains is not None else Gains(), torque_limits)

    @classmethod
    def initial_state(cls, params: Any = None, *, axle: tuple[float, float],
                      phi: float, ee: tuple[float, float], elbow: int = 1) -> np.ndarray:
        """``q`` at rest (wheel angles zero) with the axle midpoint at ``axle`` (m), heading
        ``phi`` (rad) and the end-effector at ``ee`` (m): :func:`robot.ik.initial_q`."""
        p = params if params is not None else model.WMMParams()
        return initial_q(p, axle, phi, ee, elbow)
