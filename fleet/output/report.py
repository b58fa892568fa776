"""Report figures of a recorded run, after the paper's Figs. 6-9, as PNGs in ``out_dir/report/``.

Per robot with recorded ticks:

- ``<robot>_plane.png``: desired and actual end-effector and axle-midpoint paths in the plane,
  the base outline at a few instants, and the walls (hatched on the wall side);
- ``<robot>_errors.png``: end-effector and axle tracking errors over time (norm, x, y);
- ``<robot>_forces.png``: measured, disturbance and desired end-effector forces, and wall
  penetration;
- ``<robot>_torques.png``: the four motor torques.

With several robots, ``plane.png`` shows them all. A transport run (a ``payload`` track) adds:

- ``payload_path.png``: the payload's frame origin against the plan, its outline (and the
  planned one) at a few instants, the anchors, the robots' axle paths and bases, obstacles and
  walls;
- ``payload_wrist.png``: each robot's wrist (pin) force magnitude against the desired one, and
  the force-tracking error;
- ``payload_shares.png``: each robot's load share, and the total pin force it is a share of;
- ``payload_internal.png``: the internal (squeeze) and manipulating parts of the pin forces,
  with the setpoint of ``squeeze`` robots;
- ``payload_tracking.png``: payload position and heading errors against the plan;
- ``payload_friction.png``: the floor's friction wrench on the payload over time (force
  components, moment about the centre of mass), with the contact wrench of the obstacles.

A passive payload (no robots) gets the path, friction and tracking figures.

(Their names end in none of the per-robot kinds, so no robot name can collide with them.)
Figures are drawn with matplotlib's Agg
canvas directly (no pyplot, no global backend switch), so this runs headless and leaves an
interactive session's backend alone. A cut-short recording is drawn as far as it goes.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from fleet.recording import Recording, RobotTrack, load

__all__ = ["make_report", "REPORT_DIR"]

REPORT_DIR = "report"
# The base outline is for orientation only: a nominal footprint (m), centred on the base centre
# of mass C = q[0:2] and turned by the heading phi = q[2].
BASE_LENGTH = 0.5
BASE_WIDTH = 0.4
BASE_POSES = 6  # instants at which the base is drawn
DPI = 100


def _figure(rows: int, title: str, height: float = 2.3) -> tuple[Figure, list[Axes]]:
    """A column of time plots sharing the time axis. Fixed margins: a layout engine would
    measure every tick label of every figure and triple the drawing time."""
    h = 0.9 + height * rows
    fig = Figure(figsize=(8.0, h), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0].tolist()
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.5 / h, top=1 - 0.6 / h, hspace=0.35)
    fig.suptitle(title)
    return fig, axes


def _title(rec: Recording, text: str) -> str:
    return text if rec.complete else f"{text} (recording incomplete)"


def _mark_events(ax: Axes, events: Iterable[Mapping[str, Any]], robot: str | None) -> None:
    """Faults (of this robot; of any robot for ``None``), every one ``summary.json`` reports
    (:func:`fleet.recording.summary.fault_reports`): a fault that took the robot's controller
    away as a red dashed line, an injected fault that left it running (a motor failure, a
    frozen controller, a stuck or dropped-out sensor) as an orange band over its duration.
    When something went wrong is often the first question about a run."""
    from fleet.recording.summary import fault_reports

    labelled: set[str] = set()
    for f in fault_reports([dict(e) for e in events]):
        t = f.get("t")
        if not isinstance(t, (int, float)) or (robot is not None and f.get("robot") != robot):
            continue
        who = "" if robot is not None else f"{f.get('robot')}: "
        if f.get("policy") is not None:
            label = f"{who}fault ({f['kind']})"
            ax.axvline(float(t), color="tab:red", linestyle="--", lw=0.8,
                       label=None if label in labelled else label)
        else:
            end = f.get("ended")
            end = float(end) if isinstance(end, (int, float)) else max(float(t), ax.dataLim.x1)
            label = f"{who}injected {f['kind']}" + (f" ({f['motor']})" if f.get("motor") else "")
            ax.axvspan(float(t), end, color="tab:orange", alpha=0.15, lw=0,
                       label=None if label in labelled else label)
        labelled.add(label)


def _walls(scenario: Any, names: list[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Wall lines ``name -> (point, unit normal into free space)`` found in the scenario.

    The scenario schema is not this module's: any mapping with a 2-vector ``point`` and
    ``normal`` is a wall (as :class:`robot.plant.Wall`), named by its ``name`` key, by the key
    it sits under, or else by the recording's wall names in order.
    """
    found: list[tuple[str | None, np.ndarray, np.ndarray]] = []

    def walk(node: Any, key: str | None) -> None:
        if isinstance(node, Mapping):
            point, normal = node.get("point"), node.get("normal")
            p: np.ndarray | None
            n: np.ndarray | None
            try:
                p = np.asarray(point, dtype=float).reshape(2)
                n = np.asarray(normal, dtype=float).reshape(2)
            except (TypeError, ValueError):
                p = n = None
            if p is not None and n is not None and np.all(np.isfinite(n)) and np.hypot(*n) > 0:
                found.append((node.get("name", key), p, n / np.hypot(*n)))
                return
            for k, v in node.items():
                walk(v, str(k))
        elif isinstance(node, list | tuple):
            for v in node:
                walk(v, None)

    walk(scenario, None)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    unnamed = iter(n for n in names if n not in {f[0] for f in found})
    for name, p, n in found:
        if name is None or name not in names:
            name = next(unnamed, name)
        if name is not None:
            out[str(name)] = (p, n)
    return out


def _draw_walls(ax: Axes, walls: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """Each wall as a line across the current view, hatched on its far (wall) side."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    span = math.hypot(x1 - x0, y1 - y0)
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    depth = 0.03 * span
    for i, (name, (p, n)) in enumerate(walls.items()):
        along = np.array([-n[1], n[0]])
        # The point of the line nearest the view centre, and the line across the whole view.
        foot = p + along * float(np.dot(centre - p, along))
        a, b = foot - along * span, foot + along * span
        label = name if "wall" in name.lower() else f"wall {name}"
        ax.plot(*np.c_[a, b], color="0.2", linewidth=1.5, label=label if i < 4 else None)
        band = np.array([a, b, b - n * depth, a - n * depth])
        ax.add_patch(Polygon(band, closed=True, fill=False, hatch="///", edgecolor="0.45", lw=0))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)


def _draw_bases(ax: Axes, track: RobotTrack, color: str, label: str | None,
                instants: np.ndarray | None = None) -> None:
    """The base outline, heading and end-effector at ``instants`` (tick indices; default
    :data:`BASE_POSES` evenly spread)."""
    n = len(track)
    if instants is None:
        instants = np.unique(np.linspace(0, n - 1, BASE_POSES).round().astype(int))
    corners = 0.5 * np.array(
        [[BASE_LENGTH, BASE_WIDTH], [-BASE_LENGTH, BASE_WIDTH], [-BASE_LENGTH, -BASE_WIDTH],
         [BASE_LENGTH, -BASE_WIDTH]]
    )  # fmt: skip
    for j, k in enumerate(instants[instants < n]):
        x, y, phi = track.q[k, :3]
        rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        outline = corners @ rot.T + [x, y]
        ax.add_patch(
            Polygon(
                outline, closed=True, fill=False, edgecolor=color, alpha=0.6, lw=1.0,
                label=label if j == 0 else None,
            )
        )  # fmt: skip
        nose = np.array([x, y]) + rot @ [0.5 * BASE_LENGTH, 0.0]
        ax.plot([x, nose[0]], [y, nose[1]], color=color, alpha=0.6, lw=1.0)  # heading
        if "ee" in track:
            ax.plot(*track.ee[k], marker="o", ms=3, color=color, alpha=0.8)


def _plane_figure(points: list[np.ndarray], legend_in: float) -> tuple[Figure, Axes, float]:
    """A figure for a plane view of ``points`` (each (k, 2), m) with ``legend_in`` inches below
    the axes for the legend; returns it, its axes and its height (in)."""
    # Size the figure to the paths, so that equal axes do not leave it mostly empty.
    finite = np.concatenate(points) if points else np.zeros((1, 2))
    finite = finite[np.all(np.isfinite(finite), axis=1)]
    span = np.ptp(finite, axis=0) + 2 * max(BASE_LENGTH, BASE_WIDTH) if len(finite) else [1, 1]
    height = float(np.clip(6.6 * span[1] / span[0], 2.2, 6.6)) + 1.0 + legend_in
    fig = Figure(figsize=(8.0, height), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    fig.subplots_adjust(
        left=0.1, right=0.97, bottom=(0.55 + legend_in) / height, top=1 - 0.45 / height
    )
    return fig, ax, height


def _plane_finish(fig: Figure, ax: Axes, height: float, legend_in: float,
                  walls: Mapping[str, Any], title: str, ncols: int, path: Path) -> Path:
    """Equal axes, walls across the view, labels, the legend below; then the file."""
    # Let equal axes widen the data limits to fill the box, then freeze them for the walls,
    # which are drawn across the whole view.
    ax.margins(0.08)
    ax.set_aspect("equal", adjustable="datalim")
    ax.apply_aspect()
    xlim, ylim = ax.get_xlim(), ax.get_ylim()
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlim(xlim)
    ax.set_ylim(ylim)
    _draw_walls(ax, walls)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.55 / (height - legend_in - 1.0)),
        ncols=ncols,
        fontsize="small",
        frameon=False,
    )
    fig.savefig(path)
    return path


def _plane(
    rec: Recording, names: list[str], path: Path, title: str, walls: Mapping[str, Any]
) -> Path:
    points = [
        rec.robots[name][key].reshape(-1, 2)
        for name in names
        for key in ("ee", "ee_des", "axle", "axle_des")
        if key in rec.robots[name]
    ]
    points += [rec.robots[name].q[:, :2] for name in names if "q" in rec.robots[name]]
    single = len(names) == 1
    legend_in = 0.6 if single else 0.25 * math.ceil((len(names) + 6) / 4) + 0.3
    fig, ax, height = _plane_figure(points, legend_in)
    # One robot: every line labelled. Several: a colour per robot and a key to the line styles.
    styles = {
        "ee_des": ("--", 1.0, 1.0, "end-effector, desired"),
        "ee": ("-", 1.6, 1.0, "end-effector"),
        "axle_des": (":", 1.2, 1.0, "axle midpoint, desired"),
        "axle": ("-", 0.8, 0.7, "axle midpoint"),
    }
    for i, name in enumerate(names):
        track = rec.robots[name]
        label: str | None
        for key, (style, lw, alpha, label) in styles.items():
            if key not in track:
                continue
            if single:
                color = "tab:blue" if key.startswith("ee") else "tab:orange"
            else:
                color = f"C{i % 10}"
                label = name if key == "ee" else None
            ax.plot(*track[key].T, style, color=color, lw=lw, alpha=alpha, label=label)
        if "q" in track:
            _draw_bases(ax, track, "0.3" if single else f"C{i % 10}", "base" if i == 0 else None)
    if not single:
        for style, lw, _alpha, label in styles.values():
            ax.plot([], [], style, color="0.3", lw=lw, label=label)
    return _plane_finish(fig, ax, height, legend_in, walls, title, 3 if single else 4, path)


def _save(fig: Figure, axes: list[Axes], rec: Recording, name: str | None, path: Path,
          legend_loc: str = "upper right") -> Path:
    """Grid, fault marks and legends on every time plot, then the file."""
    for ax in axes:
        ax.grid(True, alpha=0.3)
        _mark_events(ax, rec.events, name)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc=cast(Any, legend_loc), fontsize="small")
    axes[-1].set_xlabel("time [s]")
    fig.savefig(path)
    return path


def _errors(rec: Recording, name: str, track: RobotTrack, path: Path) -> Path:
    fig, axes = _figure(2, _title(rec, f"{name}: tracking errors"))
    parts = (("end-effector", "ee", "ee_des"), ("axle midpoint", "axle", "axle_des"))
    for ax, (label, actual, desired) in zip(axes, parts, strict=True):
        if actual in track and desired in track:
            err = (track[actual] - track[desired]).reshape(len(track), -1)
            ax.plot(track.t, np.sqrt(np.sum(err**2, axis=1)), color="k", lw=1.2, label="|e|")
            ax.plot(track.t, err[:, 0], color="tab:blue", lw=0.9, label="e_x")
            ax.plot(track.t, err[:, 1], color="tab:orange", lw=0.9, label="e_y")
        ax.set_title(f"{label} error (actual - desired)", fontsize="medium")
        ax.set_ylabel("error [m]")
    return _save(fig, axes, rec, name, path)


def _forces(rec: Recording, name: str, track: RobotTrack, path: Path) -> Path:
    fig, axes = _figure(3, _title(rec, f"{name}: end-effector forces (on the robot)"))
    styles = (
        ("F_meas", "measured", "tab:blue", "-"),
        ("F_dist", "disturbance (unmeasured)", "tab:red", "-"),
        ("F_des", "desired", "k", "--"),
    )
    for ax, (i, axis) in zip(axes[:2], enumerate("xy"), strict=True):
        for key, label, color, style in styles:
            if key in track:
                ax.plot(track.t, track[key][:, i], style, color=color, lw=1.0, label=label)
        ax.set_title(f"force along {axis}", fontsize="medium")
        ax.set_ylabel(f"F_{axis} [N]")
    ax = axes[2]
    pen = track.fields.get("wall_pen")
    if pen is not None and pen.ndim == 2 and pen.shape[1] > 0:
        for j in range(pen.shape[1]):
            wall = rec.wall_names[j] if j < len(rec.wall_names) else f"wall {j}"
            ax.plot(track.t, 1e3 * pen[:, j], lw=1.0, label=wall)
    else:
        ax.text(0.5, 0.5, "no walls", transform=ax.transAxes, ha="center", va="center")
    ax.set_title("wall penetration", fontsize="medium")
    ax.set_ylabel("penetration [mm]")
    return _save(fig, axes, rec, name, path)


def _torques(rec: Recording, name: str, track: RobotTrack, path: Path) -> Path:
    fig, axes = _figure(2, _title(rec, f"{name}: motor torques"))
    groups = (("wheel", ((0, "tau_R, right wheel"), (1, "tau_L, left wheel"))),
              ("arm", ((2, "tau_1, joint 1"), (3, "tau_2, joint 2"))))  # fmt: skip
    for ax, (group, motors) in zip(axes, groups, strict=True):
        if "tau" in track:
            for col, label in motors:
                ax.plot(track.t, track.tau[:, col], lw=1.0, label=label)
        ax.set_title(f"{group} motors", fontsize="medium")
        ax.set_ylabel("torque [N m]")
    return _save(fig, axes, rec, name, path)


# ---------------------------------------------------------------------------- transport
PAYLOAD_POSES = 4  # instants at which the payload outline and the bases are drawn
SHARE_FLOOR = 0.01  # load shares are drawn where the total pin force exceeds this x its peak


def _view(rec: Recording) -> dict[str, Any]:
    """What the run's world said to draw (its setup's view data), or {} if nothing."""
    from fleet.scenario import view_of

    return view_of(rec.scenario, rec.view) or {}


def _payload_outlines(view: Mapping[str, Any]) -> list[np.ndarray] | None:
    """The payload's outlines (each (k, 2), its own frame, m): its convex pieces (``outlines``
    of the view data), else its one ``outline`` (a recording from before compound shapes);
    None without a payload."""
    pay = view.get("payload")
    if pay is None:
        return None
    pieces = pay.get("outlines") or [pay["outline"]]
    return [np.asarray(p, dtype=float).reshape(-1, 2) for p in pieces]


def _obstacles(view: Mapping[str, Any]) -> list[tuple[str, np.ndarray]]:
    """``(name, outline (k, 2), world frame, m)`` of each obstacle."""
    return [(str(o["name"]), np.asarray(o["outline"], dtype=float).reshape(-1, 2))
            for o in view.get("obstacles", [])]


def _setpoints(rec: Recording, t: np.ndarray) -> list[tuple[list[str], np.ndarray]]:
    """The internal-force setpoints the robots' strategies command over ``t``: one curve per
    group of robots that command the same, with their names. Exact from the scenario compiled
    again (a plugin strategy's too); where that cannot be (a plugin file gone since the run),
    from the view data's samples (:meth:`fleet.scenario.Setup.view`), interpolated."""
    from fleet.scenario import from_dict

    try:
        return from_dict(rec.scenario).setup.setpoints(t)
    except Exception:  # a scenario this version cannot read, or a plugin that is gone
        pass
    view = getattr(rec, "view", None) or {}
    if "setpoints" not in view:
        return []
    ts = np.asarray(view["t"], dtype=float)
    return [(list(c["robots"]), np.interp(t, ts, np.asarray(c["internal"], dtype=float)))
            for c in view["setpoints"]]


def _on_body(pose: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Points ``local`` (k, 2) of a body frame at ``pose`` (x, y, theta), in the world."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return local @ np.array([[c, s], [-s, c]]) + pose[:2]


def _payload_plane(rec: Recording, names: list[str], path: Path,
                   walls: Mapping[str, Any]) -> Path:
    pay = rec.tracks["payload"]
    n = len(pay)
    view = _view(rec)
    outlines = _payload_outlines(view)
    obstacles = _obstacles(view)
    instants = np.unique(np.linspace(0, n - 1, PAYLOAD_POSES).round().astype(int))
    points = [pay.pose[:, :2], pay.pose_des[:, :2]]
    if outlines is not None:
        points += [_on_body(pay.pose[k], o) for k in instants for o in outlines]
    points += [rec.robots[name].axle for name in names if "axle" in rec.robots[name]]
    points += [rec.robots[name].q[:, :2] for name in names if "q" in rec.robots[name]]
    points += [o for _, o in obstacles]
    has_q = any("q" in rec.robots[name] for name in names)
    labels = (4 if outlines is not None else 2) + has_q + 1 + len(names) + bool(obstacles) + min(
        len(walls), 4)
    legend_in = 0.22 * math.ceil(labels / 3) + 0.15
    fig, ax, height = _plane_figure(points, legend_in)
    for j, (name, o) in enumerate(obstacles):
        ax.add_patch(Polygon(o, closed=True, facecolor="0.75", edgecolor="0.35", hatch="xx",
                             lw=1.0, label="obstacle" if j == 0 else None))
        ax.annotate(name, o.mean(axis=0), ha="center", va="center", fontsize="x-small",
                    color="0.2")
    # The payload in black and the plan in dashed grey: the robots take the colour cycle.
    ax.plot(*pay.pose[:, :2].T, "-", color="k", lw=1.8, label="payload frame origin")
    ax.plot(*pay.pose_des[:, :2].T, "--", color="0.55", lw=1.0, label="plan (payload frame)")
    if outlines is not None:
        # a disc's turning shows only through a radius drawn on it
        round_shape = bool(view["payload"].get("round"))
        reach = max(float(np.max(np.hypot(*o.T))) for o in outlines)
        for j, k in enumerate(instants):
            for p, o in enumerate(outlines):
                first = j == 0 and p == 0
                ax.add_patch(Polygon(_on_body(pay.pose[k], o), closed=True, fill=False,
                                     edgecolor="k", lw=1.2,
                                     label="payload outline" if first else None))
                ax.add_patch(Polygon(_on_body(pay.pose_des[k], o), closed=True, fill=False,
                                     edgecolor="0.55", linestyle="--", lw=0.8,
                                     label="planned outline" if first else None))
            if round_shape:
                tick = _on_body(pay.pose[k], np.array([[0.0, 0.0], [reach, 0.0]]))
                ax.plot(*tick.T, color="k", lw=1.0)
    anchors = pay.anchors.reshape(n, -1, 2)
    for i, name in enumerate(names):
        track = rec.robots[name]
        color = f"C{i % 10}"
        if "axle" in track:
            ax.plot(*track.axle.T, "-", color=color, lw=0.9, label=f"{name}: axle midpoint")
        if "q" in track:
            _draw_bases(ax, track, color, "bases" if i == 0 else None, instants)
        if i < anchors.shape[1]:
            ax.plot(*anchors[instants, i].T, "x", color=color, ms=6, mew=1.4,
                    label="anchors" if i == 0 else None)
    title = _title(rec, "payload in the plane: path against the plan")
    return _plane_finish(fig, ax, height, legend_in, walls, title, 3, path)


def _transport_time_figures(rec: Recording, names: list[str], report: Path) -> list[Path]:
    """The transport figures over time, from :func:`payload.metrics.transport_metrics`."""
    from payload.metrics import transport_metrics

    tm = transport_metrics(rec)
    t = tm.t
    N = len(tm.names)
    colors = {name: f"C{names.index(name) % 10}" if name in names else "0.3" for name in tm.names}
    mag = np.linalg.norm(tm.forces, axis=2)
    files = [_friction(rec, report / "payload_friction.png")]
    if not N:  # a passive payload: no pins
        return files + [_tracking(rec, tm, report / "payload_tracking.png")]

    # wrist forces
    fig, axes = _figure(2, _title(rec, "wrist (pin) forces, each robot on the payload"))
    for i, name in enumerate(tm.names):
        f_des = np.linalg.norm(rec.robots[name].F_des[: len(t)], axis=1)
        axes[0].plot(t, mag[:, i], color=colors[name], lw=1.2, label=f"{name}")
        axes[0].plot(t, f_des, "--", color=colors[name], lw=0.9, label=f"{name}, desired")
        axes[1].plot(t, tm.force_error[:, i], color=colors[name], lw=1.0, label=name)
    axes[0].set_title("pin force magnitude |F_i| (solid) and desired |F_d,i| (dashed)",
                      fontsize="medium")
    axes[0].set_ylabel("|F| [N]")
    axes[1].set_title("force-tracking error |F_i - F_d,i|", fontsize="medium")
    axes[1].set_ylabel("error [N]")
    files.append(_save(fig, axes, rec, None, report / "payload_wrist.png"))

    # load shares
    # Where the pins carry next to nothing a share is the ratio of two noises: leave it out.
    total = mag.sum(axis=1)
    floor = SHARE_FLOOR * (float(np.max(total)) if len(total) else 0.0)
    shown = np.where((total > floor)[:, None], tm.load_share, np.nan)
    fig, axes = _figure(2, _title(rec, "load shares"))
    for i, name in enumerate(tm.names):
        axes[0].plot(t, shown[:, i], color=colors[name], lw=1.0, label=name)
    if N:
        axes[0].axhline(1.0 / N, color="k", linestyle="--", lw=0.8, label=f"1/N = {1 / N:.3g}")
    axes[0].set_ylim(-0.03, 1.03)
    axes[0].set_title(f"load share |F_i| / sum_j |F_j| (where the total exceeds "
                      f"{SHARE_FLOOR:.0%} of its peak)", fontsize="medium")
    axes[0].set_ylabel("share [-]")
    axes[1].plot(t, total, color="k", lw=1.0, label="sum_j |F_j|")
    if floor > 0:
        axes[1].axhline(floor, color="0.5", linestyle=":", lw=0.8,
                        label=f"{SHARE_FLOOR:.0%} of the peak")
    axes[1].set_title("total pin force", fontsize="medium")
    axes[1].set_ylabel("force [N]")
    files.append(_save(fig, axes, rec, None, report / "payload_shares.png"))

    # internal force
    fig, axes = _figure(1, _title(rec, "internal (squeeze) force on the payload"), height=3.2)
    ax = axes[0]
    ax.plot(t, tm.internal_norm, color="tab:purple", lw=1.3, label="internal |(I - G+ G) f|")
    ax.plot(t, np.linalg.norm(tm.manipulating.reshape(len(t), -1), axis=1), color="0.5",
            lw=0.9, label="manipulating |G+ G f|")
    for who, y in _setpoints(rec, t):
        ax.plot(t, y, "--", color="k", lw=1.0, label=f"squeeze setpoint ({', '.join(who)})")
    ax.set_title("norm of the internal and manipulating parts of the pin forces f (2N)",
                 fontsize="medium")
    ax.set_ylabel("force [N]")
    # a squeeze setpoint ramps up toward the upper right
    files.append(_save(fig, axes, rec, None, report / "payload_internal.png", "lower right"))

    files.append(_tracking(rec, tm, report / "payload_tracking.png"))
    return files


def _friction(rec: Recording, path: Path) -> Path:
    """The floor's friction wrench on the payload, and the obstacles' contact wrench."""
    pay = rec.tracks["payload"]
    t = pay.t
    fig, axes = _figure(2, _title(rec, "floor friction on the payload"))
    fr = pay.friction
    axes[0].plot(t, fr[:, 0], color="tab:blue", lw=1.0, label="F_x")
    axes[0].plot(t, fr[:, 1], color="tab:orange", lw=1.0, label="F_y")
    axes[0].plot(t, np.hypot(fr[:, 0], fr[:, 1]), color="k", lw=1.2, label="|F|")
    if "contact" in pay and np.any(pay.contact[:, :2]):
        axes[0].plot(t, np.hypot(pay.contact[:, 0], pay.contact[:, 1]), ":", color="tab:red",
                     lw=1.0, label="|contact force|")
    axes[0].set_title("friction force (world frame), averaged over each control period",
                      fontsize="medium")
    axes[0].set_ylabel("force [N]")
    axes[1].plot(t, fr[:, 2], color="k", lw=1.0, label="M_z")
    axes[1].set_title("friction moment about the centre of mass", fontsize="medium")
    axes[1].set_ylabel("moment [N m]")
    return _save(fig, axes, rec, None, path)


def _tracking(rec: Recording, tm: Any, path: Path) -> Path:
    """The payload's position and heading errors against the plan."""
    pay = rec.tracks["payload"]
    t = tm.t
    m = len(t)
    fig, axes = _figure(2, _title(rec, "payload tracking errors (actual - plan)"))
    e = pay.pose[:m, :2] - pay.pose_des[:m, :2]
    axes[0].plot(t, 1e3 * tm.position_error, color="k", lw=1.2, label="|e|")
    axes[0].plot(t, 1e3 * e[:, 0], color="tab:blue", lw=0.9, label="e_x")
    axes[0].plot(t, 1e3 * e[:, 1], color="tab:orange", lw=0.9, label="e_y")
    axes[0].set_title("position error of the payload frame origin", fontsize="medium")
    axes[0].set_ylabel("error [mm]")
    dth = (pay.pose[:m, 2] - pay.pose_des[:m, 2] + math.pi) % (2 * math.pi) - math.pi
    axes[1].plot(t, np.degrees(dth), color="k", lw=1.0, label="e_theta (wrapped)")
    axes[1].set_title("heading error", fontsize="medium")
    axes[1].set_ylabel("error [deg]")
    return _save(fig, axes, rec, None, path)


def _file_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def make_report(out_dir: str | os.PathLike[str]) -> list[Path]:
    """Draw the report figures of the run in ``out_dir`` into ``out_dir/report/``.

    Works on a cut-short recording too (its titles say so). Robots without recorded ticks get no
    figures. Returns the files written.
    """
    out_dir = Path(out_dir)
    rec = load(out_dir)
    report = out_dir / REPORT_DIR
    report.mkdir(parents=True, exist_ok=True)
    walls = _walls(rec.scenario, rec.wall_names)
    names = [name for name, track in rec.robots.items() if len(track)]
    files: list[Path] = []
    for name in names:
        track = rec.robots[name]
        stem = report / _file_name(name)
        files.append(
            _plane(rec, [name], Path(f"{stem}_plane.png"),
                   _title(rec, f"{name}: end-effector and base in the plane"), walls)
        )  # fmt: skip
        files.append(_errors(rec, name, track, Path(f"{stem}_errors.png")))
        files.append(_forces(rec, name, track, Path(f"{stem}_forces.png")))
        files.append(_torques(rec, name, track, Path(f"{stem}_torques.png")))
    if len(names) > 1:
        files.append(
            _plane(rec, names, report / "plane.png", _title(rec, "fleet in the plane"), walls)
        )
    payload = rec.tracks.get("payload")
    if payload is not None and len(payload):
        files.append(_payload_plane(rec, names, report / "payload_path.png", walls))
        files.extend(_transport_time_figures(rec, names, report))
    return files
