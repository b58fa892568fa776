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


class _TaskRefs:
    """The world's copy of each robot's references, for the recording only (the controllers
    compute their own): ``(x_d, xd_d, F_d, axle_des)`` at time ``t``."""

    def __init__(self, plan: TaskPlan) -> None:
        self.plan = plan

    def at(self, t: float, ee, ee_vel, F):
        (xd, vd, _), axle = self.plan.ee.sample(t), self.plan.base.sample(t)[0]
        return xd, vd, self.plan.force, axle


class _StrategyRefs:
    def __init__(self, strategy) -> None:
        self.strategy = strategy

    def at(self, t: float, ee, ee_vel, F):
        ref = self.strategy.reference(t, ee, ee_vel, F)
        return ref.x_d, ref.xd_d, ref.F_d, (ref.base.x, ref.base.y)


class World:
    """Physics of all robots of a scenario, and of their payload when there is one."""

    COLLISION_EVERY = 10  # control ticks between footprint collision checks

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.dt = scenario.time.physics_dt
        self.substeps = scenario.control_every
        self.control_period = self.dt * self.substeps
        self.n_ticks = scenario.n_steps // self.substeps
        self.walls = build_walls(scenario)
        self.names = [r.name for r in scenario.robots]
        self.plants: dict[str, Plant] = {}
        self._refs: dict[str, _TaskRefs | _StrategyRefs] = {}
        self._q: dict[str, list[float]] = {}
        self._zd: dict[str, list[float]] = {}
        self.payload = None
        self.tracks: list[str] = []
        transport = scenario.payload is not None
        if transport:
            from fleet import assembly

            self.plan = assembly.build_plan(scenario)
            self.payload = assembly.build_payload_world(scenario)
            self.tracks = ["payload"]
            self._obstacles = assembly.obstacles(scenario)
        for i, spec in enumerate(scenario.robots):
            dist = [make_disturbance(d.kind, **_fields(d)) for d in spec.disturbances]
            self.plants[spec.name] = Plant(spec.plant_params(), self.walls, dist)
            if transport:
                q0 = assembly.robot_start(scenario, i)
                self._refs[spec.name] = _StrategyRefs(assembly.build_strategy(scenario, i,
                                                                              self.plan))
            else:
                plan = build_plan(spec)
                self._refs[spec.name] = _TaskRefs(plan)
                q0 = initial_state(spec, plan).q
            self._q[spec.name] = [float(x) for x in q0]
            self._zd[spec.name] = [0.0, 0.0, 0.0, 0.0]
        self.tick = 0
        self._forces: dict[str, EEForces] = {}
        if transport:
            self._pin = self._pin_forces()
            self._impulse = [0.0] * 9  # pins, friction, contact: (Fx, Fy, Mz) averaged per tick
            self._collisions: set[tuple[str, str]] = set()

    @property
    def t(self) -> float:
        """Simulation time (s) of the current tick, computed from the tick count (no drift)."""
        return self.tick * self.control_period

    def open_recorder(self, out_dir):
        """The run's recorder, with this world's robots, walls and tracks."""
        from fleet.recording import Recorder

        return Recorder(out_dir, scenario=self.scenario.to_dict(), robots=self.names,
                        walls=[w.name for w in self.walls], tracks=self.tracks)

    def state(self, name: str) -> PlantState:
        return PlantState(self.t, np.array(self._q[name]), np.array(self._zd[name]))

    def forces(self, name: str) -> EEForces:
        """Every force on robot ``name``'s end-effector; the pin's is measured (wrist sensor)."""
        f = self.plants[name].ee_forces(self.state(name))
        if self.payload is not None:
            px, py = self._pin[self.names.index(name)]
            f = EEForces((f.measured[0] + px, f.measured[1] + py), f.unmeasured, f.walls,
                         f.penetration)
        return f

    def reading(self, name: str, forces: EEForces | None = None) -> Reading:
        f = forces if forces is not None else self.forces(name)
        return Reading(self.tick, self.t, tuple(self._q[name]), tuple(self._zd[name]),
                       f.measured)

    def readings(self) -> dict[str, Reading]:
        """Every robot's reading at the current tick (kept for the recording of this tick)."""
        self._forces = {name: self.forces(name) for name in self.names}
        return {name: self.reading(name, self._forces[name]) for name in self.names}

    def record(self, rec, commands: dict[str, tuple[float, ...]]) -> None:
        """Write the current tick of every robot (state, references, command, forces) and of
        the payload."""
        t = self.t
        forces = self._forces
        for i, name in enumerate(self.names):
            plant = self.plants[name]
            q, zd = self._q[name], self._zd[name]
            ee, ee_vel = plant.ee_state(q, zd)
            f = forces[name]
            xd, vd, F_d, axle_des = self._refs[name].at(t, ee, ee_vel, f.measured)
            fields = {
                "q": np.array(q),
                "zd": np.array(zd),
                "ee": np.array(ee),
                "ee_vel": np.array(ee_vel),
                "ee_des": np.array(xd),
                "ee_vel_des": np.array(vd),
                "axle": np.array(plant.axle_midpoint(q)),
                "axle_des": np.array(axle_des),
                "tau": np.array(commands[name]),
                "F_meas": np.array(f.measured),
                "F_dist": np.array(f.unmeasured),
                "F_des": np.array(F_d),
                "wall_force": np.array(f.walls, float).reshape(-1),
                "wall_pen": np.array(f.penetration, float),
            }
            if self.payload is not None:
                fields["F_pin"] = np.array(self._pin[i])
            rec.robot_tick(name, t, fields)
        if self.payload is not None:
            pw = self.payload
            (cx, cy), (vx, vy), w = pw.com_state()
            pose_des = self.plan.sample(t)[0]
            anchors = [a for a, _ in pw.anchors()]
            rec.track_tick("payload", t, {
                "pose": np.array(pw.pose()),
                "pose_des": np.array(pose_des),
                "com": np.array((cx, cy)),
                "vel": np.array((vx, vy, w)),
                "anchors": np.array(anchors).reshape(-1),
                "pin_wrench": np.array(self._impulse[0:3]),
                "friction": np.array(self._impulse[3:6]),
                "contact": np.array(self._impulse[6:9]),
            })

    def advance(self, commands: dict[str, tuple[float, ...]]) -> None:
        """One control period with each robot's motor torques held (zero-order hold)."""
        if self.payload is not None:
            self._advance_transport(commands)
            return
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

    # ------------------------------------------------------------------ transport
    def _pin_forces(self) -> list[tuple[float, float]]:
        ees, vels = [], []
        for name in self.names:
            e, v = self.plants[name].ee_state(self._q[name], self._zd[name])
            ees.append(e)
            vels.append(v)
        return self.payload.pin_forces(ees, vels)

    def _kick(self, F: list[tuple[float, float]], h: float) -> None:
        for name, f in zip(self.names, F):
            self._zd[name] = self.plants[name].kick(self._q[name], self._zd[name], f, h)
        self.payload.kick(F, h)

    def _pin_wrench(self, F: list[tuple[float, float]]) -> tuple[float, float, float]:
        """Net force and moment (about the centre of mass) of the pins on the payload."""
        pw = self.payload
        (cx, cy), _, _ = pw.com_state()
        fx = fy = mz = 0.0
        for (a, _), f in zip(pw.anchors(), F):
            fx -= f[0]
            fy -= f[1]
            mz -= (a[0] - cx) * f[1] - (a[1] - cy) * f[0]
        return fx, fy, mz

    def _advance_transport(self, commands: dict[str, tuple[float, ...]]) -> None:
        """Kick-drift-kick of the pin springs around the robots' RK4 and the payload's drift
        (see :mod:`payload.world`); forces on the payload averaged over the tick for the
        recording."""
        t0, h, pw = self.t, self.dt, self.payload
        F = self._pin
        acc = [0.0] * 9
        half = 0.5 * h
        for k in range(self.substeps):
            wr = self._pin_wrench(F)
            self._kick(F, half)
            fx, fy = pw.apply_friction(h)
            for name in self.names:
                self._q[name], self._zd[name] = self.plants[name].step_lists(
                    t0 + k * h, self._q[name], self._zd[name], commands[name], h)
            pw.drift(h)
            F = self._pin_forces()
            wr2 = self._pin_wrench(F)
            self._kick(F, half)
            fr, ct = pw.last_friction, pw.last_contact
            for j in range(3):
                acc[j] += 0.5 * (wr[j] + wr2[j])
                acc[3 + j] += fr[j]
                acc[6 + j] += ct[j]
        self._pin = F
        self._impulse = [a / self.substeps for a in acc]
        self.tick += 1
        if self.tick % self.COLLISION_EVERY == 0:
            self._check_collisions()

    def _check_collisions(self) -> None:
        """Robot footprints against each other and the static obstacles; a new contact is a
        ``collision`` event, its end a ``collision_end``."""
        from fleet.assembly import footprint_vertices
        from payload.geometry import convex_overlap, shape_overlap

        feet = [footprint_vertices(spec, self._q[spec.name]) for spec in self.scenario.robots]
        now: set[tuple[str, str]] = set()
        names = self.names
        for i, a in enumerate(names):
            for j in range(i + 1, len(names)):
                if convex_overlap(feet[i], feet[j]):
                    now.add((a, names[j]))
            for ob in self._obstacles:
                if shape_overlap(feet[i], ob.vertices, ob.radius, ob.segment):
                    now.add((a, ob.name))
        self._new_collisions = sorted(now - self._collisions)
        self._ended_collisions = sorted(self._collisions - now)
        self._collisions = now

    def pop_events(self) -> list[tuple[str, dict]]:
        """Events the physics produced since the last call (collisions), for the recording."""
        out: list[tuple[str, dict]] = []
        if self.payload is None:
            return out
        for a, b in getattr(self, "_new_collisions", []):
            out.append(("collision", {"a": a, "b": b}))
        for a, b in getattr(self, "_ended_collisions", []):
            out.append(("collision_end", {"a": a, "b": b}))
        self._new_collisions, self._ended_collisions = [], []
        return out
