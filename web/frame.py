"""What the view draws at one instant, whether it comes from a recording or from the bus.

A :class:`Frame` holds every robot's state at one simulation time as (N, ...) arrays in the
scene's robot order (SI units, world frame). :class:`RecordingFrames` cuts frames out of a
recorded run at any time, and the time-series windows the plots show.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robot.comms import ESTIMATE_UNITS
from robot.kinds.wmm import WMMKind

__all__ = ["ESTIMATE_UNITS", "LINK_DELIVERED", "LINK_LOST", "LINK_WINDOW", "Frame",
           "PayloadFrame", "RecordingFrames", "SERIES", "TRANSPORT_SERIES", "estimate_series",
           "fault_lines", "link_states", "obstacle_outlines", "payload_outline",
           "payload_outlines", "setpoint_lines"]

# The plotted time series, one line per robot: key -> (title, unit).
SERIES: dict[str, tuple[str, str]] = {
    "force": ("wrist force |F|", "N"),
    "ee_error": ("end-effector error", "m"),
    "axle_error": ("base (axle) error", "m"),
}
# With a payload: each robot's share of the load, and the internal (squeeze) force, one line.
TRANSPORT_SERIES: dict[str, tuple[str, str]] = {
    "share": ("load share", "-"),
    "internal": ("internal force", "N"),
}


def payload_outline(view: Mapping[str, Any] | None) -> np.ndarray | None:
    """The payload's outline (K, 2) in its own frame (m), from a run's view data
    (:meth:`fleet.scenario.Setup.view`); None without a payload."""
    pay = (view or {}).get("payload")
    return None if pay is None else np.asarray(pay["outline"], float).reshape(-1, 2)


def payload_outlines(view: Mapping[str, Any] | None) -> list[np.ndarray] | None:
    """The outlines (each (K, 2), its own frame, m) of the payload's convex pieces, whose union
    it is: the view data's ``outlines``, else its one ``outline`` (a recording from before
    compound payloads); None without a payload."""
    pay = (view or {}).get("payload")
    if pay is None:
        return None
    return [np.asarray(p, float).reshape(-1, 2) for p in pay.get("outlines") or [pay["outline"]]]


def fault_lines(events: Sequence[Mapping[str, Any]], t: float) -> list[str]:
    """What went wrong by simulation time ``t`` (s), one line per fault of the run's
    ``events`` (:func:`fleet.recording.summary.fault_reports`: detected and injected), for a
    robot status block: ``r1: fault (deadline) at 0.420 s``, ``r2: motor_failure (motor 1) since
    0.200 s`` (or ``0.200-0.500 s`` once over)."""
    from fleet.recording.summary import fault_reports

    out = []
    for f in fault_reports([dict(e) for e in events]):
        t0 = f.get("t")
        if not isinstance(t0, (int, float)) or t0 > t + 1e-12:
            continue
        if f.get("policy") is not None:
            out.append(f"{f.get('robot')}: fault ({f['kind']}) at {t0:.3f} s")
            continue
        what = f["kind"] + (f" (motor {f['motor']})" if f.get("motor") else "")
        end = f.get("ended")
        span = (f"{t0:.3f}-{end:.3f} s" if isinstance(end, (int, float)) and end <= t
                else f"since {t0:.3f} s")
        out.append(f"{f.get('robot')}: {what} {span}")
    return out


def setpoint_lines(view: Mapping[str, Any] | None) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """``(label, times (s), internal force (N))`` of each internal-force setpoint the run's
    strategies declare, from its view data (``setpoints``): one line per group of robots that
    command the same ("setpoint", or "setpoint rear, front" when groups differ)."""
    view = view or {}
    curves = view.get("setpoints") or []
    ts = np.asarray(view.get("t", ()), float)
    out = []
    for c in curves:
        label = "setpoint" if len(curves) == 1 else f"setpoint {', '.join(c['robots'])}"
        out.append((label, ts, np.asarray(c["internal"], float)))
    return out


LINK_DELIVERED = 1.0  # a link that delivered a message in the window, none lost
LINK_LOST = 2.0  # a link that lost a message in the window
LINK_WINDOW = 0.25  # s of simulation time a link's state covers


def link_states(heard: np.ndarray, lost: np.ndarray) -> np.ndarray:
    """The links to draw, ``(L, 3)`` rows ``[sender, receiver, state]`` (robot indices;
    :data:`LINK_LOST` where more messages were lost than delivered over a window, else
    :data:`LINK_DELIVERED` where any was), from the messages delivered over the window
    (``heard[receiver, sender]``) and lost (``lost[sender, receiver]``)."""
    n = heard.shape[0]
    rows = []
    for a in range(n):
        for b in range(n):
            if lost[a, b] > heard[b, a]:
                rows.append((a, b, LINK_LOST))
            elif heard[b, a] > 0:
                rows.append((a, b, LINK_DELIVERED))
    return np.array(rows, float).reshape(-1, 3)


_TRUTH_OF = {"mass": ("payload", "mass"), "inertia": ("payload", "inertia"),
             "com_x": ("com", 0), "com_y": ("com", 1), "anchor_x": ("anchor", 0),
             "anchor_y": ("anchor", 1), "lever_x": ("lever", 0), "lever_y": ("lever", 1)}


def estimate_series(view: Mapping[str, Any] | None
                    ) -> list[tuple[str, list[str], float | dict[str, float] | None]]:
    """Per name of what the robots estimate (the view data's ``estimates``): ``(name,
    robots that estimate it, truth)``, the truth a number, one per robot (``anchor_x``,
    ``anchor_y``: its own anchor; ``lever_x``, ``lever_y``: its anchor from the centre of
    mass) or None when the run's data has none."""
    view = view or {}
    est = view.get("estimates") or {}
    names: dict[str, list[str]] = {}
    for robot, keys in est.items():
        for k in keys:
            names.setdefault(k, []).append(robot)
    pay = view.get("payload") or {}
    anchors = view.get("anchors") or {}
    out: list[tuple[str, list[str], float | dict[str, float] | None]] = []
    for k, robots in names.items():
        src = _TRUTH_OF.get(k)
        truth: float | dict[str, float] | None = None
        if src is not None and src[0] == "payload" and src[1] in pay:
            truth = float(pay[src[1]])
        elif src is not None and src[0] == "com" and "com" in pay:
            truth = float(pay["com"][src[1]])
        elif src is not None and src[0] == "anchor":
            truth = {r: float(anchors[r][src[1]]) for r in robots if r in anchors} or None
        elif src is not None and src[0] == "lever" and "com" in pay:
            truth = {r: float(anchors[r][src[1]]) - float(pay["com"][src[1]])
                     for r in robots if r in anchors} or None
        out.append((k, robots, truth))
    return out


def obstacle_outlines(view: Mapping[str, Any] | None) -> list[tuple[str, np.ndarray]]:
    """``(name, outline (K, 2))`` in the world frame (m) of a run's obstacles, from its view
    data."""
    return [(str(o["name"]), np.asarray(o["outline"], float).reshape(-1, 2))
            for o in (view or {}).get("obstacles", [])]


@dataclass
class PayloadFrame:
    """The payload at one instant: its pose ``(x, y, theta)`` (m, rad) and, one row per robot
    in scene order, the anchors (N, 2) in the world frame, the pin forces acting on the
    payload (N, 2) (N) and each pin's share of the load (N,), in [0, 1] (NaN: no load)."""

    pose: np.ndarray
    anchors: np.ndarray
    forces: np.ndarray
    shares: np.ndarray


@dataclass
class Frame:
    """Every robot's state at simulation time ``t`` (s), robots in scene order.

    ``q`` (N, ``n_q``) joint states; ``wrist`` (N, 2) the wrist force measured on each robot (N);
    ``wall`` (N, W, 2) each wall's contact force on each end-effector; ``ee_des`` and
    ``axle_des`` (N, 2) the references; ``status`` one word per robot ("ok", "fault",
    "stale", "ended"); ``payload`` when the run has one; ``links`` the network's links
    that delivered or lost a message lately (:func:`link_states`), with comms.
    """

    t: float
    q: np.ndarray
    wrist: np.ndarray | None = None
    wall: np.ndarray | None = None
    ee_des: np.ndarray | None = None
    axle_des: np.ndarray | None = None
    status: list[str] | None = None
    payload: PayloadFrame | None = None
    links: np.ndarray | None = None  # the network's links to draw (link_states)
    extra: dict[str, Any] = field(default_factory=dict)


class RecordingFrames:
    """Frames and plot windows of a recorded run (:func:`fleet.recording.load` output).

    Robots are in the recording's order. A robot whose track ends early (a run cut short)
    holds its last recorded state and reads as "ended" after it.
    """

    def __init__(self, recording: Any, names: Sequence[str] | None = None) -> None:
        self.names = list(names if names is not None else recording.robot_names)
        tracks = [recording.robots[n] for n in self.names]
        self._tracks = tracks
        if not tracks or any(len(tr) == 0 for tr in tracks):
            empty = [n for n, tr in zip(self.names, tracks) if len(tr) == 0]
            raise ValueError(f"the recording has no ticks for robot(s) {empty or self.names}")
        self.t_start = min(float(tr.t[0]) for tr in tracks)
        self.t_end = max(float(tr.t[-1]) for tr in tracks)
        self._walls = len(recording.wall_names)
        self._scenario = recording.scenario
        # The plotted series, computed once: (times, values) per line.
        self._series: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        for key, f in (("force", lambda tr: _norm(tr, "F_meas")),
                       ("ee_error", lambda tr: _dist(tr, "ee", "ee_des")),
                       ("axle_error", lambda tr: _dist(tr, "axle", "axle_des"))):
            self._series[key] = [(tr.t, f(tr)) for tr in tracks]
        self.series: dict[str, tuple[str, str]] = dict(SERIES)
        self.series_labels: dict[str, list[str]] = dict.fromkeys(SERIES, self.names)
        tracks_ = getattr(recording, "tracks", {}) or {}
        self.payload = tracks_.get("payload")
        from fleet.scenario import view_of

        self.view = view_of(recording.scenario, getattr(recording, "view", None))
        self._tm = None
        if self.payload is not None and len(self.payload) and self.names == list(
                recording.robot_names) and all("F_pin" in tr for tr in tracks):
            from payload.metrics import transport_metrics

            tm = transport_metrics(recording)
            self._tm = tm
            self._series["share"] = [(tm.t, tm.load_share[:, i]) for i in range(len(tracks))]
            self._series["internal"] = [(tm.t, tm.internal_norm)]
            self.series.update(TRANSPORT_SERIES)
            self.series_labels["share"] = self.names
            self.series_labels["internal"] = ["internal"]
            for label, ts, y in setpoint_lines(self.view):
                self._series["internal"].append((ts, y))
                self.series_labels["internal"].append(label)
        self._add_estimates(recording)
        self._links = self._link_counts(tracks)

    def _add_estimates(self, recording: Any) -> None:
        """A plot per estimated quantity: each robot's estimate and the truth."""
        est = (self.view or {}).get("estimates") or {}
        t0, t1 = self.t_start, self.t_end
        for name, robots, truth in estimate_series(self.view):
            key = f"est:{name}"
            lines, labels = [], []
            for r in robots:
                tr = recording.robots.get(r)
                if tr is None or "belief" not in tr:
                    continue
                b = np.asarray(tr["belief"], float).reshape(len(tr), -1)
                j = list(est[r]).index(name)
                if j < b.shape[1]:
                    lines.append((tr.t, b[:, j]))
                    labels.append(r)
            if not lines:
                continue
            truths = truth if isinstance(truth, dict) else {"": truth} if truth is not None \
                else {}
            for who, v in truths.items():
                lines.append((np.array([t0, t1]), np.array([v, v])))
                labels.append(f"truth {who}".strip())
            self._series[key] = lines
            self.series[key] = (f"estimate: {name}", ESTIMATE_UNITS.get(name, "-"))
            self.series_labels[key] = labels

    def _link_counts(self, tracks: Sequence[Any]) -> tuple[np.ndarray, np.ndarray] | None:
        """Running sums over the ticks (with a zero row first) of the messages delivered
        (``[tick, receiver, sender]``) and lost (``[tick, sender, receiver]``), for
        :meth:`frame`'s links; None without comms."""
        n = len(tracks)
        if not tracks or not all("msg_heard" in tr and "msg_lost" in tr for tr in tracks):
            return None
        T = len(tracks[0])
        if any(len(tr) != T for tr in tracks):
            return None
        heard = np.stack([np.asarray(tr["msg_heard"], float).reshape(T, -1) for tr in tracks], 1)
        lost = np.stack([np.asarray(tr["msg_lost"], float).reshape(T, -1) for tr in tracks], 1)
        if heard.shape[2] != n or lost.shape[2] != n:
            return None
        zero = np.zeros((1, n, n))
        return (np.concatenate([zero, np.cumsum(heard, axis=0)]),
                np.concatenate([zero, np.cumsum(lost, axis=0)]))

    @property
    def settle_time(self) -> float | None:
        """The run's ``metrics.settle_time`` (s), where its settled window starts."""
        m = (self._scenario or {}).get("metrics") or {}
        v = m.get("settle_time")
        return None if v is None else float(v)

    def force_magnitudes(self) -> np.ndarray:
        """Every drawn force's magnitude (N) over the run, thinned: the pin forces on the
        payload, else the wrist and wall forces (what the arrows show)."""
        if self._tm is not None:
            f = np.asarray(self._tm.forces, float).reshape(len(self._tm.t), -1, 2)
            return np.hypot(f[..., 0], f[..., 1])[::10].ravel()
        out = [_norm(tr, "F_meas")[::10] for tr in self._tracks]
        for tr in self._tracks:
            if "wall_force" in tr:
                w = np.asarray(tr["wall_force"], float)[::10].reshape(-1, 2)
                out.append(np.hypot(w[:, 0], w[:, 1]))
        return np.concatenate(out) if out else np.empty(0)

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start

    def _index(self, t: float) -> list[int]:
        return [
            int(np.clip(np.searchsorted(tr.t, t, side="right") - 1, 0, len(tr) - 1))
            for tr in self._tracks
        ]

    def frame(self, t: float) -> Frame:
        """The frame at the last tick at or before ``t`` (s) of each robot."""
        idx = self._index(t)
        tracks = self._tracks

        def stack(key: str, shape: tuple[int, ...]) -> np.ndarray | None:
            if not all(key in tr for tr in tracks):
                return None
            return np.stack([tr[key][i].reshape(shape) for tr, i in zip(tracks, idx)])

        status = ["ok" if t <= tr.t[-1] else "ended" for tr in tracks]
        wall = stack("wall_force", (-1, 2)) if self._walls else None
        payload = None
        if self._tm is not None and self.payload is not None:
            tm = self._tm
            k = int(np.clip(np.searchsorted(tm.t, t, side="right") - 1, 0, len(tm.t) - 1))
            payload = PayloadFrame(
                pose=self.payload.pose[k].copy(),
                anchors=self.payload.anchors[k].reshape(-1, 2).copy(),
                forces=tm.forces[k].copy(),
                shares=tm.load_share[k].copy(),
            )
        q = None
        if all("q" in tr for tr in tracks):  # each robot's of its kind's size, NaN after it
            rows = [np.asarray(tr["q"][i], float).reshape(-1) for tr, i in zip(tracks, idx)]
            q = np.full((len(rows), max([WMMKind.n_q, *(len(r) for r in rows)])), np.nan)
            for k, r in enumerate(rows):
                q[k, :len(r)] = r
        if q is None:
            raise KeyError("a robot of this recording has no joint states 'q' to draw")
        links = None
        if self._links is not None:
            tt = tracks[0].t
            k1 = int(np.searchsorted(tt, t, side="right"))
            k0 = int(np.searchsorted(tt, t - LINK_WINDOW, side="right"))
            H, L = self._links
            links = link_states(H[k1] - H[k0], L[k1] - L[k0])
        return Frame(
            t=float(t),
            q=q,
            wrist=stack("F_meas", (2,)),
            wall=wall,
            ee_des=stack("ee_des", (2,)),
            axle_des=stack("axle_des", (2,)),
            status=status,
            payload=payload,
            links=links,
        )

    def window(self, key: str, t: float, span: float, points: int = 200
               ) -> tuple[np.ndarray, list[np.ndarray]]:
        """The series ``key`` (a key of :attr:`series`) over ``[t - span, t]`` on a common
        time grid of at most ``points`` samples: ``(times, [values per line])``, one line per
        robot (or one, for the internal force)."""
        lo = max(self.t_start, t - span)
        grid = np.linspace(lo, max(lo, t), points)
        ys = []
        for tt, v in self._series[key]:
            y = np.interp(grid, tt, v) if len(tt) else np.full(points, np.nan)
            if len(tt):
                y[grid > tt[-1]] = np.nan  # a track cut short draws nothing after its end
            ys.append(y)
        return grid, ys

    def payload_path(self, key: str, t0: float, t1: float, points: int = 400) -> np.ndarray:
        """The payload's recorded ``pose`` or ``pose_des`` positions (K, 2) in [t0, t1]."""
        if self.payload is None or key not in self.payload:
            return np.empty((0, 2))
        tt = self.payload.t
        i0 = int(np.searchsorted(tt, t0, side="left"))
        i1 = int(np.searchsorted(tt, t1, side="right"))
        xy = self.payload[key][i0:i1, :2]
        if len(xy) > points:
            step = int(np.ceil(len(xy) / points))
            xy = np.concatenate([xy[::step], xy[-1:]])
        return np.asarray(xy, dtype=float)

    def path(self, key: str, t0: float, t1: float, points: int = 400) -> list[np.ndarray]:
        """Every robot's recorded 2-D field ``key`` (e.g. ``ee``, ``axle_des``) between times
        ``t0`` and ``t1``, at most ``points`` samples each: a list of (K, 2) arrays, without the
        ticks where it is NaN (a reference where no controller command was applied)."""
        out = []
        for tr in self._tracks:
            if key not in tr:
                out.append(np.empty((0, 2)))
                continue
            i0 = int(np.searchsorted(tr.t, t0, side="left"))
            i1 = int(np.searchsorted(tr.t, t1, side="right"))
            xy = tr[key][i0:i1]
            xy = xy[np.isfinite(xy).all(axis=1)]
            if len(xy) > points:
                step = int(np.ceil(len(xy) / points))
                xy = np.concatenate([xy[::step], xy[-1:]])
            out.append(np.asarray(xy, dtype=float))
        return out


def _norm(tr: Any, a: str) -> np.ndarray:
    return np.hypot(*tr[a].T) if a in tr else np.zeros(len(tr))


def _dist(tr: Any, a: str, b: str) -> np.ndarray:
    if a in tr and b in tr:
        return np.hypot(*(tr[a] - tr[b]).T)
    return np.zeros(len(tr))
