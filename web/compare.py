"""Several recorded runs on one timeline: ``fleet view DIR1 DIR2 [...]``.

Two layouts. ``overlay`` draws every run on the same floor, each run's robots and payload in
its own tint, so that two strategies on the same task can be compared moment by moment;
``grid`` puts each run in its own cell of the floor, in the usual robot colours, with the
run's name above it. Either way the plots overlay the runs (one dash pattern per run), and
the one time slider moves them all. A sweep's folder (run folders, and a ``results.csv``
with one row per run when there is one) opens the same way: its runs, or those chosen by row.
"""

from __future__ import annotations

import csv
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from web.frame import Frame, RecordingFrames, obstacle_outlines, payload_outlines
from web.framing import arrow_scale
from web.plots import Line
from web.replay import ReplayViewer, _robot_params
from web.scene import FleetScene, robot_colors

__all__ = ["CompareViewer", "RunEntry", "runs_of", "open_compare", "main", "LAYOUTS", "TINTS"]

LAYOUTS = ("overlay", "grid")
# One tint per run in the overlay (blue, orange, green, purple, ...); a run's robots are
# shades of it.
TINTS = [(31, 119, 180), (230, 110, 10), (40, 150, 40), (140, 90, 190), (150, 80, 60),
         (210, 90, 170)]
DASHES: list[tuple[float, ...]] = [(), (7.0, 4.0), (2.0, 3.0), (10.0, 3.0, 2.0, 3.0)]
RUN_FOLDER_COLUMNS = ("run_dir", "dir", "folder", "path", "run", "out")


@dataclass
class RunEntry:
    """One run to show: its folder, its label, and its row of the sweep's table (if any)."""

    path: Path
    label: str
    row: dict[str, str] = field(default_factory=dict)


def _is_run(d: Path) -> bool:
    return (d / "recording.mcap").is_file()


def _read_table(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return [dict(r) for r in csv.DictReader(f)]


def sweep_runs(folder: Path) -> list[RunEntry]:
    """The runs of a sweep's folder: one per row of its ``results.csv`` (a column such as
    ``run_dir`` names the run's folder, relative to the sweep's), or, without a table, every
    sub-folder with a recording, by name."""
    table = folder / "results.csv"
    subs = sorted(d for d in folder.iterdir() if d.is_dir() and _is_run(d))
    if table.is_file():
        rows = _read_table(table)
        col = next((c for c in RUN_FOLDER_COLUMNS if rows and c in rows[0]), None)
        out = []
        for i, row in enumerate(rows):
            if col is not None:
                d = Path(row[col])
                d = d if d.is_absolute() else folder / d
            elif len(rows) == len(subs):
                d = subs[i]  # no folder column: the table's rows are the folders in order
            else:
                raise ValueError(f"{table}: no column naming the run folders (one of "
                                 f"{', '.join(RUN_FOLDER_COLUMNS)})")
            if not _is_run(d):
                raise ValueError(f"{table}: row {i}: {d} has no recording.mcap")
            out.append(RunEntry(d, d.name, row))
        return out
    if not subs:
        raise ValueError(f"{folder}: neither a run (recording.mcap) nor a sweep (run folders)")
    return [RunEntry(d, d.name) for d in subs]


def runs_of(dirs: Sequence[str | os.PathLike[str]], select: Sequence[str] = ()
            ) -> list[RunEntry]:
    """The runs that ``fleet view DIR ...`` shows: each run folder as it is, each sweep
    folder's runs; ``select`` keeps those whose row number (0-based, in the sweep's table) or
    folder name is in it."""
    out: list[RunEntry] = []
    for d in map(Path, dirs):
        if not d.is_dir():
            raise FileNotFoundError(f"{d}: no such folder (expected recording.mcap in it)")
        if _is_run(d):
            out.append(RunEntry(d, d.name))
            continue
        runs = sweep_runs(d)
        if select:
            keep = {str(s) for s in select}
            runs = [r for i, r in enumerate(runs) if str(i) in keep or r.path.name in keep]
            if not runs:
                raise ValueError(f"{d}: no run matches --runs {','.join(select)}")
        out.extend(runs)
    labels = [r.label for r in out]
    if len(set(labels)) < len(labels):  # two folders of one name: number them
        for i, r in enumerate(out):
            r.label = f"{i + 1}:{r.label}"
    return out


def _shades(tint: tuple[int, int, int], n: int) -> np.ndarray:
    """``n`` shades of ``tint`` (uint8, (n, 3)), dark to light."""
    c = np.asarray(tint, float)
    k = np.linspace(-0.35, 0.45, n) if n > 1 else np.zeros(1)
    out = np.where(k[:, None] < 0, c * (1 + k[:, None]), c + (255 - c) * k[:, None])
    return np.round(out).astype(np.uint8)


class _GroupFrames:
    """The runs' frames on one timeline: a frame at ``t`` holds each run's frame at ``t``
    (a run that ended holds its last state) in ``extra["runs"]``, and every robot of every
    run stacked in run order."""

    def __init__(self, frames: Sequence[RecordingFrames]) -> None:
        self.runs = list(frames)
        self.t_start = min(f.t_start for f in self.runs)
        self.t_end = max(f.t_end for f in self.runs)

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    def frame(self, t: float) -> Frame:
        fs = [f.frame(t) for f in self.runs]
        status = [s for fr in fs for s in (fr.status or ["ok"] * len(fr.q))]
        return Frame(t=float(t), q=np.concatenate([fr.q for fr in fs]), status=status,
                     extra={"runs": fs})


class _SceneGroup:
    """The runs' scenes as one: what the draw loop asks of a scene, sent to each."""

    def __init__(self, scenes: Sequence[FleetScene], offsets: np.ndarray) -> None:
        self.scenes = list(scenes)
        self.offsets = np.asarray(offsets, float).reshape(-1, 2)
        self.colors = np.concatenate([s.colors for s in self.scenes])
        self.traces_visible = True
        self._force_scale = self.scenes[0].force_scale

    @property
    def force_scale(self) -> float:
        return self._force_scale

    @force_scale.setter
    def force_scale(self, v: float) -> None:
        self._force_scale = float(v)
        for s in self.scenes:
            s.force_scale = float(v)

    def update(self, frame: Frame) -> None:
        for s, fr in zip(self.scenes, frame.extra["runs"]):
            s.update(fr)

    def floor_points(self, frame: Frame) -> np.ndarray:
        return np.concatenate([s.floor_points(fr) + off for s, fr, off in
                               zip(self.scenes, frame.extra["runs"], self.offsets)])

    def plan_points(self) -> np.ndarray:
        return np.concatenate([s.plan_points() + off
                               for s, off in zip(self.scenes, self.offsets)])

    def set_plan_visible(self, visible: bool) -> None:
        for s in self.scenes:
            s.set_plan_visible(visible)

    def set_traces_visible(self, visible: bool) -> None:
        self.traces_visible = bool(visible)
        for s in self.scenes:
            s.set_traces_visible(visible)


class CompareViewer(ReplayViewer):
    """Recorded runs ``recordings`` (:func:`fleet.recording.load` outputs) labelled
    ``labels``, on one timeline, in ``layout`` (:data:`LAYOUTS`)."""

    def __init__(self, server: Any, recordings: Sequence[Any], labels: Sequence[str],
                 layout: str = "overlay", title: str | None = None,
                 rows: Sequence[dict[str, str]] | None = None) -> None:
        if layout not in LAYOUTS:
            raise ValueError(f"layout {layout!r}: one of {', '.join(LAYOUTS)}")
        if not recordings:
            raise ValueError("no run to show")
        self.recordings = list(recordings)
        self.recording = self.recordings[0]
        self.labels = list(labels)
        self.layout = layout
        self.rows = list(rows or [{} for _ in self.recordings])
        runs = [RecordingFrames(r) for r in self.recordings]
        self.run_frames = runs
        group = _GroupFrames(runs)
        self._init_timeline(group, all(r.complete for r in self.recordings))
        scenes, offsets = self._scenes(server, runs)
        self.group = _SceneGroup(scenes, offsets)
        names = [f"{lab}: {n}" for lab, f in zip(self.labels, runs) for n in f.names]
        # the plots: the first run's series, each run's lines in its colours and dash
        series = dict(runs[0].series)
        for f in runs[1:]:
            series = {k: v for k, v in series.items() if k in f.series}
        lines: dict[str, list[Line]] = {}
        for key in series:
            lines[key] = []
            for k, (lab, f, sc) in enumerate(zip(self.labels, runs, scenes)):
                colors = dict(zip(f.names, sc.colors))
                for nm in f.series_labels[key]:
                    c = colors.get(nm, np.asarray(TINTS[k % len(TINTS)]))
                    lines[key].append(Line(f"{lab}: {nm}", (int(c[0]), int(c[1]), int(c[2])),
                                           DASHES[k % len(DASHES)]))
        self._series = series
        settle = [f.settle_time for f in runs if f.settle_time is not None]
        forces = np.concatenate([f.force_magnitudes() for f in runs])
        super(ReplayViewer, self).__init__(
            server, names, [], (), None, title=title or "compare: " + " | ".join(self.labels),
            series=series, first=group.frame(group.t_start), force_scale=arrow_scale(forces),
            settle_time=max(settle) if settle else None, scene=self.group, lines=lines)
        self._add_run_table()

    def _scenes(self, server: Any, runs: Sequence[RecordingFrames]
                ) -> tuple[list[FleetScene], np.ndarray]:
        overlay = self.layout == "overlay"
        scenes: list[FleetScene] = []
        extents = []
        for f in runs:
            pts = [np.asarray(p, float).reshape(-1, 2) for p in
                   f.path("ee_des", f.t_start, f.t_end, 50) + f.path("axle", f.t_start,
                                                                      f.t_end, 50)]
            p = np.concatenate(pts) if pts else np.zeros((1, 2))
            extents.append((p.min(axis=0), p.max(axis=0)))
        n = len(runs)
        cols = int(np.ceil(np.sqrt(n)))
        # whole metres: the cells' floor grids (0.5 m) then fall on each other's lines
        cell = np.ceil(np.max([hi - lo for lo, hi in extents], axis=0) + 1.5)
        offsets = np.zeros((n, 2))
        if not overlay:
            for k in range(n):
                offsets[k] = ((k % cols) * cell[0], -(k // cols) * cell[1])
        for k, (f, rec, lab) in enumerate(zip(runs, self.recordings, self.labels)):
            scenario = rec.scenario or {}
            root = f"/runs/{k}"
            server.scene.add_frame(root, position=(*offsets[k], 0.0), show_axes=False)
            walls = (scenario.get("environment") or {}).get("walls") or []
            plans = dict(zip(f.names, zip(f.path("ee_des", f.t_start, f.t_end, 200),
                                          f.path("axle_des", f.t_start, f.t_end, 200))))
            tint = TINTS[k % len(TINTS)]
            colors = _shades(tint, len(f.names)) if overlay else robot_colors(len(f.names))
            pale = _shades(tint, 3)[2]
            pay_color = ((int(pale[0]), int(pale[1]), int(pale[2])) if overlay
                         else (205, 170, 110))
            outline = payload_outlines(f.view) if f.payload is not None else None
            scenes.append(FleetScene(
                server, f.names, _robot_params(scenario, f.names), walls, plans,
                root=f"{root}/fleet", payload=outline,
                payload_plan=f.payload_path("pose_des", f.t_start, f.t_end, 200),
                obstacles=obstacle_outlines(f.view), colors=colors,
                payload_color=pay_color, floor=k == 0 or not overlay))
            if not overlay:
                lo, hi = extents[k]
                server.scene.add_label(f"{root}/label", lab,
                                       position=((lo[0] + hi[0]) / 2, hi[1] + 0.9, 0.4))
        return scenes, offsets

    def _add_run_table(self) -> None:
        """The runs, their tint and their row of the sweep's table, in the panel."""
        cols = sorted({c for r in self.rows for c in r})
        head = "".join(f"<th>{c}</th>" for c in cols)
        body = []
        for k, (lab, row) in enumerate(zip(self.labels, self.rows)):
            c = self.group.scenes[k].colors[0]
            dash = ("solid", "dashed", "dotted", "dash-dot")[k % len(DASHES)]
            # in the overlay a run is its tint; in the grid, its cell (and the usual colours)
            mark = (f'<span style="color:#{int(c[0]):02x}{int(c[1]):02x}{int(c[2]):02x}">'
                    f"■</span>") if self.layout == "overlay" else "▦"
            cells = "".join(f"<td>{row.get(c, '')}</td>" for c in cols)
            body.append(f"<tr><td>{mark} {lab} ({dash})</td>{cells}</tr>")
        html = (f'<table style="font-size:0.8em"><tr><th>run</th>{head}</tr>'
                f'{"".join(body)}</table>')
        with self.server.gui.add_folder("Runs", order=-1):
            self.server.gui.add_html(html)

    # -- what the draw loop asks -------------------------------------------------------------

    def plot_window(self, key: str, span: float) -> tuple[np.ndarray, list[np.ndarray]]:
        grid: np.ndarray | None = None
        ys: list[np.ndarray] = []
        for f in self.run_frames:
            x, lines = f.window(key, self._t, span)
            if grid is None:
                grid = x
            for y in lines:
                y2 = np.interp(grid, x, y, left=np.nan, right=np.nan)
                ys.append(y2)
        assert grid is not None
        return grid, ys

    def floor_points(self, frame: Frame) -> np.ndarray:
        """What the start camera frames: every run's robots and payload at ``frame`` and
        where they go over the whole run (their axle and end-effector paths, the payload's),
        each in its cell, so that no run leaves the picture as it moves."""
        pts = [self.group.floor_points(frame)]
        for f, off in zip(self.run_frames, self.group.offsets):
            paths = [*f.path("axle", f.t_start, f.t_end, 100), *f.path("ee", f.t_start,
                                                                       f.t_end, 100),
                     f.payload_path("pose", f.t_start, f.t_end, 100)]
            pts += [np.asarray(p, float).reshape(-1, 2) + off for p in paths if len(p)]
        return np.concatenate(pts)

    def _draw_traces(self, frame: Frame) -> None:
        if not self.group.traces_visible:
            return
        for s, f in zip(self.group.scenes, self.run_frames):
            t = min(self._t, f.t_end)
            s.set_traces(f.path("ee", f.t_start, t, 200), f.path("axle", f.t_start, t, 200),
                         f.payload_path("pose", f.t_start, t, 200))

    def follow_target(self, frame: Frame) -> tuple[float, float] | None:
        name = self._follow
        if name in self.names:
            i = self.names.index(name)
            k = next(k for k, s in enumerate(self._run_slices()) if s.start <= i < s.stop)
            xy = frame.q[i, :2] + self.group.offsets[k]
            return float(xy[0]), float(xy[1])
        return None

    def _run_slices(self) -> list[slice]:
        out, i = [], 0
        for f in self.run_frames:
            out.append(slice(i, i + len(f.names)))
            i += len(f.names)
        return out

    def status_html(self, frame: Frame) -> str:
        lines = []
        for lab, rec in zip(self.labels, self.recordings):
            faults = [e for e in rec.events
                      if e.get("kind") == "fault" and e.get("t", 0.0) <= frame.t]
            if faults:
                lines.append(f"<b>{lab}</b>: fault at {faults[-1].get('t', 0.0):.3f} s: "
                             f"{faults[-1].get('reason', '')}<br>")
        return "".join(lines)


def open_compare(dirs: Sequence[str | os.PathLike[str]], layout: str = "overlay",
                 port: int | None = None, host: str = "127.0.0.1",
                 select: Sequence[str] = ()) -> CompareViewer:
    """Load the runs of ``dirs`` (run or sweep folders), serve them side by side and start
    drawing; the caller stops it."""
    from fleet.recording import load
    from web.server import start_server

    entries = runs_of(dirs, select)
    recordings = [load(e.path) for e in entries]
    server = start_server(port, host=host)
    try:
        viewer = CompareViewer(server, recordings, [e.label for e in entries], layout,
                               rows=[e.row for e in entries])
    except BaseException:
        server.stop()
        raise
    viewer.start()
    return viewer


def main(dirs: Sequence[str | os.PathLike[str]], port: int | None = None,
         layout: str = "overlay", runs: Sequence[str] = (), quiet: bool = False) -> int:
    """``fleet view DIR [DIR ...]``: one run folder is its replay (:func:`web.replay.main`);
    several, or a sweep's folder, are served side by side until Ctrl-C."""
    from web.replay import main as replay_main
    from web.replay import serve

    if len(dirs) == 1 and (_is_run(Path(dirs[0])) or not Path(dirs[0]).is_dir()):
        return replay_main(dirs[0], port)
    try:
        viewer = open_compare(dirs, layout=layout, port=port, select=runs)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for lab, row in zip(viewer.labels, viewer.rows) if not quiet else ():
        print(f"  {lab}" + "".join(f"  {k}={v}" for k, v in row.items()), flush=True)
    return serve(viewer, f"{len(viewer.labels)} runs ({layout})")
