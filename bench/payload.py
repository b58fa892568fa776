"""Benchmark: the per-tick cost of the payload world, next to the robots' own steps.

Not a test. A transport tick of the world (``World.advance``, i.e. ``PinCoupling.advance`` of
:mod:`fleet.sim.coupling` around the robot bank) is the robots' steps (``RobotBank.step``)
plus the payload world around them: pin forces, the two half kicks of the pin impulses on
every robot and on the payload, floor friction, pymunk's drift (collisions included), the pin
wrench and the force averages the recording keeps, and the world's checks of the state. This
script times, in one process, for 3 robots around a triangular payload and for 8 around an
octagonal one (both on a rough floor between walls, carried along a line by ``equal_share``):

- ``tick``: ``World.advance`` of a closed-loop run from the start (the controllers run between
  the timed calls, as in the in-process runner);
- ``robot steps, in situ``: the robots' ``RobotBank.step`` calls inside ``World.advance``,
  each timed where it runs (a second closed-loop run, ``RobotBank.step`` wrapped in a clock);
- ``robot steps, replayed``: the same calls alone, with the very inputs the world gave them
  (captured once, in a warm-up run). They run faster there than in situ (warm caches), so
  this bounds the robots' part from below;
- ``closed-loop tick``: ``World.readings`` + every controller + ``World.advance``, the whole
  in-process tick without the recording;
- ``run tick``: the closed-loop tick plus the recording, as ``fleet run`` does it in process;
- ``collision checks``: the footprint checks ``World.advance`` runs every tenth tick, as a mean
  per tick (a median of the ticks would not see them);
- ``friction``: the floor friction of one physics step (``PayloadWorld.apply_friction``, the
  coupled law of :mod:`payload.friction`) against the law it replaced (two independent Coulomb
  laws, force ``mu m g`` and torque ``mu m g radius``), both on the very velocities the world
  gave the friction in the warm-up run, in a tight loop, interleaved.

Every fleet runs three times, its payload side on each path (``Fleet._world``):

- ``fused``: what a transport's world does by default, the coupling's fused steps (two C
  calls per physics step around the robots' step, chipmunk's step inside the second;
  ``fleet.sim.coupling._FusedSteps``);
- ``C``: step by step, every part its own call into C (``robot/csrc/fk_payload.c``) with
  pymunk's ``space.step`` between them, the robots' bank robot by robot: the default before
  the fused steps;
- ``Python``: the reference, the payload side in Python.

All three give the same bits: the runs must end in the same state. The robots' own steps are
compiled on every path. ``payload + pins = tick - robot steps (in situ)`` is the payload
world's overhead; the target is that it stays under 25 % of a recorded run's tick. The
measurements are interleaved: every round times each kind once for each fleet, in an order
that rotates from round to round, so a burst of load on the machine hits all kinds alike; the
table shows medians over the rounds of the per-round medians. The medians leave out the rare
expensive ticks (the payload nearly at rest: the stop check, Newton's method); the second
table gives the means, which is what a run pays, in this thread's CPU time
(``time.thread_time_ns``: on a loaded machine the wall clock's mean is dominated by the ticks in
which the process was preempted): ``World.advance`` and the robots' steps per call, the
closed-loop and the run tick over the whole loop.

    python bench/payload.py [--rounds 10] [--ticks 1000] [--profile]
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable

# Run as a script, this file's folder comes first on sys.path, and this file would shadow the
# ``payload`` package that the world imports.
if sys.path and os.path.abspath(sys.path[0] or ".") == os.path.dirname(os.path.abspath(__file__)):
    del sys.path[0]

import numpy as np  # noqa: E402 - after the sys.path fix above
import pymunk  # noqa: E402

from fleet.scenario import Scenario, from_dict  # noqa: E402
from fleet.sim.bank import RobotBank  # noqa: E402
from fleet.sim.collisions import Collisions  # noqa: E402
from fleet.sim.parts import build_parts  # noqa: E402
from fleet.sim.runner import build_nodes  # noqa: E402
from fleet.sim.world import World  # noqa: E402

TARGET = 0.25  # payload + pins, as a fraction of a tick
PATHS = ("fused", "C", "Python")  # the payload side's paths (Fleet._world)
IN_SITU = {"kick": "kick_rates", "ee": "ee_states"}  # timed RobotBank methods
# the robots' steps are timed around RobotBank.step, their kick rates and end-effector states
# around the bank's calls on the step-by-step paths (a plant holds its step_lists, kick and
# ee_state as instance attributes, the compiled kernel's or the Python ones, so the class
# cannot wrap them; the fused steps compute them inside their C)
GAINS = {"kv": 20, "kp": 100, "kf": 0.2}
ARM_OUT = 0.55  # m, from the anchor out to the arm mount
MOUNT = 0.216  # m, axle midpoint to arm mount along the heading (d + L_a of the defaults)


def fleet_scenario(n: int, duration: float = 1.0) -> dict:
    """``n`` robots (3 or 8) around a regular polygonal payload, all heading along +x, each
    arm reaching in to an anchor near a vertex (3) or an edge (8); the plan is a line at
    0.3 m/s on a floor with Coulomb friction, between two walls and past a crate."""
    if n == 3:  # the paper's Fig. 1: a triangle
        R, anchor_r, phase = 0.8, 0.62, math.pi / 2
    elif n == 8:
        R, anchor_r, phase = 1.0, 0.85, 0.0
    else:
        raise ValueError("the benchmark fleets have 3 or 8 robots")
    vertex = math.pi / n if n == 8 else 0.0  # octagon: anchors on the edge midpoints' rays
    verts = [[round(R * math.cos(phase + vertex + 2 * math.pi * k / n), 9),
              round(R * math.sin(phase + vertex + 2 * math.pi * k / n), 9)] for k in range(n)]
    robots = []
    for k in range(n):
        a = phase + 2 * math.pi * k / n
        ax, ay = anchor_r * math.cos(a), anchor_r * math.sin(a)
        slot = [ax + ARM_OUT * math.cos(a) - MOUNT, ay + ARM_OUT * math.sin(a), 0.0]
        robots.append({"name": f"r{k}", "slot": slot, "anchor": [ax, ay],
                       "strategy": {"kind": "equal_share"}, "controller": {"gains": GAINS}})
    return {
        "name": f"bench-payload-{n}",
        "duration": duration,
        "metrics": {"settle_time": 0.5 * duration},
        "payload": {"shape": {"kind": "polygon", "vertices": verts}, "mass": 4.0 * n,
                    "friction": {"mu": 0.2}},
        "plan": {"kind": "line", "start": [0.0, 0.0, 0.0], "velocity": [0.3, 0.0],
                 "ramp": 0.5 * duration},
        "environment": {"obstacles": [
            {"kind": "segment", "name": "north", "a": [-4.0, 3.0], "b": [8.0, 3.0]},
            {"kind": "segment", "name": "south", "a": [-4.0, -3.0], "b": [8.0, -3.0]},
            {"kind": "box", "name": "crate", "center": [5.0, 2.2], "size": [0.6, 0.6]},
        ]},
        "robots": robots,
    }


def old_friction(pw, vel: tuple[float, float, float], h: float) -> tuple[float, float, float]:
    """The floor friction law before the coupled one, as it stood in ``PayloadWorld``: Coulomb
    ``mu m g`` against the sliding velocity and ``mu m g radius`` against the spin, each
    saturating on its own (``radius``: 2/3 of the outline's mean distance from the frame
    origin). Returns the new velocities; for timing against :meth:`PayloadWorld.apply_friction`."""
    fr = pw.friction
    m, I = pw._mass, pw._moment
    radius = pw._old_radius
    vx, vy, w = vel
    jmax = fr.mu * m * fr.g * h
    sp = math.hypot(vx, vy)
    if sp > 0.0:
        j = min(jmax, m * sp)
        vx -= j * vx / sp / m
        vy -= j * vy / sp / m
    if radius > 0.0 and w != 0.0:
        jw = min(jmax * radius, I * abs(w))
        w -= math.copysign(jw, w) / I
    b = pw.body
    b.velocity = (vx, vy)
    b.angular_velocity = w
    pw._vel = (vx, vy, w)
    pw._fric = [0.0, 0.0, 0.0]
    return vx, vy, w


class Fleet:
    """One benchmark fleet: its scenario, and the ``step_lists`` inputs of a warm-up run."""

    def __init__(self, n: int, ticks: int, path: str = "fused") -> None:
        assert path in PATHS
        self.n = n
        self.path = path  # the payload side's path (see _world)
        self.key = (n, path)
        self.scenario: Scenario = from_dict(fleet_scenario(n, duration=ticks * 1e-3))
        # per tick, the robots' steps: (time, q, zd, torques, h) of each RobotBank.step call
        self.calls: list[list[tuple[float, list, list, list, float]]] = []
        world, nodes = self._build()
        world.coupling.fused = False  # the warm-up step by step: its friction calls captured
        self.ticks = world.n_ticks
        current: list[tuple[float, list, list, list, float]] = []
        bank = world.bank
        step = bank.step

        def capture(t0: float, taus, h: float, _step=step) -> None:
            current.append((t0, [list(q) for q in bank.q], [list(z) for z in bank.zd],
                            np.asarray(taus, float).tolist(), h))
            _step(t0, taus, h)

        bank.step = capture  # type: ignore[method-assign]
        pw = world.payload
        self.friction_inputs: list[tuple[tuple[float, float, float], float]] = []
        apply = pw._friction_from  # what apply_friction and kick_and_friction call

        def capture_friction(vel: tuple[float, float, float], h: float,
                             _apply=apply) -> tuple[float, float]:
            self.friction_inputs.append((vel, pw.body.angle))
            return _apply(vel, h)

        pw._friction_from = capture_friction
        for _ in range(self.ticks):
            commands = self._commands(world, nodes)
            world.advance(commands)
            self.calls.append(current[:])
            current.clear()
        self.final = self._state(world)

    def _build(self) -> tuple[World, dict]:
        return self._world(), build_nodes(self.scenario)

    def _world(self) -> World:
        """A world of this fleet, its payload side on this fleet's path: ``fused`` (the
        coupling's fused steps, :class:`fleet.sim.coupling._FusedSteps`: two C calls per
        physics step around the robots' step, pymunk's in the second; the robot bank
        batched, as they need and a transport's world has by default), ``C`` (step by step,
        each of the payload world's friction and pins (``PayloadWorld.use_compiled``) and the
        robots' side of the pins (each plant's ``kick`` and ``ee_state``) its own call into
        C, the bank robot by robot: a transport's world before the fused steps), or ``Python``
        (those in Python, the bank robot by robot); the robots' own steps compiled on every
        path."""
        world = World(self.scenario, build_parts(self.scenario, batch=self.path == "fused"))
        assert world.payload is not None, "a transport"
        world.payload.use_compiled(self.path != "Python")
        world.coupling.fused = self.path == "fused"
        if self.path == "Python":
            bank = world.bank
            for plant in bank.plants:
                for attr in ("kick", "ee_state"):
                    plant.__dict__.pop(attr, None)  # the compiled one, if any
            bank._kick = [p.kick for p in bank.plants]  # what the bank bound at its start
            bank._ee_state = [p.ee_state for p in bank.plants]
        return world

    @staticmethod
    def _commands(world: World, nodes: dict) -> dict:
        return {name: nodes[name].command(r.t, r.q, r.zd, r.F).tau_m
                for name, r in world.readings().items()}

    @staticmethod
    def _state(world: World) -> tuple:
        return (world.payload.pose(), tuple(tuple(q) for q in world.bank.q))

    def time_ticks(self) -> tuple[list[int], list[int], list[int], int]:
        """A closed-loop run from the start: per tick, ns of ``World.advance`` and of the whole
        tick (readings, controllers, advance) on the wall clock, ns of this thread's CPU time
        in ``World.advance``; and the thread's CPU time of the whole loop (ns)."""
        world, nodes = self._build()
        clock, cpu = time.perf_counter_ns, time.thread_time_ns
        advance, command = world.advance, self._commands
        t_adv, t_tick, c_adv = [], [], []
        c_start = cpu()
        for _ in range(self.ticks):
            t0 = clock()
            commands = command(world, nodes)
            c1 = cpu()
            t1 = clock()
            advance(commands)
            t2 = clock()
            c2 = cpu()
            t_adv.append(t2 - t1)
            t_tick.append(t2 - t0)
            c_adv.append(c2 - c1)
        c_all = cpu() - c_start
        assert self._state(world) == self.final, "the run is not deterministic"
        return t_adv, t_tick, c_adv, c_all

    def time_run(self) -> tuple[list[int], int]:
        """The in-process runner's loop (readings, controllers, recording, advance, events),
        recording into a temporary folder: ns per tick (wall clock), and the thread's CPU time
        of the whole loop (ns)."""
        world, nodes = self._build()
        clock = time.perf_counter_ns
        out = []
        with tempfile.TemporaryDirectory() as tmp, world.open_recorder(tmp) as rec:
            c_start = time.thread_time_ns()
            for _ in range(self.ticks):
                t0 = clock()
                commands = self._commands(world, nodes)
                world.record(rec, commands)
                world.advance(commands)
                for kind, data in world.pop_events():
                    rec.event(world.t, kind, **data)
                out.append(clock() - t0)
            c_all = time.thread_time_ns() - c_start
        return out, c_all

    def time_steps_in_situ(self) -> dict[str, list[int]]:
        """A closed-loop run from the start with ``RobotBank.step``, ``RobotBank.kick_rates``
        and ``RobotBank.ee_states`` wrapped in a clock: per tick, ns spent inside each during
        ``World.advance`` (the last two are the robots' side of the pin coupling: the kick rate
        ``H^-1 J^T F`` and the end-effector state for the pin force, once per robot and physics
        step)."""
        clock, cpu = time.perf_counter_ns, time.thread_time_ns
        spent = dict.fromkeys(["in situ", "in situ cpu", *IN_SITU, "collisions"], 0)
        originals = {key: getattr(RobotBank, attr) for key, attr in IN_SITU.items()}
        bank_step = RobotBank.step

        def timed(key: str, method: Callable) -> Callable:
            def wrapper(*args):
                t0 = clock()
                out = method(*args)
                spent[key] += clock() - t0
                return out
            return wrapper

        def timed_cpu(method: Callable) -> Callable:  # the robots' steps, also in CPU time
            def wrapper(*args):
                c0 = cpu()
                t0 = clock()
                out = method(*args)
                spent["in situ"] += clock() - t0
                spent["in situ cpu"] += cpu() - c0
                return out
            return wrapper

        out: dict[str, list[int]] = {key: [] for key in spent}
        try:
            for key, attr in IN_SITU.items():
                setattr(RobotBank, attr, timed(key, originals[key]))
            RobotBank.step = timed_cpu(bank_step)  # type: ignore[method-assign]
            world, nodes = self._build()
            collisions = world.collisions
            assert isinstance(collisions, Collisions), "a transport"
            check = collisions.check  # every COLLISION_EVERY ticks: medians miss it
            collisions.check = timed("collisions", check)  # type: ignore[method-assign]
            for _ in range(self.ticks):
                commands = self._commands(world, nodes)
                for key in spent:
                    spent[key] = 0
                world.advance(commands)
                for key, ns in spent.items():
                    out[key].append(ns)
        finally:
            for key, attr in IN_SITU.items():
                setattr(RobotBank, attr, originals[key])
            RobotBank.step = bank_step  # type: ignore[method-assign]
        assert self._state(world) == self.final, "the run is not deterministic"
        return out

    def time_steps(self) -> list[int]:
        """Per tick, ns of the robots' steps alone (``RobotBank.step`` of a bank of this
        path's kind), on the inputs the world gave them, each call timed on its own (the
        state put back in the bank before it, untimed)."""
        bank = self._world().bank
        clock = time.perf_counter_ns
        step = bank.step
        out = []
        for calls in self.calls:
            ns = 0
            for t, q, z, taus, h in calls:
                bank._set([list(x) for x in q], [list(x) for x in z])
                t0 = clock()
                step(t, taus, h)
                ns += clock() - t0
            out.append(ns)
        return out


    def time_friction(self, old: bool) -> list[int]:
        """Per physics step, ns of the floor friction (the coupled law on this fleet's path, or
        the old law) on the velocities of the warm-up run, each step from its recorded state."""
        world = self._world()
        pw = world.payload
        body = self.scenario.setup.payload
        assert body is not None and pw is not None, "a transport"
        verts = body.shape.outline()
        pw._old_radius = 2.0 / 3.0 * sum(math.hypot(*v) for v in verts) / len(verts)
        b = pw.body
        clock = time.perf_counter_ns
        h = world.dt
        out = []
        for vel, angle in self.friction_inputs:
            b.angle = angle
            pw._vel = vel
            if old:
                t0 = clock()
                old_friction(pw, vel, h)
                out.append(clock() - t0)
            else:
                t0 = clock()
                pw.apply_friction(h)
                out.append(clock() - t0)
        return out


def profile(fleet: Fleet, top: int = 18) -> None:
    """cProfile of ``World.advance`` over a closed-loop run (the controllers not profiled)."""
    import cProfile
    import pstats

    world, nodes = fleet._build()
    prof = cProfile.Profile()
    for _ in range(fleet.ticks):
        commands = fleet._commands(world, nodes)
        prof.enable()
        world.advance(commands)
        prof.disable()
    print(f"--- profile of World.advance, {fleet.n} robots, {fleet.key[1]} payload path, "
          f"{fleet.ticks} ticks "
          "(cProfile inflates Python call overhead)")
    pstats.Stats(prof).sort_stats("tottime").print_stats(top)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=10, help="interleaved rounds")
    parser.add_argument("--ticks", type=int, default=1000, help="control ticks (1 ms) per run")
    parser.add_argument("--profile", action="store_true", help="also print a cProfile")
    args = parser.parse_args()

    load0 = os.getloadavg()
    fleets = [Fleet(n, args.ticks, path) for n in (3, 8) for path in PATHS]
    for f in fleets:
        assert f.final == fleets[0 if f.n == 3 else len(PATHS)].final, \
            f"{f.n} robots: the {f.path} payload path differs from the fused one"
    kinds = ("tick", "tick mean", "steps", "closed", "closed mean", "run", "run mean",
             "collisions", "friction", "old friction", "in situ", "in situ mean", *IN_SITU)
    Key = tuple[int, str]
    per_round: dict[tuple[Key, str], list[float]] = {(f.key, k): [] for f in fleets
                                                     for k in kinds}

    def ticks(f: Fleet) -> Callable[[], None]:
        def job() -> None:
            adv, whole, cpu_adv, cpu_all = f.time_ticks()
            per_round[f.key, "tick"].append(statistics.median(adv) / 1e3)
            per_round[f.key, "tick mean"].append(statistics.mean(cpu_adv) / 1e3)
            per_round[f.key, "closed"].append(statistics.median(whole) / 1e3)
            per_round[f.key, "closed mean"].append(cpu_all / len(whole) / 1e3)
        return job

    def in_situ(f: Fleet) -> Callable[[], None]:
        def job() -> None:
            for key, ns in f.time_steps_in_situ().items():
                if key == "in situ cpu":
                    per_round[f.key, "in situ mean"].append(statistics.mean(ns) / 1e3)
                    continue
                stat = statistics.mean if key == "collisions" else statistics.median
                per_round[f.key, key].append(stat(ns) / 1e3)
        return job

    def steps(f: Fleet) -> Callable[[], None]:
        def job() -> None:
            per_round[f.key, "steps"].append(statistics.median(f.time_steps()) / 1e3)
        return job

    def run(f: Fleet) -> Callable[[], None]:
        def job() -> None:
            ns, cpu_all = f.time_run()
            per_round[f.key, "run"].append(statistics.median(ns) / 1e3)
            per_round[f.key, "run mean"].append(cpu_all / len(ns) / 1e3)
        return job

    def friction(f: Fleet) -> Callable[[], None]:
        def job() -> None:
            for old, key in ((False, "friction"), (True, "old friction")):
                per_round[f.key, key].append(statistics.median(f.time_friction(old)) / 1e3)
        return job

    jobs = [make(f) for f in fleets for make in (ticks, in_situ, steps, run, friction)]
    for r in range(args.rounds):
        k = r % len(jobs)
        for job in jobs[k:] + jobs[:k]:
            job()
    load1 = os.getloadavg()

    def med(key: Key, kind: str) -> float:
        return statistics.median(per_round[key, kind])

    now = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    print(f"payload benchmark, {now}, Python {platform.python_version()}, numpy "
          f"{np.__version__}, pymunk {pymunk.version}, {args.rounds} rounds x {args.ticks} "
          f"ticks, physics and control 1 ms; load average {load0[0]:.1f} at the start, "
          f"{load1[0]:.1f} at the end ({os.cpu_count()} cores)")
    print()
    keys = [f.key for f in fleets]
    w = 44

    def row(label: str, values: dict[Key, float], unit: str = "",
            only: list[Key] | None = None) -> None:
        print(f"{label:<{w}}" + "".join(
            f"{values[k]:9.1f}{unit:<2}" if only is None or k in only else f"{'-':>9}  "
            for k in keys))

    def of(kind: str) -> dict[Key, float]:
        return {k: med(k, kind) for k in keys}

    print(f"{'median us per tick (payload path)':<{w}}"
          + "".join(f"{f'{n} {path}':>11}" for n, path in keys))
    tick = of("tick")
    row("World.advance (tick)", tick)
    row("  robots' steps (RobotBank.step), in situ", of("in situ"))
    over = {k: tick[k] - med(k, "in situ") for k in keys}
    row("  payload + pins", over)
    row("  payload + pins, % of the tick", {k: 100 * over[k] / tick[k] for k in keys}, " %")
    step_by_step = [k for k in keys if k[1] != "fused"]  # the fused path has them in C
    row("    of which robots' kick rate H^-1 J^T F", of("kick"), only=step_by_step)
    row("    of which robots' ee_state", of("ee"), only=step_by_step)
    row("    of which the rest (pymunk, pins)",
        {k: over[k] - med(k, "kick") - med(k, "ee") for k in keys}, only=step_by_step)
    row(f"collision checks (1 tick in {World.COLLISION_EVERY}), mean", of("collisions"))
    row("floor friction, coupled (per step)", of("friction"))
    row("floor friction, the old law (per step)", of("old friction"))
    row("  coupled - old, % of the tick",
        {k: 100 * (med(k, "friction") - med(k, "old friction")) / tick[k] for k in keys}, " %")
    row("robots' steps (RobotBank.step), replayed", of("steps"))
    row("closed-loop tick (with controllers)", of("closed"))
    closed = {k: over[k] / med(k, "closed") for k in keys}
    row("  payload + pins, % of it", {k: 100 * closed[k] for k in keys}, " %")
    row("run tick (closed loop + recording)", of("run"))
    runs = {k: over[k] / med(k, "run") for k in keys}
    row("  payload + pins, % of it", {k: 100 * runs[k] for k in keys}, " %")
    print(f"{'mean CPU us per tick (what a run pays)':<{w}}")
    row("World.advance (tick), mean", of("tick mean"))
    row("  robots' steps, in situ, mean", of("in situ mean"))
    over_m = {k: med(k, "tick mean") - med(k, "in situ mean") for k in keys}
    row("  payload + pins, means", over_m)
    row("closed-loop tick, mean", of("closed mean"))
    row("run tick (closed loop + recording), mean", of("run mean"))
    runs_m = {k: over_m[k] / med(k, "run mean") for k in keys}
    row("  payload + pins, % of it (means)", {k: 100 * runs_m[k] for k in keys}, " %")
    print()
    for n in (3, 8):
        f, c, p = (n, "fused"), (n, "C"), (n, "Python")
        verdict = "meets" if runs[f] < TARGET else "misses"
        print(f"{n} robots: payload + pins {over[f]:.1f} us fused, {over[c]:.1f} us with C "
              f"step by step ({over[f] / over[c]:.2f}x), {over[p]:.1f} us with Python; "
              f"{100 * runs[f]:.1f} % of a recorded run's tick fused {verdict} the "
              f"{100 * TARGET:.0f} % target ({100 * runs[c]:.1f} % C step by step, "
              f"{100 * runs[p]:.1f} % Python); by the means {100 * runs_m[f]:.1f} % fused, "
              f"{100 * runs_m[c]:.1f} % C step by step, {100 * runs_m[p]:.1f} % Python; tick "
              f"round medians {min(per_round[f, 'tick']):.1f}..{max(per_round[f, 'tick']):.1f}"
              " us (fused)")
    if args.profile:
        for f in fleets:
            profile(f)


if __name__ == "__main__":
    main()
