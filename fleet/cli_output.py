"""The ``fleet`` commands that read or make recorded runs in bulk and show them: compare,
sweep, report, export, view and render (the argument parser is in :mod:`fleet.cli`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["cmd_compare", "cmd_export", "cmd_render", "cmd_report", "cmd_sweep", "cmd_view"]


def cmd_compare(args: argparse.Namespace) -> int:
    from fleet.output.compare import compare, format_table

    try:
        rows = compare(args.files, args.out or Path("runs") / "compare", args.set or [])
    except ValueError as e:  # not a transport scenario
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.json:
        from fleet.output.compare import format_json

        print(format_json(rows))
    elif args.csv:
        from fleet.output.compare import format_csv

        print(format_csv(rows))
    else:
        print(format_table(rows))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    if args.spec == "report":  # always the report: a sweep file named report is ./report
        return _sweep_report(args)
    if args.dir is not None:
        print(f"error: unexpected argument {args.dir!r} (fleet sweep SPEC.yaml --out DIR, or "
              "fleet sweep report DIR)", file=sys.stderr)
        return 2
    from fleet.study import SweepError, load_sweep, run_sweep

    try:
        sweep = load_sweep(args.spec, args.set or [])
    except SweepError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("runs") / f"sweep-{sweep.name}"
    points, seeds = len({r.point for r in sweep.runs}), len({r.seed for r in sweep.runs})
    print(f"sweep {sweep.name}: {len(sweep.runs)} runs ({points} points x {seeds} seeds), all "
          f"validated; into {out}/", file=sys.stderr)
    try:
        rows = run_sweep(sweep, out, jobs=args.jobs, backend=args.backend,
                         address=args.address, keep=args.keep,
                         retry_failed=args.retry_failed, progress=not args.quiet)
    except RuntimeError as e:  # e.g. the ray backend without ray
        print(f"error: {e}", file=sys.stderr)
        return 2
    bad = [r for r in rows if r.get("status") != "ok"]
    print(f"wrote {out}/results.csv ({len(rows)} rows, {len(bad)} not ok)")
    for r in bad:
        print(f"  point {r['point']} seed {r['seed']}: {r['status']}: {r.get('error')}")
    return 0


def _sweep_report(args: argparse.Namespace) -> int:
    from fleet.study.report import write_report

    if args.dir is None:
        also = (" (to run the sweep file named report, give it as ./report)"
                if Path("report").is_file() else "")
        print(f"error: fleet sweep report DIR: which sweep folder?{also}", file=sys.stderr)
        return 2
    try:
        figures, table, text = write_report(args.dir, args.metric, args.x, args.by,
                                            args.where or ())
    except (FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(text)
    for f in figures:
        print(f"figure {f}")
    print(f"table {table}")
    return 0


def _readable_run(run_dir: str) -> tuple[object | None, str | None]:
    """The recording of ``run_dir`` and an error, one of them None; says what it lost."""
    from fleet.recording import RecordingError, load

    try:
        rec = load(run_dir)
    except FileNotFoundError:
        return None, f"{run_dir}: no recording (recording.mcap) there"
    except (RecordingError, OSError) as e:
        return None, f"{run_dir}: {e}"
    for line in rec.damage_report():
        print(f"warning: {run_dir}: {line}", file=sys.stderr)
    if rec.ticks == 0:
        return None, f"{run_dir}: the recording has no ticks"
    return rec, None


def cmd_report(args: argparse.Namespace) -> int:
    from fleet.output.report import make_report

    _rec, err = _readable_run(args.dir)
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for f in make_report(Path(args.dir)):
        if not args.quiet:
            print(f)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from fleet.recording.export import ExportError, export
    from fleet.recording.ros2 import Ros2Error
    from fleet.sim.progress import Progress

    try:
        if args.format == "ros2":
            if args.rate is not None:
                print("error: --rate: a ROS 2 recording has every tick (leave --rate out)",
                      file=sys.stderr)
                return 2
            from fleet.recording import ros2

            files = [ros2.export(args.dir, args.out)]
        else:
            out = Path(args.out) if args.out else Path(args.dir) / "tables"
            bar: list[Progress] = []  # made once the number of tables is known

            def tables(k: int, n: int, path: Path) -> None:
                if not bar:
                    bar.append(Progress(n, "export", "tables", enabled=sys.stderr.isatty(),
                                        every_step=True))
                bar[0].update(k)
                if k == n:
                    bar[0].close()

            files = export(args.dir, out, args.format, args.rate,
                           progress=None if args.quiet else tables)
    except (ExportError, Ros2Error, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for f in files if not args.quiet else ():
        print(f)
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from web.compare import main as view_main

    for d in args.dirs:
        if not (Path(d) / "recording.mcap").exists():
            continue  # a sweep's folder, or not a run: the view says what it finds there
        _rec, err = _readable_run(d)
        if err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    return view_main(args.dirs, port=args.port, layout=args.layout,
                     runs=[r for r in (args.runs or "").split(",") if r], quiet=args.quiet)


def cmd_render(args: argparse.Namespace) -> int:
    from web.render import main as render_main

    _rec, err = _readable_run(args.dir)
    if err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return render_main(args.dir, args.out, args.t0, args.t1, args.fps, args.camera,
                       None if args.plot == "none" else args.plot, args.quiet)
