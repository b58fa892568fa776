"""Benchmark: the compiled robot kernel against the generated Python tick, one robot at a time
and batched.

Not a test. A robot tick is one ``RedundancyController.compute`` plus one ``Plant.step_lists``
(1 ms), over the closed loop of the paper's test 1 (end-effector on a sine, base on a line,
references precomputed), as the world and its nodes call them. Kinds, timed in the same run:

- ``python``: both on the generated Python (``FLEET_KERNEL=python``), the reference;
- ``compiled``: both on the compiled kernel, one call per robot (what every run now gets);
- ``batched N`` (N = 1, 3, 16, 64): N robots of different parameters (masses and inertias
  scaled by 0.8-1.2), each tick one ``ControllerBatch.compute`` and one ``PlantBatch.step`` for
  all of them, on arrays (the entry points a robot bank calls); per robot-tick.

Before timing, the compiled closed loop is checked against the Python one bit for bit (every
command and state of the run). Rounds are interleaved: each times every kind once, in an order
that rotates, so a burst of load hits all kinds alike; the table gives the medians over rounds
of each round's mean per robot-tick, and the ratios to the Python tick of the same run.

    python bench/kernel.py [--rounds 15] [--ticks 2000]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time

import numpy as np

import robot.trajectory as tr
from robot import kernel
from robot.controller import RedundancyController, Reference
from robot.ik import initial_q
from robot.model import WMMParams
from robot.plant import Plant

DT = 1e-3
BATCH = (1, 3, 16, 64)
TARGETS = {"compiled": 10.0, "batched": 30.0}  # x faster than the Python tick (issue 10)


class Loop:
    """The paper's test 1: parameters, start, and every tick's reference (object and packed)."""

    def __init__(self, ticks: int) -> None:
        self.params = WMMParams()
        ee, base = tr.Sine((0.0, 0.0), 1.0, 0.25, 1.0), tr.Line((0.0, 0.0), (1.0, 0.0))
        self.q0 = initial_q(self.params, (0.0, 0.0), 0.0, (0.0, 0.0)).tolist()
        self.refs = []
        for k in range(ticks):
            x, v, a = ee.sample(k * DT)
            self.refs.append(Reference(x, v, a, (0.0, 0.0), base.unicycle(k * DT)))
        self.packed = [np.array(kernel.pack_reference(r)) for r in self.refs]

    def single(self, mode: str) -> tuple[float, list]:
        """One robot, one call at a time, on ``mode``'s path: (s per tick, the run's log)."""
        os.environ[kernel.ENV] = mode
        plant, ctrl = Plant(self.params), RedundancyController(self.params)
        compute, step = ctrl.compute, plant.step_lists
        q, zd, F = self.q0, [0.0] * 4, (0.0, 0.0)
        log = []
        t0 = time.perf_counter()
        for k, ref in enumerate(self.refs):
            out = compute(k * DT, q, zd, ref, F)
            q, zd = step(k * DT, q, zd, out.tau_m, DT)
            log.append((out, q, zd))
        return (time.perf_counter() - t0) / len(self.refs), log

    def batched(self, n: int, rng: np.random.Generator) -> float:
        """``n`` robots of different parameters in one batch call each per tick: s per
        robot-tick."""
        os.environ[kernel.ENV] = "c"
        base = self.params.as_dict()
        plants, ctrls = [], []
        for _ in range(n):
            scaled = {k: v * rng.uniform(0.8, 1.2) if k.startswith(("m", "I")) else v
                      for k, v in base.items()}
            p = WMMParams(**scaled)
            plants.append(Plant(p))
            ctrls.append(RedundancyController(p))
        pb, cb = kernel.PlantBatch(plants), kernel.ControllerBatch(ctrls)
        q, z = np.tile(self.q0, (n, 1)), np.zeros((n, 4))
        refs = [np.tile(r, (n, 1)) for r in self.packed]
        F = np.zeros((n, 2))
        t0 = time.perf_counter()
        for k, ref in enumerate(refs):
            tau, _, _, _ = cb.compute(k * DT, q, z, ref, F)
            q, z = pb.step(k * DT, q, z, tau, DT, F)
        return (time.perf_counter() - t0) / len(refs) / n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15, help="interleaved rounds")
    parser.add_argument("--ticks", type=int, default=2000, help="ticks per round")
    args = parser.parse_args()
    if not kernel.available():
        raise SystemExit(f"the compiled kernel is not built: {kernel.status()}")

    loop = Loop(args.ticks)
    _, ref_log = loop.single("python")
    _, c_log = loop.single("c")
    identical = all(a == b for a, b in zip(ref_log, c_log))
    assert identical, "the compiled closed loop differs from the Python one"

    rng = np.random.default_rng(0)
    kinds = ["python", "compiled", *(f"batched {n}" for n in BATCH)]
    jobs = {"python": lambda: loop.single("python")[0], "compiled": lambda: loop.single("c")[0]}
    for n in BATCH:
        jobs[f"batched {n}"] = lambda n=n: loop.batched(n, rng)
    per_round: dict[str, list[float]] = {k: [] for k in kinds}
    load_before = os.getloadavg()
    for r in range(args.rounds):
        order = kinds[r % len(kinds):] + kinds[: r % len(kinds)]
        for kind in order:
            per_round[kind].append(jobs[kind]() * 1e6)
    load_after = os.getloadavg()
    os.environ.pop(kernel.ENV, None)

    now = datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")
    print(f"kernel benchmark, {now}, Python {platform.python_version()}, "
          f"{os.cpu_count()} CPUs, load average {' '.join(f'{x:.2f}' for x in load_before)} "
          f"before, {' '.join(f'{x:.2f}' for x in load_after)} after; {args.rounds} rounds x "
          f"{args.ticks} ticks of test 1, dt = {DT * 1e3:g} ms")
    print(f"compiled closed loop == Python closed loop, bit for bit, {args.ticks} ticks: "
          f"{identical}")
    print()
    py = statistics.median(per_round["python"])
    print(f"{'':<12} {'us/robot-tick':>14} {'round spread':>17} {'x python':>9} {'target':>8}")
    for kind in kinds:
        xs = per_round[kind]
        med = statistics.median(xs)
        target = TARGETS.get(kind.split()[0])
        verdict = "" if target is None else (
            f">= {target:g}: {'met' if py / med >= target else 'missed'}")
        print(f"{kind:<12} {med:14.2f} {min(xs):8.2f}..{max(xs):<7.2f} {py / med:9.1f}  "
              f"{verdict}")


if __name__ == "__main__":
    main()
