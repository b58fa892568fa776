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
from robot.kind import KINDS, Drawing, Field, Layout, RobotKind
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
    # the wheels, then the arm: q[3:], zd and tau in the same order
    joints = (("theta_R", 3, 0, 0), ("theta_L", 4, 1, 1), ("theta_1", 5, 2, 2),
              ("theta_2", 6, 3, 3))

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

    @classmethod
    def rest_state(cls, params: Any, base: tuple[float, float, float], ee: tuple[float, float],
                   elbow: int = 1) -> np.ndarray:
        """The base's reference point is the axle midpoint: :meth:`initial_state`."""
        return cls.initial_state(params, axle=(base[0], base[1]), phi=base[2], ee=ee,
                                 elbow=elbow)

    @classmethod
    def effective_mass(cls, params: Any, q: Any) -> float:
        """From the reduced inertia ``H`` and the Jacobian ``J`` (:mod:`robot.model`)."""
        m = model.WMM(params)
        H, _, _ = m.reduced(q, np.zeros(cls.n_z))
        J = m.J(q)
        W = np.linalg.inv(J @ np.linalg.solve(H, J.T))
        return float(np.linalg.eigvalsh(W).min())

    @classmethod
    def drawing(cls, params: Any = None) -> Drawing:
        """The base box of :data:`robot.body.PARTS` (0.10 m behind the axle to 0.06 m ahead of
        the mount, between the wheels), the wheels on the axle ``d`` behind C turning by
        ``theta_R``, ``theta_L``, the axle midpoint the reference point."""
        p = params if params is not None else model.WMMParams()
        d, b, r, la = float(p.d), float(p.b), float(p.r), float(p.L_a)
        i = cls.q_labels.index
        return Drawing(box=(-(d + 0.10), la + 0.06, max(2 * b - 2 * body.WHEEL_W, 0.1)),
                       wheels=(("wheel_right", -d, -b, r, i("theta_R")),
                               ("wheel_left", -d, b, r, i("theta_L"))),
                       ref=-d, L_a=la, L1=float(p.L1), L2=float(p.L2),
                       qi=(i("x_c"), i("y_c"), i("phi"), i("theta_1"), i("theta_2")))
