"""The ``fleet`` command: run, check and inspect scenarios and their recordings."""

from __future__ import annotations

import argparse
import errno
import json
import os
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from fleet.cli_output import (
    cmd_compare,
    cmd_export,
    cmd_render,
    cmd_report,
    cmd_sweep,
    cmd_view,
)

__all__ = ["main", "build_parser"]


_RUN_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
_LOCATOR = re.compile(r"^[a-z][a-z0-9-]*/\S+$")


def _count(text: str) -> int:
    """A whole number >= 0 (argparse type)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {n}")
    return n


def _port(text: str) -> int:
    """An argparse type: a TCP port, 0 (any free one) to 65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 0 to 65535, got {port}")
    return port


def _domain(text: str) -> int:
    """An argparse type: a ROS 2 domain id, 0 to 232."""
    try:
        d = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a ROS 2 domain id, got {text!r}") from None
    if not 0 <= d <= 232:
        raise argparse.ArgumentTypeError(f"a ROS 2 domain id is 0 to 232, got {d}")
    return d


def _run_id(text: str) -> str:
    if not _RUN_ID.match(text):
        raise argparse.ArgumentTypeError(
            f"a run id is 1 to 64 letters, digits, '_' or '-', got {text!r}")
    return text


def _endpoint(text: str) -> str:
    if not _LOCATOR.match(text):
        raise argparse.ArgumentTypeError(
            f"expected a Zenoh endpoint such as tcp/127.0.0.1:7447, got {text!r}")
    return text


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not 0 < v <= 86400:
        raise argparse.ArgumentTypeError(f"expected 0 < seconds <= 86400, got {text!r}")
    return v


def _rate(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate in Hz, got {text!r}") from None
    if not 0 < v <= 1e6:
        raise argparse.ArgumentTypeError(f"expected 0 < rate <= 1e6 Hz, got {text!r}")
    return v


def _out_folder(out: Path) -> str | None:
    """What is wrong with ``out`` as a run folder, or None."""
    if out.exists() and not out.is_dir():
        return f"--out {out} is a file; give a folder"
    parent = next((p for p in out.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        return f"--out {out}: {parent} is a file"
    return None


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


def _ros2_ready(args: argparse.Namespace) -> str | None:
    """For ``--ros2``: its domain resolved (``ROS_DOMAIN_ID`` when none is given, else 0), or
    what is wrong (a bad ``ROS_DOMAIN_ID``, the ros2 extra not installed)."""
    if args.ros2 is None:
        return None
    if args.ros2 < 0:
        env = os.environ.get("ROS_DOMAIN_ID", "").strip() or "0"
        try:
            args.ros2 = _domain(env)
        except argparse.ArgumentTypeError as e:
            return f"--ros2: ROS_DOMAIN_ID: {e}"
    import importlib.util

    missing = [m for m in ("rosbags", "xxhash") if importlib.util.find_spec(m) is None]
    if missing:
        return (f"--ros2 needs the {' and '.join(map(repr, missing))} package: install the "
                "ros2 extra, pip install 'fleet-wmm[ros2]'")
    return None


def cmd_run(args: argparse.Namespace) -> int:
    from fleet.scenario import load
    from fleet.sim.outcomes import EXIT_USAGE

    overrides = list(args.set or [])
    if args.mode:
        overrides.append(f"time.mode={args.mode}")
    overrides += _zenoh_overrides(args)
    scenario = load(args.file, overrides)
    from fleet.runtime.access import run_secret  # not the bus: an in-process run needs no Zenoh

    run_secret(create=True)  # before any process of the run starts: they all inherit it
    if args.external and scenario.time.mode == "inprocess":
        print("error: --external needs a distributed mode (lockstep or realtime)",
              file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else _default_out(scenario.name)
    bad = _out_folder(out) or _ros2_ready(args)
    if bad:
        print(f"error: {bad}", file=sys.stderr)
        return EXIT_USAGE
    view = None  # the live view: a viewer process on the run's bus (fleet.runtime.view_process)
    if not args.headless:
        from fleet.runtime import view_process
        from fleet.runtime.supervisor import new_run_id

        args.run_id = args.run_id or new_run_id()
        port = args.port if args.port is not None else scenario.viewer.port
        scenario, view = view_process.start(scenario, args.run_id, port, out)
    bridge = None  # the live Foxglove bridge: another listener on the run's bus
    if args.foxglove is not None:
        from fleet.runtime import foxglove_bridge
        from fleet.runtime.supervisor import new_run_id

        args.run_id = args.run_id or new_run_id()
        scenario, bridge = foxglove_bridge.start(scenario, args.run_id, args.foxglove,
                                                 args.foxglove_origin or ())
    ros2 = None  # the live ROS 2 topics: another listener on the run's bus
    try:
        if args.ros2 is not None:
            from fleet.runtime import ros2_publisher
            from fleet.runtime.supervisor import new_run_id

            args.run_id = args.run_id or new_run_id()
            scenario, ros2 = ros2_publisher.start(
                scenario, args.run_id, args.ros2,
                args.ros2_connect or [ros2_publisher.DEFAULT_CONNECT])
        return _run(args, scenario, out, view, bridge or ros2)
    finally:
        for listener in (ros2, bridge):
            if listener is not None:
                listener.close()


def _run(args: argparse.Namespace, scenario, out: Path, view, bridge) -> int:
    from fleet.runtime.launch import LaunchError, run_scenario
    from fleet.sim.outcomes import EXIT_DIVERGED, EXIT_INTERRUPTED

    try:
        # in process, telemetry for whoever listens (the live view, the Foxglove bridge); a
        # distributed world publishes it anyway
        result = run_scenario(
            scenario, out, progress=not args.quiet,
            telemetry=view is not None or bridge is not None, run_id=args.run_id,
            external=args.external or (), join_timeout=args.join_timeout, source=args.file,
            overrides=list(args.set or []) + _zenoh_overrides(args))
    except LaunchError as e:  # e.g. --external names no robot
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # said as a distributed world says it
        from fleet.recording import RECORDING_FILE, write_error

        if e.filename != str(out / RECORDING_FILE):
            raise
        print(f"error: {write_error(e, e.filename)}", file=sys.stderr)
        return 1
    code = result.exit_code
    if not result.summary:  # only a distributed run can end before its world recorded
        if result.outcome == "interrupted":
            print("run interrupted before it started; nothing recorded", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(f"error: the run did not start ({result.outcome}); nothing recorded",
              file=sys.stderr)
        return code or 1
    print(f"wrote {out}/ (recording.mcap, scenario.yaml, summary.json)")
    for name, r in result.summary.get("robots", {}).items():
        if r.get("ee_error_rms") is None:
            continue
        print(f"  {name}: ee error rms {r['ee_error_rms']:.4g} m, max {r['ee_error_max']:.4g} m;"
              f" axle error rms {r['axle_error_rms']:.4g} m")
    _print_transport(result.summary)
    for f in result.summary.get("faults", []):
        print(f"  fault: {_fault_line(f)}")
    if args.report:
        from fleet.output.report import make_report

        for f in make_report(out):
            print(f"  figure {f}")
    if code == EXIT_INTERRUPTED:
        print("run interrupted before the end", file=sys.stderr)
    elif code == EXIT_DIVERGED:
        print(f"run diverged: {result.summary.get('reason', 'see the diverged event')}; "
              "recorded up to the last finite tick", file=sys.stderr)
    elif code != 0:
        print("run stopped before the end" if result.summary else "run failed",
              file=sys.stderr)
    if view is not None:
        from fleet.runtime import view_process

        view_process.finish(view, code == 0)
    return code


def cmd_robot(args: argparse.Namespace) -> int:
    from fleet.runtime.bus import Endpoints, loopback_endpoints
    from fleet.runtime.robot_process import ControllerSetup, RobotConfig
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
    cfg = RobotConfig(None, args.name, args.run_id, Endpoints.of(z, connect=connect),
                      join_timeout=args.join_timeout, verbose=not args.quiet,
                      setup=ControllerSetup.of(scenario, args.name).to_dict())
    from fleet.runtime import proc

    proc.stop_on_sigterm()
    return robot_main(cfg)


def cmd_control(args: argparse.Namespace) -> int:
    from fleet.runtime.bus import Endpoints, Keys, ZenohBus
    from fleet.runtime.messages import Control, ControlAction

    ep = Endpoints(mode=args.zenoh_mode or "peer", connect=tuple(args.connect))
    try:
        bus = ZenohBus(ep)
    except Exception as e:  # zenoh refuses the endpoint
        print(f"error: cannot open a Zenoh session to {', '.join(args.connect)}: {e}",
              file=sys.stderr)
        return 2
    try:
        keys = Keys(args.run_id)
        pub = bus.publisher(keys.control)
        if not pub.wait_matching(args.timeout):
            print(f"error: no world of run {args.run_id} at {', '.join(args.connect)} (or "
                  "FLEET_SECRET is not the run's secret)", file=sys.stderr)
            return 2
        pub.put(Control(0, ControlAction[args.action.upper()]).encode())
    finally:
        bus.close()
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from fleet.scenario import load

    for f in args.files:
        s = load(f, args.set or [])
        if args.quiet:
            continue
        print(f"ok: {f} ({s.name}: {len(s.robots)} robot(s), {s.duration:g} s, "
              f"mode {s.time.mode})")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from fleet.scenario import json_schema, load_plugins

    for f in args.scenario or ():
        load_plugins(f)  # its plugins' kinds join the built-in ones
    if args.sweep:
        from fleet.study.spec import sweep_json_schema

        schema = sweep_json_schema()
    else:
        schema = json_schema()
    text = json.dumps(schema, indent=2)
    if args.out:
        try:
            Path(args.out).write_text(text + "\n")
        except OSError as e:  # the error of the final flush names no file: say which
            raise OSError(e.errno, e.strerror, args.out) from None
    else:
        print(text)
    return 0


def cmd_completion(args: argparse.Namespace) -> int:
    from fleet.cli_completion import script

    print(script(build_parser(), args.shell), end="")
    return 0


def cmd_new(args: argparse.Namespace) -> int:
    from fleet.templates import TemplateError, new_strategy

    try:
        written = new_strategy(args.name, args.out, force=args.force)
    except TemplateError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    name = args.name
    print(f"wrote {written.plugin} (the strategy {name}: edit it)")
    print(f"wrote {written.scenario} (the beam-tow task, both robots on {name})")
    if args.quiet:
        return 0
    equal = _bundled("scenarios/transport/strategies/equal_share.yaml")
    compare = (f"fleet compare {written.scenario} {equal}" if equal else
               f"fleet compare {written.scenario} EQUAL.yaml   (EQUAL.yaml: extends: "
               f"{written.scenario.name}, set: {{robots.*.strategy: {{kind: equal_share}}}})")
    print("next:")
    print(f"  fleet check {written.scenario}")
    print(f"  fleet run {written.scenario} --headless --out runs/{name} --report")
    print(f"  {compare}")
    print("docs/plugins.md walks through it, up to a sweep against equal_share")
    return 0


def _bundled(rel: str) -> str | None:
    """A file of fleet's source checkout (``scenarios/...``), as a path from the current
    folder if it is below it; None where fleet is installed without its scenarios."""
    path = Path(__file__).resolve().parents[1] / rel
    if not path.is_file():
        return None
    try:
        return str(path.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _fault_line(f: dict) -> str:
    """One fault of ``summary.json`` in words: robot, kind, when, and what drove the robot."""
    t = f.get("t")
    when = f"at t = {t:.3f} s" if isinstance(t, (int, float)) else "at an unknown time"
    if f.get("policy") is not None:
        return f"robot {f.get('robot')} ({f.get('kind')}) {when}, policy {f.get('policy')}"
    extra = f", motor {f['motor']}" if f.get("motor") else ""
    until = f.get("ended")
    span = f" to t = {until:.3f} s" if isinstance(until, (int, float)) else " to the end"
    return (f"robot {f.get('robot')} ({f.get('kind')}{extra}, injected) {when}{span}; its "
            "controller ran on")


def _print_transport(summary: dict) -> None:
    """After a transport run: load shares, internal force and payload errors, whole run and
    settled (``summary.json``'s names)."""
    pay = summary.get("payload")
    if not pay:
        return

    def g(x: float | None) -> str:
        return "-" if x is None else f"{x:.4g}"

    if "stop_time_translation" in pay:  # a passive payload: how it moved, when it stopped
        def when(x: float | None) -> str:
            return "still moving at the end" if x is None else f"at {x:.4g} s"

        print(f"  payload: slid {g(pay.get('distance'))} m and turned {g(pay.get('turn'))} rad "
              f"(in all {g(pay.get('turn_total'))} rad); stopped sliding "
              f"{when(pay.get('stop_time_translation'))} and turning "
              f"{when(pay.get('stop_time_rotation'))}; "
              f"{g(pay.get('energy_dissipated'))} J dissipated")
        return

    print(f"  payload: position error max {g(pay.get('position_error_max'))} m (settled "
          f"{g(pay.get('position_error_max_settled'))}), heading error max "
          f"{g(pay.get('heading_error_max'))} rad (settled "
          f"{g(pay.get('heading_error_max_settled'))}); internal force rms "
          f"{g(summary.get('internal_force_rms'))} N (settled "
          f"{g(summary.get('internal_force_rms_settled'))})")
    for name, r in summary.get("robots", {}).items():
        if "load_share_mean" in r:
            print(f"  {name}: load share mean {g(r['load_share_mean'])} (settled "
                  f"{g(r.get('load_share_mean_settled'))}), force error rms "
                  f"{g(r.get('force_error_rms'))} N (settled "
                  f"{g(r.get('force_error_rms_settled'))})")
    for name, r in summary.get("robots", {}).items():
        said = []
        if "belief_final" in r:
            said.append("estimates " + ", ".join(
                f"{k} {_values(v)}" for k, v in r["belief_final"].items()))
        if "messages" in r:
            m = r["messages"]
            said.append(f"messages sent {m['sent']}, delivered {m['delivered']}, lost "
                        f"{m['lost']}")
        if said:
            print(f"  {name}: {'; '.join(said)}")
    apart = {k: v for k, v in (summary.get("beliefs") or {}).items() if not v.get("agree")}
    if apart:
        print("  the robots' estimates disagree: " + "; ".join(
            f"{k} from {_values(v['min'])} to {_values(v['max'])}" for k, v in apart.items()),
            file=sys.stderr)


def _values(v: object) -> str:
    """An estimate (a float or a pair) in few digits."""
    if isinstance(v, list):
        return "[" + ", ".join("-" if x is None else f"{x:.4g}" for x in v) + "]"
    return "-" if v is None else f"{v:.4g}" if isinstance(v, float | int) else str(v)


def _zenoh_args(p: argparse.ArgumentParser, listen_help: str | None) -> None:
    if listen_help:
        p.add_argument("--listen", action="append", metavar="ENDPOINT", type=_endpoint,
                       help=f"Zenoh endpoint {listen_help}; overrides zenoh.listen")
    p.add_argument("--connect", action="append", metavar="ENDPOINT", type=_endpoint,
                   help="Zenoh endpoint to connect to (a zenohd router, or where the world "
                   "listens); overrides zenoh.connect")
    p.add_argument("--zenoh-mode", choices=["peer", "client"], help="overrides zenoh.mode")


def build_parser() -> argparse.ArgumentParser:
    from fleet import __version__
    from fleet.cli_completion import SHELLS
    from fleet.templates import KINDS

    p = argparse.ArgumentParser(
        prog="fleet",
        description="Simulate cooperative transport by wheeled mobile manipulators.",
        allow_abbrev=False,
    )
    p.add_argument("--version", action="version", version=f"fleet {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    r = sub.add_parser("run", help="run a scenario and write its recording and summary")
    r.add_argument("file", help="scenario YAML file")
    r.add_argument("--out", help="output folder (default: runs/<name>-<time>)")
    r.add_argument("--headless", action="store_true", help="no browser view")
    r.add_argument("--port", type=_port,
                   help="port of the live view on 127.0.0.1 (default: viewer.port of the "
                   "scenario, else 8080 or the next free)")
    r.add_argument("--mode", choices=["inprocess", "lockstep", "realtime"],
                   help="time mode (overrides time.mode)")
    r.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a scenario value, e.g. robots.0.controller.gains.kv=20")
    r.add_argument("--report", action="store_true", help="draw the report figures afterwards")
    r.add_argument("--foxglove", type=_port, nargs="?", const=8765, metavar="PORT",
                   help="serve the run live on Foxglove's WebSocket protocol on 127.0.0.1 "
                   "(default port 8765; 0: any free one)")
    r.add_argument("--foxglove-origin", action="append", metavar="ORIGIN",
                   help="with --foxglove: let the pages of this site connect too "
                   "(scheme://host[:port]; the Foxglove web app's always may; repeatable)")
    r.add_argument("--ros2", type=_domain, nargs="?", const=-1, metavar="DOMAIN",
                   help="publish the run live as ROS 2 topics over Zenoh, as rmw_zenoh does, "
                   "on ROS 2 domain DOMAIN (default: ROS_DOMAIN_ID, else 0; needs: pip "
                   "install 'fleet-wmm[ros2]')")
    r.add_argument("--ros2-connect", action="append", type=_endpoint, metavar="ENDPOINT",
                   help="the Zenoh router of the ROS 2 side (default tcp/127.0.0.1:7447, "
                   "rmw_zenoh's; repeatable)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.add_argument("--run-id", type=_run_id,
                   help="the run's id on the bus (default: a new random one)")
    _kernel_flag(r)
    r.add_argument("--external", action="append", metavar="ROBOT",
                   help="leave this robot's controller to a 'fleet robot' command started "
                   "elsewhere (repeatable)")
    r.add_argument("--join-timeout", type=_seconds, metavar="S",
                   help="how long the world waits for the controllers to join (default 60 s, "
                   "600 s with --external)")
    _zenoh_args(r, "the world listens on (default: tcp/127.0.0.1 on a free port)")
    r.set_defaults(func=cmd_run)

    rb = sub.add_parser("robot", help="run one robot's controller, joining a run started "
                        "elsewhere (fleet run --external ROBOT)")
    rb.add_argument("file", help="scenario YAML file (the same as the run's)")
    rb.add_argument("--name", required=True, help="the robot")
    rb.add_argument("--run-id", required=True, type=_run_id,
                    help="the run's id (fleet run prints it)")
    rb.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                    help="the same overrides as the run's")
    rb.add_argument("--join-timeout", type=_seconds, default=600.0, metavar="S",
                    help="how long to wait for the world (default 600 s)")
    rb.add_argument("-q", "--quiet", action="store_true")
    _kernel_flag(rb)
    _zenoh_args(rb, None)
    rb.set_defaults(func=cmd_robot)

    ct = sub.add_parser("control", help="pause, resume or stop a distributed run")
    ct.add_argument("run_id", type=_run_id, help="the run's id")
    ct.add_argument("action", choices=["pause", "resume", "stop"])
    ct.add_argument("--connect", action="append", required=True, metavar="ENDPOINT",
                    type=_endpoint,
                    help="where the world listens, e.g. tcp/127.0.0.1:7447")
    ct.add_argument("--zenoh-mode", choices=["peer", "client"])
    ct.add_argument("--timeout", type=_seconds, default=10.0, metavar="S")
    _quiet_flag(ct)
    ct.set_defaults(func=cmd_control)

    c = sub.add_parser("check", help="validate scenario files")
    c.add_argument("files", nargs="+")
    c.add_argument("--set", action="append", metavar="KEY.PATH=VALUE")
    _quiet_flag(c, "no line per valid file: only errors (the exit status says)")
    c.set_defaults(func=cmd_check)

    s = sub.add_parser("schema", help="print the JSON Schema of scenario files (or of sweep "
                       "files: --sweep)")
    s.add_argument("--out", help="write to this file instead of standard output")
    s.add_argument("--sweep", action="store_true",
                   help="the schema of sweep files (fleet sweep) instead of scenario files")
    _quiet_flag(s)
    s.add_argument("--scenario", action="append", metavar="FILE",
                   help="include the kinds of this scenario's plugins (repeatable)")
    s.set_defaults(func=cmd_schema)

    nw = sub.add_parser("new", help="write a template of your own kind and a scenario that "
                        "uses it (fleet new strategy NAME; docs/plugins.md)")
    nw.add_argument("what", choices=list(KINDS), help="the kind of template")
    nw.add_argument("name", help="the kind's name (letters, digits, underscores), also the "
                    "files' names: NAME.py and NAME.yaml")
    nw.add_argument("--out", default=".", metavar="DIR",
                    help="the folder to write them in (default: the current one)")
    nw.add_argument("--force", action="store_true", help="overwrite files that exist")
    _quiet_flag(nw, "no next steps: only the files written")
    nw.set_defaults(func=cmd_new)

    cp = sub.add_parser("compare", help="run transport scenarios and tabulate internal "
                        "force, load shares and force errors")
    cp.add_argument("files", nargs="+", help="transport scenario files")
    cp.add_argument("--out", help="folder for the runs (default: runs/compare)")
    cp.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                    help="override applied to every scenario (robots.*.KEY and "
                    "robots.NAME.KEY too)")
    fmt = cp.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print the table as JSON")
    fmt.add_argument("--csv", action="store_true", help="print the table as CSV (one column "
                     "per robot for the per-robot metrics)")
    _quiet_flag(cp)
    cp.set_defaults(func=cmd_compare)

    sw = sub.add_parser("sweep", help="run a study: scenarios over parameters and seeds "
                        "(fleet sweep SPEC.yaml --out DIR), or draw its figures and table "
                        "(fleet sweep report DIR)")
    sw.add_argument("spec", help="the sweep file, or the word report (a sweep file named "
                    "report: ./report)")
    sw.add_argument("dir", nargs="?", help="with 'report': the sweep's folder")
    sw.add_argument("--out", help="the sweep's folder (default: runs/sweep-<name>)")
    sw.add_argument("--jobs", type=_count, default=1, metavar="N",
                    help="local worker processes, alive across runs (default 1; 0: in this "
                    "process; with --backend ray: most runs at once)")
    sw.add_argument("--backend", choices=["local", "ray"], default="local",
                    help="local workers, or Ray (pip install 'fleet-wmm[ray]')")
    sw.add_argument("--address", help="with --backend ray: an existing cluster (auto, "
                    "HOST:PORT, ray://HOST:10001; default: RAY_ADDRESS, else a private local "
                    "Ray instance, started and stopped here)")
    sw.add_argument("--keep", choices=["all", "summary"], default="summary",
                    help="of each run's folder, keep everything or only its summary and "
                    "scenario (default)")
    sw.add_argument("--retry-failed", action="store_true",
                    help="run again the runs whose row is not ok (done runs are skipped)")
    sw.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                    help="override applied to every run (as in fleet run --set)")
    sw.add_argument("--metric", help="report: one metric's figure")
    sw.add_argument("--x", help="report: the parameter on the x axis")
    sw.add_argument("--by", help="report: one line per value of this parameter (file: one "
                    "per scenario)")
    sw.add_argument("--where", action="append", metavar="PARAM=VALUE",
                    help="report: draw only the runs with this value of a parameter "
                    "(repeatable)")
    sw.add_argument("-q", "--quiet", action="store_true", help="no progress line")
    sw.set_defaults(func=cmd_sweep)

    rp = sub.add_parser("report", help="draw the figures of a recorded run")
    rp.add_argument("dir", help="run folder")
    _quiet_flag(rp, "no line per figure written: only errors")
    rp.set_defaults(func=cmd_report)

    ex = sub.add_parser("export", help="tables of a recorded run: one per robot and one for "
                        "the payload, units in the column names")
    ex.add_argument("dir", help="run folder")
    ex.add_argument("--format", choices=["csv", "parquet", "ros2"], default="csv",
                    help="csv (default), parquet (needs: pip install 'fleet-wmm[export]') or "
                    "ros2: one MCAP file of standard ROS 2 messages at every tick, "
                    "DIR/ros2.mcap (needs: pip install 'fleet-wmm[ros2]')")
    ex.add_argument("--rate", type=_rate, metavar="HZ",
                    help="one row per 1/HZ s (the first tick on or after it) instead of every "
                    "tick")
    ex.add_argument("--out", help="folder for the tables (default: DIR/tables; ros2: DIR)")
    _quiet_flag(ex, "no line per table written: only errors")
    ex.set_defaults(func=cmd_export)

    v = sub.add_parser("view", help="replay a recorded run in the browser, or several side "
                       "by side")
    v.add_argument("dirs", nargs="+", metavar="DIR",
                   help="run folder(s), or a sweep's folder (run folders and results.csv)")
    v.add_argument("--port", type=_port, help="port on 127.0.0.1 (default 8080, or the next free)")
    v.add_argument("--layout", choices=["overlay", "grid"], default="overlay",
                   help="several runs: on one floor, each in its tint (default), or in a grid")
    v.add_argument("--runs", metavar="ROWS",
                   help="of a sweep: the rows of its results.csv (0-based) or run folder "
                   "names to show, comma-separated (default: all)")
    _quiet_flag(v, "no line per run shown: only the page's address and errors")
    v.set_defaults(func=cmd_view)

    rn = sub.add_parser("render", help="a video or a still of a recorded run (headless "
                        "chromium; mp4 needs pip install 'fleet-wmm[render]')")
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

    cl = sub.add_parser("completion", help="print a shell completion script: "
                        "eval \"$(fleet completion bash)\" in ~/.bashrc (zsh: in ~/.zshrc)")
    cl.add_argument("shell", choices=SHELLS)
    _quiet_flag(cl)
    cl.set_defaults(func=cmd_completion)
    for command in sub.choices.values():  # --headles is not --headless, on every command
        command.allow_abbrev = False
    return p


def _quiet_flag(p: argparse.ArgumentParser, what: str = "nothing but the result and errors") \
        -> None:
    p.add_argument("-q", "--quiet", action="store_true", help=what)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``fleet`` command; returns its exit code (:mod:`fleet.sim.outcomes`: 0 done, 1
    failed, 2 bad input or usage, 4 diverged, 130 interrupted). No traceback for anything a
    user can give: an unexpected error is one line (``FLEET_DEBUG=1`` shows the traceback)."""
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as e:  # argparse: --help (0) or a usage error (2)
            return int(e.code or 0) if isinstance(e.code, int) else 2
        _select_kernel(args)
        if args.func is cmd_run and args.mode != "inprocess" and not args.external:
            # a distributed run (the default mode) forks its processes from a template: start
            # it now, so that its imports overlap ours and the scenario's loading
            from fleet.runtime import template

            template.start_early()
        try:
            import fleet.scenario  # noqa: F401 - the long import, where a Ctrl-C is "interrupted"
        except Exception as e:
            # pydantic-core turns a Ctrl-C that lands while it builds a model's schema into a
            # SchemaError that names the KeyboardInterrupt: that is an interrupt too
            if type(e).__name__ == "SchemaError" and "KeyboardInterrupt" in str(e):
                raise KeyboardInterrupt from e
            raise
    except KeyboardInterrupt:  # Ctrl-C while the command starts
        _discard_early()
        print("interrupted", file=sys.stderr)
        return 130
    try:
        return _dispatch(args)
    finally:
        _discard_early()  # started for a run that turned out in process, or failed


def _discard_early() -> None:
    """End the template a distributed run started early and no run took. Only a process that
    imported :mod:`fleet.runtime.template` can have started one: an in-process run, or any
    other command, never imports it (its sockets and subprocess machinery: 10 ms)."""
    template = sys.modules.get("fleet.runtime.template")
    if template is not None:
        template.discard_early()


def _dispatch(args: argparse.Namespace) -> int:
    from fleet.scenario import ScenarioError
    from robot.files import UnreadableFileError

    try:
        return int(args.func(args) or 0)
    except ScenarioError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader went away (fleet schema | head): quietly
        _quiet_stdout()
        return 1
    except OSError as e:  # a path the user gave (exit 2), or a write that failed (exit 1)
        print(f"error: {_os_error(e)}", file=sys.stderr)
        return 1 if e.errno in _WRITE_ERRORS else 2
    except UnreadableFileError as e:  # a file that is not a regular one, or too large
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        if os.environ.get("FLEET_DEBUG"):
            raise
        print(f"internal error: {type(e).__name__}: {e} (FLEET_DEBUG=1 shows where)",
              file=sys.stderr)
        return 1


_WRITE_ERRORS = {errno.ENOSPC, errno.EIO, errno.EFBIG, errno.EROFS, errno.EDQUOT}


def _os_error(e: OSError) -> str:
    """An error of the system in one line: the file (cut to a readable length) and the cause,
    with what a full disk means said."""
    name = e.filename if e.filename is not None else ""
    name = str(name)
    if len(name) > 200:
        name = name[:100] + "..." + name[-60:]
    why = e.strerror or str(e)
    if e.errno == errno.ENOSPC:
        why += " (the disk is full)"
    return f"{name}: {why}" if name else why


def _quiet_stdout() -> None:
    """Point standard output at /dev/null, so the interpreter's flush at exit does not fail
    again on the closed pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
