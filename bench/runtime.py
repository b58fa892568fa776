"""Benchmark: the runtime, in process and distributed (one process per controller, Zenoh).

Not a test. Runs the same scenario with 1, 3 and 6 robots (the paper's first test side by side,
robot ``i`` on the line ``y = 2 i``; no payload, so the robots do not interact) at a 1 ms
control period and 1 ms physics step, in ``inprocess`` and ``lockstep`` modes (and
``lockstep`` with ``time.actuation_delay: 1``, which overlaps the world's physics with the
controllers' computation), and reports for each: control ticks per second of wall time, the
real-time factor (simulated s per wall s), the median and 99th percentile of one tick's wall
time, the CPU time the world's process spends per tick (all its threads; in process that is
the controllers too), and the ratio of the lockstep real-time factor to the in-process one.

Timing is the world loop's own (``summary.json``: ``wall_time_s``, ``step_median_s``,
``step_p99_s``): process start-up and the join handshake are not in it. Rounds are interleaved
(every round runs each configuration once, in an order that rotates), and the table shows the
median over the rounds, so a burst of load on the machine hits all configurations alike.

    /root/venv/bin/python bench/runtime.py [--robots 1 3 6] [--duration 2] [--rounds 3]
"""

from __future__ import annotations

import argparse
import copy
import datetime
import os
import platform
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleet.runtime.supervisor import run_distributed  # noqa: E402
from fleet.scenario import Scenario, from_dict  # noqa: E402
from fleet.sim.runner import run  # noqa: E402

TARGETS = {("lockstep", 3): 2.0, ("inprocess", 3): 20.0}  # real-time factor

_GAINS = {"kv": 10, "kp": 25, "kf": 10, "k2": 5, "xi": 2, "kpv": 4, "kpw": 8, "k5": 0, "k6": 0}


def fleet_scenario(n: int, duration: float) -> Scenario:
    """``n`` robots on parallel lines, 1 ms control period and physics step."""
    robots = []
    for i in range(n):
        y = 2.0 * i
        robots.append({
            "name": f"r{i + 1}",
            "controller": {"gains": dict(_GAINS)},
            "task": {
                "ee": {"kind": "sine", "start": [0.0, y], "speed": 1.0,
                       "amplitude": 0.25 - 0.02 * i, "wavenumber": 1.0 + 0.1 * i},
                "base": {"kind": "line", "start": [0.0, y], "velocity": [1.0, 0.0]},
            },
        })
    return from_dict({
        "name": f"bench-{n}-robots",
        "duration": duration,
        "time": {"physics_dt": 0.001, "control_period": 0.001},
        "metrics": {"settle_time": duration / 2},
        "robots": robots,
    })


def measure(sc: Scenario, mode: str, out: Path) -> dict[str, float]:
    if mode == "inprocess":
        summary = run(sc, out, progress=False).summary
    else:
        delay = mode.endswith("+delay")
        d = copy.deepcopy(sc.to_dict())
        d["time"]["actuation_delay"] = 1 if delay else 0
        res = run_distributed(from_dict(d), out, mode="lockstep", progress=False)
        if res.exit_code != 0:
            raise RuntimeError(f"{mode} run failed with {res.exit_code}")
        summary = res.summary
    if summary.get("faults"):
        raise RuntimeError(f"{mode}: faults {summary['faults']}")
    wall = summary["wall_time_s"]
    return {
        "steps_per_s": summary["ticks"] / wall,
        "rtf": summary["real_time_factor"],
        "median_us": summary["step_median_s"] * 1e6,
        "p99_us": summary["step_p99_s"] * 1e6,
        "world_cpu_us": summary["loop_cpu_s"] / summary["ticks"] * 1e6,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[1, 3, 6])
    ap.add_argument("--modes", nargs="+", default=["inprocess", "lockstep", "lockstep+delay"],
                    choices=["inprocess", "lockstep", "lockstep+delay"])
    ap.add_argument("--duration", type=float, default=2.0, help="simulated s per run")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)

    configs = [(n, m) for n in args.robots for m in args.modes]
    results: dict[tuple[int, str], list[dict[str, float]]] = {c: [] for c in configs}
    scenarios = {n: fleet_scenario(n, args.duration) for n in args.robots}
    with tempfile.TemporaryDirectory(prefix="fleet-bench-") as tmp:
        for r in range(args.rounds):
            order = configs[r % len(configs):] + configs[: r % len(configs)]
            for n, mode in order:
                out = Path(tmp) / f"{n}-{mode}-{r}"
                results[(n, mode)].append(measure(scenarios[n], mode, out))
                print(f"round {r + 1}/{args.rounds}: {n} robot(s) {mode}: "
                      f"{results[(n, mode)][-1]['rtf']:.2f}x", file=sys.stderr)

    def med(n: int, mode: str, key: str) -> float:
        return statistics.median(x[key] for x in results[(n, mode)])

    print(f"# fleet runtime benchmark, {datetime.date.today()}, {platform.node()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}; "
          f"{args.duration:g} s simulated per run, median of {args.rounds} rounds\n")
    print("| robots | mode | steps/s | real-time factor | step median (us) | step p99 (us) "
          "| world CPU/step (us) | vs inprocess | target |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---|")
    for n, mode in configs:
        rtf = med(n, mode, "rtf")
        ratio = ""
        if mode != "inprocess" and (n, "inprocess") in results:
            ratio = f"{rtf / med(n, 'inprocess', 'rtf'):.2f}"
        target = TARGETS.get((mode, n))
        verdict = "" if target is None else (f">= {target:g}x: " +
                                             ("met" if rtf >= target else "missed"))
        print(f"| {n} | {mode} | {med(n, mode, 'steps_per_s'):,.0f} | {rtf:.2f}x | "
              f"{med(n, mode, 'median_us'):,.0f} | {med(n, mode, 'p99_us'):,.0f} | "
              f"{med(n, mode, 'world_cpu_us'):,.0f} | {ratio} | {verdict} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
