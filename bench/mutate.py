"""Mutation testing of the physics, control and transport code: each mutant (a one-line bug, see
``bench/mutation/operators.py``) is applied in a temporary copy of the source tree and the tests
that run its line are run against it; a mutant they pass is a survivor.

Run by hand (never by the test suite: a campaign takes minutes):

    python bench/mutate.py --map                     # which tests run which lines (coverage)
    python bench/mutate.py --sample 6 --seed 0       # the campaign: 6 mutants per module
    python bench/mutate.py --map-add tests/test_mutants_x.py   # after new tests
    python bench/mutate.py --sample 6 --seed 0 --rerun RESULTS.json   # its survivors again

``--map`` runs the test files in ``MAP_TESTS`` (and ``tests/test_mutants_*.py``) once under
coverage with one context per test (``bench/mutation/coverage_plugin.py``) and keeps, for every
line of the mutated modules, the tests that ran it, with each test's duration. A mutant runs
those tests, fastest first and at most ``--budget`` seconds of them, with ``pytest -x`` and
``FLEET_KERNEL=python`` (so that the generated Python, which the mutants touch, is what runs;
the compiled kernel is still there for the tests that compare the two); a line outside any
function (run at import) gets every test of its module. Results: killed (a test failed, or the
module would not import), timed out (counted as killed), survived, equivalent (listed in
``bench/mutation/equivalent.txt`` with the reason), and the score killed / (mutants -
equivalent). ``--rerun FILE`` runs again the survivors in a results file (after new tests),
``--report A B`` merges results files into one table. The worktree is never written: mutants
live in copies under a temporary folder.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import queue
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "mutation"))
from operators import Mutant, mutants  # noqa: E402

MODULES = [
    "robot/model.py", "robot/plant.py", "robot/controller.py", "robot/dynamics.py",
    "robot/floor.py", "robot/sharing.py", "robot/sensors.py", "robot/footprint.py",
    "robot/pose_path.py", "robot/trajectory.py", "robot/kernel.py", "robot/base_tracking.py",
    "robot/body.py", "robot/ik.py", "robot/plan.py",
    "robot/strategies/equal_share.py", "robot/strategies/leader_follower.py",
    "robot/strategies/motion.py", "robot/strategies/squeeze.py",
    "payload/world.py", "payload/friction.py", "payload/shape.py", "payload/geometry.py",
    "payload/metrics.py", "payload/obstacles.py",
    "fleet/sim/coupling.py", "fleet/sim/bank.py", "fleet/sim/sensors.py", "fleet/sim/world.py",
]
# the test files that exercise those modules in process (the runtime's, web's and wire tests
# run the world in other processes or not at all, so coverage sees nothing of them there)
MAP_TESTS = [
    "controller", "dynamics_fast", "friction", "fuzz", "golden", "grasp", "kernel", "model",
    "paper_scenarios", "payload_world", "placement", "plant", "pose_path", "registries",
    "reliability", "scenario", "sensor_noise", "shapes", "symbolic", "transport", "world_parts",
    "compose",
]
EQUIVALENT = HERE / "mutation" / "equivalent.txt"
DEFAULT_OUT = Path(tempfile.gettempdir()) / "fleet-mutation"


def _env(tree: Path) -> dict[str, str]:
    env = dict(os.environ, FLEET_KERNEL="python", PYTHONPATH=str(tree),
               PYTHONDONTWRITEBYTECODE="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env.pop("FLEET_MUTATION_DURATIONS", None)
    return env


def build_map(out: Path, tests: list[str] | None = None) -> None:
    """Run ``tests`` (default: ``MAP_TESTS`` and every ``tests/test_mutants_*.py``) under
    coverage; write ``map.json`` (lines -> tests, durations, the tests that fail without any
    mutant), merged into the one already there when ``tests`` are given."""
    out.mkdir(parents=True, exist_ok=True)
    merge = tests is not None
    if tests is None:
        tests = [f"tests/test_{t}.py" for t in MAP_TESTS]
        tests += sorted(str(p.relative_to(ROOT)) for p in ROOT.glob("tests/test_mutants_*.py"))
    rc = out / "coveragerc"
    rc.write_text("[run]\nsource = robot, payload, fleet.sim\n"
                  f"data_file = {out / '.coverage'}\nomit = */robot/_terms.py\n")
    durations, log = out / "durations.json", out / "map.log"
    env = dict(os.environ, FLEET_KERNEL="python", FLEET_MUTATION_DURATIONS=str(durations),
               PYTHONPATH=str(HERE / "mutation"))
    start = time.monotonic()
    with open(log, "w") as f:
        subprocess.run([sys.executable, "-m", "coverage", "run", f"--rcfile={rc}", "-m",
                        "pytest", "-q", "-p", "no:cacheprovider", "-p", "coverage_plugin",
                        "-rfE", *tests], cwd=ROOT, env=env, stdout=f, stderr=subprocess.STDOUT,
                       check=False)
    print(f"coverage run: {time.monotonic() - start:.0f} s, log {log}")
    write_map(out, log, durations, merge)


def write_map(out: Path, log: Path, durations: Path, merge: bool = False) -> None:
    import coverage

    data = coverage.CoverageData(basename=str(out / ".coverage"))
    data.read()
    old = json.loads((out / "map.json").read_text()) if merge else None
    lines: dict[str, dict[str, list[str]]] = {}
    for path in MODULES:
        by_line = data.contexts_by_lineno(str(ROOT / path))
        lines[path] = {str(n): sorted(c for c in ctx if c) for n, ctx in by_line.items()}
        if old is not None:
            for n, ts in old["lines"].get(path, {}).items():
                lines[path][n] = sorted(set(ts) | set(lines[path].get(n, [])))
    failing = [line.split()[1] for line in log.read_text().splitlines()
               if line.startswith(("FAILED ", "ERROR "))]
    times = json.loads(durations.read_text())
    if old is not None:
        times = {**old["durations"], **times}
        failing = sorted(set(old["failing"]) | set(failing))
    result = {"lines": lines, "durations": times, "failing": failing}
    (out / "map.json").write_text(json.dumps(result))
    print(f"map: {out / 'map.json'}; failing without mutants: {failing}")


def _function_lines(source: str) -> set[int]:
    """The lines inside function bodies (the others run once, at import)."""
    inside: set[int] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            inside.update(range(node.body[0].lineno, node.end_lineno + 1))  # type: ignore[operator]
    return inside


def load_equivalent() -> dict[str, str]:
    out = {}
    for line in EQUIVALENT.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            mid, _, reason = line.partition(" ")
            out[mid] = reason.strip()
    return out


def select(m: Mutant, source: str, cov: dict, inside: set[int], budget: float) -> list[str]:
    """The tests that run ``m``'s lines, fastest first, without those failing already, as many
    as fit in ``budget`` seconds of their own durations (at least one)."""
    lines = cov["lines"][m.path]
    end_line = m.line + source[m.start:m.end].count("\n")
    span = range(m.line, end_line + 1)
    if any(n in inside for n in span):
        tests = {t for n in span for t in lines.get(str(n), [])}
    else:
        tests = {t for ts in lines.values() for t in ts}
    tests -= set(cov["failing"])
    out: list[str] = []
    spent = 0.0
    for t in sorted(tests, key=lambda t: (cov["durations"].get(t, 1e9), t)):
        spent += cov["durations"].get(t, 5.0)
        if out and spent > budget:
            break
        out.append(t)
    return out


def make_tree(base: Path, i: int) -> Path:
    """A copy of the project's files (tracked and new, not ignored) and its compiled kernel."""
    tree = base / f"tree{i}"
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    files += [str(p.relative_to(ROOT)) for p in (ROOT / "robot").glob("_kernel_c*")]
    for f in files:
        if (ROOT / f).is_file():
            (tree / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, tree / f)
    check = subprocess.run([sys.executable, "-c", "import robot, payload, fleet; "
                            "print(robot.__file__, payload.__file__, fleet.__file__)"],
                           cwd=tree, env=_env(tree), capture_output=True, text=True, check=True)
    if any(not p.startswith(str(tree)) for p in check.stdout.split()):
        raise SystemExit(f"the copy does not shadow the worktree: {check.stdout}")
    return tree


def run_one(m: Mutant, tests: list[str], trees: queue.Queue, timeout: float) -> tuple[str, float]:
    """``(status, seconds)`` of one mutant."""
    if not tests:
        return "no tests", 0.0
    tree = trees.get()
    target = tree / m.path
    original = target.read_text()
    start = time.monotonic()
    try:
        target.write_text(m.apply(original))
        for pyc in (target.parent / "__pycache__").glob(target.stem + ".*.pyc"):
            pyc.unlink()
        proc = subprocess.Popen([sys.executable, "-m", "pytest", "-x", "-q", "-p",
                                 "no:cacheprovider", "-o", "addopts=", *tests], cwd=tree,
                                env=_env(tree), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        try:
            rc = proc.wait(timeout=timeout)
            status = "survived" if rc == 0 else "no tests" if rc == 5 else "killed"
        except subprocess.TimeoutExpired:
            status = "timeout"
        finally:
            try:
                os.killpg(proc.pid, signal.SIGKILL)  # the run's own group: its children too
            except ProcessLookupError:
                pass
            proc.wait()
    finally:
        target.write_text(original)
        trees.put(tree)
    return status, time.monotonic() - start


def campaign(args: argparse.Namespace) -> None:
    cov = json.loads((args.out / "map.json").read_text())
    equivalent = load_equivalent()
    modules = args.modules or MODULES
    rerun = None
    if args.rerun:
        rerun = {r["mid"] for r in json.loads(Path(args.rerun).read_text())["mutants"]
                 if r["status"] in ("survived", "no tests")}
    chosen: list[tuple[Mutant, list[str], float]] = []
    for path in modules:
        source = (ROOT / path).read_text()
        ms = mutants(path, source)
        if args.sample:
            rng = random.Random(f"{args.seed}:{path}")
            ms = sorted(rng.sample(ms, min(args.sample, len(ms))), key=lambda m: m.start)
        if rerun is not None:
            ms = [m for m in ms if m.mid in rerun]
        inside = _function_lines(source)
        for m in ms:
            tests = select(m, source, cov, inside, args.budget)
            budget = sum(cov["durations"].get(t, 5.0) for t in tests)
            chosen.append((m, tests, args.timeout + 3 * budget))
    base = Path(tempfile.mkdtemp(prefix="fleet-mutants-"))
    records = []
    start = time.monotonic()
    load0 = os.getloadavg()
    try:
        trees: queue.Queue = queue.Queue()
        for i in range(args.jobs):
            trees.put(make_tree(base, i))
        todo = [(m, t, b) for m, t, b in chosen if m.mid not in equivalent]
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            futures = [pool.submit(run_one, m, t, trees, b) for m, t, b in todo]
            for n, ((m, tests, _), fut) in enumerate(zip(todo, futures), 1):
                status, secs = fut.result()
                records.append({"mid": m.mid, "path": m.path, "line": m.line, "op": m.op,
                                "old": m.old, "new": m.new, "status": status,
                                "seconds": round(secs, 2), "tests": len(tests)})
                print(f"[{n}/{len(todo)}] {status:8} {secs:6.1f} s  {m.mid} {m.diff()}",
                      flush=True)
    finally:
        shutil.rmtree(base, ignore_errors=True)
    for m, tests, _ in chosen:
        if m.mid in equivalent:
            records.append({"mid": m.mid, "path": m.path, "line": m.line, "op": m.op,
                            "old": m.old, "new": m.new, "status": "equivalent",
                            "reason": equivalent[m.mid], "seconds": 0, "tests": len(tests)})
    info = {"seconds": round(time.monotonic() - start), "load_before": load0,
            "load_after": os.getloadavg(), "sample": args.sample, "seed": args.seed,
            "jobs": args.jobs, "rerun": args.rerun, "budget": args.budget}
    name = "rerun" if args.rerun else "results"
    (args.out / f"{name}.json").write_text(json.dumps({"info": info, "mutants": records},
                                                      indent=1))
    report = render(records, info, modules)
    (args.out / f"{name}.md").write_text(report)
    print(report)


def render(records: list[dict], info: dict, modules: list[str]) -> str:
    rows = ["| module | mutants | killed | timed out | survived | equivalent | score |",
            "|---|---:|---:|---:|---:|---:|---:|"]
    totals = [0, 0, 0, 0, 0]

    def row(name: str, c: list[int]) -> str:
        live = c[0] - c[4]
        score = f"{100 * (c[1] + c[2]) / live:.1f} %" if live else "-"
        return f"| {name} | {' | '.join(map(str, c))} | {score} |"

    for path in modules:
        rs = [r for r in records if r["path"] == path]
        if not rs:
            continue
        c = [len(rs)] + [sum(r["status"] == s for r in rs)
                         for s in ("killed", "timeout", "survived", "equivalent")]
        c[3] += sum(r["status"] == "no tests" for r in rs)
        totals = [a + b for a, b in zip(totals, c)]
        rows.append(row(f"`{path}`", c))
    rows.append(row("**all**", totals))
    lines = [f"{info['seconds']} s with {info['jobs']} jobs, load average "
             f"{info['load_before'][0]:.1f} before and {info['load_after'][0]:.1f} after (of the"
             f" first run); sample {info['sample'] or 'all'} per module, seed {info['seed']}, "
             f"up to {info['budget']:.0f} s of tests per mutant. Score ="
             " (killed + timed out) / (mutants - equivalent).", "", *rows, "", "Survivors:", ""]
    for r in records:
        if r["status"] in ("survived", "no tests"):
            lines.append(f"- `{r['mid']}` {r['path']}:{r['line']} ({r['op']}, {r['status']}): "
                         f"`{' '.join(r['old'].split())}` -> `{' '.join(r['new'].split())}`")
    return "\n".join(lines) + "\n"


def merged_report(files: list[str], modules: list[str]) -> str:
    """One table from results files, a later file's status of a mutant replacing an earlier
    one's (a campaign, then its reruns), with today's list of equivalent mutants."""
    equivalent = load_equivalent()
    by_id: dict[str, dict] = {}
    infos = []
    for name in files:
        data = json.loads(Path(name).read_text())
        infos.append(data["info"])
        for r in data["mutants"]:
            by_id[r["mid"]] = r
    for mid, r in by_id.items():
        if mid in equivalent:
            r.update(status="equivalent", reason=equivalent[mid])
    info = dict(infos[0], seconds=sum(i["seconds"] for i in infos),
                seed=", ".join(sorted({str(i["seed"]) for i in infos})),
                budget=max(i.get("budget", 30.0) for i in infos))
    return render(list(by_id.values()), info, modules)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--map", action="store_true", help="build the line -> tests map and stop")
    ap.add_argument("--map-add", nargs="+", metavar="TEST_FILE",
                    help="add these test files to the map (after writing new tests)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="map and results folder")
    ap.add_argument("--modules", nargs="*", help="paths from the root (default: all)")
    ap.add_argument("--sample", type=int, default=0, help="mutants per module (0: all)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=60.0,
                    help="seconds per mutant on top of 3x its tests' own time")
    ap.add_argument("--budget", type=float, default=30.0,
                    help="seconds of tests (their mapped durations, fastest first) per mutant")
    ap.add_argument("--rerun", help="a results.json: run its survivors again")
    ap.add_argument("--list", action="store_true", help="print the mutants and stop")
    ap.add_argument("--report", nargs="+", metavar="RESULTS",
                    help="print one table of results files (later ones override) and stop")
    args = ap.parse_args()
    if args.map:
        build_map(args.out)
    elif args.map_add:
        build_map(args.out, args.map_add)
    elif args.report:
        print(merged_report(args.report, args.modules or MODULES))
    elif args.list:
        for path in args.modules or MODULES:
            for m in mutants(path, (ROOT / path).read_text()):
                print(m.mid, m.op, m.diff())
    else:
        campaign(args)


if __name__ == "__main__":
    main()
