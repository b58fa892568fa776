"""Your own kinds: strategies, controllers, sensor noise models, payload shapes, plans,
trajectories, disturbances and obstacles, from a file of your own or an installed package.

A plugin registers its kinds with the decorators the built-in kinds use, named here, and is
declared where it is used: a scenario's ``plugins:`` list (a ``.py`` file relative to the
scenario file, or an importable module name), or an installed package's entry point in the
group ``fleet.plugins`` (loaded always). Every process that reads the scenario loads it first,
so a plugin kind runs like a built-in one in every mode. ``docs/plugins.md`` walks through
writing one (``fleet new strategy NAME`` writes a commented template)::

    from dataclasses import dataclass

    from fleet.plugins import Strategy, param, register_strategy


    @register_strategy("half_share")
    @dataclass
    class HalfShare(Strategy):
        \"\"\"Half of the minimum-norm share of the planned wrench.\"\"\"

        fraction: float = param(0.5, ge=0, le=1, doc="Fraction of the share (1).")

        def start(self) -> None:
            self._share = self.ctx.share_matrix()  # rows of G+ (2 x 3), payload frame

        def desired_force(self, t: float) -> tuple[float, float]:
            ...

A kind is a dataclass of its parameters (each a :func:`param` with its description, unit and
bounds: they become its scenario keys, checked and documented like the built-in ones'),
subclassing the base of its family:

============================  ======================  ==========================================
decorator                     base                    what it implements
============================  ======================  ==========================================
``register_strategy``         :class:`Strategy`       ``desired_force(t)`` or ``reference(...)``
``register_controller``       :class:`ControllerKind` ``make(model, gains, torque_limits)``
``register_sensor_noise``     :class:`Noise`          ``part`` and ``apply(value, t, rng)``
``register_shape``            :class:`Shape`          outline, mass properties, pymunk shapes
``register_plan``             :class:`PosePath`       ``sample(t)`` of the payload's pose
``register_trajectory``       :class:`Path`           ``sample(t)`` of a point
``register_disturbance``      :class:`Disturbance`    ``at(t, x, xd)``
``register_obstacle``         :class:`Obstacle`       ``outline()``, pymunk shapes
============================  ======================  ==========================================

What a strategy may read: its own measurements (the arguments of ``reference``: its
end-effector position and velocity as its controller's model sees them, its wrist force), the
shared plan and what its robot believes (``self.ctx``, a :class:`SharingContext`: the plan, the
payload belief, every robot's anchor as it believes it, its own slot). It must not read another
robot's state: in the distributed modes each controller runs in its own process and has none.
"""

from __future__ import annotations

from payload.obstacles import OBSTACLES, Obstacle
from payload.shape import SHAPES, Shape
from robot.controller import (
    CONTROLLERS,
    Controller,
    ControllerKind,
    ControlOutput,
    Gains,
    RedundancyController,
    Reference,
)
from robot.model import WMMParams
from robot.plant import DISTURBANCES, Disturbance
from robot.pose_path import POSE_PATHS, PosePath, point_on_body
from robot.registry import Registry
from robot.sensors import SENSOR_NOISE, Noise
from robot.sharing import (
    STRATEGIES,
    PayloadBelief,
    SharingContext,
    Strategy,
    distribute,
    grasp_matrix,
    slot_reference,
)
from robot.spec import SpecError, param
from robot.trajectory import TRAJECTORIES, Path, Unicycle

__all__ = [
    "CONTROLLERS", "DISTURBANCES", "OBSTACLES", "POSE_PATHS", "SENSOR_NOISE", "SHAPES",
    "STRATEGIES", "TRAJECTORIES",
    "ControlOutput", "Controller", "ControllerKind", "Disturbance", "Gains", "Noise", "Obstacle",
    "Path", "PayloadBelief", "PosePath", "RedundancyController", "Reference", "Registry",
    "Shape", "SharingContext", "SpecError", "Strategy", "Unicycle", "WMMParams",
    "distribute", "grasp_matrix", "param", "point_on_body", "slot_reference",
    "register_controller", "register_disturbance", "register_obstacle", "register_plan",
    "register_sensor_noise", "register_shape", "register_strategy", "register_trajectory",
]

register_strategy = STRATEGIES.register
"""``@register_strategy("name")``: a force-sharing strategy (a :class:`Strategy` dataclass)."""
register_controller = CONTROLLERS.register
"""``@register_controller("name")``: a controller kind (a :class:`ControllerKind` dataclass)."""
register_sensor_noise = SENSOR_NOISE.register
"""``@register_sensor_noise("name")``: a sensor noise model (a :class:`Noise` dataclass)."""
register_shape = SHAPES.register
"""``@register_shape("name")``: a payload shape (a :class:`Shape` dataclass)."""
register_plan = POSE_PATHS.register
"""``@register_plan("name")``: a payload plan kind (a :class:`PosePath` dataclass)."""
register_trajectory = TRAJECTORIES.register
"""``@register_trajectory("name")``: an end-effector or base path kind (a :class:`Path`)."""
register_disturbance = DISTURBANCES.register
"""``@register_disturbance("name")``: a force on an end-effector (a :class:`Disturbance`)."""
register_obstacle = OBSTACLES.register
"""``@register_obstacle("name")``: a static obstacle kind (an :class:`Obstacle` dataclass)."""
