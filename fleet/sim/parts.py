"""The parts of a world, built from a scenario in one place.

:func:`build_parts` turns a scenario into the world's parts (robot bank, coupling, sensor
model, record layout, collisions) through the scenario's own builders
(:mod:`fleet.scenario.assembly`, :func:`build_plan`, :func:`build_walls`). Each part takes
plain runtime objects (plants, initial states, a payload world, obstacles, footprints), so a
compiled setup can build them instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

from fleet.scenario import RobotSpec, Scenario
from fleet.sim.bank import RobotBank
from fleet.sim.collisions import Collisions, NoCollisions
from fleet.sim.coupling import NoCoupling, PinCoupling
from fleet.sim.record import RecordLayout
from fleet.sim.references import References
from fleet.sim.sensors import SensorModel
from robot.ik import initial_q
from robot.plan import TaskPlan
from robot.plant import Plant, PlantState, Wall, make_disturbance
from robot.trajectory import make_path

__all__ = ["COLLISION_EVERY", "WorldParts", "build_parts", "build_plan", "build_walls",
           "initial_state"]

COLLISION_EVERY = 10  # control ticks between footprint collision checks


@dataclass
class WorldParts:
    """What a :class:`fleet.sim.world.World` is made of: the robots' ``names`` (robot order),
    the ``walls`` (compliant walls the end-effectors touch), and its parts."""

    names: list[str]
    walls: tuple[Wall, ...]
    bank: RobotBank
    coupling: NoCoupling | PinCoupling
    sensors: SensorModel
    layout: RecordLayout
    collisions: NoCollisions | Collisions


def _fields(model) -> dict:
    d = model.model_dump()
    d.pop("kind", None)
    return d


def build_plan(spec: RobotSpec) -> TaskPlan:
    """The task plan of one robot from its scenario entry."""
    task = spec.task
    return TaskPlan(
        ee=make_path(task.ee.kind, **_fields(task.ee)),
        base=make_path(task.base.kind, **_fields(task.base)),
        force=(float(task.force[0]), float(task.force[1])),
    )


def build_walls(scenario: Scenario) -> tuple[Wall, ...]:
    return tuple(
        Wall(point=tuple(w.point), normal=tuple(w.normal), stiffness=w.stiffness,
             damping=w.damping, measured=w.measured, name=w.name)
        for w in scenario.environment.walls
    )


def initial_state(spec: RobotSpec, plan: TaskPlan) -> PlantState:
    """At rest, axle midpoint on the base path's start, end-effector on its path's start."""
    params = spec.plant_params()
    axle = plan.base.sample(0.0)[0]
    phi = spec.initial.phi
    if phi is None:
        phi = plan.base.unicycle(0.0).phi
    elbow = 1 if spec.initial.elbow == "positive" else -1
    q0 = initial_q(params, axle, float(phi), plan.ee.sample(0.0)[0], elbow)
    return PlantState.at_rest(q0)


def build_parts(scenario: Scenario) -> WorldParts:
    """The world's parts for ``scenario``: with a payload, the pin coupling and footprint
    collisions among its obstacles; without, the robots alone on their task plans."""
    walls = build_walls(scenario)
    names = [r.name for r in scenario.robots]
    plants = [Plant(spec.plant_params(), walls,
                    [make_disturbance(d.kind, **_fields(d)) for d in spec.disturbances])
              for spec in scenario.robots]
    coupling: NoCoupling | PinCoupling
    collisions: NoCollisions | Collisions
    if scenario.payload is not None:
        from fleet.scenario import assembly

        plan = assembly.build_plan(scenario)
        bank = RobotBank(plants, [assembly.robot_start(scenario, i)
                                  for i in range(len(scenario.robots))])
        coupling = PinCoupling(bank, assembly.build_payload_world(scenario), plan)
        references = References.from_scenario(scenario, pose_plan=plan)
        collisions = Collisions(
            names, [partial(assembly.footprint_vertices, spec) for spec in scenario.robots],
            assembly.obstacles(scenario), COLLISION_EVERY)
    else:
        task_plans = [build_plan(spec) for spec in scenario.robots]
        bank = RobotBank(plants, [initial_state(spec, p).q
                                  for spec, p in zip(scenario.robots, task_plans)])
        coupling = NoCoupling(bank)
        references = References.from_scenario(scenario, task_plans)
        collisions = NoCollisions()
    return WorldParts(names, walls, bank, coupling, SensorModel.from_scenario(scenario),
                      RecordLayout(names, references), collisions)
