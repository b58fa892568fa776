"""Peak memory of a run against its length (the speed issue's target: a 120 s run's within
20 % of a 10 s run's).

Each measurement is the max RSS (``ru_maxrss``) of a fresh ``python`` process that runs one
scenario in process, recording and summary included, and exits. Two scenarios: 3 robots on
parallel lines (``bench/runtime.py``'s fleet, 1 ms control period) and ``triangle_arc`` (3
robots carrying a payload); each for 10 s and 120 s of simulated time. Each is run twice: with
the summary as runs compute it (``streamed``: :func:`fleet.recording.summary.stream_summary`,
the recording read a time window at a time) and, for comparison in the same rounds, from the
whole recording loaded at once (``loaded``: ``compute_summary(load(out))``, what runs did
before). Rounds are interleaved, medians over the rounds; the load column is the median
machine load (1-minute average) at the measurements of the row.

    python bench/memory.py [--rounds 1] [--durations 10 120] [--only robots transport]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TRIANGLE = ROOT / "scenarios" / "transport" / "triangle_arc.yaml"

_CHILD = """
import resource, sys, tempfile
sys.path.insert(0, {root!r}); sys.path.append({bench!r})  # after: bench/payload.py
if {loaded!r}:
    import fleet.recording.summary as summary
    from fleet.recording import load

    def whole(out, settle_time, window=None):
        rec = load(out)
        return summary.compute_summary(rec, settle_time), rec

    summary.stream_summary = whole
from fleet.sim.runner import run
if {scenario!r} == "robots":
    from runtime import fleet_scenario
    sc = fleet_scenario(3, {dur})
else:
    from fleet.scenario import load as load_scenario
    sc = load_scenario({path!r}, ["duration={dur}", "metrics.settle_time={settle}"])
with tempfile.TemporaryDirectory() as d:
    assert run(sc, d, progress=False).complete
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def peak_rss_mb(scenario: str, duration: float, loaded: bool) -> float:
    """Max RSS (MB) of a fresh process running ``scenario`` (``robots`` or ``transport``) in
    process for ``duration`` s, its summary streamed or from the loaded recording."""
    code = _CHILD.format(root=str(ROOT), bench=str(ROOT / "bench"), loaded=loaded,
                         scenario=scenario, dur=duration, path=str(TRIANGLE),
                         settle=duration / 2)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return int(out.stdout.split()[-1]) / 1024


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--durations", type=float, nargs=2, default=[10.0, 120.0],
                    metavar=("SHORT", "LONG"), help="s of simulated time")
    ap.add_argument("--only", nargs="+", choices=["robots", "transport"],
                    default=["robots", "transport"])
    args = ap.parse_args(argv)
    short, long = args.durations
    cases = [(s, how) for s in args.only for how in ("streamed", "loaded")]
    mb: dict[tuple[str, str, float], list[float]] = {}
    load: dict[tuple[str, str], list[float]] = {}
    for r in range(args.rounds):
        for scenario, how in cases:
            for dur in (short, long):
                v = peak_rss_mb(scenario, dur, how == "loaded")
                mb.setdefault((scenario, how, dur), []).append(v)
                load.setdefault((scenario, how), []).append(os.getloadavg()[0])
                print(f"round {r + 1}: {scenario} {how} {dur:g} s: {v:.0f} MB "
                      f"(load {os.getloadavg()[0]:.1f})", file=sys.stderr, flush=True)
    print(f"\n| scenario | summary | {short:g} s (MB) | {long:g} s (MB) | ratio | load |")
    print("|---|---|---:|---:|---:|---:|")
    for scenario, how in cases:
        a = statistics.median(mb[scenario, how, short])
        b = statistics.median(mb[scenario, how, long])
        print(f"| {scenario} | {how} | {a:.0f} | {b:.0f} | {b / a:.2f}x | "
              f"{statistics.median(load[scenario, how]):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
