"""Scenario files: strict, typed, validated in full before anything runs.

A scenario is a YAML file read with a safe loader and validated by the pydantic models below.
Every mapping rejects unknown keys; numbers are not parsed out of strings; every vector has
exactly its length of finite numbers. Any problem, from a YAML syntax error to an end-effector
start the arm cannot reach, raises :class:`ScenarioError` naming the file, the line when known,
the key path (``robots[0].controller.gains.kv``), what is wrong and, where possible, a
suggestion ("did you mean 'kv'?", the list of known kinds).

Layout (SI units, world frame; see :func:`json_schema` for the full schema)::

    name: paper-test1          # required
    duration: 10.0             # s
    time: {physics_dt: 0.001, control_period: 0.001, mode: lockstep, deadline: 1.0,
           actuation_delay: 0}
    metrics: {settle_time: 2.0}
    faults: {policy: zero_torque, on_fault: continue, brake_gain: 2.0}
    zenoh: {mode: peer, listen: [], connect: [], lowlatency: true}
    telemetry: {rate: 30.0}   # Hz of wall time
    robots:
      - name: r1
        params: {}             # the simulated plant: robot.model.WMMParams fields
        controller: {kind: redundancy_resolution, gains: {...}, model: {}, torque_limits: null}
        task: {ee: {kind: sine, ...}, base: {kind: line, ...}, force: [0.0, 0.0]}
        initial: {phi: null, elbow: positive}
        disturbances: []
    environment: {walls: []}

Trajectory, disturbance and controller blocks are tagged unions on ``kind``; a new kind is a new
model class added to its union. The models only describe and check the scenario; the runtime
objects (paths, controllers) are built from them elsewhere, e.g.
``robot.trajectory.make_path(spec.kind, **spec.model_dump(exclude={"kind"}))``.

YAML is read with a subclass of ``yaml.SafeLoader`` (so no arbitrary objects) that also rejects
duplicate keys and reads YAML 1.2 floats such as ``1e-3`` and ``1.0e3`` as numbers (plain
PyYAML reads them as strings, which the strict models would then refuse).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import re
import sys
import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import yaml
from annotated_types import Ge, Gt, Le
from pydantic import (
    AllowInfNan,
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    Strict,
    StringConstraints,
    ValidationError,
    ValidationInfo,
    create_model,
    field_validator,
    model_serializer,
    model_validator,
)

from robot.model import WMMParams

__all__ = [
    "CONTROLLER_KINDS",
    "DISTURBANCE_KINDS",
    "TRAJECTORY_KINDS",
    "CirclePath",
    "ConstantDisturbance",
    "ControllerSpec",
    "DisturbanceSpec",
    "EnvironmentSpec",
    "FaultsSpec",
    "Gains",
    "HoldPath",
    "InitialSpec",
    "Issue",
    "LinePath",
    "MetricsSpec",
    "ParamOverrides",
    "PlantParams",
    "PositionSineDisturbance",
    "RedundancyResolutionController",
    "RobotSpec",
    "Scenario",
    "ScenarioError",
    "SinePath",
    "TaskSpec",
    "TelemetrySpec",
    "TimeSineDisturbance",
    "TimeSpec",
    "TrajectorySpec",
    "Wall",
    "ZenohSpec",
    "from_dict",
    "json_schema",
    "load",
    "loads",
]


# --------------------------------------------------------------------------------------- errors
@dataclass(frozen=True)
class Issue:
    """One problem in a scenario: the key path (``robots[0].task.ee``, empty for the whole file),
    what is wrong, and the 1-based line in the file when known."""

    path: str
    message: str
    line: int | None = None


class ScenarioError(Exception):
    """An invalid scenario. ``source`` is the file (or ``<string>``), ``issues`` every problem
    found; ``str()`` gives one ``file:line: path: message`` line per issue."""

    def __init__(self, source: str, issues: Sequence[Issue]) -> None:
        self.source = source
        self.issues = tuple(issues)
        super().__init__(self._format())

    def __reduce__(self) -> tuple[Any, ...]:  # picklable, e.g. across processes
        return (type(self), (self.source, self.issues))

    def _format(self) -> str:
        lines = [self._format_issue(i) for i in self.issues]
        if len(lines) == 1:
            return lines[0]
        return f"{self.source}: {len(lines)} problems in the scenario:\n" + "\n".join(
            "  " + line for line in lines
        )

    def _format_issue(self, issue: Issue) -> str:
        where = self.source if issue.line is None else f"{self.source}:{issue.line}"
        return f"{where}: {issue.path}: {issue.message}" if issue.path else (
            f"{where}: {issue.message}"
        )


class _PathError(ValueError):
    """A check inside a validator that belongs to a sub-key of the model being validated
    (``subpath``); the error formatter appends it to pydantic's location."""

    def __init__(self, subpath: tuple[str | int, ...], message: str) -> None:
        self.subpath = subpath
        self.message = message
        super().__init__(f"{_format_path(subpath)}: {message}")


# --------------------------------------------------------------------------- scalar field types
# Strict: a YAML string is never turned into a number or a bool; ints are accepted for floats.
Float = Annotated[float, Strict(), AllowInfNan(False)]
PositiveFloat = Annotated[float, Strict(), AllowInfNan(False), Gt(0)]
NonNegativeFloat = Annotated[float, Strict(), AllowInfNan(False), Ge(0)]
Vec2 = tuple[Float, Float]
Name = Annotated[str, Strict(), StringConstraints(pattern=r"^[A-Za-z0-9_-]+$")]


class _Spec(BaseModel):
    """Base of every scenario block: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, field_title_generator=lambda name, _info: name
    )


def _require_kind(schema: dict[str, Any]) -> None:
    # ``kind`` has a default so that models can be built in Python without repeating it, but a
    # file must always say which kind it means: mark it required in the published schema.
    required = schema.setdefault("required", [])
    if "kind" not in required:
        required.insert(0, "kind")


class _Tagged(_Spec):
    """A member of a union discriminated by ``kind`` (which a file must always give)."""

    model_config = ConfigDict(json_schema_extra=_require_kind)

    kind: str  # each member narrows it to its Literal; declared here so that it comes first


def _vec(x: float, y: float) -> tuple[float, float]:
    return (float(x), float(y))


# --------------------------------------------------------------------------------- trajectories
class HoldPath(_Tagged):
    """Stand still at ``point``; ``heading`` is the reference heading while not moving."""

    kind: Literal["hold"] = "hold"
    point: Vec2 = Field(description="Position [x, y] (m).")
    heading: Float = Field(0.0, description="Reference heading (rad) while holding.")

    def initial_position(self) -> tuple[float, float]:
        """Position (m) at t = 0."""
        return _vec(*self.point)

    def initial_heading(self) -> float:
        """Heading (rad) at t = 0: ``heading``."""
        return self.heading


class _MovingPath(_Tagged):
    def initial_velocity(self) -> tuple[float, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def initial_heading(self) -> float:
        """Heading (rad) at t = 0: the direction of the velocity, 0 if the path starts at rest."""
        vx, vy = self.initial_velocity()
        return math.atan2(vy, vx) if (vx or vy) else 0.0


class LinePath(_MovingPath):
    """Constant velocity: ``p(t) = start + velocity t``."""

    kind: Literal["line"] = "line"
    start: Vec2 = Field(description="Position [x, y] (m) at t = 0.")
    velocity: Vec2 = Field(description="Velocity [vx, vy] (m/s).")

    def initial_position(self) -> tuple[float, float]:
        """Position (m) at t = 0."""
        return _vec(*self.start)

    def initial_velocity(self) -> tuple[float, float]:
        """Velocity (m/s) at t = 0."""
        return _vec(*self.velocity)


class SinePath(_MovingPath):
    """Sine wave along x: ``x = x0 + speed t``, ``y = y0 + amplitude sin(wavenumber (x - x0) +
    phase)``."""

    kind: Literal["sine"] = "sine"
    start: Vec2 = Field(description="[x0, y0] (m): x at t = 0 and the wave's mid-line y.")
    speed: Float = Field(1.0, description="Speed along x (m/s).")
    amplitude: Float = Field(0.25, description="Amplitude in y (m).")
    wavenumber: Float = Field(1.0, description="Spatial frequency along x (rad/m).")
    phase: Float = Field(0.0, description="Phase at x = x0 (rad).")

    def initial_position(self) -> tuple[float, float]:
        """Position (m) at t = 0."""
        return _vec(self.start[0], self.start[1] + self.amplitude * math.sin(self.phase))

    def initial_velocity(self) -> tuple[float, float]:
        """Velocity (m/s) at t = 0."""
        s = self.speed
        return _vec(s, self.amplitude * self.wavenumber * s * math.cos(self.phase))


class CirclePath(_MovingPath):
    """Circle: ``p(t) = center + radius (cos(w t + phase), sin(w t + phase))``."""

    kind: Literal["circle"] = "circle"
    center: Vec2 = Field(description="Centre [x, y] (m).")
    radius: PositiveFloat = Field(description="Radius (m).")
    angular_velocity: Float = Field(description="Angular velocity w (rad/s), nonzero; > 0 is "
                                    "counter-clockwise.")
    phase: Float = Field(0.0, description="Angle (rad) at t = 0.")

    @field_validator("angular_velocity")
    @classmethod
    def _nonzero(cls, w: float) -> float:
        if w == 0:
            raise ValueError("must be nonzero (use kind: hold for a point at rest)")
        return w

    def initial_position(self) -> tuple[float, float]:
        """Position (m) at t = 0."""
        return _vec(self.center[0] + self.radius * math.cos(self.phase),
                    self.center[1] + self.radius * math.sin(self.phase))

    def initial_velocity(self) -> tuple[float, float]:
        """Velocity (m/s) at t = 0."""
        rw = self.radius * self.angular_velocity
        return _vec(-rw * math.sin(self.phase), rw * math.cos(self.phase))


TrajectorySpec = Annotated[
    Union[HoldPath, LinePath, SinePath, CirclePath],  # noqa: UP007 - a tagged union of models
    Field(discriminator="kind"),
]
"""A planar path of a point (end-effector or base axle midpoint), tagged by ``kind``."""


# --------------------------------------------------------------------------------- disturbances
class _Disturbance(_Tagged):
    """An unmeasured force (N, world frame) on the end-effector, active for
    ``start <= t < stop``."""

    start: NonNegativeFloat = Field(0.0, description="Time (s) the force switches on.")
    stop: Float | None = Field(None, description="Time (s) the force switches off; null: never.")

    @field_validator("stop")
    @classmethod
    def _after_start(cls, stop: float | None, info: ValidationInfo) -> float | None:
        start = info.data.get("start")
        if stop is not None and start is not None and stop <= start:
            raise ValueError(f"must be > start ({start!r} s), got {stop!r}")
        return stop


class ConstantDisturbance(_Disturbance):
    """A constant force ``F = force``."""

    kind: Literal["constant"] = "constant"
    force: Vec2 = Field(description="Force [Fx, Fy] (N).")


class TimeSineDisturbance(_Disturbance):
    """A force oscillating in time: ``F = amplitude sin(frequency t + phase)``."""

    kind: Literal["time_sine"] = "time_sine"
    amplitude: Vec2 = Field(description="Amplitude [Ax, Ay] (N).")
    frequency: Float = Field(description="Angular frequency (rad/s).")
    phase: Float = Field(0.0, description="Phase (rad) at t = 0.")


class PositionSineDisturbance(_Disturbance):
    """A force that varies with the end-effector position:
    ``F = amplitude sin(wavenumber * ee[axis] + phase)``."""

    kind: Literal["position_sine"] = "position_sine"
    amplitude: Vec2 = Field(description="Amplitude [Ax, Ay] (N).")
    wavenumber: Float = Field(description="Spatial frequency (rad/m).")
    axis: Literal["x", "y"] = Field("x", description="The end-effector coordinate it depends on.")
    phase: Float = Field(0.0, description="Phase (rad) at ee[axis] = 0.")


DisturbanceSpec = Annotated[
    Union[ConstantDisturbance, TimeSineDisturbance, PositionSineDisturbance],  # noqa: UP007
    Field(discriminator="kind"),
]
"""An unmeasured end-effector force, tagged by ``kind``."""


# ------------------------------------------------------------------------------ WMM parameters
_PARAM_DOCS = {
    "b": "Half the distance between the drive wheels (m).",
    "d": "From the wheel axle to the base centre of mass C (m).",
    "r": "Wheel radius (m).",
    "L_a": "From C to the arm mount P_a, along the heading (m).",
    "L1": "Link 1 length (m).",
    "L2": "Link 2 length (m).",
    "Lcm1": "Joint 1 to the link 1 centre of mass (m).",
    "Lcm2": "Joint 2 to the link 2 centre of mass (m).",
    "m_c": "Base mass (kg).",
    "I_c": "Base inertia about C, vertical axis (kg m^2).",
    "m_w": "Wheel mass (kg).",
    "I_w": "Wheel inertia about its axle (kg m^2).",
    "m1": "Link 1 mass (kg).",
    "m2": "Link 2 mass (kg).",
    "I1": "Link 1 inertia about its centre of mass (kg m^2).",
    "I2": "Link 2 inertia about its centre of mass (kg m^2).",
    "c_R": "Right wheel damping (N m s/rad).",
    "c_L": "Left wheel damping (N m s/rad).",
    "c1": "Joint 1 damping, base to link 1 (N m s/rad).",
    "c2": "Joint 2 damping, link 1 to link 2 (N m s/rad).",
}
_PARAM_FIELDS = tuple(f.name for f in dataclasses.fields(WMMParams))


def _param_doc(name: str) -> str:
    return _PARAM_DOCS.get(name, "See robot.model.WMMParams.")


def _wmm_params(changes: Mapping[str, float], base: WMMParams | None = None) -> WMMParams:
    """``WMMParams`` with ``changes``; its ValueError message without the class prefix."""
    try:
        return (WMMParams() if base is None else base).with_(**changes)
    except ValueError as e:
        raise ValueError(re.sub(r"^WMMParams\.\w+ ", "", str(e))) from None


class _ParamsBase(_Spec):
    @field_validator("*", check_fields=False)
    @classmethod
    def _physical(cls, v: float | None, info: ValidationInfo) -> float | None:
        # Each value alone against WMMParams' own checks, so that the error names its key.
        if v is not None and info.field_name is not None:
            _wmm_params({info.field_name: v})
        return v


class _PlantParamsBase(_ParamsBase):
    def to_wmm(self) -> WMMParams:
        """These parameters as ``robot.model.WMMParams``."""
        return WMMParams(**self.model_dump())

    @model_validator(mode="after")
    def _consistent(self) -> _PlantParamsBase:
        _wmm_params(self.model_dump())  # any check across fields
        return self


def _drop_defaults_from_schema(schema: dict[str, Any]) -> None:
    # An override left out means "as the plant"; do not advertise ``null`` as a value.
    for prop in schema.get("properties", {}).values():
        prop.pop("default", None)


class _ParamOverridesBase(_ParamsBase):
    model_config = ConfigDict(json_schema_extra=_drop_defaults_from_schema)

    @model_serializer(mode="wrap")
    def _only_given(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return {k: v for k, v in handler(self).items() if v is not None}

    def changes(self) -> dict[str, float]:
        """The overridden parameters only."""
        return {k: v for k, v in self.__dict__.items() if v is not None}


PlantParams = create_model(  # type: ignore[call-overload]
    "PlantParams",
    __base__=_PlantParamsBase,
    __doc__="Parameters of the simulated plant (robot.model.WMMParams; SI units). Keys left "
    "out take the WMMParams defaults.",
    **{f.name: (Float, Field(f.default, description=_param_doc(f.name)))
       for f in dataclasses.fields(WMMParams)},
)
ParamOverrides = create_model(  # type: ignore[call-overload]
    "ParamOverrides",
    __base__=_ParamOverridesBase,
    __doc__="Changes to some WMMParams fields (SI units); the keys left out keep their values.",
    **{name: (Float, Field(None, description=_param_doc(name))) for name in _PARAM_FIELDS},
)


# ---------------------------------------------------------------------------------- controllers
class Gains(_Spec):
    """Gains of the redundancy-resolution controller (Table 3 of the paper)."""

    kv: NonNegativeFloat = Field(10.0, description="Task-space velocity gain k_v (1/s), Eq. 18.")
    kp: NonNegativeFloat = Field(25.0, description="Task-space position gain k_p (1/s^2), Eq. 18.")
    kf: NonNegativeFloat = Field(10.0, description="Task-space force gain k_f (m/(N s^2)), Eq. 18.")
    k2: PositiveFloat = Field(5.0, description="Unicycle tracking gain (the paper's b, 1/m^2), "
                              "Eq. 21.")
    xi: PositiveFloat = Field(2.0, description="Unicycle tracking damping ratio (1), Eq. 21.")
    kpv: PositiveFloat = Field(4.0, description="Wheel-rate loop forward-speed gain (1/s), Eq. 23.")
    kpw: PositiveFloat = Field(8.0, description="Wheel-rate loop yaw-rate gain (1/s), Eq. 23.")
    k5: NonNegativeFloat = Field(0.0, description="Point-stabilisation gain (1/s), Eq. 22.")
    k6: NonNegativeFloat = Field(0.0, description="Point-stabilisation gain (1), Eq. 22.")


class RedundancyResolutionController(_Spec):
    """The paper's dynamic redundancy resolution: impedance control of the end-effector, the
    base tracking its path in the null space."""

    kind: Literal["redundancy_resolution"] = "redundancy_resolution"
    gains: Gains = Field(default_factory=Gains, description="Controller gains.")
    model: ParamOverrides = Field(  # type: ignore[valid-type]
        default_factory=ParamOverrides,
        description="The controller's belief: WMMParams changes on top of the plant's params "
        "({} = the exact plant model).",
    )
    torque_limits: tuple[PositiveFloat, PositiveFloat, PositiveFloat, PositiveFloat] | None = (
        Field(None, description="Motor torque limits [tau_R, tau_L, tau_1, tau_2] (N m); "
              "null: no limits.")
    )


ControllerSpec = Annotated[
    Union[RedundancyResolutionController],  # noqa: UP007 - a one-member union grows by kind
    Field(discriminator="kind"),
]
"""A robot's controller, tagged by ``kind`` (default ``redundancy_resolution``)."""

_DEFAULT_CONTROLLER = "redundancy_resolution"


# --------------------------------------------------------------------------- payload transport
Pose3 = tuple[Float, Float, Float]


class HoldPlan(_Tagged):
    """The payload stays at ``pose``."""

    kind: Literal["hold"] = "hold"
    pose: Pose3 = Field(description="Pose [x, y, theta] (m, m, rad).")

    def initial_pose(self) -> tuple[float, float, float]:
        return tuple(map(float, self.pose))  # type: ignore[return-value]


class LinePlan(_Tagged):
    """The payload moves from ``start`` at ``velocity`` (and ``angular_velocity``), reached
    from rest along a smoothstep over ``ramp`` s."""

    kind: Literal["line"] = "line"
    start: Pose3 = Field(description="Pose [x, y, theta] (m, m, rad) at t = 0.")
    velocity: Vec2 = Field(description="Velocity [vx, vy] (m/s) after the ramp.")
    angular_velocity: Float = Field(0.0, description="Turn rate (rad/s) after the ramp.")
    ramp: NonNegativeFloat = Field(1.0, description="Time (s) to reach the velocity from rest.")

    def initial_pose(self) -> tuple[float, float, float]:
        return tuple(map(float, self.start))  # type: ignore[return-value]


class ArcPlan(_Tagged):
    """The payload's frame origin travels on a circle around ``center``, from the polar angle
    ``start_angle`` at ``angular_speed`` after a ``ramp``; with ``rotate`` its heading turns
    with the arc."""

    kind: Literal["arc"] = "arc"
    center: Vec2 = Field(description="Centre [x, y] (m).")
    radius: PositiveFloat = Field(description="Radius (m).")
    start_angle: Float = Field(description="Polar angle (rad) of the start point about the "
                               "centre.")
    angular_speed: Float = Field(description="Angular speed (rad/s) after the ramp; > 0 is "
                                 "counter-clockwise.")
    heading: Float = Field(0.0, description="Payload heading (rad) at t = 0.")
    rotate: Annotated[bool, Strict()] = Field(True, description="Turn the payload with the arc.")
    ramp: NonNegativeFloat = Field(1.0, description="Time (s) to reach the speed from rest.")

    def initial_pose(self) -> tuple[float, float, float]:
        c = self.center
        return (c[0] + self.radius * math.cos(self.start_angle),
                c[1] + self.radius * math.sin(self.start_angle), float(self.heading))


class WaypointsPlan(_Tagged):
    """A smooth path through ``poses`` (a clamped cubic spline in time, at rest at both ends),
    timed so that the speed stays within ``max_speed`` and the turn rate within
    ``max_turn_rate``."""

    kind: Literal["waypoints"] = "waypoints"
    poses: tuple[Pose3, ...] = Field(min_length=2, description="Poses [x, y, theta] (m, m, "
                                     "rad) to pass through, the first at t = 0.")
    max_speed: PositiveFloat = Field(0.5, description="Speed limit (m/s).")
    max_turn_rate: PositiveFloat = Field(0.5, description="Turn-rate limit (rad/s).")

    def initial_pose(self) -> tuple[float, float, float]:
        return tuple(map(float, self.poses[0]))  # type: ignore[return-value]


PlanSpec = Annotated[
    Union[HoldPlan, LinePlan, ArcPlan, WaypointsPlan],  # noqa: UP007 - a tagged union of models
    Field(discriminator="kind"),
]
"""The shared plan: the desired payload trajectory, tagged by ``kind``."""


class BoxShape(_Tagged):
    """A rectangle ``size`` = [length, width] (m) centred on the payload frame's origin."""

    kind: Literal["box"] = "box"
    size: tuple[PositiveFloat, PositiveFloat] = Field(description="[length, width] (m).")

    def vertices(self) -> tuple[tuple[float, float], ...]:
        a, b = self.size[0] / 2, self.size[1] / 2
        return ((-a, -b), (a, -b), (a, b), (-a, b))


class PolygonShape(_Tagged):
    """A convex polygon, ``vertices`` in the payload frame (m), counter-clockwise."""

    kind: Literal["polygon"] = "polygon"
    vertices: tuple[Vec2, ...] = Field(min_length=3, description="Vertices [x, y] (m).")

    @field_validator("vertices")
    @classmethod
    def _convex(cls, v: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
        n = len(v)
        cross = [(v[(i + 1) % n][0] - v[i][0]) * (v[(i + 2) % n][1] - v[(i + 1) % n][1])
                 - (v[(i + 1) % n][1] - v[i][1]) * (v[(i + 2) % n][0] - v[(i + 1) % n][0])
                 for i in range(n)]
        if not all(c > 0 for c in cross):
            raise ValueError("must be a convex polygon listed counter-clockwise")
        return v


class CircleShape(_Tagged):
    """A disc of ``radius`` (m) centred on the payload frame's origin."""

    kind: Literal["circle"] = "circle"
    radius: PositiveFloat = Field(description="Radius (m).")


ShapeSpec = Annotated[
    Union[BoxShape, PolygonShape, CircleShape],  # noqa: UP007 - a tagged union of models
    Field(discriminator="kind"),
]


class FrictionSpec(_Spec):
    """Floor friction on the payload."""

    mu: NonNegativeFloat = Field(0.0, description="Coulomb coefficient (1) against sliding.")
    viscous: NonNegativeFloat = Field(0.0, description="Viscous coefficient (N s/m).")
    radius: NonNegativeFloat | None = Field(
        None, description="Lever arm (m) of the rotational friction; null: 2/3 of the shape's "
        "mean radius.")
    g: PositiveFloat = Field(9.81, description="Gravity (m/s^2) pressing it on the floor.")


class BeliefSpec(_Spec):
    """What the robots believe of the payload where it differs from the truth (null: exact)."""

    mass: PositiveFloat | None = Field(None, description="Mass (kg).")
    inertia: PositiveFloat | None = Field(None, description="Inertia about the centre of mass "
                                          "(kg m^2).")
    com: Vec2 | None = Field(None, description="Centre of mass [x, y] (m), payload frame.")
    mu: NonNegativeFloat | None = Field(None, description="Floor friction coefficient (1).")


class PayloadSpec(_Spec):
    """The rigid payload the robots carry (a pymunk body in the floor plane)."""

    shape: ShapeSpec = Field(description="Its outline, in its own frame.")
    mass: PositiveFloat = Field(description="Mass (kg).")
    inertia: PositiveFloat | None = Field(
        None, description="Inertia about the centre of mass (kg m^2); null: uniform density.")
    com: Vec2 = Field((0.0, 0.0), description="True centre of mass [x, y] (m), payload frame.")
    friction: FrictionSpec = Field(default_factory=FrictionSpec, description="Floor friction.")
    belief: BeliefSpec = Field(default_factory=BeliefSpec,
                               description="The robots' nominal payload, if not the truth.")

    def vertices(self) -> tuple[tuple[float, float], ...]:
        """Outline vertices (m, payload frame); empty for a circle."""
        sh = self.shape
        if isinstance(sh, BoxShape):
            return sh.vertices()
        if isinstance(sh, PolygonShape):
            return tuple(sh.vertices)
        return ()

    def mean_radius(self) -> float:
        sh = self.shape
        if isinstance(sh, CircleShape):
            return sh.radius
        return sum(math.hypot(*v) for v in self.vertices()) / len(self.vertices())


class PinSpec(_Spec):
    """The compliant pin joint between the end-effector and its anchor."""

    stiffness: PositiveFloat = Field(5.0e4, description="Spring stiffness (N/m).")
    damping: NonNegativeFloat = Field(100.0, description="Damping (N s/m).")


class MotionStrategy(_Tagged):
    """Impedance tracking of its own anchor trajectory, no force term."""

    kind: Literal["motion"] = "motion"


class EqualShareStrategy(_Tagged):
    """Feedforward of its part of the minimum-norm wrench distribution, with force feedback
    (controller gain kf)."""

    kind: Literal["equal_share"] = "equal_share"


class LeaderFollowerStrategy(_Tagged):
    """The leader follows the plan; a follower knows no plan and moves with what it feels,
    as the admittance ``mass xdd + damping xd = F``."""

    kind: Literal["leader_follower"] = "leader_follower"
    role: Literal["leader", "follower"] = Field(description="leader or follower.")
    mass: PositiveFloat = Field(2.0, description="Follower admittance mass (kg).")
    damping: NonNegativeFloat = Field(10.0, description="Follower admittance damping (N s/m).")


class SqueezeStrategy(_Tagged):
    """equal_share plus a commanded internal (grip) force."""

    kind: Literal["squeeze"] = "squeeze"
    internal_force: NonNegativeFloat = Field(
        20.0, description="Norm of the internal force vector of all robots (N).")
    ramp: NonNegativeFloat = Field(2.0, description="Smoothstep ramp to the setpoint (s).")


StrategySpec = Annotated[
    Union[MotionStrategy, EqualShareStrategy, LeaderFollowerStrategy,  # noqa: UP007
          SqueezeStrategy],
    Field(discriminator="kind"),
]
"""A force-sharing strategy, tagged by ``kind``."""


class FootprintSpec(_Spec):
    """The base's outline for collision checks: a rectangle centred on C, along the heading."""

    length: PositiveFloat = Field(0.5, description="Along the heading (m).")
    width: PositiveFloat = Field(0.44, description="Across the heading (m).")


# ------------------------------------------------------------------------------------ robots
class TaskSpec(_Spec):
    """What the robot is asked to do."""

    ee: TrajectorySpec = Field(description="Desired end-effector path.")
    base: TrajectorySpec = Field(description="Desired path of the base axle midpoint.")
    force: Vec2 = Field((0.0, 0.0), description="Desired force F_d [Fx, Fy] (N) the "
                        "end-effector exerts on the environment.")


class InitialSpec(_Spec):
    """Initial configuration; the arm angles follow from the end-effector start by inverse
    kinematics."""

    phi: Float | None = Field(None, description="Base heading (rad) at t = 0; null: the heading "
                              "of the base path at t = 0.")
    elbow: Literal["positive", "negative"] = Field(
        "positive", description="Sign of theta_2 - theta_1 (wrapped into (-pi, pi]).")


class RobotSpec(_Spec):
    """One wheeled mobile manipulator: its plant, controller, task and start."""

    name: Name = Field(description="Unique robot name.")
    params: PlantParams = Field(  # type: ignore[valid-type]
        default_factory=PlantParams,
        description="The simulated plant: WMMParams fields ({} = the defaults).",
    )
    controller: ControllerSpec = Field(
        default_factory=RedundancyResolutionController, description="The robot's controller."
    )
    task: TaskSpec | None = Field(None, description="Desired paths and force (single-robot "
                                  "tasks; with a payload the plan sets them).")
    slot: Pose3 | None = Field(None, description="With a payload: the axle-midpoint pose [x, "
                               "y, heading] (m, m, rad) in the payload frame.")
    anchor: Vec2 | None = Field(None, description="With a payload: the grasp point [x, y] (m) "
                                "in the payload frame.")
    anchor_belief: Vec2 | None = Field(
        None, description="Where the robot believes its anchor is, if not where it is (a grasp "
        "error; m, payload frame).")
    pin: PinSpec = Field(default_factory=PinSpec, description="With a payload: the pin joint.")
    strategy: StrategySpec = Field(default_factory=EqualShareStrategy,
                                   description="With a payload: the force-sharing strategy.")
    footprint: FootprintSpec = Field(default_factory=FootprintSpec,
                                     description="The base outline for collision checks.")
    initial: InitialSpec = Field(default_factory=InitialSpec, description="Initial configuration.")
    disturbances: tuple[DisturbanceSpec, ...] = Field(
        (), description="Unmeasured forces on the end-effector."
    )

    @field_validator("controller", mode="before")
    @classmethod
    def _default_kind(cls, v: Any) -> Any:
        if isinstance(v, Mapping) and "kind" not in v:
            return {"kind": _DEFAULT_CONTROLLER, **v}
        return v

    def plant_params(self) -> WMMParams:
        """Parameters of the simulated plant."""
        return self.params.to_wmm()

    def model_params(self) -> WMMParams:
        """The controller's model: the plant's parameters with ``controller.model`` on top."""
        return self.plant_params().with_(**self.controller.model.changes())

    def initial_heading(self) -> float:
        """Base heading phi0 (rad) at t = 0: ``initial.phi``, else the base path's heading."""
        if self.initial.phi is not None:
            return self.initial.phi
        if self.task is None:
            raise ValueError("a robot of a transport scenario takes its heading from its slot")
        return self.task.base.initial_heading()

    def initial_mount(self) -> tuple[float, float]:
        """Arm mount P_a (m) at t = 0: ``d + L_a`` ahead of the base path's start."""
        p, phi = self.plant_params(), self.initial_heading()
        ax, ay = self.task.base.initial_position()
        return _vec(ax + (p.d + p.L_a) * math.cos(phi), ay + (p.d + p.L_a) * math.sin(phi))

    @model_validator(mode="after")
    def _check(self) -> RobotSpec:
        try:
            _wmm_params(self.controller.model.changes(), self.plant_params())
        except ValueError as e:
            raise _PathError(("controller", "model"), str(e)) from None
        if self.task is not None:
            self._check_reach()
        return self

    def _check_reach(self) -> None:
        lo, hi = self.plant_params().reach
        px, py = self.initial_mount()
        ex, ey = self.task.ee.initial_position()
        dist = math.hypot(ex - px, ey - py)
        if lo < dist < hi:
            return
        phi = self.initial_heading()
        ux, uy = ((ex - px) / dist, (ey - py) / dist) if dist > 0 else (math.cos(phi),
                                                                        math.sin(phi))
        mid = 0.5 * (lo + hi)
        raise _PathError(
            ("task", "ee"),
            f"the end-effector start ({ex:.6g}, {ey:.6g}) m is {dist:.6g} m from the arm mount "
            f"P_a ({px:.6g}, {py:.6g}) m (base heading {phi:.6g} rad), but the plant arm reaches "
            f"only distances strictly inside (|L1 - L2|, L1 + L2) = ({lo:.6g}, {hi:.6g}) m; move "
            f"the end-effector start, e.g. to ({px + mid * ux:.6g}, {py + mid * uy:.6g}), or "
            f"the base path",
        )


# -------------------------------------------------------------------------------- environment
class Wall(_Spec):
    """A compliant planar wall acting on the end-effectors that press into it."""

    name: Name = Field(description="Unique wall name.")
    point: Vec2 = Field(description="A point [x, y] (m) on the wall surface.")
    normal: Vec2 = Field(description="Normal [nx, ny] pointing into free space (normalized on "
                         "load; nonzero).")
    stiffness: PositiveFloat = Field(1000.0, description="Contact stiffness (N/m).")
    damping: NonNegativeFloat = Field(0.0, description="Contact damping (N s/m).")
    measured: Annotated[bool, Strict()] = Field(
        True, description="Whether the robot's wrist sensor measures this wall's force."
    )

    @field_validator("normal")
    @classmethod
    def _unit(cls, n: tuple[float, float]) -> tuple[float, float]:
        scale = max(abs(n[0]), abs(n[1]))
        if scale == 0:
            raise ValueError("must be a nonzero vector, got [0, 0]")
        if abs(math.hypot(*n) - 1.0) <= 4 * sys.float_info.epsilon:
            return n  # already unit: kept bit for bit, so that loading again changes nothing
        nx, ny = n[0] / scale, n[1] / scale  # scaled first, so that hypot cannot overflow
        norm = math.hypot(nx, ny)
        return (nx / norm, ny / norm)


class BoxObstacle(_Tagged):
    """A static rectangle: ``size`` [length, width] (m) at ``center``, turned by ``angle``."""

    kind: Literal["box"] = "box"
    name: Name = Field(description="Unique obstacle name.")
    center: Vec2 = Field(description="Centre [x, y] (m).")
    size: tuple[PositiveFloat, PositiveFloat] = Field(description="[length, width] (m).")
    angle: Float = Field(0.0, description="Rotation (rad).")

    def vertices(self) -> tuple[tuple[float, float], ...]:
        a, b = self.size[0] / 2, self.size[1] / 2
        c, s = math.cos(self.angle), math.sin(self.angle)
        return tuple((self.center[0] + c * x - s * y, self.center[1] + s * x + c * y)
                     for x, y in ((-a, -b), (a, -b), (a, b), (-a, b)))


class PolygonObstacle(_Tagged):
    """A static convex polygon, ``vertices`` in the world frame (m), counter-clockwise."""

    kind: Literal["polygon"] = "polygon"
    name: Name = Field(description="Unique obstacle name.")
    vertices: tuple[Vec2, ...] = Field(min_length=3, description="Vertices [x, y] (m).")

    _convex = field_validator("vertices")(PolygonShape._convex.__func__)  # type: ignore[attr-defined]


class SegmentObstacle(_Tagged):
    """A static segment from ``a`` to ``b`` (m) of half-thickness ``radius`` (m): a thin wall."""

    kind: Literal["segment"] = "segment"
    name: Name = Field(description="Unique obstacle name.")
    a: Vec2 = Field(description="One end [x, y] (m).")
    b: Vec2 = Field(description="The other end [x, y] (m).")
    radius: NonNegativeFloat = Field(0.05, description="Half-thickness (m).")


ObstacleSpec = Annotated[
    Union[BoxObstacle, PolygonObstacle, SegmentObstacle],  # noqa: UP007
    Field(discriminator="kind"),
]


class EnvironmentSpec(_Spec):
    """What the robots meet in the world."""

    walls: tuple[Wall, ...] = Field((), description="Compliant walls acting on end-effectors.")
    obstacles: tuple[ObstacleSpec, ...] = Field(
        (), description="Static obstacles the payload collides with and the robots' bases must "
        "not touch.")

    @field_validator("walls")
    @classmethod
    def _unique(cls, walls: tuple[Wall, ...]) -> tuple[Wall, ...]:
        _check_unique([w.name for w in walls], "wall")
        return walls

    @field_validator("obstacles")
    @classmethod
    def _unique_obstacles(cls, obs: tuple[Any, ...]) -> tuple[Any, ...]:
        _check_unique([o.name for o in obs], "obstacle")
        return obs


def _check_unique(names: Sequence[str], what: str) -> None:
    first: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in first:
            raise _PathError(
                (i, "name"), f"duplicate {what} name {name!r} (also item [{first[name]}])"
            )
        first[name] = i


# ------------------------------------------------------------------------------ run settings
class TimeSpec(_Spec):
    """Time stepping."""

    physics_dt: PositiveFloat = Field(0.001, description="Physics integration step (s).")
    control_period: PositiveFloat = Field(
        0.001, description="Controller period (s), an integer multiple of physics_dt."
    )
    mode: Literal["inprocess", "lockstep", "realtime"] = Field(
        "lockstep",
        description="lockstep: a world process and one controller process per robot over "
        "Zenoh, each tick waits for every controller (deterministic: records what inprocess "
        "records); inprocess: one process, the controllers called directly; realtime: "
        "distributed, paced to the wall clock, the newest command applied.",
    )
    deadline: PositiveFloat = Field(
        1.0, description="Wall time (s) a controller has to answer: in lockstep, the world "
        "waits this long for a tick's command; in realtime, a command older than this is "
        "stale. Then the robot is faulted (see faults).",
    )
    actuation_delay: Annotated[int, Strict(), Ge(0), Le(1)] = Field(
        0, description="Control ticks (0 or 1) between the sensor reading a command is "
        "computed from and the period it is applied in; 1 is a real digital controller's "
        "one-sample delay and lets the world step the physics while the controllers compute. "
        "Deterministic in every mode.",
    )

    @field_validator("control_period")
    @classmethod
    def _multiple(cls, period: float, info: ValidationInfo) -> float:
        dt = info.data.get("physics_dt")
        if dt is None:
            return period
        ratio = period / dt
        n = round(ratio)
        if n < 1 or abs(ratio - n) > 1e-9 * ratio:
            raise ValueError(
                f"must be an integer multiple of physics_dt ({dt!r} s), got {period!r} s "
                f"({ratio:.6g} steps); e.g. {max(n, 1) * dt!r}"
            )
        return period

    @property
    def control_every(self) -> int:
        """Physics steps per control tick."""
        return max(1, round(self.control_period / self.physics_dt))


class MetricsSpec(_Spec):
    """How the run is scored."""

    settle_time: NonNegativeFloat = Field(
        2.0, description="Time (s) excluded from the steady-state metrics; < duration."
    )


class FaultsSpec(_Spec):
    """What the world does with a robot whose controller dies (its liveliness token goes away),
    misses its deadline or reports an error: the robot is faulted for the rest of the run."""

    policy: Literal["zero_torque", "brake", "hold_last"] = Field(
        "zero_torque", description="The faulted robot's motor torques: zero_torque: all zero; "
        "brake: viscous braking of every motor, -brake_gain times its rate; hold_last: the last "
        "command received, held.")
    on_fault: Literal["continue", "stop"] = Field(
        "continue", description="continue: the run goes on; stop: the run ends at the fault "
        "(not complete).")
    brake_gain: PositiveFloat = Field(
        2.0, description="Motor braking gain (N m s/rad) of the brake policy.")


_Locator = Annotated[str, Strict(), StringConstraints(pattern=r"^[a-z][a-z0-9-]*/\S+$")]


class ZenohSpec(_Spec):
    """Zenoh endpoints of the distributed modes (locators such as ``tcp/127.0.0.1:7447``).

    The world process listens on ``listen`` (default: tcp on 127.0.0.1, a free port) and
    connects to ``connect``; each robot's controller connects to ``connect`` when given (e.g. a
    ``zenohd`` router) or else to where the world listens. Multicast and gossip scouting are
    off: only the endpoints given are used."""

    mode: Literal["peer", "client"] = Field(
        "peer", description="peer: processes connect to each other directly; client: through "
        "the routers in connect.")
    listen: tuple[_Locator, ...] = Field(
        (), description="Where the world listens ([]: tcp/127.0.0.1 on a free port; peer only).")
    connect: tuple[_Locator, ...] = Field(
        (), description="Where every process connects (a router, or another host's world).")
    lowlatency: Annotated[bool, Strict()] = Field(
        True, description="Zenoh's low-latency transport (no QoS priorities): shorter round "
        "trips; a peer or router without it still connects.")

    @model_validator(mode="after")
    def _check(self) -> ZenohSpec:
        if self.mode == "client" and self.listen:
            raise _PathError(("listen",), "a client does not listen; use mode: peer, or "
                             "give only connect")
        if self.mode == "client" and not self.connect:
            raise _PathError(("connect",), "a client needs a router to connect to, e.g. "
                             "[tcp/127.0.0.1:7447]")
        return self


class TelemetrySpec(_Spec):
    """The downsampled live stream on ``fleet/<run>/telemetry`` (distributed modes)."""

    rate: Annotated[float, Strict(), AllowInfNan(False), Gt(0), Le(60)] = Field(
        30.0, description="Messages per second of wall time (Hz), at most 60.")


class RecordingSpec(_Spec):
    """What ``recording.mcap`` holds beside every tick of every robot."""

    scene_rate: Annotated[float, Strict(), AllowInfNan(False), Ge(0), Le(1000)] = Field(
        30.0, description="Rate (Hz of simulation time) of the Foxglove scene, frame and plot "
        "channels; 0: none.")
    compression: Literal["zstd", "lz4", "none"] = Field(
        "zstd", description="Compression of the file's chunks.")
    every: Annotated[int, Strict(), Ge(1)] = Field(
        1, description="Record every n-th control tick of the robots and the payload (1: every "
        "tick; the run itself is the same).")


class ViewerSpec(_Spec):
    """The live browser view that ``fleet run`` starts unless ``--headless``."""

    port: Annotated[int, Strict(), Ge(0), Le(65535)] | None = Field(
        None, description="Port on 127.0.0.1 (0: any free one; null: 8080, or the next free); "
        "--port overrides it.")


class Scenario(_Spec):
    """A complete scenario file: what to simulate, for how long, and how to score it."""

    model_config = ConfigDict(title="fleet scenario")

    name: Annotated[str, Strict(), StringConstraints(pattern=r"^[A-Za-z0-9_.-]+$")] = Field(
        description="Scenario name ([A-Za-z0-9_.-]+)."
    )
    description: Annotated[str, Strict()] = Field("", description="Free text.")
    duration: PositiveFloat = Field(10.0, description="Simulated time (s).")
    seed: Annotated[int, Strict(), Ge(0)] = Field(0, description="Random seed (integer >= 0).")
    time: TimeSpec = Field(default_factory=TimeSpec, description="Time stepping.")
    metrics: MetricsSpec = Field(default_factory=MetricsSpec, description="Scoring.")
    faults: FaultsSpec = Field(default_factory=FaultsSpec,
                               description="What happens to a robot whose controller fails.")
    zenoh: ZenohSpec = Field(default_factory=ZenohSpec,
                             description="Zenoh endpoints of the distributed modes.")
    telemetry: TelemetrySpec = Field(default_factory=TelemetrySpec,
                                     description="The live telemetry stream.")
    viewer: ViewerSpec = Field(default_factory=ViewerSpec, description="The live browser view.")
    recording: RecordingSpec = Field(default_factory=RecordingSpec,
                                     description="The run's recording file.")
    robots: tuple[RobotSpec, ...] = Field(
        min_length=1, description="The robots (at least one; unique names)."
    )
    environment: EnvironmentSpec = Field(
        default_factory=EnvironmentSpec, description="The world around the robots."
    )
    payload: PayloadSpec | None = Field(
        None, description="The payload the robots carry together (null: each robot has its "
        "own task).")
    plan: PlanSpec | None = Field(None, description="With a payload: its desired trajectory, "
                                  "shared by every robot.")

    @field_validator("robots")
    @classmethod
    def _unique(cls, robots: tuple[RobotSpec, ...]) -> tuple[RobotSpec, ...]:
        _check_unique([r.name for r in robots], "robot")
        return robots

    @model_validator(mode="after")
    def _check(self) -> Scenario:
        if self.metrics.settle_time >= self.duration:
            raise _PathError(
                ("metrics", "settle_time"),
                f"must be < duration ({self.duration!r} s), got {self.metrics.settle_time!r}",
            )
        if self.time.physics_dt > self.duration:
            raise _PathError(
                ("time", "physics_dt"),
                f"must be <= duration ({self.duration!r} s), got {self.time.physics_dt!r}",
            )
        _check_transport(self)
        return self

    @property
    def n_steps(self) -> int:
        """Number of physics steps: ``round(duration / physics_dt)``."""
        return round(self.duration / self.time.physics_dt)

    @property
    def control_every(self) -> int:
        """Physics steps per control tick: ``control_period / physics_dt``."""
        return self.time.control_every

    def robot(self, name: str) -> RobotSpec:
        """The robot called ``name`` (KeyError, with the known names, if none)."""
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(f"no robot {name!r} (robots: {', '.join(r.name for r in self.robots)})")

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain data (lists, dicts, floats), every default filled in; it loads
        back to an equal Scenario. ``controller.model`` keeps only the given changes, since its
        meaning is relative to ``params``."""
        return self.model_dump(mode="json")


# --------------------------------------------------------------------------- transport checks
def _check_transport(sc: Scenario) -> None:
    """Cross-checks of a transport scenario: every robot on a slot with an anchor it can reach,
    no task of its own, bases clear of each other and of obstacles, gains the pins allow."""
    if sc.payload is None:
        if sc.plan is not None:
            raise _PathError(("plan",), "a plan needs a payload (add a payload block)")
        for i, r in enumerate(sc.robots):
            if r.task is None:
                raise _PathError(("robots", i, "task"), "required when there is no payload")
            for key in ("slot", "anchor", "anchor_belief"):
                if getattr(r, key) is not None:
                    raise _PathError(("robots", i, key), "only meaningful with a payload")
        return
    if sc.plan is None:
        raise _PathError(("plan",), "required with a payload: the desired payload trajectory")
    for i, r in enumerate(sc.robots):
        if r.task is not None:
            raise _PathError(("robots", i, "task"), "with a payload the plan sets every robot's "
                             "task; remove it and give slot and anchor")
        for key in ("slot", "anchor"):
            if getattr(r, key) is None:
                raise _PathError(("robots", i, key), "required with a payload")
    from fleet.scenario.assembly import AssemblyError, check_assembly

    try:
        check_assembly(sc)
    except AssemblyError as e:
        raise _PathError(e.path, e.message) from None


# ---------------------------------------------------------------------------------- public API
def load(path: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Read and validate the scenario file at ``path``.

    ``overrides`` are ``KEY.PATH=VALUE`` strings applied to the file's data before validation:
    the value is read as YAML (``20``, ``[1, 2]``, ``{kind: hold, point: [0, 1]}``), list
    indices are numbers (``robots.0.controller.gains.kv=20``; ``robots[0]....`` also works).
    Raises :class:`ScenarioError` for any problem.
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(source, [Issue("", "scenario file not found")]) from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(source, [Issue("", f"cannot read the scenario file: {e}")]) from None
    return loads(text, source=source, overrides=overrides)


def loads(text: str, source: str = "<string>", overrides: Sequence[str] = ()) -> Scenario:
    """Validate the scenario in the YAML ``text``; ``source`` names it in error messages."""
    data, lines = _parse_yaml(text, source)
    return _validate(data, source, overrides, lines)


def from_dict(
    data: Mapping[str, Any], source: str = "<dict>", overrides: Sequence[str] = ()
) -> Scenario:
    """Validate a scenario given as plain data (e.g. :meth:`Scenario.to_dict` output)."""
    return _validate(copy.deepcopy(dict(data)), source, overrides, {})


def json_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a scenario file, with a description (and unit) on every
    field, for editors to complete and check YAML. Checks that JSON Schema cannot express
    (reach, finiteness, period multiples, unique names) are only done by :func:`load`."""
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            **Scenario.model_json_schema()}


# ------------------------------------------------------------------------------------- YAML
class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that rejects duplicate keys and reads YAML 1.2 floats (``1e-3``)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:  # unhashable key: the base constructor reports it
                continue
            if first is not None:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping", node.start_mark,
                    f"found duplicate key {key!r} (first given on line {first})",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^(?:[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+|[-+]?\.[0-9_]+[eE][-+]?[0-9]+)$"),
    list("-+0123456789."),
)

_Lines = dict[tuple[str | int, ...], int]


def _parse_yaml(text: str, source: str) -> tuple[Any, _Lines]:
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        what = e.problem or e.context or "invalid YAML"
        if e.context and e.problem and e.problem.startswith("but "):
            what = f"{e.context}, {e.problem}"  # "expected a single document, but found ..."
        if mark is not None:
            what += f" (column {mark.column + 1})"
        if e.context and e.context_mark is not None and e.context.startswith("while "):
            what += f", {e.context} that starts on line {e.context_mark.line + 1}"
        line = mark.line + 1 if mark is not None else None
        raise ScenarioError(source, [Issue("", f"YAML error: {what}", line)]) from None
    except yaml.YAMLError as e:
        raise ScenarioError(source, [Issue("", f"YAML error: {e}")]) from None
    finally:
        loader.dispose()
    lines: _Lines = {}
    if node is not None:
        _line_map(node, (), lines, set())
    return data, lines


def _line_map(node: yaml.Node, path: tuple[str | int, ...], out: _Lines, active: set[int]) -> None:
    """Record the 1-based line of every key and list item, by its key path."""
    out.setdefault(path, node.start_mark.line + 1)
    if id(node) in active:  # a recursive alias
        return
    active.add(id(node))
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            if isinstance(key_node, yaml.ScalarNode):
                out[path + (key_node.value,)] = key_node.start_mark.line + 1
                _line_map(value_node, path + (key_node.value,), out, active)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _line_map(item, path + (i,), out, active)
    active.discard(id(node))


# -------------------------------------------------------------------------------- overrides
_SEGMENT = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*|[0-9]+")


def _parse_override(text: str) -> tuple[tuple[str | int, ...], Any]:
    """``"robots.0.controller.gains.kv=20"`` -> ``(("robots", 0, ...), 20)``."""
    key, eq, raw = text.partition("=")
    if not eq:
        raise ValueError("expected KEY.PATH=VALUE")
    dotted = re.sub(r"\[([0-9]+)\]", r".\1", key.strip())
    segments = dotted.split(".")
    if not all(_SEGMENT.fullmatch(s) for s in segments):
        raise ValueError(
            f"bad key path {key.strip()!r}: expected keys and list indices separated by dots, "
            "e.g. robots.0.controller.gains.kv"
        )
    try:
        value = yaml.load(raw, Loader=_Loader)  # a SafeLoader subclass
    except yaml.YAMLError as e:
        raise ValueError(f"the value {raw!r} is not valid YAML: {e}") from None
    return tuple(int(s) if s.isdigit() else s for s in segments), value


def _apply_override(data: Any, path: tuple[str | int, ...], value: Any) -> None:
    node = data
    for i, part in enumerate(path):
        here = _format_path(path[:i]) or "the top level"
        last = i == len(path) - 1
        if isinstance(part, int):
            if not isinstance(node, list):
                raise ValueError(f"{here} is not a list, so it has no item [{part}]")
            if part >= len(node):
                raise ValueError(f"{here} has {len(node)} item(s), so it has no item [{part}]")
            if last:
                node[part] = value
            else:
                node = node[part]
        else:
            if not isinstance(node, dict):
                kind = "a list (use an index)" if isinstance(node, list) else "not a mapping"
                raise ValueError(f"{here} is {kind}, so it has no key {part!r}")
            if last:
                node[part] = value
            else:
                if part not in node:
                    if isinstance(path[i + 1], int):
                        raise ValueError(f"{_format_path(path[:i + 1])} is not in the scenario, "
                                         f"so it has no item [{path[i + 1]}]")
                    node[part] = {}  # a block left out of the file: validation checks its keys
                node = node[part]


# --------------------------------------------------------------------------------- validation
def _validate(data: Any, source: str, overrides: Sequence[str], lines: _Lines) -> Scenario:
    if isinstance(overrides, str):
        raise TypeError("overrides must be a sequence of 'KEY.PATH=VALUE' strings, not one string")
    if data is None:
        raise ScenarioError(source, [Issue("", "the scenario is empty")])
    if not isinstance(data, dict):
        raise ScenarioError(source, [Issue(
            "", f"the scenario must be a mapping of keys (name, robots, ...), got "
            f"{_describe(data)}", 1 if lines else None)])
    applied: list[tuple[tuple[str | int, ...], str]] = []
    problems = []
    for text in overrides:
        try:
            path, value = _parse_override(text)
            _apply_override(data, path, value)
        except ValueError as e:
            problems.append(Issue("", f"override {text!r}: {e}"))
            continue
        applied.append((path, text))
    if problems:
        raise ScenarioError(source, problems)
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        errors = e.errors()
        # A list whose items failed also reports "too short" (no valid items); drop that echo.
        nested = {tuple(err["loc"][:n]) for err in errors for n in range(len(err["loc"]))}
        errors = [err for err in errors
                  if not (err["type"] == "too_short" and tuple(err["loc"]) in nested)]
        issues = list(dict.fromkeys(_issue(err, lines, applied) for err in errors))
        issues.sort(key=lambda i: math.inf if i.line is None else i.line)
        raise ScenarioError(source, issues) from None


def _issue(err: Any, lines: _Lines, applied: list[tuple[tuple[str | int, ...], str]]) -> Issue:
    loc = tuple(err["loc"])
    kind = err["type"]
    ctx = err.get("ctx") or {}
    cause = ctx.get("error")
    if isinstance(cause, _PathError):
        loc += cause.subpath
    if kind == "missing" and loc and isinstance(loc[-1], int):
        loc, kind = loc[:-1], "too_short"  # a fixed-length vector with items missing
    path, tp = _walk(loc)
    message = _message(kind, err, ctx, loc, tp)
    if kind == "union_tag_invalid":
        path = path + ("kind",)
    for opath, text in applied:
        # the override set this value or a block holding it, or the value holds the override
        if path[: len(opath)] == opath or (path and opath[: len(path)] == path):
            message += f" (set by override {text!r})"
            break
    return Issue(_format_path(path), message, _line(lines, path))


def _message(kind: str, err: Any, ctx: Mapping[str, Any], loc: tuple[str | int, ...],
             tp: Any) -> str:
    """What is wrong, in the file's terms; ``loc`` is pydantic's location, ``tp`` the type
    there."""
    given = f", got {_describe(err['input'])}"
    if kind == "extra_forbidden":
        parent = _single(_walk(loc[:-1])[1])
        return "unknown key" + _key_hint(str(loc[-1]), parent)
    if kind == "missing":
        return "required key missing"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        expected = re.findall(r"'([^']*)'", ctx.get("expected_tags", ""))
        if not expected:
            expected = [k for k in map(_kind_of, _union_members(_unwrap(tp))) if k]
        family, known = _KIND_FAMILIES.get(frozenset(expected), ("", tuple(expected)))
        what = f"{family} kind" if family else "kind"
        listing = f"known {what}s: {', '.join(known)}"
        if kind == "union_tag_not_found":
            return f"'kind' missing; {listing}"
        tag = str(ctx.get("tag"))
        return f"unknown {what} {tag!r}{_did_you_mean(tag, known)}; {listing}"
    if kind in ("value_error", "assertion_error"):
        cause = ctx.get("error")
        return cause.message if isinstance(cause, _PathError) else str(cause)
    if kind == "literal_error":
        options = re.findall(r"'([^']*)'", ctx.get("expected", ""))
        value = err["input"]
        hint = _did_you_mean(value, options) if isinstance(value, str) else ""
        return f"expected one of {', '.join(options)}{given}{hint}"
    if kind in ("too_short", "too_long"):
        args = get_args(_single(tp)) if get_origin(_single(tp)) is tuple else ()
        if args and ... not in args:  # a fixed-length vector
            return f"expected exactly {len(args)} numbers{given}"
        if kind == "too_short":
            return f"expected at least {ctx.get('min_length')} item(s){given}"
        return f"expected at most {ctx.get('max_length')} item(s){given}"
    simple = {
        "float_type": "expected a number",
        "int_type": "expected an integer",
        "string_type": "expected a string",
        "bool_type": "expected true or false",
        "tuple_type": "expected a list",
        "list_type": "expected a list",
        "model_type": "expected a mapping of keys",
        "model_attributes_type": "expected a mapping of keys",
        "dict_type": "expected a mapping of keys",
        "finite_number": "expected a finite number",
        "string_pattern_mismatch": f"must match {ctx.get('pattern')}",
    }
    if kind in simple:
        return simple[kind] + given
    bounds = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
              "less_than_equal": "<="}
    if kind in bounds:
        limit = next(iter(ctx.values()))
        return f"must be {bounds[kind]} {limit}{given}"
    return f"{err['msg']}{given}"


def _key_hint(key: str, parent: Any) -> str:
    if not (isinstance(parent, type) and issubclass(parent, BaseModel)):
        return ""
    allowed = list(parent.model_fields)
    close = _did_you_mean(key, allowed)
    if not close:  # the key may belong one level down (``controller.kv`` for ``gains.kv``)
        deeper = [f"{name}.{key}" for name, f in parent.model_fields.items()
                  if _is_model(_unwrap(f.annotation)) and key in _unwrap(f.annotation).model_fields]
        if deeper:
            close = f" (did you mean {deeper[0]!r}?)"
    return f"{close}; allowed keys: {', '.join(allowed)}" if allowed else close


def _did_you_mean(word: str, options: Sequence[str]) -> str:
    by_lower = {o.lower(): o for o in options}
    close = difflib.get_close_matches(word.lower(), list(by_lower), n=1, cutoff=0.6)
    return f" (did you mean {by_lower[close[0]]!r}?)" if close else ""


def _describe(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} item(s)"
    return type(value).__name__


def _format_path(path: Sequence[str | int]) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _line(lines: _Lines, path: tuple[str | int, ...]) -> int | None:
    for n in range(len(path), -1, -1):
        if path[:n] in lines:
            return lines[path[:n]]
    return None


# ------------------------------------------------------------- walking the models along a path
def _unwrap(tp: Any) -> Any:
    while get_origin(tp) is Annotated:
        tp = get_args(tp)[0]
    return tp


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _kind_of(tp: Any) -> str | None:
    f = tp.model_fields.get("kind") if _is_model(tp) else None
    args = get_args(f.annotation) if f is not None else ()
    return args[0] if len(args) == 1 and isinstance(args[0], str) else None


def _union_members(tp: Any) -> tuple[Any, ...]:
    if get_origin(tp) in (Union, types.UnionType):
        return tuple(_unwrap(a) for a in get_args(tp) if a is not type(None))
    return ()


def _step(tp: Any, part: str | int) -> tuple[Any, bool]:
    """The type one key below ``tp``, and whether ``part`` was a union tag (pydantic puts the
    ``kind`` of a tagged union member into its error locations)."""
    tp = _unwrap(tp)
    members = _union_members(tp)
    if members:
        for m in members:
            if isinstance(part, str) and _kind_of(m) == part:
                return m, True
        return (_step(members[0], part) if len(members) == 1 else (None, False))
    if _is_model(tp):
        if part in tp.model_fields:
            return tp.model_fields[part].annotation, False
        if part == _kind_of(tp):
            return tp, True
        return None, False
    args = get_args(tp)
    if get_origin(tp) is tuple and isinstance(part, int):
        if len(args) == 2 and args[1] is ...:
            return args[0], False
        return (args[part] if part < len(args) else None), False
    if get_origin(tp) is list and isinstance(part, int):
        return args[0], False
    return None, False


def _walk(loc: tuple[str | int, ...]) -> tuple[tuple[str | int, ...], Any]:
    """The user-facing key path of a pydantic location (tags removed) and the type there."""
    tp: Any = Scenario
    path: list[str | int] = []
    for part in loc:
        if tp is None:
            path.append(part)
            continue
        tp, was_tag = _step(tp, part)
        if not was_tag:
            path.append(part)
    return tuple(path), tp


def _single(tp: Any) -> Any:
    """``tp`` without ``Annotated`` and, for a one-member union, its member."""
    tp = _unwrap(tp)
    members = _union_members(tp)
    return members[0] if len(members) == 1 else tp


# ------------------------------------------------------------------------------- kind names
def _kinds(union: Any) -> tuple[str, ...]:
    members = get_args(_unwrap(union)) or (_unwrap(union),)
    return tuple(get_args(m.model_fields["kind"].annotation)[0] for m in members)


TRAJECTORY_KINDS: tuple[str, ...] = _kinds(TrajectorySpec)
DISTURBANCE_KINDS: tuple[str, ...] = _kinds(DisturbanceSpec)
CONTROLLER_KINDS: tuple[str, ...] = _kinds(ControllerSpec)
_KIND_FAMILIES = {
    frozenset(TRAJECTORY_KINDS): ("trajectory", TRAJECTORY_KINDS),
    frozenset(DISTURBANCE_KINDS): ("disturbance", DISTURBANCE_KINDS),
    frozenset(CONTROLLER_KINDS): ("controller", CONTROLLER_KINDS),
}
