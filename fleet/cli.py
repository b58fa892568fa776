"""The ``fleet`` command: run, check and inspect scenarios and their recordings."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path

__all__ = ["main", "build_parser"]


def _default_out(name: str) -> Path:
    return Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def cmd_run(args: argparse.Namespace) -> int:
    from fleet.runner import run
    from fleet.scenario import load

    overrides = list(args.set or [])
    if args.mode:
        overrides.append(f"time.mode={args.mode}")
    scenario = load(args.file, overrides)
    if scenario.time.mode != "inprocess":
        print(f"note: mode {scenario.time.mode!r} is not available yet; running inprocess",
              file=sys.stderr)
    if not args.headless:
        print("note: the live browser view is not available yet; running headless",
              file=sys.stderr)
    out = Path(args.out) if args.out else _default_out(scenario.name)
    result = run(scenario, out, progress=not args.quiet)
    print(f"wrote {out}/ (recording.mcap, scenario.yaml, summary.json)")
    for name, r in result.summary.get("robots", {}).items():
        print(f"  {name}: ee error rms {r['ee_error_rms']:.4g} m, max {r['ee_error_max']:.4g} m;"
              f" axle error rms {r['axle_error_rms']:.4g} m")
    if args.report:
        from fleet.report import make_report

        for f in make_report(out):
            print(f"  figure {f}")
    if not result.complete:
        print("run interrupted before the end", file=sys.stderr)
        return 130
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from fleet.scenario import load

    for f in args.files:
        s = load(f, args.set or [])
        print(f"ok: {f} ({s.name}: {len(s.robots)} robot(s), {s.duration:g} s, "
              f"mode {s.time.mode})")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from fleet.scenario import json_schema

    text = json.dumps(json_schema(), indent=2)
    if args.out:
        Path(args.out).write_text(text + "\n")
    else:
        print(text)
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from fleet.compare import compare, format_table

    try:
        rows = compare(args.files, args.out or Path("runs") / "compare", args.set or [])
    except ValueError as e:  # not a transport scenario
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(format_table(rows))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from fleet.report import make_report

    for f in make_report(Path(args.dir)):
        print(f)
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from web.replay import main as view_main

    return view_main(args.dir, port=args.port)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fleet",
        description="Simulate cooperative transport by wheeled mobile manipulators.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    r = sub.add_parser("run", help="run a scenario and write its recording and summary")
    r.add_argument("file", help="scenario YAML file")
    r.add_argument("--out", help="output folder (default: runs/<name>-<time>)")
    r.add_argument("--headless", action="store_true", help="no browser view")
    r.add_argument("--mode", choices=["inprocess", "lockstep", "realtime"],
                   help="time mode (overrides time.mode)")
    r.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a scenario value, e.g. robots.0.controller.gains.kv=20")
    r.add_argument("--report", action="store_true", help="draw the report figures afterwards")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)

    c = sub.add_parser("check", help="validate scenario files")
    c.add_argument("files", nargs="+")
    c.add_argument("--set", action="append", metavar="KEY.PATH=VALUE")
    c.set_defaults(func=cmd_check)

    s = sub.add_parser("schema", help="print the JSON Schema of scenario files")
    s.add_argument("--out", help="write to this file instead of standard output")
    s.set_defaults(func=cmd_schema)

    cp = sub.add_parser("compare", help="run transport scenarios and tabulate internal "
                        "force, load shares and force errors")
    cp.add_argument("files", nargs="+", help="transport scenario files")
    cp.add_argument("--out", help="folder for the runs (default: runs/compare)")
    cp.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                    help="override applied to every scenario")
    cp.set_defaults(func=cmd_compare)

    rp = sub.add_parser("report", help="draw the figures of a recorded run")
    rp.add_argument("dir", help="run folder")
    rp.set_defaults(func=cmd_report)

    v = sub.add_parser("view", help="replay a recorded run in the browser")
    v.add_argument("dir", help="run folder")
    v.add_argument("--port", type=int, help="port on 127.0.0.1 (default 8080, or the next free)")
    v.set_defaults(func=cmd_view)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from fleet.scenario import ScenarioError

    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
