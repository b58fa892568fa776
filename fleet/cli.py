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


def _zenoh_overrides(args: argparse.Namespace) -> list[str]:
    """``--listen``, ``--connect``, ``--zenoh-mode`` as scenario overrides (validated there)."""
    out = []
    if getattr(args, "zenoh_mode", None):
        out.append(f"zenoh.mode={args.zenoh_mode}")
    if getattr(args, "listen", None):
        out.append(f"zenoh.listen={json.dumps(args.listen)}")
    if getattr(args, "connect", None):
        out.append(f"zenoh.connect={json.dumps(args.connect)}")
    return out


def _kernel_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--kernel", choices=["c", "python"],
                   help="the robots' plant step and control law: the compiled kernel or the "
                        "generated Python (the same bits; default: c where built; sets "
                        "FLEET_KERNEL for the run's processes)")


def _select_kernel(args: argparse.Namespace) -> None:
    """``--kernel`` as ``FLEET_KERNEL``, which the run's own processes inherit."""
    if getattr(args, "kernel", None):
        import os

        from robot.kernel import ENV

        os.environ[ENV] = args.kernel


def cmd_run(args: argparse.Namespace) -> int:
    from fleet.scenario import load

    overrides = list(args.set or [])
    if args.mode:
        overrides.append(f"time.mode={args.mode}")
    overrides += _zenoh_overrides(args)
    scenario = load(args.file, overrides)
    if args.external and scenario.time.mode == "inprocess":
        print("error: --external needs a distributed mode (lockstep or realtime)",
              file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else _default_out(scenario.name)
    view = None  # the live view: a viewer process on the run's bus (fleet.runtime.view_process)
    if not args.headless:
        from fleet.runtime import view_process as launch
        from fleet.runtime.supervisor import new_run_id

        args.run_id = args.run_id or new_run_id()
        port = args.port if args.port is not None else scenario.viewer.port
        scenario, view = launch.start(scenario, args.run_id, port, out)
    bridge = None  # the live Foxglove bridge: another listener on the run's bus
    if args.foxglove is not None:
        from fleet.runtime import foxglove_bridge
        from fleet.runtime.supervisor import new_run_id

        args.run_id = args.run_id or new_run_id()
        scenario, bridge = foxglove_bridge.start(scenario, args.run_id, args.foxglove)
    try:
        return _run(args, scenario, out, view, bridge)
    finally:
        if bridge is not None:
            bridge.close()


def _run(args: argparse.Namespace, scenario, out: Path, view, bridge) -> int:
    if scenario.time.mode == "inprocess":
        from fleet.runtime.view_process import monitor
        from fleet.sim.runner import run

        # telemetry for whoever listens: the live view, the Foxglove bridge
        with monitor(view or bridge, scenario, args.run_id) as monitor_for:
            result = run(scenario, out, progress=not args.quiet, monitor_for=monitor_for)
        code = 0 if result.complete else 130
    else:
        from fleet.runtime.supervisor import run_distributed

        try:
            result = run_distributed(
                scenario, out, run_id=args.run_id, external=args.external or (),
                progress=not args.quiet, join_timeout=args.join_timeout, source=args.file,
                overrides=list(args.set or []) + _zenoh_overrides(args))
        except ValueError as e:  # e.g. --external names no robot
            print(f"error: {e}", file=sys.stderr)
            return 2
        code = result.exit_code
        if not result.summary:
            print(f"error: the run did not start ({result.outcome}); nothing recorded",
                  file=sys.stderr)
            return code or 1
    print(f"wrote {out}/ (recording.mcap, scenario.yaml, summary.json)")
    for name, r in result.summary.get("robots", {}).items():
        if r.get("ee_error_rms") is None:
            continue
        print(f"  {name}: ee error rms {r['ee_error_rms']:.4g} m, max {r['ee_error_max']:.4g} m;"
              f" axle error rms {r['axle_error_rms']:.4g} m")
    for f in result.summary.get("faults", []):
        print(f"  fault: robot {f.get('robot')} ({f.get('reason')}) at t = {f.get('t'):.3f} s,"
              f" policy {f.get('policy')}")
    if args.report:
        from fleet.output.report import make_report

        for f in make_report(out):
            print(f"  figure {f}")
    if code == 130:
        print("run interrupted before the end", file=sys.stderr)
    elif code != 0:
        print("run stopped before the end" if result.summary else "run failed",
              file=sys.stderr)
    if view is not None:
        from fleet.runtime import view_process as launch

        launch.finish(view, code == 0)
    return code


def cmd_robot(args: argparse.Namespace) -> int:
    from fleet.runtime.bus import Endpoints, loopback_endpoints
    from fleet.runtime.robot_process import RobotConfig
    from fleet.runtime.robot_process import main as robot_main
    from fleet.scenario import load

    scenario = load(args.file, list(args.set or []) + _zenoh_overrides(args))
    names = [r.name for r in scenario.robots]
    if args.name not in names:
        print(f"error: no robot {args.name!r} in {args.file} (robots: {', '.join(names)})",
              file=sys.stderr)
        return 2
    z = scenario.zenoh
    connect = tuple(z.connect) or loopback_endpoints(z.listen)
    if not connect:
        print("error: where is the world? give --connect ENDPOINT (fleet run --external "
              "prints it) or zenoh.listen/connect in the scenario", file=sys.stderr)
        return 2
    cfg = RobotConfig(scenario.to_dict(), args.name, args.run_id,
                      Endpoints(mode=z.mode, listen=(), connect=connect,
                                lowlatency=z.lowlatency),
                      join_timeout=args.join_timeout, verbose=not args.quiet)
    from fleet.runtime import proc

    proc.stop_on_sigterm()
    return robot_main(cfg)


def cmd_control(args: argparse.Namespace) -> int:
    from fleet.runtime.bus import Endpoints, Keys, ZenohBus
    from fleet.runtime.messages import Control, ControlAction

    ep = Endpoints(mode=args.zenoh_mode or "peer", connect=tuple(args.connect))
    bus = ZenohBus(ep)
    try:
        keys = Keys(args.run_id)
        pub = bus.publisher(keys.control)
        if not pub.wait_matching(args.timeout):
            print(f"error: no world of run {args.run_id} at {', '.join(args.connect)}",
                  file=sys.stderr)
            return 2
        pub.put(Control(0, ControlAction[args.action.upper()]).encode())
    finally:
        bus.close()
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
    from fleet.output.compare import compare, format_table

    try:
        rows = compare(args.files, args.out or Path("runs") / "compare", args.set or [])
    except ValueError as e:  # not a transport scenario
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(format_table(rows))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from fleet.output.report import make_report

    for f in make_report(Path(args.dir)):
        print(f)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from fleet.recording.export import ExportError, export

    out = Path(args.out) if args.out else Path(args.dir) / "tables"
    try:
        files = export(args.dir, out, args.format, args.rate)
    except (ExportError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for f in files:
        print(f)
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from web.compare import main as view_main

    return view_main(args.dirs, port=args.port, layout=args.layout,
                     runs=[r for r in (args.runs or "").split(",") if r])


def cmd_render(args: argparse.Namespace) -> int:
    from web.render import main as render_main

    return render_main(args.dir, args.out, args.t0, args.t1, args.fps, args.camera,
                       None if args.plot == "none" else args.plot, args.quiet)


def _zenoh_args(p: argparse.ArgumentParser, listen_help: str | None) -> None:
    if listen_help:
        p.add_argument("--listen", action="append", metavar="ENDPOINT",
                       help=f"Zenoh endpoint {listen_help}; overrides zenoh.listen")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to (a zenohd router, or where the world "
                   "listens); overrides zenoh.connect")
    p.add_argument("--zenoh-mode", choices=["peer", "client"], help="overrides zenoh.mode")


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
    r.add_argument("--port", type=int,
                   help="port of the live view on 127.0.0.1 (default: viewer.port of the "
                   "scenario, else 8080 or the next free)")
    r.add_argument("--mode", choices=["inprocess", "lockstep", "realtime"],
                   help="time mode (overrides time.mode)")
    r.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a scenario value, e.g. robots.0.controller.gains.kv=20")
    r.add_argument("--report", action="store_true", help="draw the report figures afterwards")
    r.add_argument("--foxglove", type=int, nargs="?", const=8765, metavar="PORT",
                   help="serve the run live on Foxglove's WebSocket protocol on 127.0.0.1 "
                   "(default port 8765; 0: any free one)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.add_argument("--run-id", help="the run's id on the bus (default: a new random one)")
    _kernel_flag(r)
    r.add_argument("--external", action="append", metavar="ROBOT",
                   help="leave this robot's controller to a 'fleet robot' command started "
                   "elsewhere (repeatable)")
    r.add_argument("--join-timeout", type=float, metavar="S",
                   help="how long the world waits for the controllers to join (default 60 s, "
                   "600 s with --external)")
    _zenoh_args(r, "the world listens on (default: tcp/127.0.0.1 on a free port)")
    r.set_defaults(func=cmd_run)

    rb = sub.add_parser("robot", help="run one robot's controller, joining a run started "
                        "elsewhere (fleet run --external ROBOT)")
    rb.add_argument("file", help="scenario YAML file (the same as the run's)")
    rb.add_argument("--name", required=True, help="the robot")
    rb.add_argument("--run-id", required=True, help="the run's id (fleet run prints it)")
    rb.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                    help="the same overrides as the run's")
    rb.add_argument("--join-timeout", type=float, default=600.0, metavar="S",
                    help="how long to wait for the world (default 600 s)")
    rb.add_argument("-q", "--quiet", action="store_true")
    _kernel_flag(rb)
    _zenoh_args(rb, None)
    rb.set_defaults(func=cmd_robot)

    ct = sub.add_parser("control", help="pause, resume or stop a distributed run")
    ct.add_argument("run_id", help="the run's id")
    ct.add_argument("action", choices=["pause", "resume", "stop"])
    ct.add_argument("--connect", action="append", required=True, metavar="ENDPOINT",
                    help="where the world listens, e.g. tcp/127.0.0.1:7447")
    ct.add_argument("--zenoh-mode", choices=["peer", "client"])
    ct.add_argument("--timeout", type=float, default=10.0, metavar="S")
    ct.set_defaults(func=cmd_control)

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

    ex = sub.add_parser("export", help="tables of a recorded run: one per robot and one for "
                        "the payload, units in the column names")
    ex.add_argument("dir", help="run folder")
    ex.add_argument("--format", choices=["csv", "parquet"], default="csv",
                    help="csv (default) or parquet (needs: pip install 'fleet[export]')")
    ex.add_argument("--rate", type=float, metavar="HZ",
                    help="one row per 1/HZ s (the first tick on or after it) instead of every "
                    "tick")
    ex.add_argument("--out", help="folder for the tables (default: DIR/tables)")
    ex.set_defaults(func=cmd_export)

    v = sub.add_parser("view", help="replay a recorded run in the browser, or several side "
                       "by side")
    v.add_argument("dirs", nargs="+", metavar="DIR",
                   help="run folder(s), or a sweep's folder (run folders and results.csv)")
    v.add_argument("--port", type=int, help="port on 127.0.0.1 (default 8080, or the next free)")
    v.add_argument("--layout", choices=["overlay", "grid"], default="overlay",
                   help="several runs: on one floor, each in its tint (default), or in a grid")
    v.add_argument("--runs", metavar="ROWS",
                   help="of a sweep: the rows of its results.csv (0-based) or run folder "
                   "names to show, comma-separated (default: all)")
    v.set_defaults(func=cmd_view)

    rn = sub.add_parser("render", help="a video or a still of a recorded run (headless "
                        "chromium; mp4 needs pip install 'fleet[render]')")
    rn.add_argument("dir", help="run folder")
    rn.add_argument("--out", required=True, help="run.mp4, run.gif or frame.png")
    rn.add_argument("--t0", type=float, help="start (s; default: the run's start; a .png is "
                    "the frame at t0)")
    rn.add_argument("--t1", type=float, help="end (s; default: the run's end)")
    rn.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    rn.add_argument("--camera", default="frame robots",
                    help="'frame robots' (default), 'top', 'whole plan', or px,py,pz,lx,ly,lz")
    rn.add_argument("--plot", default="force",
                    help="the plot in the corner: force, ee_error, axle_error, share, "
                    "internal, or none")
    rn.add_argument("-q", "--quiet", action="store_true", help="no progress")
    rn.set_defaults(func=cmd_render)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    from fleet.scenario import ScenarioError

    args = build_parser().parse_args(argv)
    _select_kernel(args)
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
