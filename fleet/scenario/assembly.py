"""Assembly of a transport scenario: robots on their slots, end-effectors on their anchors.

Builds, from a validated scenario, what the world and the controllers need (the plan, the
payload world, each robot's initial state and its force-sharing strategy) and checks that the
assembly can work before anything runs: every anchor within its arm's reach, bases clear of
each other and of obstacles, and controller gains that the pins allow.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from payload.geometry import convex_overlap, shape_overlap
from payload.world import Friction, Obstacle, PayloadBody, PayloadWorld, PinJoint
from robot.controller import Gains
from robot.ik import UnreachableError, initial_q
from robot.model import WMM
from robot.pose_path import PosePath, make_pose_path
from robot.sharing import PayloadBelief, SharingContext, Strategy, make_strategy

if TYPE_CHECKING:
    from fleet.scenario import RobotSpec, Scenario

__all__ = [
    "AssemblyError",
    "build_plan",
    "belief",
    "sharing_context",
    "build_strategy",
    "robot_start",
    "build_payload_world",
    "obstacles",
    "footprint_vertices",
    "check_assembly",
    "stability_margin",
]


class AssemblyError(ValueError):
    """A transport scenario that cannot be assembled; ``path`` is the scenario key."""

    def __init__(self, path: tuple[str | int, ...], message: str) -> None:
        self.path = path
        self.message = message
        super().__init__(message)


def _fields(model) -> dict:
    d = model.model_dump()
    d.pop("kind", None)
    return d


def build_plan(sc: Scenario) -> PosePath:
    """The shared plan: the desired payload trajectory."""
    return make_pose_path(sc.plan.kind, **_fields(sc.plan))


def _inertia(sc: Scenario) -> float:
    return _payload_body(sc).moment()


def _friction_radius(sc: Scenario) -> float:
    fr = sc.payload.friction
    return fr.radius if fr.radius is not None else 2.0 / 3.0 * sc.payload.mean_radius()


def belief(sc: Scenario) -> PayloadBelief:
    """The payload as the robots believe it (the truth where the scenario says nothing)."""
    p, b = sc.payload, sc.payload.belief
    return PayloadBelief(
        mass=b.mass if b.mass is not None else p.mass,
        inertia=b.inertia if b.inertia is not None else _inertia(sc),
        com=tuple(b.com) if b.com is not None else (0.0, 0.0),
        mu=b.mu if b.mu is not None else p.friction.mu,
        radius=_friction_radius(sc),
        viscous=p.friction.viscous,
        g=p.friction.g,
    )


def _believed_anchor(r: RobotSpec) -> tuple[float, float]:
    a = r.anchor_belief if r.anchor_belief is not None else r.anchor
    return (float(a[0]), float(a[1]))


def sharing_context(sc: Scenario, i: int, plan: PosePath | None = None) -> SharingContext:
    """What robot ``i`` knows: the plan, the nominal payload, the shared (believed) geometry."""
    return SharingContext(
        index=i,
        plan=plan if plan is not None else build_plan(sc),
        belief=belief(sc),
        anchors=tuple(_believed_anchor(r) for r in sc.robots),
        slot=tuple(map(float, sc.robots[i].slot)),  # type: ignore[arg-type]
    )


def build_strategy(sc: Scenario, i: int, plan: PosePath | None = None) -> Strategy:
    spec = sc.robots[i].strategy
    return make_strategy(spec.kind, sharing_context(sc, i, plan), **_fields(spec))


def _on_body(pose: tuple[float, float, float], p) -> tuple[float, float]:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return (pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1])


def robot_start(sc: Scenario, i: int) -> np.ndarray:
    """Initial ``q`` of robot ``i``: at rest, axle midpoint on its slot of the payload's start
    pose, end-effector on its (true) anchor."""
    r = sc.robots[i]
    pose = sc.plan.initial_pose()
    axle = _on_body(pose, r.slot[:2])
    phi = r.initial.phi if r.initial.phi is not None else pose[2] + r.slot[2]
    anchor = _on_body(pose, r.anchor)
    elbow = 1 if r.initial.elbow == "positive" else -1
    try:
        return initial_q(r.plant_params(), axle, phi, anchor, elbow)
    except UnreachableError as e:
        raise AssemblyError(("robots", i, "anchor"), f"out of reach from slot {tuple(r.slot)}: "
                            f"{e}") from None


def _payload_body(sc: Scenario) -> PayloadBody:
    p = sc.payload
    return PayloadBody(
        mass=p.mass,
        vertices=p.vertices(),
        radius=getattr(p.shape, "radius", 0.0),
        inertia=p.inertia,
        com=tuple(p.com),
    )


def obstacles(sc: Scenario) -> list[Obstacle]:
    """Static obstacles of the payload world (the walls become long thin segments)."""
    out = []
    for o in sc.environment.obstacles:
        if o.kind == "segment":
            out.append(Obstacle((tuple(o.a), tuple(o.b)), o.radius, o.name, segment=True))
        else:
            out.append(Obstacle(tuple(map(tuple, o.vertices())) if o.kind == "box"
                                else tuple(map(tuple, o.vertices)), 0.0, o.name))
    return out


def build_payload_world(sc: Scenario) -> PayloadWorld:
    """The pymunk payload world with one pin per robot, at the plan's start pose."""
    p = sc.payload
    fr = p.friction
    pins = [PinJoint(tuple(r.anchor), r.pin.stiffness, r.pin.damping) for r in sc.robots]
    return PayloadWorld(
        _payload_body(sc), sc.plan.initial_pose(), pins,
        Friction(mu=fr.mu, viscous=fr.viscous, radius=_friction_radius(sc), g=fr.g),
        obstacles(sc),
    )


def footprint_vertices(r: RobotSpec, q) -> list[tuple[float, float]]:
    """World vertices of robot ``r``'s base footprint at ``q`` (a rectangle centred on C)."""
    a, b = r.footprint.length / 2, r.footprint.width / 2
    c, s = math.cos(q[2]), math.sin(q[2])
    return [(q[0] + c * x - s * y, q[1] + s * x + c * y)
            for x, y in ((-a, -b), (a, -b), (a, b), (-a, b))]


def effective_mass(r: RobotSpec, q: np.ndarray) -> float:
    """The lightest end-effector effective mass (kg): the smallest eigenvalue of
    ``W = (J H^-1 J^T)^-1`` at ``q``."""
    m = WMM(r.plant_params())
    H, _, _ = m.reduced(q, np.zeros(4))
    J = m.J(q)
    W = np.linalg.inv(J @ np.linalg.solve(H, J.T))
    return float(np.linalg.eigvalsh(W).min())


def stability_margin(gains: Gains, m: float, damping: float, period: float) -> float:
    """``(k_v + (k_f + 1/m) D) T_c``: the force-feedback loop through a pin of damping ``D`` is
    stable only while this stays below 2 (the loop closes through the pin's damping force,
    measured once per control period ``T_c``)."""
    return (gains.kv + (gains.kf + 1.0 / m) * damping) * period


def check_assembly(sc: Scenario) -> None:
    """Raise :class:`AssemblyError` if the transport scenario cannot work as assembled."""
    qs = [robot_start(sc, i) for i in range(len(sc.robots))]
    feet = [footprint_vertices(r, q) for r, q in zip(sc.robots, qs)]
    for j in range(len(feet)):
        for i in range(j):
            if convex_overlap(feet[i], feet[j]):
                raise AssemblyError(
                    ("robots", j, "slot"),
                    f"robot {sc.robots[j].name!r}'s base overlaps robot {sc.robots[i].name!r}'s "
                    "at the start; move the slots apart")
    obs = obstacles(sc)
    for i, foot in enumerate(feet):
        for ob in obs:
            if shape_overlap(foot, ob.vertices, ob.radius, ob.segment):
                raise AssemblyError(("robots", i, "slot"),
                                    f"robot {sc.robots[i].name!r}'s base starts inside obstacle "
                                    f"{ob.name!r}")
    pose = sc.plan.initial_pose()
    pv = sc.payload.vertices() or tuple(
        (sc.payload.shape.radius * math.cos(k * math.pi / 8),
         sc.payload.shape.radius * math.sin(k * math.pi / 8)) for k in range(16))
    outline = [_on_body(pose, v) for v in pv]
    for ob in obs:
        if shape_overlap(outline, ob.vertices, ob.radius, ob.segment):
            raise AssemblyError(("plan",), f"the payload starts inside obstacle {ob.name!r}")
    plan = build_plan(sc)
    ctrl = sc.time.control_period
    h = sc.time.physics_dt
    for i, (r, q) in enumerate(zip(sc.robots, qs)):
        m = effective_mass(r, q)
        g = build_strategy(sc, i, plan).gains(Gains(**r.controller.gains.model_dump()))
        margin = stability_margin(g, m, r.pin.damping, ctrl)
        if margin >= 2.0:
            kf_max = (2.0 / ctrl - g.kv) / r.pin.damping - 1.0 / m
            raise AssemblyError(
                ("robots", i, "controller", "gains", "kf"),
                f"unstable with this pin: (k_v + (k_f + 1/m) D) T_c = ({g.kv:g} + ({g.kf:g} + "
                f"1/{m:.3g}) {r.pin.damping:g}) {ctrl:g} = {margin:.3g} >= 2 (m: the lightest "
                f"effective mass at the pin, kg; D: pin damping, N s/m; T_c: control period, "
                f"s); use k_f < {max(kf_max, 0.0):.3g}, less pin damping or a shorter control "
                "period")
        w = math.sqrt(r.pin.stiffness / m)
        if w * h >= 1.0:
            raise AssemblyError(
                ("robots", i, "pin", "stiffness"),
                f"too stiff for the physics step: sqrt(k/m) dt = sqrt({r.pin.stiffness:g}/"
                f"{m:.3g}) {h:g} = {w * h:.3g} >= 1; use stiffness < {(1.0 / h) ** 2 * m:.3g} "
                "N/m or a smaller time.physics_dt")
