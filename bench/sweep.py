"""Benchmark: a sweep's throughput on local workers, and its overhead per run.

Not a test. Runs one sweep of ``--runs`` short transport runs (the equal-share beam, a grid of
grasp errors, ``--duration`` s of simulated time each) with ``--jobs 1`` and ``--jobs 2``
(``fleet.study.run_sweep`` into a fresh folder each time, workers started anew), in
interleaved rounds, and reports the medians over rounds of:

- throughput: runs per second of wall time over the whole sweep (workers' start included),
  and the ratio of 2 jobs to 1 (the issue asks at least 1.8 on a 2-core machine);
- overhead per run: the sweep's wall time with 1 job less the sum of its runs' own world loops
  (``run_wall_s``), per run: loading the scenario, building the world, the recording's summary,
  the result row, the dispatch to the worker and the worker's start spread over the runs (the
  issue asks under 0.3 s);
- within the worker: ``wall_time_s - run_wall_s`` per run (the part of the overhead spent in
  the worker, from the scenario's data to the row).

    python bench/sweep.py [--runs 8] [--duration 2] [--rounds 3]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fleet.study import load_sweep, run_sweep  # noqa: E402

SPEC = """\
name: bench
scenarios: [{scenario}]
set: [duration={duration}, metrics.settle_time={settle}, "robots.rear.anchor_belief=[-0.7, 0]"]
grid:
  grasp_error: {{path: robots.rear.anchor_belief.0, relative: true, values: {values}}}
metrics: [internal_force_rms]
"""


def one(spec: Path, jobs: int) -> dict[str, float]:
    sweep = load_sweep(spec)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        rows = run_sweep(sweep, tmp, jobs=jobs, progress=False)
        wall = time.perf_counter() - t0
    assert all(r["status"] == "ok" for r in rows), rows
    n = len(rows)
    loops = sum(r["run_wall_s"] for r in rows)
    return {"throughput": n / wall, "overhead": (wall * jobs - loops) / n,
            "in_worker": sum(r["wall_time_s"] - r["run_wall_s"] for r in rows) / n,
            "loop": loops / n}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "bench.yaml"
        values = [round(0.001 * i, 4) for i in range(args.runs)]
        spec.write_text(SPEC.format(
            scenario=ROOT / "scenarios" / "transport" / "strategies" / "equal_share.yaml",
            duration=args.duration, settle=args.duration / 2, values=values))
        results: dict[int, list[dict[str, float]]] = {1: [], 2: []}
        for k in range(args.rounds):
            for jobs in ((1, 2) if k % 2 == 0 else (2, 1)):
                results[jobs].append(one(spec, jobs))
                print(f"round {k + 1} jobs {jobs}: {results[jobs][-1]}", file=sys.stderr)
    med = {j: {key: statistics.median(r[key] for r in rs) for key in rs[0]}
           for j, rs in results.items()}
    load = os.getloadavg()
    print(f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, {platform.node()}, "
          f"{os.cpu_count()} cores, load {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}; "
          f"{args.runs} runs of {args.duration:g} s, {args.rounds} rounds (medians)")
    print("| jobs | runs/s | run's own loop (s) | overhead per run (s) | in the worker (s) |")
    print("|---|---|---|---|---|")
    for j in (1, 2):
        m = med[j]
        print(f"| {j} | {m['throughput']:.3f} | {m['loop']:.3f} | {m['overhead']:.3f} | "
              f"{m['in_worker']:.3f} |")
    print(f"throughput 2 jobs / 1 job: {med[2]['throughput'] / med[1]['throughput']:.2f} "
          "(target >= 1.8); overhead per run with 1 job: "
          f"{med[1]['overhead']:.3f} s (target < 0.3 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
