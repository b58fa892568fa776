"""Benchmark: where a controller process's memory goes, by module group and by mapping.

Not a test. Two views of one robot's controller process (``bench/startup.py`` measures the
whole run's):

- ``imports``: a fresh ``python`` that imports what a controller imports, group by group
  (numpy, zenoh, the robot core, the runtime modules a controller runs), then builds a robot's
  node from its compiled setup and opens a Zenoh session; ``VmRSS`` and its anonymous and
  file-backed parts (``/proc/self/status``) after each step. The groups a controller no longer
  imports (pydantic, the scenario schema, the world and the runner) come last, for their size;
- ``mapped``: a controller of a lockstep run of ``scenarios/multi/three_lines.yaml``, its
  resident memory by mapping (``/proc/PID/smaps``: each shared library, the heap, the
  anonymous mappings), once it is running (``real time`` on the run's standard error).

    python bench/controller_memory.py [--only imports mapped]

``FLEET_FORK=0`` (controllers started with ``python -m``) and ``FLEET_LEAN_TEMPLATE=0``
(forked from the template itself) change what ``mapped`` measures.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
THREE = ROOT / "scenarios" / "multi" / "three_lines.yaml"

GROUPS = [
    ("numpy", ["numpy"]),
    ("zenoh", ["zenoh"]),
    ("robot core", ["robot", "robot.kinds", "robot.sharing", "robot.strategies"]),
    ("fleet runtime (a controller's)", ["fleet.runtime.messages", "fleet.runtime.bus",
                                        "fleet.runtime.serving", "fleet.runtime.robot_process"]),
    ("node built from its setup", ["NODE"]),
    ("Zenoh session open", ["SESSION"]),
    ("pydantic (not a controller's)", ["pydantic"]),
    ("scenario schema (not a controller's)", ["fleet.scenario.schema", "fleet.scenario"]),
    ("world and runner (not a controller's)", ["fleet.sim.runner",
                                               "fleet.runtime.world_process"]),
]

_CHILD = r"""
import importlib, json, sys, time
def st():
    d = {}
    for line in open("/proc/self/status"):
        k = line.split(":")[0]
        if k in ("VmRSS", "RssAnon", "RssFile"):
            d[k] = int(line.split()[1]) / 1024
    return d
groups = json.loads(sys.argv[1])
setup = json.loads(sys.stdin.read())
out = [("python", st())]
session = None
for label, mods in groups:
    for m in mods:
        if m == "NODE":
            from fleet.runtime.robot_process import ControllerSetup
            s = ControllerSetup.from_dict(setup)
            node = s.build_node()
            s.loaded()
        elif m == "SESSION":
            import zenoh
            session = zenoh.open(zenoh.Config())
            time.sleep(1.0)  # its threads started
        else:
            importlib.import_module(m)
    out.append((label, st()))
print(json.dumps(out))
"""


def imports() -> None:
    from fleet.runtime.robot_process import ControllerSetup
    from fleet.scenario import load

    sc = load(THREE)
    setup = ControllerSetup.of(sc, sc.robots[0].name).to_dict()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(GROUPS)], cwd=ROOT, env=env,
                       input=json.dumps(setup), capture_output=True, text=True, check=True)
    prev = None
    print("imports: VmRSS (RssAnon + RssFile) MB after each step, the change in brackets")
    for label, d in json.loads(r.stdout):
        delta = "" if prev is None else (f"  (+{d['VmRSS'] - prev['VmRSS']:.1f}: anon "
                                         f"+{d['RssAnon'] - prev['RssAnon']:.1f}, file "
                                         f"+{d['RssFile'] - prev['RssFile']:.1f})")
        print(f"  {label:40s} {d['VmRSS']:6.1f} ({d['RssAnon']:.1f} + {d['RssFile']:.1f})"
              f"{delta}")
        prev = d


def _name(path: str) -> str:
    base = os.path.basename(path) or path
    for key in ("numpy", "zenoh", "pydantic", "pymunk", "libpython", "python3", "libcrypto",
                "openblas", "_kernel_c", "_columns_c"):
        if key in base:
            return key + " (lib)"
    return base


def _smaps(pid: int) -> tuple[dict[str, float], collections.Counter[str]]:
    status = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            k = line.split(":")[0]
            if k in ("VmRSS", "RssAnon", "RssFile", "Threads"):
                status[k] = float(line.split()[1]) / (1 if k == "Threads" else 1024)
    by: collections.Counter[str] = collections.Counter()
    cur = "[anon]"
    with open(f"/proc/{pid}/smaps") as f:
        for line in f:
            if re.match(r"^[0-9a-f]+-[0-9a-f]+ ", line):
                parts = line.split()
                cur = _name(parts[5]) if len(parts) > 5 else "[anon]"
            elif line.startswith("Rss:"):
                by[cur] += int(line.split()[1]) / 1024
    return status, by


def _controller(sid: int, name: str) -> int | None:
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        pid = int(entry)
        try:
            if os.getsid(pid) != sid:
                continue
            with open(f"/proc/{pid}/comm") as f:
                comm = f.read().strip()
            with open(f"/proc/{pid}/cmdline", "rb") as fb:
                cmd = fb.read()
        except (OSError, ProcessLookupError):
            continue
        if comm == f"robot {name}" or (b"robot_process" in cmd and
                                       f"--name\0{name}\0".encode() in cmd):
            return pid
    return None


def _by_comm(sid: int, comm: str) -> int | None:
    for entry in os.listdir("/proc"):
        try:
            if entry.isdigit() and os.getsid(int(entry)) == sid:
                with open(f"/proc/{entry}/comm") as f:
                    if f.read().strip() == comm:
                        return int(entry)
        except (OSError, ProcessLookupError):
            continue
    return None


def mapped() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        p = subprocess.Popen([sys.executable, "-m", "fleet.cli", "run", str(THREE), "--headless",
                              "--mode", "lockstep", "--out", tmp, "--set", "duration=30"],
                             cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True, start_new_session=True,
                             env={**os.environ, "PYTHONPATH": str(ROOT)})
        try:
            assert p.stderr is not None
            for line in p.stderr:
                if "real time" in line:
                    break
            pid = _controller(p.pid, "r1")
            if pid is None:
                raise SystemExit("no controller process found")
            status, by = _smaps(pid)
            lean = _by_comm(p.pid, "fleet ctl tmpl")
            parent = _smaps(lean)[0] if lean is not None else None
        finally:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    print(f"mapped (FLEET_FORK={os.environ.get('FLEET_FORK', '1')}, FLEET_LEAN_TEMPLATE="
          f"{os.environ.get('FLEET_LEAN_TEMPLATE', '1')}): controller r1 VmRSS "
          f"{status['VmRSS']:.1f} MB = anon {status['RssAnon']:.1f} + file "
          f"{status['RssFile']:.1f}, {status['Threads']:.0f} threads")
    for k, v in by.most_common(10):
        print(f"  {k:40s} {v:6.1f} MB")
    if parent is not None:
        print(f"  (the controller template it is forked from: VmRSS {parent['VmRSS']:.1f} MB = "
              f"anon {parent['RssAnon']:.1f} + file {parent['RssFile']:.1f})")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="+", choices=["imports", "mapped"],
                    default=["imports", "mapped"])
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    if "imports" in args.only:
        imports()
    if "mapped" in args.only:
        mapped()
    return 0


if __name__ == "__main__":
    sys.exit(main())
