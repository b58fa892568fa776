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
from fleet.sim.plans import build_plan
from robot.ik import initial_q
from robot.plan import TaskPlan
from robot.plant import EEForces, Plant, PlantState, Wall, make_disturbance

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


_NO_FORCES = EEForces((0.0, 0.0), (0.0, 0.0), (), ())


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


def _bounding_box(points, pad: float = 0.0) -> tuple[float, float, float, float]:
    """``(x_min, y_min, x_max, y_max)`` of ``points`` (m), grown by ``pad``."""
    xs = [p[0] for p in points]
    ys = [p[1] for p in points]
    return (min(xs) - pad, min(ys) - pad, max(xs) + pad, max(ys) + pad)


def _boxes_meet(a: tuple[float, ...], b: tuple[float, ...], margin: float = 1e-9) -> bool:
    """Whether two bounding boxes come within ``margin`` (m) of each other: if not, the shapes
    in them cannot touch, whatever the rounding of the exact test."""
    return not (a[2] < b[0] - margin or b[2] < a[0] - margin
                or a[3] < b[1] - margin or b[3] < a[1] - margin)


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
            from fleet.scenario import assembly

            self.plan = assembly.build_plan(scenario)
            self.payload = assembly.build_payload_world(scenario)
            self.tracks = ["payload"]
            self._obstacles = assembly.obstacles(scenario)
            self._obstacle_boxes = [_bounding_box(ob.vertices, ob.radius)
                                    for ob in self._obstacles]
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
            self._ee_state = [self.plants[name].ee_state for name in self.names]
            self._kick_rate = [self.plants[name].kick for name in self.names]
            self._pin = self._pin_forces()
            # Kept from the end of one physics step for the start of the next, where the
            # positions and the pin forces are the same: the pins' wrench on the payload, and
            # each robot's kick rate H^-1 J^T F.
            self._wrench = self.payload.pin_wrench(self._pin)
            self._rates = self._kick_rates(self._pin)
            self._impulse = [0.0] * 9  # pins, friction, contact: (Fx, Fy, Mz) averaged per tick
            self._collisions: set[tuple[str, str]] = set()

    @property
    def t(self) -> float:
        """Simulation time (s) of the current tick, computed from the tick count (no drift)."""
        return self.tick * self.control_period

    def open_recorder(self, out_dir):
        """The run's recorder, with this world's robots, walls and tracks."""
        from fleet.recording import Recorder
        from fleet.sim.scene_setup import recorder_options

        return Recorder(out_dir, scenario=self.scenario.to_dict(), robots=self.names,
                        walls=[w.name for w in self.walls], tracks=self.tracks,
                        **recorder_options(self.scenario))

    def state(self, name: str) -> PlantState:
        return PlantState(self.t, np.array(self._q[name]), np.array(self._zd[name]))

    def forces(self, name: str) -> EEForces:
        """Every force on robot ``name``'s end-effector; the pin's is measured (wrist sensor)."""
        plant = self.plants[name]
        if plant.walls or plant.disturbances:
            f = plant.ee_forces(self.state(name))
        else:  # nothing acts but the pin, if any: skip the dynamics terms
            f = _NO_FORCES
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

    def record(self, rec, commands: dict[str, tuple[float, ...]],
               extra: dict[str, dict] | None = None) -> None:
        """Write the current tick of every robot (state, references, command, forces) and of
        the payload; ``extra`` adds fields per robot (the runtime's ``cmd_age``,
        ``cmd_status``)."""
        t = self.t
        forces = self._forces
        for i, name in enumerate(self.names):
            plant = self.plants[name]
            q, zd = self._q[name], self._zd[name]
            ee, ee_vel = plant.ee_state(q, zd)
            f = forces[name]
            xd, vd, F_d, axle_des = self._refs[name].at(t, ee, ee_vel, f.measured)
            # Python floats as they are: the recorder packs them with one precompiled struct
            # per field, several times cheaper than making numpy arrays of them first.
            fields = {
                "q": q,
                "zd": zd,
                "ee": ee,
                "ee_vel": ee_vel,
                "ee_des": xd,
                "ee_vel_des": vd,
                "axle": plant.axle_midpoint(q),
                "axle_des": axle_des,
                "tau": commands[name],
                "F_meas": f.measured,
                "F_dist": f.unmeasured,
                "F_des": F_d,
                "wall_force": [c for w in f.walls for c in w],
                "wall_pen": f.penetration,
            }
            if self.payload is not None:
                fields["F_pin"] = self._pin[i]
            if extra is not None:
                fields.update(extra[name])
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
        q, zd = self._q, self._zd
        ees, vels = [], []
        for name, ee_state in zip(self.names, self._ee_state):
            e, v = ee_state(q[name], zd[name])
            ees.append(e)
            vels.append(v)
        return self.payload.pin_forces(ees, vels)

    def _kick_rates(self, F: list[tuple[float, float]]) -> list[list[float]]:
        """Each robot's ``H^-1 J^T F`` at its configuration: :meth:`Plant.kick` from rest over
        1 s (exactly the rate it would add, so a kick by ``h`` below is :meth:`Plant.kick`'s)."""
        rest, q = (0.0, 0.0, 0.0, 0.0), self._q
        return [kick(q[name], rest, f, 1.0)
                for name, kick, f in zip(self.names, self._kick_rate, F)]

    def _kick(self, rates: list[list[float]], h: float) -> None:
        zd = self._zd
        for name, d in zip(self.names, rates):
            z = zd[name]
            zd[name] = [z[0] + h * d[0], z[1] + h * d[1], z[2] + h * d[2], z[3] + h * d[3]]

    def _pin_wrench(self, F: list[tuple[float, float]]) -> tuple[float, float, float]:
        """Net force and moment (about the centre of mass) of the pins on the payload."""
        return self.payload.pin_wrench(F)

    def _advance_transport(self, commands: dict[str, tuple[float, ...]]) -> None:
        """Kick-drift-kick of the pin springs around the robots' RK4 and the payload's drift
        (see :mod:`payload.world`); forces on the payload averaged over the tick for the
        recording."""
        t0, h, pw = self.t, self.dt, self.payload
        names, plants, q, zd = self.names, self.plants, self._q, self._zd
        F, wr, rates = self._pin, self._wrench, self._rates
        a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = a8 = 0.0
        half = 0.5 * h
        for k in range(self.substeps):
            self._kick(rates, half)
            pw.kick(F, half)
            pw.apply_friction(h)
            tk = t0 + k * h
            for name in names:
                q[name], zd[name] = plants[name].step_lists(tk, q[name], zd[name],
                                                            commands[name], h)
            pw.drift(h)
            F = self._pin_forces()
            wr2 = pw.pin_wrench(F)
            rates = self._kick_rates(F)
            self._kick(rates, half)
            pw.kick(F, half)
            fr, ct = pw.last_friction, pw.last_contact
            a0 += 0.5 * (wr[0] + wr2[0])
            a1 += 0.5 * (wr[1] + wr2[1])
            a2 += 0.5 * (wr[2] + wr2[2])
            a3 += fr[0]
            a4 += fr[1]
            a5 += fr[2]
            a6 += ct[0]
            a7 += ct[1]
            a8 += ct[2]
            wr = wr2
        self._pin, self._wrench, self._rates = F, wr, rates
        n = self.substeps
        self._impulse = [a0 / n, a1 / n, a2 / n, a3 / n, a4 / n, a5 / n, a6 / n, a7 / n, a8 / n]
        self.tick += 1
        if self.tick % self.COLLISION_EVERY == 0:
            self._check_collisions()

    def _check_collisions(self) -> None:
        """Robot footprints against each other and the static obstacles; a new contact is a
        ``collision`` event, its end a ``collision_end``. Bounding boxes screen the pairs: the
        exact tests, which cost far more, run only where the boxes come within 1 nm."""
        from fleet.scenario.assembly import footprint_vertices
        from payload.geometry import convex_overlap, shape_overlap

        feet = [footprint_vertices(spec, self._q[spec.name]) for spec in self.scenario.robots]
        boxes = [_bounding_box(f) for f in feet]
        now: set[tuple[str, str]] = set()
        names = self.names
        for i, a in enumerate(names):
            box = boxes[i]
            for j in range(i + 1, len(names)):
                if _boxes_meet(box, boxes[j]) and convex_overlap(feet[i], feet[j]):
                    now.add((a, names[j]))
            for ob, ob_box in zip(self._obstacles, self._obstacle_boxes):
                if _boxes_meet(box, ob_box) and shape_overlap(feet[i], ob.vertices, ob.radius,
                                                              ob.segment):
                    now.add((a, ob.name))
        self._new_collisions = sorted(now - self._collisions)
        self._ended_collisions = sorted(self._collisions - now)
        self._collisions = now

    def snapshot(self) -> tuple[dict[str, tuple[list[float], tuple[float, float]]],
                                dict[str, tuple[float, ...]]]:
        """For live telemetry: every robot's ``(q, ee)`` now, and named extras (the payload's
        ``payload.pose`` ``[x, y, theta]`` and each robot's pin force ``pin.<name>``, N)."""
        robots = {}
        for name in self.names:
            q = self._q[name]
            robots[name] = (q, self.plants[name].ee_state(q, self._zd[name])[0])
        extra: dict[str, tuple[float, ...]] = {}
        if self.payload is not None:
            extra["payload.pose"] = tuple(self.payload.pose())
            for name, f in zip(self.names, self._pin):
                extra[f"pin.{name}"] = tuple(f)
        return robots, extra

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
