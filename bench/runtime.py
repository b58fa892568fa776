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

Modes: ``inprocess``; ``lockstep`` (one controller process per robot); ``lockstep+delay``;
``grouped`` (lockstep with ``time.controllers: grouped``, ``--hosts`` host processes). The
issue's set (``--issue``): in process 1, 3, 16, 64 and 256 robots; lockstep per robot and
grouped for 3 and 16; the README's first command (``scenarios/transport/box_corridor.yaml`` in
its default mode, lockstep, headless) with the CPU a tick summed over all its processes (the
children's CPU time of a ``--box-duration`` run less that of a 1 s run, over the ticks between:
start-up and join cancel); and the peak memory (max RSS of a child process running it) of a
2 s in-process run of 256 robots against a 0.5 s one. Each table row states the machine's load
average at its rounds.

``--baseline REV`` (with ``--issue``) runs the rows for a second checkout too (``git worktree
add`` of revision ``REV`` into a temporary folder, removed at the end; its robot kernel and
column codec built there), each run in a fresh process of its checkout, the two checkouts
alternating within every round, and prints both with their ratio (and each one's box_corridor
CPU a tick over its processes); ``--inprocess`` keeps only the in-process rows.

    python bench/runtime.py [--robots 1 3 6] [--duration 2] [--rounds 3]
    python bench/runtime.py --issue [--rounds 3]
    python bench/runtime.py --issue [--inprocess] --baseline main [--rounds 5]
    python bench/runtime.py --phases 3 64

``--phases`` times the phases of the in-process batched tick (the loop's own calls, wrapped;
medians over the ticks, us per call): the true state for the controllers (``readings``), the
references and the law batch (``controllers``), the record with its end-effector states, axle
midpoints and the recorder's calls inside, and the physics with the guard (``physics``).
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

# real-time factor (issue 24; issue 10's were 30x, 2x, 2x, 2x, 1x)
TARGETS = {("lockstep", 3): 2.5, ("inprocess", 3): 40.0, ("inprocess", 64): 4.0,
           ("inprocess", 256): 1.0, ("grouped", 16): 2.5, ("box_corridor", 4): 1.5}
BOX_CPU_TARGET_US = 600.0  # box_corridor's CPU a tick, summed over its processes (issue 24)
MEMORY_TARGET = 1.10  # peak RSS of the long run over the short one (issue 24)
DURATIONS = {1: 2.0, 3: 2.0, 16: 1.0, 64: 0.5, 256: 0.5}  # simulated s of the in-process rows
BOX = ROOT / "scenarios" / "transport" / "box_corridor.yaml"

_GAINS = {"kv": 10, "kp": 25, "kf": 10, "k2": 5, "xi": 2, "kpv": 4, "kpw": 8, "k5": 0, "k6": 0}


def fleet_scenario(n: int, duration: float) -> Scenario:
    """``n`` robots on parallel lines, 1 ms control period and physics step; the sine of
    robot ``i`` is the ``i % 16``-th robot's (beyond 16 robots the amplitude would turn
    negative and the wavenumber grow until the run diverges: 256 robots stopped at tick 70)."""
    robots = []
    for i0 in range(n):
        y = 2.0 * i0
        i = i0 % 16
        robots.append({
            "name": f"r{i0 + 1}",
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


def _children_cpu() -> float:
    """CPU time (s) of this process's waited-for children so far (user + system)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def measure(sc: Scenario, mode: str, out: Path, hosts: int = 2) -> dict[str, float]:
    cpu0 = _children_cpu()
    if mode == "inprocess":
        summary = run(sc, out, progress=False).summary
    else:
        delay = mode.endswith("+delay")
        d = copy.deepcopy(sc.to_dict())
        d["time"]["actuation_delay"] = 1 if delay else 0
        if mode == "grouped":
            d["time"]["controllers"] = "grouped"
            d["time"]["hosts"] = hosts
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
        "load": os.getloadavg()[0],
        # every process of a distributed run, start-up included (see cpu_per_tick_us)
        "children_cpu_s": _children_cpu() - cpu0,
        "ticks": summary["ticks"],
    }


def cpu_per_tick_us(long: dict[str, float], short: dict[str, float]) -> float:
    """CPU a tick (us) summed over a distributed run's processes (the world, the controllers,
    the supervisor): the children's CPU of a long run less that of a short one of the same
    scenario, over the ticks between, so that the processes' start-up and join cancel."""
    return ((long["children_cpu_s"] - short["children_cpu_s"])
            / (long["ticks"] - short["ticks"]) * 1e6)


def box_corridor(duration: float | None) -> Scenario:
    """The README's first command's scenario (its default mode, lockstep), headless."""
    from fleet.scenario import load

    over = [] if duration is None else [f"duration={duration}",
                                        f"metrics.settle_time={duration / 2}"]
    return load(BOX, over)


_PEAK = """
import json, resource, sys, tempfile
sys.path.insert(0, {root!r})
from fleet.scenario import from_dict
from fleet.sim.runner import run
sc = from_dict(json.loads(sys.stdin.read()))
with tempfile.TemporaryDirectory() as d:
    run(sc, d, progress=False)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def peak_rss_mb(n: int, duration: float, root: Path = ROOT) -> float:
    """Max RSS (MB) of a fresh process of the checkout at ``root`` running ``n`` robots in
    process for ``duration`` s (recording and summary included); the scenario goes in by
    standard input, so that the process imports only that checkout."""
    import json
    import subprocess

    code = _PEAK.format(root=str(root))
    out = subprocess.run([sys.executable, "-c", code],
                         input=json.dumps(fleet_scenario(n, duration).to_dict()),
                         capture_output=True, text=True, check=True, cwd=root)
    return int(out.stdout.split()[-1]) / 1024


_CHILD = """
import json, os, resource, sys, tempfile
sys.path.insert(0, {root!r})
from fleet.scenario import from_dict
sc = from_dict(json.loads(sys.stdin.read()))
with tempfile.TemporaryDirectory() as d:
    if sc.time.mode == "inprocess":
        from fleet.sim.runner import run
        s = run(sc, d, progress=False).summary
    else:
        from fleet.runtime.supervisor import run_distributed
        res = run_distributed(sc, d, progress=False)
        if res.exit_code != 0:
            raise SystemExit(f"the run failed with {{res.exit_code}}")
        s = res.summary
r = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({{"wall": s["wall_time_s"], "ticks": s["ticks"], "rtf": s["real_time_factor"],
                  "median": s["step_median_s"], "p99": s["step_p99_s"], "cpu": s["loop_cpu_s"],
                  "children": r.ru_utime + r.ru_stime, "load": os.getloadavg()[0]}}))
"""


def mode_scenario(sc: Scenario, mode: str, hosts: int = 2) -> Scenario:
    """``sc`` in time mode ``mode`` (``inprocess``, ``lockstep``, ``grouped``: lockstep with
    ``hosts`` controller hosts)."""
    d = copy.deepcopy(sc.to_dict())
    d["time"]["mode"] = "inprocess" if mode == "inprocess" else "lockstep"
    if mode == "grouped":
        d["time"]["controllers"] = "grouped"
        d["time"]["hosts"] = hosts
    return from_dict(d)


def measure_in(root: Path, sc: Scenario) -> dict[str, float]:
    """:func:`measure` of ``sc`` in its time mode, in a fresh process of the checkout at
    ``root`` (``children_cpu_s``: the CPU of the run's own child processes, start-up
    included)."""
    import json
    import subprocess

    code = _CHILD.format(root=str(root))
    out = subprocess.run([sys.executable, "-c", code], input=json.dumps(sc.to_dict()),
                         capture_output=True, text=True, check=True, cwd=root)
    s = json.loads(out.stdout.strip().splitlines()[-1])
    return {"steps_per_s": s["ticks"] / s["wall"], "rtf": s["rtf"],
            "median_us": s["median"] * 1e6, "p99_us": s["p99"] * 1e6,
            "world_cpu_us": s["cpu"] / s["ticks"] * 1e6, "load": s["load"],
            "children_cpu_s": s["children"], "ticks": s["ticks"]}


def checkout(rev: str, into: Path) -> Path:
    """A worktree of revision ``rev`` at ``into`` (``git worktree add --detach``), its compiled
    parts built as its own install would build them (the robot kernel; the column codec where
    it has one)."""
    import subprocess

    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(into),
                    rev], check=True)
    for build in ("robot/_kernel_build.py", "fleet/recording/_columns_build.py"):
        if (into / build).exists():
            subprocess.run([sys.executable, build], cwd=into, check=True, capture_output=True,
                           start_new_session=True)
    return into


def issue_ab(args: argparse.Namespace) -> int:
    """The issue's rows for this checkout and ``--baseline`` (``--inprocess``: the in-process
    rows only), each run in a fresh process of its checkout, the checkouts alternating within
    every round; medians and the ratio of the real-time factors."""
    import shutil
    import subprocess

    configs: list[tuple[str, int]] = [("inprocess", n) for n in DURATIONS]
    if not args.inprocess:
        configs += [(m, n) for n in (3, 16) for m in ("lockstep", "grouped")]
        configs += [("box_corridor", 4)]
    scen = {c: (box_corridor(args.box_duration) if c[0] == "box_corridor" else
                mode_scenario(fleet_scenario(c[1], DURATIONS[c[1]]), c[0], args.hosts))
            for c in configs}
    short_box = box_corridor(1.0)
    sides = ["after"] + (["before"] if args.baseline else [])
    results: dict[tuple[str, str, int], list[dict[str, float]]] = {
        (side, *c): [] for side in sides for c in configs}
    box_cpu: dict[str, list[float]] = {side: [] for side in sides}
    mem: dict[tuple[str, float], list[float]] = {(side, d): [] for side in sides
                                                 for d in (0.5, 2.0)}
    tmp = Path(tempfile.mkdtemp(prefix="fleet-bench-"))
    roots = {"after": ROOT}
    try:
        if args.baseline:
            roots["before"] = checkout(args.baseline, tmp / "baseline")
        runs = [(side, c) for c in configs for side in sides]
        for r in range(args.rounds):
            order = runs[r % len(runs):] + runs[: r % len(runs)]
            for side, c in order:
                res = measure_in(roots[side], scen[c])
                results[(side, *c)].append(res)
                if c[0] == "box_corridor":
                    box_cpu[side].append(cpu_per_tick_us(res, measure_in(roots[side],
                                                                          short_box)))
                print(f"round {r + 1}/{args.rounds}: {side} {c[0]} {c[1]}: {res['rtf']:.2f}x "
                      f"(load {res['load']:.1f})", file=sys.stderr)
            for side in (sides if r < args.memory_rounds else ()):
                for d in (0.5, 2.0):
                    mem[(side, d)].append(peak_rss_mb(256, d, roots[side]))
                    print(f"round {r + 1}: {side} peak RSS, 256 robots, {d:g} s: "
                          f"{mem[(side, d)][-1]:.0f} MB", file=sys.stderr)
    finally:
        if "before" in roots:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(roots["before"])], check=False)
        shutil.rmtree(tmp, ignore_errors=True)

    def med(c: tuple[str, str, int], key: str) -> float:
        return statistics.median(x[key] for x in results[c])

    print(f"# fleet benchmark (issue set), {datetime.date.today()}, {platform.node()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}; median of "
          f"{args.rounds} rounds" + (f"; before = {args.baseline}" if args.baseline else "")
          + "\n")
    print("| mode | robots | checkout | real-time factor | step median (us) | world CPU/step "
          "(us) | load (median) | after / before | target |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---|")
    for mode, n in configs:
        for side in sides:
            c = (side, mode, n)
            rtf = med(c, "rtf")
            ratio = (f"{rtf / med(('before', mode, n), 'rtf'):.2f}"
                     if side == "after" and args.baseline else "")
            target = TARGETS.get((mode, n))
            verdict = "" if target is None or side == "before" else (
                f">= {target:g}x: " + ("met" if rtf >= target else "missed"))
            print(f"| {mode} | {n} | {side} | {rtf:.2f}x | {med(c, 'median_us'):,.0f} | "
                  f"{med(c, 'world_cpu_us'):,.0f} | {med(c, 'load'):.1f} | {ratio} | "
                  f"{verdict} |")
    for side, v in box_cpu.items():
        if v:
            cpu = statistics.median(v)
            print(f"\nbox_corridor, {side}: CPU a tick summed over its processes "
                  f"({args.box_duration:g} s less 1 s): {cpu:,.0f} us (target <= "
                  f"{BOX_CPU_TARGET_US:g}: {'met' if cpu <= BOX_CPU_TARGET_US else 'missed'})")
    for side in sides:
        if mem[(side, 0.5)]:
            a, b = statistics.median(mem[(side, 0.5)]), statistics.median(mem[(side, 2.0)])
            print(f"\npeak RSS, 256 robots in process, {side}: 0.5 s run {a:.0f} MB, 2 s run "
                  f"{b:.0f} MB (ratio {b / a:.2f}; target <= {MEMORY_TARGET:.2f}: "
                  f"{'met' if b / a <= MEMORY_TARGET else 'missed'})")
    return 0


def phases(robots: list[int]) -> int:
    """Per-phase medians of the batched in-process tick (module docstring, ``--phases``)."""
    import time

    import fleet.recording.mcap_file as mcap
    import fleet.sim.bank as bank
    import fleet.sim.batch as batch
    import fleet.sim.world as world

    spans: dict[str, list[float]] = {}
    clock = time.perf_counter

    def wrap(cls: type, name: str, label: str) -> None:
        f = getattr(cls, name)
        times = spans.setdefault(label, [])

        def timed(*a, **k):
            t = clock()
            out = f(*a, **k)
            times.append(clock() - t)
            return out

        setattr(cls, name, timed)

    wrap(world.World, "true_arrays", "readings (true state as arrays)")
    wrap(batch.BatchLink, "compute", "controllers (references + one law batch)")
    wrap(batch.BatchLink, "keep", "keep the commands (for a later fault)")
    wrap(world.World, "record_batch", "record (all of it)")
    wrap(bank.RobotBank, "ee_states", "  of which end-effector states")
    wrap(bank.RobotBank, "axle_midpoints", "  of which axle midpoints")
    wrap(mcap.Recorder, "robot_tick", "  of which Recorder.robot_tick (per robot)")
    wrap(world.World, "advance_array", "physics (one PlantArrays step, guard)")
    print("| phase | " + " | ".join(f"{n} robots (us)" for n in robots) + " |")
    print("|---|" + "---:|" * len(robots))
    table: dict[str, list[str]] = {}
    ticks = []
    for n in robots:
        for v in spans.values():
            v.clear()
        with tempfile.TemporaryDirectory(prefix="fleet-bench-") as d:
            s = run(fleet_scenario(n, DURATIONS.get(n, 0.5)), d, progress=False).summary
        ticks.append(f"{s['step_median_s'] * 1e6:,.0f} (load {os.getloadavg()[0]:.1f})")
        for label, v in spans.items():
            per = statistics.median(v) if v else float("nan")
            if "per robot" in label:
                per *= n
                label = label.replace("(per robot)", "(all robots)")
            table.setdefault(label, []).append(f"{per * 1e6:,.1f}")
    print("| tick (median) | " + " | ".join(ticks) + " |")
    for label, cells in table.items():
        print(f"| {label} | " + " | ".join(cells) + " |")
    return 0


def issue(args: argparse.Namespace) -> int:
    """The issue's measurements, interleaved rounds, medians (see the module docstring)."""
    sizes = (1, 3, 16, 64, 256)
    configs: list[tuple[str, int]] = [("inprocess", n) for n in sizes]
    configs += [(m, n) for n in (3, 16) for m in ("lockstep", "grouped")]
    configs += [("box_corridor", 4)]
    scen = {n: fleet_scenario(n, DURATIONS[n]) for n in sizes}
    results: dict[tuple[str, int], list[dict[str, float]]] = {c: [] for c in configs}
    box_cpu: list[float] = []
    mem: dict[float, list[float]] = {0.5: [], 2.0: []}
    with tempfile.TemporaryDirectory(prefix="fleet-bench-") as tmp:
        for r in range(args.rounds):
            order = configs[r % len(configs):] + configs[: r % len(configs)]
            for mode, n in order:
                out = Path(tmp) / f"{n}-{mode}-{r}"
                if mode == "box_corridor":
                    res = measure(box_corridor(args.box_duration), "lockstep", out)
                    short = measure(box_corridor(1.0), "lockstep", Path(tmp) / f"short-{r}")
                    box_cpu.append(cpu_per_tick_us(res, short))
                else:
                    res = measure(scen[n], mode, out, hosts=args.hosts)
                results[(mode, n)].append(res)
                print(f"round {r + 1}/{args.rounds}: {mode} {n}: {res['rtf']:.2f}x "
                      f"(load {res['load']:.1f})", file=sys.stderr)
            for d in (mem if r < args.memory_rounds else ()):
                mem[d].append(peak_rss_mb(256, d))
                print(f"round {r + 1}: peak RSS, 256 robots, {d:g} s: {mem[d][-1]:.0f} MB",
                      file=sys.stderr)

    def med(c: tuple[str, int], key: str) -> float:
        return statistics.median(x[key] for x in results[c])

    print(f"# fleet runtime benchmark (issue set), {datetime.date.today()}, {platform.node()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}; median of "
          f"{args.rounds} rounds; grouped = {args.hosts} controller hosts\n")
    print("| mode | robots | steps/s | real-time factor | step median (us) | world CPU/step "
          "(us) | load (median) | vs per-robot lockstep | target |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
    for c in configs:
        mode, n = c
        rtf = med(c, "rtf")
        ratio = ""
        if mode == "grouped" and ("lockstep", n) in results:
            ratio = f"{rtf / med(('lockstep', n), 'rtf'):.2f}"
        target = TARGETS.get(c)
        verdict = "" if target is None else (f">= {target:g}x: "
                                             + ("met" if rtf >= target else "missed"))
        print(f"| {mode} | {n} | {med(c, 'steps_per_s'):,.0f} | {rtf:.2f}x | "
              f"{med(c, 'median_us'):,.0f} | {med(c, 'world_cpu_us'):,.0f} | "
              f"{med(c, 'load'):.1f} | {ratio} | {verdict} |")
    if box_cpu:
        cpu = statistics.median(box_cpu)
        print(f"\nbox_corridor, CPU a tick summed over its processes ({args.box_duration:g} s "
              f"less 1 s): {cpu:,.0f} us (target <= {BOX_CPU_TARGET_US:g}: "
              f"{'met' if cpu <= BOX_CPU_TARGET_US else 'missed'})")
    if mem[0.5]:
        a, b = statistics.median(mem[0.5]), statistics.median(mem[2.0])
        print(f"\npeak RSS, 256 robots in process: 0.5 s run {a:.0f} MB, 2 s run {b:.0f} MB "
              f"(ratio {b / a:.2f}; target <= {MEMORY_TARGET:.2f}: "
              f"{'met' if b / a <= MEMORY_TARGET else 'missed'})")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[1, 3, 6])
    ap.add_argument("--modes", nargs="+", default=["inprocess", "lockstep", "lockstep+delay"],
                    choices=["inprocess", "lockstep", "lockstep+delay", "grouped"])
    ap.add_argument("--duration", type=float, default=2.0, help="simulated s per run")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--issue", action="store_true", help="the issue's set (module docstring)")
    ap.add_argument("--hosts", type=int, default=2, help="controller hosts of 'grouped'")
    ap.add_argument("--box-duration", type=float, default=30.0,
                    help="simulated s of the box_corridor run (--issue)")
    ap.add_argument("--memory-rounds", type=int, default=1,
                    help="rounds that also measure the peak memory (--issue)")
    ap.add_argument("--inprocess", action="store_true",
                    help="only the in-process rows (--issue), each in a fresh process")
    ap.add_argument("--baseline", metavar="REV",
                    help="with --issue: also run revision REV (a temporary worktree), "
                         "interleaved, each run in a fresh process")
    ap.add_argument("--phases", type=int, nargs="+", metavar="N",
                    help="the phases of the batched in-process tick for N robots")
    args = ap.parse_args(argv)
    if args.phases:
        return phases(args.phases)
    if args.baseline and not args.issue:
        ap.error("--baseline needs --issue")
    if args.issue and (args.inprocess or args.baseline):
        return issue_ab(args)
    if args.issue:
        return issue(args)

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
