"""The setup: a scenario compiled once into the runtime objects every part of a run uses.

Validation, the world, the controller nodes, the live view and the report all take the
:class:`Setup` of a scenario (``scenario.setup``) instead of re-deriving plans, strategies,
shapes and initial states from the scenario's blocks. It is computed once per process (a
scenario's validation builds it for a transport, to check the assembly) and is read-only:
what changes during a run (a payload world, a strategy with state) is made from it afresh by
whoever runs it (:meth:`Setup.payload_world`, :meth:`RobotSetup.strategy_for`).

:meth:`Setup.view` is what a viewer or a report needs to draw the run (outlines, plan paths),
as plain data; it goes into the recording's metadata, so a recording says how to draw itself.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from fleet.scenario.placement import PlacementError, place, plan_heading
from payload.obstacles import Obstacle
from payload.world import Friction, PayloadBody, PayloadWorld, PinJoint
from robot.comms import neighbour_graph
from robot.controller import Controller, ControllerKind, Gains, RedundancyResolution
from robot.floor import SupportError
from robot.footprint import Footprint
from robot.ik import UnreachableError, initial_q
from robot.kind import KINDS, RobotKind
from robot.plan import TaskPlan
from robot.plant import Disturbance, Plant, Wall
from robot.pose_path import PosePath
from robot.registry import user_frame
from robot.sensors import Noise
from robot.sharing import PayloadBelief, SharingContext, Strategy

if TYPE_CHECKING:
    from fleet.scenario.schema import RobotSpec, Scenario

__all__ = ["AssemblyError", "RobotSetup", "Setup", "compile_setup", "on_body"]

Vec = tuple[float, float]
VIEW_PATH_POINTS = 200  # samples of each planned path in the view data


class AssemblyError(ValueError):
    """A scenario that cannot be assembled; ``path`` is the scenario key."""

    def __init__(self, path: tuple[str | int, ...], message: str) -> None:
        self.path = path
        self.message = message
        super().__init__(message)


def on_body(pose: Sequence[float], p: Sequence[float]) -> Vec:
    """World position of the body-frame point ``p`` for the body pose ``(x, y, theta)``."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return (pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1])


@dataclass(frozen=True)
class RobotSetup:
    """One robot, compiled: its plant (``params``) and the controller's model of it
    (``model``), the gains its controller runs with (after its strategy's changes), its start
    ``q0`` (7), and either its own ``task`` or, in a transport, its ``strategy`` (unbound) and
    what it knows (``context``), its true ``pin`` (with the true anchor); ``law``: its
    controller kind, which makes its controller. ``kind``: its robot kind
    (:data:`robot.kind.KINDS`); a robot of another kind than the WMM has its kind's
    parameters, plant and controller (``law`` and the WMM's keys do not apply to it)."""

    index: int
    name: str
    params: Any  # WMMParams for the WMM, its kind's params_class otherwise
    model: Any
    gains: Gains
    torque_limits: tuple[float, float, float, float] | None
    q0: tuple[float, ...]
    footprint: Footprint
    disturbances: tuple[Disturbance, ...]
    sensors: tuple[Noise, ...]
    task: TaskPlan | None = None
    strategy: Strategy | None = None
    context: SharingContext | None = None
    pin: PinJoint | None = None
    law: ControllerKind = RedundancyResolution()
    kind: str = "wmm"

    @property
    def robot_kind(self) -> type[RobotKind]:
        """This robot's :class:`robot.kind.RobotKind`."""
        return KINDS[self.kind]

    def plant(self, walls: Sequence[Wall]) -> Plant:
        """A fresh simulated plant of this robot (of its kind's)."""
        if self.kind != "wmm":
            return self.robot_kind.plant(self.params, walls, self.disturbances)
        return Plant(self.params, walls, self.disturbances)

    def controller(self) -> Controller:
        """A fresh controller of the robot's controller kind (``law``) with its model, gains
        and limits; a robot of another kind than the WMM gets its kind's controller."""
        if self.kind != "wmm":
            return self.robot_kind.controller(self.model, self.gains, self.torque_limits)
        return self.law.make(self.model, self.gains, self.torque_limits)

    def strategy_for(self) -> Strategy:
        """This robot's strategy, bound to what it knows (a new one each call: it may keep
        state)."""
        assert self.strategy is not None and self.context is not None, "not a transport"
        return self.strategy.bind(self.context)


@dataclass(frozen=True)
class Setup:
    """A scenario compiled once (see the module docstring). ``plan``, ``payload``, ``friction``,
    ``belief`` (the shared one, ``payload.belief`` over the truth; each robot's own is in its
    context) and ``pose0`` are None without a payload."""

    robots: tuple[RobotSetup, ...]
    walls: tuple[Wall, ...]
    obstacles: tuple[Obstacle, ...]
    duration: float
    plan: PosePath | None = None
    payload: PayloadBody | None = None
    friction: Friction | None = None
    belief: PayloadBelief | None = None
    graph: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    """With a comms block: each robot's out-neighbours (who hears it), robot order."""
    pose0: tuple[float, float, float] | None = None

    @property
    def transport(self) -> bool:
        return self.payload is not None

    @property
    def names(self) -> list[str]:
        return [r.name for r in self.robots]

    def payload_world(self) -> PayloadWorld:
        """A fresh pymunk payload world with one pin per robot, at the plan's start pose."""
        assert self.payload is not None and self.pose0 is not None, "no payload"
        pins = [r.pin for r in self.robots if r.pin is not None]
        return PayloadWorld(self.payload, self.pose0, pins,
                            self.friction if self.friction is not None else Friction(),
                            self.obstacles)

    def payload_outline(self) -> tuple[Vec, ...]:
        """The payload's outline in its own frame (m)."""
        assert self.payload is not None, "no payload"
        return self.payload.shape.outline()

    def planned(self, t: float) -> tuple[list[Vec], list[Vec], tuple[float, float, float] | None]:
        """Every robot's desired end-effector and axle positions at ``t`` (s), and the
        payload's planned pose (None without a payload)."""
        if self.plan is not None:
            pose = self.plan.sample(t)[0]
            ee = [on_body(pose, r.pin.anchor) for r in self.robots]  # type: ignore[union-attr]
            axle = [on_body(pose, r.context.slot[:2]) for r in self.robots]  # type: ignore[union-attr]
            return ee, axle, pose
        ee = [r.task.ee.sample(t)[0] for r in self.robots]  # type: ignore[union-attr]
        axle = [r.task.base.sample(t)[0] for r in self.robots]  # type: ignore[union-attr]
        return ee, axle, None

    def view(self, points: int = VIEW_PATH_POINTS) -> dict[str, Any]:
        """What a view or a report draws, as plain data (m, world frame unless said): the
        payload's outline in its own frame (a compound's convex hull), the outlines of its
        convex pieces (``outlines``; their union is the payload), whether it is round, its
        ``mass`` (kg) and ``inertia`` (kg m^2, about its centre of mass), what
        each robot believes of the payload (``beliefs``: mass, inertia, com, mu, anchor,
        resolved), the obstacles' outlines,
        every robot's planned end-effector and axle paths and the payload's planned path, each
        sampled at ``points`` times over the run, and the internal-force setpoints the
        strategies declare (``setpoints``: per group of robots, at those times; [] if none);
        with a payload also its true ``com`` (payload frame) and every robot's true anchor
        (``anchors``), the names of what each robot's strategy estimates (``estimates``, for
        the robots whose strategy does) and, with comms, who hears whom (``comms.graph``: each
        robot's out-neighbours)."""
        ts = np.linspace(0.0, self.duration, points)
        samples = [self.planned(float(t)) for t in ts]
        out: dict[str, Any] = {
            "obstacles": [{"name": o.name, "outline": [list(p) for p in o.outline()]}
                          for o in self.obstacles],
            "plans": {r.name: {"ee": [list(s[0][i]) for s in samples],
                               "axle": [list(s[1][i]) for s in samples]}
                      for i, r in enumerate(self.robots)},
            "t": ts.tolist(),
        }
        if self.payload is not None:
            shape = self.payload.shape
            out["payload"] = {"outline": [list(p) for p in self.payload_outline()],
                              "outlines": [[list(p) for p in piece] for piece in shape.outlines()],
                              "round": shape.round,
                              "mass": self.payload.mass, "inertia": self.payload.moment(),
                              "path": [list(s[2]) for s in samples]}  # type: ignore[arg-type]
            out["beliefs"] = {r.name: r.context.resolved()  # type: ignore[union-attr]
                              for r in self.robots}
            out["setpoints"] = [{"robots": names, "internal": y.tolist()}
                                for names, y in self.setpoints(ts)]
            out["payload"]["com"] = list(map(float, self.payload.center_of_mass()))
            out["anchors"] = {r.name: list(r.pin.anchor) for r in self.robots
                              if r.pin is not None}
            estimates = {r.name: list(r.strategy.estimates) for r in self.robots
                         if r.strategy is not None and r.strategy.estimates}
            if estimates:
                out["estimates"] = estimates
                out["own_estimates"] = {r.name: list(r.strategy.own_estimates)
                                        for r in self.robots if r.strategy is not None
                                        and r.strategy.own_estimates}
            if self.graph:
                out["comms"] = {"graph": {n: list(v) for n, v in self.graph.items()}}
        return out

    def setpoints(self, t: np.ndarray) -> list[tuple[list[str], np.ndarray]]:
        """The internal-force setpoints (N) the robots' strategies declare over the times
        ``t`` (s; :meth:`robot.sharing.Strategy.internal_setpoint`, a plugin's too): one curve
        per group of robots that command the same, with their names; none for strategies that
        command no squeeze."""
        curves: dict[bytes, tuple[list[str], np.ndarray]] = {}
        for r in self.robots:
            if r.strategy is None or r.strategy.internal_setpoint(0.0) is None:
                continue
            y = np.array([r.strategy.internal_setpoint(float(x)) for x in t], dtype=float)
            curves.setdefault(y.tobytes(), ([], y))[0].append(r.name)
        return list(curves.values())


# -------------------------------------------------------------------------------- compiling
def _robot_task_start(r: RobotSpec, task: TaskPlan) -> tuple[float, ...]:
    """At rest, axle midpoint on the base path's start, end-effector on its path's start."""
    params = r.plant_params()
    axle = task.base.sample(0.0)[0]
    phi = r.initial.phi
    if phi is None:
        phi = task.base.unicycle(0.0).phi
    elbow = 1 if r.initial.elbow == "positive" else -1
    return tuple(float(x) for x in initial_q(params, axle, float(phi), task.ee.sample(0.0)[0],
                                             elbow))


def _robot_slot_start(r: RobotSpec, i: int, pose: tuple[float, float, float],
                      slot: tuple[float, float, float]) -> tuple[float, ...]:
    """At rest, axle midpoint on its ``slot`` of the payload's start pose, end-effector on its
    (true) anchor."""
    assert r.anchor is not None  # checked by the schema
    axle = on_body(pose, slot[:2])
    phi = r.initial.phi if r.initial.phi is not None else pose[2] + slot[2]
    anchor = on_body(pose, r.anchor)
    elbow = 1 if r.initial.elbow == "positive" else -1
    try:
        if r.kind != "wmm":  # its kind's reference point (the WMM's axle midpoint) on the slot
            q = KINDS[r.kind].rest_state(r.kind_params(), (axle[0], axle[1], phi), anchor, elbow)
        else:
            q = initial_q(r.plant_params(), axle, phi, anchor, elbow)
    except UnreachableError as e:
        raise AssemblyError(("robots", i, "anchor"), f"out of reach from slot {tuple(slot)}: "
                            f"{e}") from None
    return tuple(float(x) for x in q)


def _slots(sc: Scenario, plan: PosePath, pose0: tuple[float, float, float],
           outline: Sequence[Vec], obstacles: Sequence[Obstacle]
           ) -> tuple[list[tuple[float, float, float]], list[tuple[float, ...]]]:
    """Every robot's slot and start ``q0``: the given slots first, then each ``slot: auto``
    in order, placed clear of the bases placed before it (:mod:`fleet.scenario.placement`)."""
    n = len(sc.robots)
    slots: list[Any] = [None if r.slot is None else tuple(map(float, r.slot))
                        for r in sc.robots]
    q0: list[Any] = [None] * n
    for i, r in enumerate(sc.robots):
        if slots[i] is not None:
            q0[i] = _robot_slot_start(r, i, pose0, slots[i])
    for i, r in enumerate(sc.robots):
        if slots[i] is not None:
            continue
        if r.kind != "wmm":
            raise AssemblyError(("robots", i, "slot"), f"a {r.kind} robot's slot must be "
                                "given (slot: auto places a WMM)")
        pl = r.placement.build()
        heading = pl.heading
        if heading is None:
            heading = (r.initial.phi - pose0[2] if r.initial.phi is not None
                       else plan_heading(plan))
        bases = [(sc.robots[j].name, sc.robots[j].footprint.build().vertices(q0[j]))
                 for j in range(n) if q0[j] is not None]
        try:
            slots[i] = place(pl, r.plant_params(), r.footprint.build(),
                             tuple(map(float, r.anchor)),  # type: ignore[arg-type]
                             float(heading), pose0, outline, bases, obstacles, r.initial.phi)
        except PlacementError as e:
            path = ("robots", i, "placement", e.key) if e.key else ("robots", i, "slot")
            raise AssemblyError(path, str(e)) from None
        q0[i] = _robot_slot_start(r, i, pose0, slots[i])
    return slots, q0


def _belief(sc: Scenario, i: int, body: PayloadBody, friction: Friction) -> PayloadBelief:
    """The payload as robot ``i`` believes it: its own ``robots[i].belief``, else the shared
    ``payload.belief``, else the truth, key by key."""
    own = sc.robots[i].belief.changes() if i >= 0 else {}
    shared = sc.payload.belief.changes()  # type: ignore[union-attr]
    truth = {"mass": body.mass, "inertia": body.moment(), "com": body.center_of_mass(),
             "mu": friction.mu}
    got = {k: own.get(k, shared.get(k, v)) for k, v in truth.items()}
    com = (float(got["com"][0]), float(got["com"][1]))
    try:  # the floor's pressure as this robot believes it: through its believed centre of mass
        points, shares = friction.shares(body.shape, com)
    except SupportError as e:
        key = (("robots", i, "belief", "com") if "com" in own else
               ("payload", "belief", "com") if "com" in shared else ("payload", "com"))
        raise AssemblyError(key, f"{e}{_support_hint(friction)}") from None
    w = np.asarray(shares, float)
    return PayloadBelief(
        mass=got["mass"], inertia=got["inertia"], com=com,
        mu=got["mu"], viscous=friction.viscous, g=friction.g,
        support=(tuple(points), tuple((w / w.sum()).tolist())))


def _support_hint(friction: Friction) -> str:
    if friction.supports:
        return " (payload.friction.supports are its feet)"
    return (" (the footprint's contact points are a quadrature of payload.shape; a centre of "
            "mass near its edge may need payload.friction.supports)")


def _failure(strategy: Strategy, e: Exception) -> str:
    """Why ``strategy`` could not start, and where in a plugin's file."""
    frame = user_frame(e, fallback=False)
    if isinstance(e, ValueError) and frame is None:  # a built-in kind's own check
        return f"the {strategy.kind} strategy cannot start here: {e}"
    where = f" ({Path(frame.filename).name}:{frame.lineno})" if frame else ""
    return f"the {strategy.kind} strategy failed to start: {type(e).__name__}: {e}{where}"


def compile_setup(sc: Scenario) -> Setup:
    """Compile a validated scenario; :class:`AssemblyError` if a robot cannot reach its
    anchor or no slot meets a robot's ``slot: auto`` placement. The slots placed here are the
    setup's (``RobotSetup.context.slot``), which :meth:`Scenario.to_dict` writes."""
    walls = tuple(w.build() for w in sc.environment.walls)
    obstacles = tuple(o.build() for o in sc.environment.obstacles)
    robots: list[RobotSetup] = []
    if sc.payload is None:
        for i, r in enumerate(sc.robots):
            task = r.task.build()  # type: ignore[union-attr]
            robots.append(RobotSetup(
                index=i, name=r.name, params=r.plant_params(), model=r.model_params(),
                gains=r.controller.gains.build(), torque_limits=r.controller.torque_limits,
                q0=_robot_task_start(r, task), footprint=r.footprint.build(),
                disturbances=tuple(d.build() for d in r.disturbances),
                sensors=tuple(n.build() for n in r.sensors), task=task,
                law=r.controller.build()))
        return Setup(tuple(robots), walls, obstacles, sc.duration)

    plan: PosePath = sc.plan.build()  # type: ignore[union-attr]
    pose0 = sc.plan.build().initial_pose()  # type: ignore[union-attr]
    body: PayloadBody = sc.payload.build()
    friction: Friction = sc.payload.friction.build()
    try:  # the true pressure, through the true centre of mass
        friction.shares(body.shape, body.center_of_mass())
    except SupportError as e:
        key = ("payload", "friction", "supports") if (
            friction.supports and len(friction.supports[0]) == 3) else ("payload", "com")
        raise AssemblyError(key, f"{e}{_support_hint(friction)}") from None
    belief = _belief(sc, -1, body, friction)  # the shared one
    # where everyone believes each anchor is; a robot's own belief of its anchor replaces its
    # entry in its own context only
    anchors = tuple(tuple(map(float, r.anchor_belief if r.anchor_belief is not None
                              else r.anchor)) for r in sc.robots)  # type: ignore[arg-type]
    slots, q0 = _slots(sc, plan, pose0, body.shape.outline(), obstacles)
    names = tuple(r.name for r in sc.robots)
    graph: dict[str, tuple[str, ...]] = {}
    if sc.comms is not None:
        graph = neighbour_graph(sc.comms, names, [tuple(r.anchor or (0.0, 0.0))
                                                  for r in sc.robots])
    hears = {n: tuple(m for m in names if n in graph.get(m, ())) for n in names}
    for i, r in enumerate(sc.robots):
        strategy: Strategy = r.strategy.build()
        own = r.belief.changes().get("anchor")
        mine = anchors if own is None else (
            anchors[:i] + (tuple(map(float, own)),) + anchors[i + 1:])
        ctx = SharingContext(index=i, plan=plan, belief=_belief(sc, i, body, friction),
                             anchors=mine,  # type: ignore[arg-type]
                             slot=slots[i], names=names, neighbours=hears[r.name],
                             comms=sc.comms is not None)
        try:  # what a run does first, here: a strategy that cannot start is the scenario's error
            gains = strategy.gains(r.controller.gains.build())
            strategy.bind(ctx)
        except Exception as e:
            raise AssemblyError(("robots", i, "strategy"), _failure(strategy, e)) from None
        wmm = r.kind == "wmm"
        robots.append(RobotSetup(
            index=i, name=r.name, params=r.plant_params() if wmm else r.kind_params(),
            model=r.model_params() if wmm else r.kind_params(), gains=gains,
            torque_limits=r.controller.torque_limits, q0=q0[i],
            footprint=r.footprint.build(), disturbances=tuple(d.build() for d in r.disturbances),
            sensors=tuple(n.build() for n in r.sensors), strategy=strategy, context=ctx,
            pin=replace(r.pin.build(), anchor=tuple(r.anchor)),  # type: ignore[arg-type]
            law=r.controller.build(), kind=r.kind))
    return Setup(tuple(robots), walls, obstacles, sc.duration, plan=plan, payload=body,
                 friction=friction, belief=belief, pose0=pose0, graph=graph)
