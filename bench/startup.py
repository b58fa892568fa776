"""Benchmark: a run's start-up (command to first tick) and its controller processes' memory.

Not a test. Each measurement is one ``python -m fleet.cli run FILE --headless`` command, in a
session of its own, of the runtime benchmark's scenario (``bench/runtime.py``: robots on
parallel lines, 1 ms control period) written to a YAML file:

- ``first tick``: from starting the command to the run's recording file appearing (the world
  opens it just before tick 0, after every controller joined), polled every 2 ms; in process
  3 robots, lockstep 3 and 16 robots (one controller process each), ``duration`` one tick;
- ``memory``: a lockstep run of ``--robots`` robots for ``--seconds`` s, its processes sampled
  from ``/proc`` while it runs (every 50 ms, the largest value of each process): per controller
  process (the median over them) ``VmRSS``, its anonymous and file-backed parts, and its
  proportional share (``Pss``: shared pages split between the processes that share them, what
  the process costs the machine); the run's total ``Pss``, all its processes. With
  ``--hosts H`` the memory run is grouped (``time.controllers: grouped``, ``H`` controller
  hosts) and its controller processes are the hosts.

Rounds are interleaved (every round measures each kind once, in an order that rotates); the
medians over rounds are printed. To compare with an older commit in the same rounds, run it
through ``before_after.py``, which checks the old commit out beside this one:

    python bench/startup.py [--rounds 3] [--robots 16] [--seconds 3] [--only inprocess3 ...]
    python bench/before_after.py main --rounds 3 -- bench/startup.py --rounds 1
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from runtime import fleet_scenario  # noqa: E402

RECORDING = "recording.mcap"


def write_scenario(where: Path, n: int, duration: float) -> Path:
    path = where / f"r{n}-{duration}.yaml"
    path.write_text(yaml.safe_dump(fleet_scenario(n, duration).to_dict()))
    return path


def command(file: Path, mode: str, out: Path, hosts: int = 0) -> list[str]:
    grouped = ["--set", "time.controllers=grouped", "--set", f"time.hosts={hosts}"] \
        if hosts else []
    return [sys.executable, "-m", "fleet.cli", "run", str(file), "--headless", "-q", "--mode",
            mode, "--out", str(out), "--set", "time.deadline=60", *grouped]


def _finish(p: subprocess.Popen, timeout: float = 300.0) -> None:
    try:
        _, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        raise RuntimeError("the run did not end") from None
    if p.returncode != 0:
        raise RuntimeError(f"the run failed ({p.returncode}): {err[-2000:]}")


def first_tick(file: Path, mode: str, tmp: Path) -> float:
    """Seconds from starting the command to its recording file appearing."""
    out = Path(tempfile.mkdtemp(dir=tmp))
    rec = out / RECORDING
    t0 = time.perf_counter()
    p = subprocess.Popen(command(file, mode, out), cwd=ROOT, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    seen = None
    while seen is None and p.poll() is None:
        if rec.exists():
            seen = time.perf_counter() - t0
        else:
            time.sleep(0.002)
    _finish(p)
    if seen is None:
        if not rec.exists():
            raise RuntimeError("no recording")
        seen = time.perf_counter() - t0  # it ran faster than one poll: an upper bound
    return seen


def _session(sid: int) -> list[int]:
    out = []
    for e in os.listdir("/proc"):
        if e.isdigit():
            try:
                with open(f"/proc/{e}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[3]) == sid and fields[0] != "Z":
                out.append(int(e))
    return out


def _is_controller(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            cmd = f.read()
        with open(f"/proc/{pid}/comm") as f:
            comm = f.read()
    except OSError:
        return False
    return (b"fleet.runtime.robot_process" in cmd or b"fleet.runtime.host_process" in cmd
            or comm.startswith(("robot ", "fleet host")))


def _kb(pid: int) -> dict[str, float]:
    """VmRSS, RssAnon, RssFile (status) and Pss (smaps_rollup) of ``pid``, in MB."""
    got: dict[str, float] = {}
    try:
        for name in ("status", "smaps_rollup"):
            with open(f"/proc/{pid}/{name}") as f:
                for line in f:
                    key, _, rest = line.partition(":")
                    if key in ("VmRSS", "RssAnon", "RssFile", "Pss"):
                        got[key] = int(rest.split()[0]) / 1024
    except (OSError, ValueError, IndexError):
        return {}
    return got


def memory(file: Path, tmp: Path, hosts: int = 0) -> dict[str, float]:
    out = Path(tempfile.mkdtemp(dir=tmp))
    p = subprocess.Popen(command(file, "lockstep", out, hosts), cwd=ROOT, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    per: dict[int, dict[str, float]] = {}
    total = 0.0
    while p.poll() is None:
        if (out / RECORDING).exists():  # every controller joined
            pss = 0.0
            for pid in _session(p.pid):
                m = _kb(pid)
                pss += m.get("Pss", 0.0)
                if m and _is_controller(pid):
                    mine = per.setdefault(pid, {})
                    for k, v in m.items():
                        mine[k] = max(mine.get(k, 0.0), v)
            total = max(total, pss)
        time.sleep(0.05)
    _finish(p)
    if not per:
        raise RuntimeError("no controller process seen")
    return {**{f"controller {k} MB": statistics.median(m.get(k, 0.0) for m in per.values())
               for k in ("VmRSS", "RssAnon", "RssFile", "Pss")},
            "run total Pss MB": total, "controllers": len(per)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--robots", type=int, default=16, help="robots of the memory run")
    ap.add_argument("--seconds", type=float, default=3.0, help="simulated s of the memory run")
    ap.add_argument("--hosts", type=int, default=0, help="the memory run grouped on this many "
                    "controller hosts (0: one controller process per robot)")
    ap.add_argument("--only", nargs="+", choices=["inprocess3", "lockstep3", "lockstep16",
                                                   "memory"], help="measure only these")
    args = ap.parse_args()
    load0 = os.getloadavg()
    results: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        tick = 0.001  # one control period: the run is its start-up, one tick and its end
        kinds = {
            "first tick, in process, 3 robots": lambda: first_tick(
                write_scenario(tmp, 3, tick), "inprocess", tmp),
            "first tick, lockstep, 3 robots": lambda: first_tick(
                write_scenario(tmp, 3, tick), "lockstep", tmp),
            "first tick, lockstep, 16 robots": lambda: first_tick(
                write_scenario(tmp, 16, tick), "lockstep", tmp),
            "memory": lambda: memory(write_scenario(tmp, args.robots, args.seconds), tmp,
                                     args.hosts),
        }
        short = dict(zip(["inprocess3", "lockstep3", "lockstep16", "memory"], kinds))
        names = [short[k] for k in args.only] if args.only else list(kinds)
        for k in range(args.rounds):
            order = names[k % len(names):] + names[:k % len(names)]
            for name in order:
                got = kinds[name]()
                if isinstance(got, dict):
                    for key, v in got.items():
                        how = f", {args.hosts} hosts" if args.hosts else ""
                        results.setdefault(f"memory, lockstep {args.robots} robots{how}: "
                                           f"{key}", []).append(v)
                else:
                    results.setdefault(name, []).append(got)
                print(f"round {k + 1}: {name}: {got}", file=sys.stderr)
    load1 = os.getloadavg()
    print(f"# {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, "
          f"{platform.python_version()}, {os.cpu_count()} cores, load "
          f"{load0[0]:.1f} -> {load1[0]:.1f}, bytecode cache "
          f"{'off' if os.environ.get('PYTHONDONTWRITEBYTECODE') else 'on'}, "
          f"FLEET_FORK={os.environ.get('FLEET_FORK', '1')}, median of {args.rounds} rounds")
    for name in sorted(results, key=lambda n: (not n.startswith("first"), n)):
        unit = "" if name.endswith("MB") or name.endswith("controllers") else " s"
        print(f"{name}: {statistics.median(results[name]):.3f}{unit}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
