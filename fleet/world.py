"""The world: steps the physics of every robot, owns simulation time, makes the sensor readings.

The world never runs a controller. Each control tick it hands every robot its own reading
(:class:`Reading`), receives motor torques back, and advances the physics by one control period
(``control_every`` physics steps, torques held). It is the core of the ``world`` process and of
the in-process runner alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleet.scenario import RobotSpec, Scenario
from robot.ik import initial_q
from robot.plan import TaskPlan
from robot.plant import EEForces, Plant, PlantState, Wall, make_disturbance
from robot.trajectory import make_path

__all__ = ["Reading", "World", "build_plan", "build_walls"]


@dataclass(frozen=True)
class Reading:
    """What robot ``name`` senses at control tick ``tick`` (time ``t``, s): its joint state
    ``q`` (7) and ``zd`` (4) and its wrist force ``F`` (N, acting on the robot)."""

    tick: int
    t: float
    q: tuple[float, ...]
    zd: tuple[float, ...]
    F: tuple[float, float]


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


class World:
    """Physics of all robots of a scenario."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.dt = scenario.time.physics_dt
        self.substeps = scenario.control_every
        self.control_period = self.dt * self.substeps
        self.n_ticks = scenario.n_steps // self.substeps
        self.walls = build_walls(scenario)
        self.names = [r.name for r in scenario.robots]
        self.plants: dict[str, Plant] = {}
        self.plans: dict[str, TaskPlan] = {}
        self._q: dict[str, list[float]] = {}
        self._zd: dict[str, list[float]] = {}
        for spec in scenario.robots:
            plan = build_plan(spec)
            dist = [make_disturbance(d.kind, **_fields(d)) for d in spec.disturbances]
            self.plants[spec.name] = Plant(spec.plant_params(), self.walls, dist)
            self.plans[spec.name] = plan
            s0 = initial_state(spec, plan)
            self._q[spec.name] = s0.q.tolist()
            self._zd[spec.name] = s0.zd.tolist()
        self.tick = 0

    @property
    def t(self) -> float:
        """Simulation time (s) of the current tick, computed from the tick count (no drift)."""
        return self.tick * self.control_period

    def state(self, name: str) -> PlantState:
        return PlantState(self.t, np.array(self._q[name]), np.array(self._zd[name]))

    def forces(self, name: str) -> EEForces:
        return self.plants[name].ee_forces(self.state(name))

    def reading(self, name: str, forces: EEForces | None = None) -> Reading:
        f = forces if forces is not None else self.forces(name)
        return Reading(self.tick, self.t, tuple(self._q[name]), tuple(self._zd[name]),
                       f.measured)

    def readings(self) -> dict[str, Reading]:
        """Every robot's reading at the current tick (kept for the recording of this tick)."""
        self._forces = {name: self.forces(name) for name in self.names}
        return {name: self.reading(name, self._forces[name]) for name in self.names}

    def record(self, rec, commands: dict[str, tuple[float, ...]]) -> None:
        """Write the current tick of every robot: state, references, command, forces."""
        t = self.t
        forces = self._forces
        for name in self.names:
            plant, plan = self.plants[name], self.plans[name]
            q, zd = self._q[name], self._zd[name]
            tm = plant.dyn.terms(q, zd)
            (xd, vd, _), axle_des = plan.ee.sample(t), plan.base.sample(t)[0]
            f = forces[name]
            rec.robot_tick(name, t, {
                "q": np.array(q),
                "zd": np.array(zd),
                "ee": np.array(tm.ee),
                "ee_vel": np.array(tm.ee_vel),
                "ee_des": np.array(xd),
                "ee_vel_des": np.array(vd),
                "axle": np.array(plant.axle_midpoint(q)),
                "axle_des": np.array(axle_des),
                "tau": np.array(commands[name]),
                "F_meas": np.array(f.measured),
                "F_dist": np.array(f.unmeasured),
                "F_des": np.array(plan.force),
                "wall_force": np.array(f.walls, float).reshape(-1),
                "wall_pen": np.array(f.penetration, float),
            })

    def advance(self, commands: dict[str, tuple[float, ...]]) -> None:
        """One control period with each robot's motor torques held (zero-order hold)."""
        t0 = self.t
        dt = self.dt
        for name in self.names:
            plant = self.plants[name]
            tau = commands[name]
            q, zd = self._q[name], self._zd[name]
            for k in range(self.substeps):
                q, zd = plant.step_lists(t0 + k * dt, q, zd, tau, dt)
            self._q[name], self._zd[name] = q, zd
        self.tick += 1
