"""Runs a scenario and writes its folder: resolved scenario, recording, summary.

``inprocess`` mode calls every robot's controller node directly, in one process, in a
deterministic order. The world, the nodes and the recording are the same objects the
distributed modes use.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fleet.node import RobotNode
from fleet.progress import Progress
from fleet.recording import Recorder, load
from fleet.scenario import Scenario
from fleet.summary import compute_summary, write_summary
from fleet.world import World
from robot.controller import Gains, RedundancyController

__all__ = ["RunResult", "build_nodes", "run"]


@dataclass
class RunResult:
    """Where a run was written, its summary and whether it finished."""

    out_dir: Path
    summary: dict
    complete: bool
    events: list = field(default_factory=list)


def build_nodes(scenario: Scenario) -> dict[str, RobotNode]:
    """One controller node per robot, each with its own belief of its parameters."""
    from fleet.world import build_plan

    nodes = {}
    for spec in scenario.robots:
        c = spec.controller
        gains = Gains(**c.gains.model_dump())
        ctrl = RedundancyController(spec.model_params(), gains, c.torque_limits)
        nodes[spec.name] = RobotNode(spec.name, ctrl, build_plan(spec))
    return nodes


def _record_tick(rec: Recorder, world: World, name: str, forces, out) -> None:
    plant = world.plants[name]
    plan = world.plans[name]
    t = world.t
    q, zd = world._q[name], world._zd[name]
    tm = plant.dyn.terms(q, zd)
    (xd, vd, _), axle_des = plan.ee.sample(t), plan.base.sample(t)[0]
    p = plant.params
    phi = q[2]
    axle = (q[0] - p.d * np.cos(phi), q[1] - p.d * np.sin(phi))
    rec.robot_tick(name, t, {
        "q": np.array(q),
        "zd": np.array(zd),
        "ee": np.array(tm.ee),
        "ee_vel": np.array(tm.ee_vel),
        "ee_des": np.array(xd),
        "ee_vel_des": np.array(vd),
        "axle": np.array(axle),
        "axle_des": np.array(axle_des),
        "tau": np.array(out.tau_m),
        "F_meas": np.array(forces.measured),
        "F_dist": np.array(forces.unmeasured),
        "F_des": np.array(plan.force),
        "wall_force": np.array(forces.walls, float).reshape(-1),
        "wall_pen": np.array(forces.penetration, float),
    })


def run(scenario: Scenario, out_dir: str | Path, progress: bool = True) -> RunResult:
    """Run ``scenario`` in process and write ``out_dir``; Ctrl-C stops it cleanly (the
    recording and summary are written up to that point and ``complete`` is False)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    world = World(scenario)
    nodes = build_nodes(scenario)
    bar = Progress(scenario.duration, scenario.name, enabled=progress)
    complete = False
    wall0 = time.perf_counter()
    with Recorder(out, scenario=scenario.to_dict(), robots=world.names,
                  walls=[w.name for w in world.walls]) as rec:
        rec.event(0.0, "started", mode="inprocess", robots=world.names)
        try:
            for _ in range(world.n_ticks):
                commands = {}
                for name in world.names:
                    forces = world.forces(name)
                    r = world.reading(name, forces)
                    outp = nodes[name].command(r.t, r.q, r.zd, r.F)
                    commands[name] = outp.tau_m
                    _record_tick(rec, world, name, forces, outp)
                world.advance(commands)
                bar.update(world.t)
            complete = True
            rec.event(world.t, "finished")
        except KeyboardInterrupt:
            rec.event(world.t, "interrupted")
        finally:
            bar.close(world.t)
    wall = time.perf_counter() - wall0
    recording = load(out)
    summary = compute_summary(recording, scenario.metrics.settle_time)
    summary.update({
        "scenario": scenario.name,
        "mode": "inprocess",
        "wall_time_s": wall,
        "real_time_factor": world.t / wall if wall > 0 else None,
        "complete": complete,
    })
    write_summary(out, summary)
    return RunResult(out, summary, complete, recording.events)
