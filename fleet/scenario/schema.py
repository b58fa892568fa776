"""The scenario schema: strict, typed, validated in full before anything runs.

A scenario is a YAML file (read by :mod:`fleet.scenario.loader`) validated by the models here.
Every mapping rejects unknown keys; numbers are not parsed out of strings; every vector has
exactly its length of finite numbers. Any problem, from a YAML syntax error to an end-effector
start the arm cannot reach, raises :class:`ScenarioError` naming the file, the line when known,
the key path (``robots[0].controller.gains.kv``), what is wrong and, where possible, a
suggestion ("did you mean 'kv'?", the list of known kinds).

Layout (SI units, world frame; see :func:`fleet.scenario.json_schema` for the full schema)::

    name: paper-test1          # required
    duration: 10.0             # s
    time: {physics_dt: 0.001, control_period: 0.001, mode: lockstep, deadline: 1.0,
           actuation_delay: 0}
    metrics: {settle_time: 2.0}
    faults: {policy: zero_torque, on_fault: continue, brake_gain: 2.0}
    zenoh: {mode: peer, listen: [], connect: [], lowlatency: true, tls: null}
    telemetry: {rate: 30.0}   # Hz of wall time
    robots:
      - name: r1
        params: {}             # the simulated plant: its kind's parameters (WMMParams)
        controller: {kind: redundancy_resolution, gains: {...}, model: {}, torque_limits: null}
        task: {ee: {kind: sine, ...}, base: {kind: line, ...}, force: [0.0, 0.0]}
        initial: {phi: null, elbow: positive}
        disturbances: []
    environment: {walls: []}

The blocks that stand for a runtime object (a trajectory, a disturbance, a plan, a payload
shape, a strategy, an obstacle, the walls, pins, friction and gains) are not written here: they
are made from the runtime dataclasses in ``robot/`` and ``payload/`` by
:mod:`fleet.scenario.models`, and the tagged unions from their registries, so a new kind is one
registered class. What stays here is the scenario's own structure (robots, environment, run
settings) and its cross-checks.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Annotated, Any, Literal, TypeAlias, cast

from annotated_types import Ge
from pydantic import (
    ConfigDict,
    Field,
    PrivateAttr,
    SerializeAsAny,
    SerializerFunctionWrapHandler,
    Strict,
    StringConstraints,
    ValidationError,
    ValidationInfo,
    ValidatorFunctionWrapHandler,
    WithJsonSchema,
    create_model,
    field_validator,
    model_serializer,
    model_validator,
)

import robot.kinds  # noqa: F401 - registers every built-in robot kind
import robot.strategies  # noqa: F401 - registers every force-sharing strategy
from fleet.scenario.base import (
    Float,
    Issue,
    Name,
    PathError,
    PositiveFloat,
    ScenarioError,
    Spec,
    Vec2,
)
from fleet.scenario.models import _prefixed, spec_model, tagged_union
from fleet.scenario.placement import Placement
from fleet.scenario.settings import (
    ChannelSpec,
    CommsSpec,
    FaultsSpec,
    MetricsSpec,
    RecordingSpec,
    TelemetrySpec,
    TimeSpec,
    ViewerSpec,
    ZenohSpec,
)
from payload.obstacles import OBSTACLES, Obstacle
from payload.shape import SHAPES, Shape
from payload.world import Friction, PayloadBody, PinJoint
from robot.controller import CONTROLLERS, ControllerKind, Gains
from robot.footprint import Footprint
from robot.kind import KINDS
from robot.model import WMMParams
from robot.plan import TaskPlan
from robot.plant import DISTURBANCES, Disturbance, Wall
from robot.pose_path import POSE_PATHS, PosePath
from robot.sensors import SENSOR_NOISE, Noise
from robot.sharing import STRATEGIES, PayloadBelief, Strategy
from robot.trajectory import TRAJECTORIES, Path

if TYPE_CHECKING:
    from fleet.scenario.setup import Setup

__all__ = [
    "CONTROLLER_KINDS",
    "DISTURBANCE_KINDS",
    "TRAJECTORY_KINDS",
    "Issue",
    "RobotSpec",
    "Scenario",
    "ScenarioError",
]

_Spec = Spec
_PathError = PathError

# ------------------------------------------------------------------- blocks from the runtime
# Made at import from the runtime classes, so a type checker cannot see them: to it, each is
# a model of any shape (Any), which is what it is until a registry is read.
if TYPE_CHECKING:
    TrajectorySpec: TypeAlias = Any
    DisturbanceSpec: TypeAlias = Any
    PlanSpec: TypeAlias = Any
    ShapeSpec: TypeAlias = Any
    StrategySpec: TypeAlias = Any
    ObstacleSpec: TypeAlias = Any
    GainsSpec: TypeAlias = Any
    TaskSpec: TypeAlias = Any
    WallSpec: TypeAlias = Any
    PinSpec: TypeAlias = Any
    FrictionSpec: TypeAlias = Any
    FootprintSpec: TypeAlias = Any
    NoiseSpec: TypeAlias = Any
    PlacementSpec: TypeAlias = Any
else:
    TrajectorySpec = tagged_union(TRAJECTORIES, Path, "trajectory", "Path")
    DisturbanceSpec = tagged_union(DISTURBANCES, Disturbance, "disturbance", "Disturbance")
    PlanSpec = tagged_union(POSE_PATHS, PosePath, "plan", "Plan")
    ShapeSpec = tagged_union(SHAPES, Shape, "payload shape", "Shape")
    StrategySpec = tagged_union(STRATEGIES, Strategy, "strategy", "Strategy")
    ObstacleSpec = tagged_union(OBSTACLES, Obstacle, "obstacle", "Obstacle")
    NoiseSpec = tagged_union(SENSOR_NOISE, Noise, "sensor noise", "Noise")
    GainsSpec = spec_model(Gains)
    TaskSpec = spec_model(TaskPlan, name="TaskSpec")
    WallSpec = spec_model(Wall)
    PinSpec = spec_model(PinJoint, name="PinSpec")
    FrictionSpec = spec_model(Friction, name="FrictionSpec")
    FootprintSpec = spec_model(Footprint, name="FootprintSpec")
    PlacementSpec = spec_model(Placement, name="PlacementSpec")
_EQUAL_SHARE = StrategySpec.member("equal_share")
TRAJECTORY_KINDS: tuple[str, ...] = tuple(k for k, _ in TRAJECTORIES.items())
DISTURBANCE_KINDS: tuple[str, ...] = tuple(k for k, _ in DISTURBANCES.items())


def _overrides_model(cls: type, names: Sequence[str], name: str, doc: str) -> type[Spec]:
    """A block of optional changes to some fields of ``cls`` (null or left out: as it is),
    with their descriptions and bounds; it serializes only what it gives."""
    from fleet.scenario.models import schema_type

    hints = __import__("typing").get_type_hints(cls)
    fields = {f.name: (schema_type(hints[f.name], f.metadata) | None,
                       Field(None, description=f.metadata.get("doc", "")))
              for f in dataclasses.fields(cls) if f.name in names}
    return create_model(name, __base__=_Overrides, __doc__=doc, **fields)  # type: ignore[call-overload]


def _drop_defaults_from_schema(schema: dict[str, Any]) -> None:
    # An override left out means "as it is"; do not advertise ``null`` as a value.
    for prop in schema.get("properties", {}).values():
        prop.pop("default", None)


class _Overrides(Spec):
    model_config = ConfigDict(json_schema_extra=_drop_defaults_from_schema)

    @model_serializer(mode="wrap")
    def _only_given(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return {k: v for k, v in handler(self).items() if v is not None}

    def changes(self) -> dict[str, Any]:
        """The overridden values only."""
        return {k: v for k, v in self.__dict__.items() if v is not None}


BeliefSpec = _overrides_model(
    PayloadBelief, ("mass", "inertia", "com", "mu"), "BeliefSpec",
    "What the robots believe of the payload where it differs from the truth (null: exact).")
if TYPE_CHECKING:
    RobotBeliefSpec: TypeAlias = Any
else:
    RobotBeliefSpec = create_model(
        "RobotBeliefSpec", __base__=BeliefSpec,
        __doc__="What this robot alone believes of the payload, over payload.belief (null: as "
        "payload.belief says, else the truth).",
        anchor=(Vec2 | None, Field(None, description="Where this robot believes its own anchor is "
                                   "(m, payload frame); null: robots[i].anchor_belief, else the "
                                   "anchor. The other robots go by anchor_belief.")))


# ------------------------------------------------------------------------------ WMM parameters
_PARAM_FIELDS = tuple(f.name for f in dataclasses.fields(WMMParams))


def _param_doc(name: str) -> str:
    f = WMMParams.__dataclass_fields__[name]
    return str(f.metadata.get("doc", "See robot.model.WMMParams."))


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


class _ParamOverridesBase(_Overrides, _ParamsBase):
    pass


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
_CONTROLLER_KEYS = {
    "gains": (GainsSpec, Field(default_factory=GainsSpec, description="Controller gains.")),
    "model": (ParamOverrides, Field(
        default_factory=ParamOverrides,
        description="The controller's belief: WMMParams changes on top of the plant's params "
        "({} = the exact plant model).")),
    "torque_limits": (tuple[PositiveFloat, PositiveFloat, PositiveFloat, PositiveFloat] | None,
                      Field(None, description="Motor torque limits [tau_R, tau_L, tau_1, tau_2] "
                            "(N m); null: no limits.")),
}
if TYPE_CHECKING:
    ControllerSpec: TypeAlias = Any
else:
    ControllerSpec = tagged_union(CONTROLLERS, ControllerKind, "controller", "Controller",
                                  extra=_CONTROLLER_KEYS, default="redundancy_resolution")
"""A robot's controller, tagged by ``kind`` (default ``redundancy_resolution``); every kind
has ``gains``, ``model`` and ``torque_limits`` besides its own parameters."""

_DEFAULT_CONTROLLER = "redundancy_resolution"
CONTROLLER_KINDS: tuple[str, ...] = tuple(k for k, _ in CONTROLLERS.items())


def _default_controller() -> Any:
    return ControllerSpec.member(_DEFAULT_CONTROLLER)()


# --------------------------------------------------------------------------- payload transport
Pose3 = tuple[Float, Float, Float]

class PayloadSensorsSpec(_Spec):
    """The common payload measurement: the centre of mass's pose and twist, measured every
    control tick with the noise models given (payload_noise), for every robot or for one that
    relays it to the others over comms."""

    to: Name = Field("all", description="all: every robot measures it (the same measurement); "
                     "a robot's name: only that robot, which relays it in its messages over "
                     "comms (the others get it as the network delivers it).")
    noise: tuple[NoiseSpec, ...] = Field(
        (), description="Its errors, applied in order (payload_noise); []: the truth.")


if TYPE_CHECKING:
    PayloadSpec: TypeAlias = Any
else:
    PayloadSpec = spec_model(PayloadBody, name="PayloadSpec", extra={
        "sensors": (PayloadSensorsSpec | None, Field(
            None, description="The common payload measurement (pose and twist) the robots "
            "get; null: none.")),
        "friction": (FrictionSpec, Field(default_factory=FrictionSpec,
                                         description="Floor friction.")),
        "belief": (BeliefSpec, Field(default_factory=BeliefSpec,
                                     description="The robots' nominal payload, if not the "
                                     "truth.")),
    })
PayloadSpec.__doc__ = "The rigid payload the robots carry (a pymunk body in the floor plane)."


# ------------------------------------------------------------------------------------ robots
class InitialSpec(_Spec):
    """Initial configuration; the arm angles follow from the end-effector start by inverse
    kinematics."""

    phi: Float | None = Field(None, description="Base heading (rad) at t = 0; null: the heading "
                              "of the base path at t = 0.")
    elbow: Literal["positive", "negative"] = Field(
        "positive", description="Sign of theta_2 - theta_1 (wrapped into (-pi, pi]).")


_SLOT_SCHEMA = {"anyOf": [
    {"type": "array", "prefixItems": [{"type": "number"}] * 3, "minItems": 3, "maxItems": 3},
    {"const": "auto"}, {"type": "null"}]}


DEFAULT_KIND = "wmm"  # a robot block without kind: the paper's WMM


def kind_params_model(kind: str) -> type[Spec]:
    """The model of the ``params`` block of a robot of ``kind``: :data:`PlantParams` for the
    WMM, else the strict model of its kind's ``params_class``
    (:func:`fleet.scenario.models.spec_model`: its fields' docs and defaults, unknown keys
    refused, its ``__post_init__`` checks naming the key), named as that class."""
    if kind == DEFAULT_KIND:
        return cast(type[Spec], PlantParams)
    return spec_model(KINDS[kind].params_class)


_OLD_RESOLVED = PlantParams().model_dump(mode="json")  # the WMM's defaults, written in full


def params_tag(kind: str) -> str:
    """The tag in front of the error locations of a ``kind`` robot's ``params`` (no key can
    be it): what the loader's messages step into that kind's model with."""
    return f"kind={kind}"


def params_models() -> tuple[type[Spec], ...]:
    """The ``params`` model of every wired robot kind registered now (the JSON Schema's)."""
    return tuple(kind_params_model(k) for k, cls in KINDS.items() if cls.wired)


def _kind_enum(schema: dict[str, Any]) -> None:
    """The JSON Schema of a robot's ``kind``: the kinds registered when it is made (a
    plugin's included)."""
    schema["enum"] = list(KINDS.names())


class RobotSpec(_Spec):
    """One wheeled mobile manipulator: its plant, controller, task and start."""

    name: Name = Field(description="Unique robot name.")
    kind: str = Field(DEFAULT_KIND, description="The robot's kind, one registered in "
                      "robot.kind.KINDS (wmm: the paper's differential-drive WMM; the others "
                      "docs/robot-kinds.md lists, and a plugin's). params are its kind's "
                      "parameters; controller.model and torque_limits are the WMM's: another "
                      "kind's controller believes its plant's params, on a slot given (the "
                      "pose of its base's reference point).",
                      json_schema_extra=lambda s: _kind_enum(s))
    params: SerializeAsAny[PlantParams] = Field(
        default_factory=PlantParams, validate_default=True,  # the default: the kind's
        description="The simulated plant: the parameters of the robot's kind (WMMParams fields "
        "for the WMM, OmniParams for an omni robot, ...; {} = the kind's defaults).",
    )
    controller: ControllerSpec = Field(
        default_factory=_default_controller, description="The robot's controller."
    )
    task: TaskSpec | None = Field(None, description="Desired paths and force (single-robot "
                                  "tasks; with a payload the plan sets them).")
    slot: Annotated[Pose3 | None, WithJsonSchema(_SLOT_SCHEMA)] = Field(
        None, description="With a payload: the axle-midpoint pose [x, y, heading] (m, m, rad) "
        "in the payload frame; auto or left out: placed by the placement block (the resolved "
        "scenario gives the slot it chose).")
    placement: PlacementSpec = Field(default_factory=PlacementSpec,
                                     description="How slot: auto places the base.")
    anchor: Vec2 | None = Field(None, description="With a payload: the grasp point [x, y] (m) "
                                "in the payload frame.")
    anchor_belief: Vec2 | None = Field(
        None, description="Where the robot believes its anchor is, if not where it is (a grasp "
        "error; m, payload frame).")
    belief: RobotBeliefSpec = Field(default_factory=RobotBeliefSpec,
                                    description="With a payload: what this robot alone "
                                    "believes of it, where not payload.belief.")
    pin: PinSpec = Field(default_factory=PinSpec, description="With a payload: the pin joint.")
    strategy: StrategySpec = Field(default_factory=_EQUAL_SHARE,
                                   description="With a payload: the force-sharing strategy.")
    footprint: FootprintSpec = Field(default_factory=FootprintSpec,
                                     description="The base outline for collision checks "
                                     "(another kind than the WMM: its params' outline unless "
                                     "given).")
    initial: InitialSpec = Field(default_factory=InitialSpec, description="Initial configuration.")
    disturbances: tuple[DisturbanceSpec, ...] = Field(
        (), description="Unmeasured forces on the end-effector."
    )
    sensors: tuple[NoiseSpec, ...] = Field(
        (), description="The errors of the robot's sensors, applied in order ([]: it reads the "
        "truth).")

    @field_validator("slot", mode="before")
    @classmethod
    def _auto_slot(cls, v: Any) -> Any:
        # auto is the same as no slot: the setup places the base (fleet.scenario.placement)
        if isinstance(v, str):
            if v == "auto":
                return None
            raise ValueError(f"expected [x, y, heading] or auto, got the string {v!r}")
        return v

    @field_validator("params", mode="wrap")
    @classmethod
    def _kind_params(cls, v: Any, handler: ValidatorFunctionWrapHandler,
                     info: ValidationInfo) -> Any:
        # validated against the robot's kind's parameters (kind is validated before params);
        # a kind that failed is its own error, and its params are not checked as another's
        if "kind" not in info.data:
            return v
        kind = info.data["kind"]
        if kind == DEFAULT_KIND:
            return handler(v)
        model = kind_params_model(kind)
        if isinstance(v, model):
            return v
        if (isinstance(v, _PlantParamsBase) and v == PlantParams()) or (
                isinstance(v, Mapping) and dict(v) == _OLD_RESOLVED):
            # the field's default, or what a resolved scenario (a recording's) wrote for a
            # robot of another kind before its params were its kind's: the kind's defaults
            v = {}
        try:
            return model.model_validate(v)
        except ValidationError as e:  # tagged, so that the error names the kind's keys
            raise _prefixed(e, params_tag(kind)) from None

    def plant_params(self) -> WMMParams:
        """Parameters of the simulated plant (a WMM's; :meth:`kind_params`: any kind's)."""
        if self.kind != DEFAULT_KIND:
            raise TypeError(f"robot {self.name} is of kind {self.kind}: its parameters are "
                            "kind_params()")
        return self.params.to_wmm()

    def kind_params(self) -> Any:
        """Parameters of the simulated plant, an instance of the robot kind's
        ``params_class`` (WMMParams for the WMM)."""
        if self.kind == DEFAULT_KIND:
            return self.params.to_wmm()
        return self.params.build()  # type: ignore[attr-defined]

    def model_params(self) -> WMMParams:
        """The controller's model: the plant's parameters with ``controller.model`` on top."""
        return self.plant_params().with_(**self.controller.model.changes())

    def initial_heading(self) -> float:
        """Base heading phi0 (rad) at t = 0: ``initial.phi``, else the base path's heading."""
        if self.initial.phi is not None:
            return self.initial.phi
        if self.task is None:
            raise ValueError("a robot of a transport scenario takes its heading from its slot")
        return self.task.build().base.unicycle(0.0).phi

    def initial_mount(self) -> tuple[float, float]:
        """Arm mount P_a (m) at t = 0: ``d + L_a`` ahead of the base path's start."""
        p, phi = self.plant_params(), self.initial_heading()
        assert self.task is not None, "a robot with its own task"
        ax, ay = self.task.build().base.sample(0.0)[0]
        return (ax + (p.d + p.L_a) * math.cos(phi), ay + (p.d + p.L_a) * math.sin(phi))

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, v: str) -> str:
        if v not in KINDS:
            raise ValueError(KINDS.unknown_message(v))
        if not KINDS[v].wired:
            raise ValueError(f"robot kind {v!r} cannot run in a scenario yet (its wiring is "
                             "not done: docs/robot-kinds.md)")
        return v

    @model_validator(mode="after")
    def _check(self) -> RobotSpec:
        if self.kind != DEFAULT_KIND:
            self._check_kind()
            self._kind_footprint()
            return self
        try:
            _wmm_params(self.controller.model.changes(), self.plant_params())
        except ValueError as e:
            raise _PathError(("controller", "model"), str(e)) from None
        if self.task is not None:
            self._check_reach()
        return self

    def _kind_footprint(self) -> None:
        """A robot of another kind with no footprint of its own: its kind's outline from its
        params (:meth:`robot.kind.RobotKind.footprint_size`), the one it is drawn with, so
        that it collides as it looks; written into the resolved scenario like any key."""
        if "footprint" in self.model_fields_set:
            return
        size = KINDS[self.kind].footprint_size(self.kind_params())
        if size is not None:  # (the model is frozen: set as its validation's own result)
            object.__setattr__(self, "footprint", FootprintSpec(length=size[0], width=size[1]))
            self.__pydantic_fields_set__.add("footprint")

    def _check_kind(self) -> None:
        """A robot of another kind than the WMM: the WMM's own keys left at their defaults
        (they would mean nothing to it), a transport's slot given (the placement searches with
        the WMM's geometry). Its params are its kind's (:meth:`_kind_params`)."""
        if self.controller.model.changes():
            raise _PathError(("controller", "model"), f"the WMM's parameters, not a "
                             f"{self.kind} robot's: leave controller.model out")
        if self.controller.torque_limits is not None:
            raise _PathError(("controller", "torque_limits"), f"the WMM's four motors; a "
                             f"{self.kind} robot has {KINDS[self.kind].n_u}: leave it out")
        if self.task is not None:
            raise _PathError(("task",), f"a {self.kind} robot runs in a transport only (a "
                             "payload, its slot given)")

    def _check_reach(self) -> None:
        lo, hi = self.plant_params().reach
        px, py = self.initial_mount()
        assert self.task is not None, "a robot with its own task"
        ex, ey = self.task.build().ee.sample(0.0)[0]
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
class EnvironmentSpec(_Spec):
    """What the robots meet in the world."""

    walls: tuple[WallSpec, ...] = Field(
        (), description="Compliant walls acting on end-effectors.")
    obstacles: tuple[ObstacleSpec, ...] = Field(
        (), description="Static obstacles the payload collides with and the robots' bases must "
        "not touch.")

    @field_validator("walls")
    @classmethod
    def _unique(cls, walls: tuple[Any, ...]) -> tuple[Any, ...]:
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


class Scenario(_Spec):
    """A complete scenario file: what to simulate, for how long, and how to score it."""

    model_config = ConfigDict(title="fleet scenario")
    _setup: Any = PrivateAttr(default=None)

    name: Annotated[str, Strict(), StringConstraints(pattern=r"^[A-Za-z0-9_.-]+$")] = Field(
        description="Scenario name ([A-Za-z0-9_.-]+)."
    )
    description: Annotated[str, Strict()] = Field("", description="Free text.")
    plugins: tuple[Annotated[str, Strict(), StringConstraints(min_length=1)], ...] = Field(
        (), description="The user's own kinds (strategies, controllers, sensor noise models, "
        "payload shapes, plans...): Python files, relative to the scenario file that names "
        "them, or importable module names (see docs/plugins.md); extends merges the lists. "
        "The resolved scenario gives each file's absolute path.")
    duration: PositiveFloat = Field(10.0, description="Simulated time (s).")
    seed: Annotated[int, Strict(), Ge(0)] = Field(0, description="Random seed (integer >= 0).")
    time: TimeSpec = Field(default_factory=TimeSpec, description="Time stepping.")
    metrics: MetricsSpec = Field(default_factory=MetricsSpec, description="Scoring.")
    faults: FaultsSpec = Field(default_factory=FaultsSpec,
                               description="What happens to a robot whose controller fails.")
    channel: ChannelSpec = Field(default_factory=ChannelSpec, description="Latency, jitter "
                                 "and loss between the world and the controllers.")
    comms: CommsSpec | None = Field(
        None, description="The network between the robots, for strategies that send messages "
        "(null: the robots cannot talk).")
    zenoh: ZenohSpec = Field(default_factory=ZenohSpec,
                             description="Zenoh endpoints of the distributed modes.")
    telemetry: TelemetrySpec = Field(default_factory=TelemetrySpec,
                                     description="The live telemetry stream.")
    viewer: ViewerSpec = Field(default_factory=ViewerSpec, description="The live browser view.")
    recording: RecordingSpec = Field(default_factory=RecordingSpec,
                                     description="The run's recording file.")
    robots: tuple[RobotSpec, ...] = Field(
        (), description="The robots (unique names); none only with a payload (a passive one, "
        "sliding from its initial_velocity)."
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
        from fleet.scenario.limits import check_limits

        if self.metrics.settle_time >= self.duration:
            raise _PathError(
                ("metrics", "settle_time"),
                f"must be < duration ({self.duration!r} s), got {self.metrics.settle_time!r}"
                f" (a shorter run needs an earlier settled window: e.g. --set "
                f"metrics.settle_time={self.duration / 2:g})",
            )
        if self.time.physics_dt > self.duration:
            raise _PathError(
                ("time", "physics_dt"),
                f"must be <= duration ({self.duration!r} s), got {self.time.physics_dt!r}",
            )
        check_limits(self)
        if self.faults.policy == "brake":
            for r in self.robots:
                if r.kind != DEFAULT_KIND:
                    raise _PathError(("faults", "policy"), f"brake acts on the WMM's motors; "
                                     f"robot {r.name} is of kind {r.kind} (zero_torque or "
                                     "hold_last)")
        _check_comms(self)
        _check_transport(self)
        return self

    @property
    def setup(self) -> Setup:
        """The scenario compiled into its runtime objects (:mod:`fleet.scenario.setup`), once."""
        if self._setup is None:
            from fleet.scenario.setup import compile_setup

            self._setup = compile_setup(self)
        return self._setup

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
        meaning is relative to ``params``. A transport's ``slot: auto`` is written as the slot
        the setup placed, so that the resolved scenario reloads to the same setup."""
        out = self.model_dump(mode="json")
        for data in out["robots"]:  # the default kind is not written: resolved files unchanged
            if data.get("kind") == DEFAULT_KIND:
                del data["kind"]
        if self.payload is not None:
            for r, data in zip(self.setup.robots, out["robots"], strict=True):
                if data["slot"] is None:
                    data["slot"] = list(r.context.slot)  # type: ignore[union-attr]
        return out


# ------------------------------------------------------------------------------- comms checks
def _check_comms(sc: Scenario) -> None:
    """Robot names in the comms block and payload.sensors are the scenario's; every noise model
    acts where it can (a robot's on its own sensors, payload_noise on the payload's)."""
    names = [r.name for r in sc.robots]
    c = sc.comms
    if c is not None:
        for i, edge in enumerate(c.edges):
            for j, who in enumerate(edge):
                if who not in names:
                    raise _PathError(("comms", "edges", i, j), f"no robot {who!r} (robots: "
                                     f"{', '.join(names)})")
            if edge[0] == edge[1]:
                raise _PathError(("comms", "edges", i), "a robot does not talk to itself")
        for i, link in enumerate(c.links):
            for j, who in enumerate(link.link):
                if who not in names:
                    raise _PathError(("comms", "links", i, "link", j), f"no robot {who!r} "
                                     f"(robots: {', '.join(names)})")
        if c.k_nearest is not None and names and c.k_nearest >= len(names):
            raise _PathError(("comms", "k_nearest"), f"must be below the number of robots "
                             f"({len(names)}), got {c.k_nearest}")
    for i, r in enumerate(sc.robots):
        for j, n in enumerate(r.sensors):
            if type(n.build()).part == "payload":
                raise _PathError(("robots", i, "sensors", j), f"{n.kind} is the payload "
                                 "measurement's noise: give it in payload.sensors.noise")
    ps = sc.payload.sensors if sc.payload is not None else None
    if ps is not None:
        if ps.to != "all" and ps.to not in names:
            raise _PathError(("payload", "sensors", "to"), f"all or a robot's name, got "
                             f"{ps.to!r} (robots: {', '.join(names)})")
        if ps.to != "all" and c is None:
            raise _PathError(("payload", "sensors", "to"), f"{ps.to} relays the measurement "
                             "over comms: the scenario needs a comms block")
        for j, n in enumerate(ps.noise):
            if type(n.build()).part != "payload":
                raise _PathError(("payload", "sensors", "noise", j), f"{n.kind} acts on a "
                                 "robot's own sensors; the payload's noise is payload_noise")


# --------------------------------------------------------------------------- transport checks
def _check_transport(sc: Scenario) -> None:
    """Cross-checks of a transport scenario: every robot on a slot with an anchor it can reach,
    no task of its own, bases clear of each other and of obstacles, gains the pins allow."""
    if sc.payload is None:
        if sc.plan is not None:
            raise _PathError(("plan",), "a plan needs a payload (add a payload block)")
        if not sc.robots:
            raise _PathError(("robots",), "at least one robot is needed without a payload")
        for i, r in enumerate(sc.robots):
            if r.task is None:
                raise _PathError(("robots", i, "task"), "required when there is no payload")
            for key in ("slot", "anchor", "anchor_belief"):
                if getattr(r, key) is not None:
                    raise _PathError(("robots", i, key), "only meaningful with a payload")
            if r.belief.changes():
                raise _PathError(("robots", i, "belief"), "only meaningful with a payload")
        return
    if sc.plan is None:
        raise _PathError(("plan",), "required with a payload: the desired payload trajectory")
    for i, r in enumerate(sc.robots):
        if r.task is not None:
            raise _PathError(("robots", i, "task"), "with a payload the plan sets every robot's "
                             "task; remove it and give slot and anchor")
        if r.anchor is None:
            raise _PathError(("robots", i, "anchor"), "required with a payload")
    from fleet.scenario.assembly import AssemblyError, check_assembly

    try:
        check_assembly(sc, sc.setup)
    except AssemblyError as e:
        raise _PathError(e.path, e.message) from None


