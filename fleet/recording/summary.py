"""Metrics of a recorded run, written to ``summary.json`` in the run folder.

:func:`compute_summary` reduces a :class:`fleet.recording.Recording` with numpy, without a loop
over ticks; :func:`stream_summary` gives the same bits from the recording read a time window at
a time, in memory that does not grow with the run (what a run writes at its end). SI units
throughout (m, N, N m, s). A metric with no samples (a robot with no ticks, no tick after the
settle time) is ``None``, written as ``null``; so is a non-finite value (a run that diverged),
since JSON has no NaN.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from fleet.recording.reader import Recording, RobotTrack
from fleet.recording.stream import DEFAULT_WINDOW, RecordingStream
from payload.running import ExactSum, Peak, RmsMax, batched

__all__ = ["SummaryStats", "compute_summary", "fault_reports", "stream_summary", "write_summary",
           "SUMMARY_FILE"]

SUMMARY_FILE = "summary.json"


def _float(x: Any) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _error_norms(track: RobotTrack, actual: str, desired: str
                 ) -> tuple[np.ndarray, np.ndarray] | None:
    """``|actual - desired|`` per tick, over the ticks that have a reference, and which ticks
    those are: a NaN reference means no controller command (faulted, or before the first),
    not a diverged run."""
    if actual not in track or desired not in track:
        return None
    want = track[desired]
    has = np.all(np.isfinite(want), axis=tuple(range(1, want.ndim)))
    return _row_norms(track[actual][has] - want[has]), has


def _row_norms(a: np.ndarray) -> np.ndarray:
    """Euclidean norm of each row (tick) of an (n, ...) array; (n,)."""
    return np.sqrt(np.sum(a * a, axis=tuple(range(1, a.ndim))))


_ERRORS = (("ee", "ee", "ee_des"), ("axle", "axle", "axle_des"))
# the channel's losses (fleet.sim.channel), where the run had a channel
_LOSSES = (("sensor_lost", "sensor_lost"), ("cmd_lost", "command_lost"))


class _RobotStats:
    """One robot's metrics over the ticks added so far (see :func:`compute_summary`)."""

    def __init__(self) -> None:
        self.ticks = 0
        self.errors = {(label, settled): RmsMax() for label, _, _ in _ERRORS
                       for settled in (False, True)}
        self.tau = Peak()
        self.losses: dict[str, ExactSum] = {}
        self.force = Peak()
        self.tracked_until: float | None = None  # the last tick with a controller's reference
        self.belief: list[float] | None = None  # the newest estimates (recorded belief)
        self.links: dict[str, np.ndarray] = {}  # msg_sent, msg_lost, msg_heard: per robot sums

    def add(self, track: RobotTrack, settle_time: float) -> None:
        self.ticks += len(track)
        settled = track.t >= settle_time
        for label, actual, desired in _ERRORS:
            found = _error_norms(track, actual, desired)
            if found is None:
                continue
            norms, ticks = found
            if label == "ee" and ticks.any():
                self.tracked_until = float(track.t[ticks][-1])
            self.errors[label, False].add(norms)
            self.errors[label, True].add(norms[settled[ticks]])
        if "tau" in track:
            self.tau.add(np.abs(track.tau))
        for field, key in _LOSSES:
            if field in track:
                self.losses.setdefault(key, ExactSum()).add(track[field])
        if "F_meas" in track and len(track):
            self.force.add(_row_norms(track.F_meas))
        if "belief" in track and len(track):
            b = np.asarray(track["belief"], dtype=np.float64).reshape(len(track), -1)
            seen = np.flatnonzero(np.any(np.isfinite(b), axis=1))
            if len(seen):
                self.belief = b[seen[-1]].tolist()
        for field in ("msg_sent", "msg_lost", "msg_heard"):
            if field in track and len(track):
                h = np.asarray(track[field], dtype=np.float64).reshape(len(track), -1)
                total = np.sum(h, axis=0)  # whole counts: exact in any order
                old = self.links.get(field)
                self.links[field] = total if old is None else old + total

    def result(self) -> dict[str, Any]:
        out: dict[str, Any] = {"ticks": self.ticks}
        for label, _, _ in _ERRORS:
            whole, late = self.errors[label, False], self.errors[label, True]
            out[f"{label}_error_rms"] = _float(whole.rms())
            out[f"{label}_error_max"] = _float(whole.max())
            out[f"{label}_error_rms_settled"] = _float(late.rms())
            out[f"{label}_error_max_settled"] = _float(late.max())
        tau = self.tau.value
        out["tau_max"] = None if tau is None else [_float(v) for v in tau]
        out["tracked_until"] = self.tracked_until
        for key, total in self.losses.items():
            out[key] = int(total.value())
        out["ee_force_max"] = _float(self.force.value)
        return out


# A part's robots whose tracks are alike (_alike) from this many on are summarised together
# (_add_alike): below it the stacking costs more than the per-robot numpy calls it saves
ALIKE_FROM = 8
# the fields _add_alike leaves to each robot's own add (a part with any is not alike)
_OWN_FIELDS = {"belief", "msg_sent", "msg_lost", "msg_heard",
               *(field for field, _ in _LOSSES)}


def _alike(tracks: list[RobotTrack]) -> bool:
    """Whether ``tracks`` (one part's, every robot's) have the same ticks and the same fields
    of the same shapes, none of them one each robot keeps on its own (:data:`_OWN_FIELDS`):
    what the batched tick records."""
    first = tracks[0]
    if not len(first) or _OWN_FIELDS.intersection(first.fields):
        return False
    t, shapes = first.t, {k: v.shape for k, v in first.fields.items()}
    for tr in tracks[1:]:
        f = tr.fields
        if f.keys() != shapes.keys() or any(f[k].shape != sh for k, sh in shapes.items()):
            return False
        if tr.t is not t and not np.array_equal(tr.t, t):
            return False
    return True


def _peaks(peaks: list[Peak], values: np.ndarray) -> None:
    """``Peak.add`` of robot ``i``'s values ``values[i]`` (robots, n, *shape) for every
    robot at once: the same maxima (the largest value, NaN if any is)."""
    m = np.max(values, axis=1)
    if any(p.value is None for p in peaks):
        for p, v in zip(peaks, m):
            p.value = v if p.value is None else np.maximum(p.value, v)
        return
    merged = np.maximum(np.stack([np.asarray(p.value) for p in peaks]), m)
    for p, v in zip(peaks, merged):
        p.value = v


def _add_alike(stats: list[_RobotStats], tracks: list[RobotTrack], settle_time: float) -> None:
    """:meth:`_RobotStats.add` of ``tracks[i]`` to ``stats[i]`` for tracks that are
    :func:`_alike`, each field stacked over the robots once: the same values, bit for bit
    (every norm, square and maximum is the same elementwise operation on the same numbers,
    and the exact sums do not depend on how the values are grouped)."""
    first = tracks[0]
    n = len(first)
    t = first.t
    settled = t >= settle_time
    for st in stats:
        st.ticks += n
    for label, actual, desired in _ERRORS:
        if actual not in first or desired not in first:
            continue
        want = np.stack([tr[desired] for tr in tracks])
        has = np.all(np.isfinite(want), axis=tuple(range(2, want.ndim)))
        if not has.all():  # some tick without a reference: each robot its own ticks
            for st, tr in zip(stats, tracks):
                norms, ticks = _error_norms(tr, actual, desired)  # type: ignore[misc]
                if label == "ee" and ticks.any():
                    st.tracked_until = float(tr.t[ticks][-1])
                st.errors[label, False].add(norms)
                st.errors[label, True].add(norms[settled[ticks]])
            continue
        d = np.stack([tr[actual] for tr in tracks]) - want
        norms = np.sqrt(np.sum(d * d, axis=tuple(range(2, d.ndim))))  # (robots, n)
        whole = [st.errors[label, False] for st in stats]
        late = [st.errors[label, True] for st in stats]
        _rms_max(whole, norms)
        _rms_max(late, norms[:, settled])
        if label == "ee":
            for st in stats:
                st.tracked_until = float(t[-1])
    if "tau" in first:
        _peaks([st.tau for st in stats], np.abs(np.stack([tr.tau for tr in tracks])))
    if "F_meas" in first:
        F = np.stack([tr.F_meas for tr in tracks])
        _peaks([st.force for st in stats], np.sqrt(np.sum(F * F, axis=tuple(range(2, F.ndim)))))


def _rms_max(sums: list[RmsMax], x: np.ndarray) -> None:
    """``RmsMax.add(x[i])`` of every robot ``i`` at once (``x``: robots x values)."""
    sq = x * x
    for s, row in zip(sums, sq):
        s.n += len(row)
        s._sq.add(row)
    if x.shape[1]:
        _peaks([s._max for s in sums], x)


def _links(order: list[str], stats: Mapping[str, _RobotStats]) -> list[dict[str, Any]]:
    """Per link (sender, receiver) with traffic: messages sent, delivered and lost."""
    n = len(order)
    out = []
    for a, sender in enumerate(order):
        s = stats[sender].links
        sent, lost = s.get("msg_sent"), s.get("msg_lost")
        if sent is None or len(sent) != n:
            continue
        for b, receiver in enumerate(order):
            heard = stats[receiver].links.get("msg_heard")
            got = int(heard[a]) if heard is not None and len(heard) == n else 0
            if sent[b] or got:
                out.append({"from": sender, "to": receiver, "sent": int(sent[b]),
                            "delivered": got, "lost": int(lost[b]) if lost is not None else 0})
    return out


def belief_dict(names: list[str], values: list[float]) -> dict[str, Any]:
    """Estimates by name, ``NAME_x`` and ``NAME_y`` grouped into ``NAME: [x, y]`` (NaN as
    None)."""
    out: dict[str, Any] = {}
    vals = dict(zip(names, values))
    for name in names:
        v = vals[name]
        for axis, other, at in (("_x", "_y", 0), ("_y", "_x", 1)):
            if name.endswith(axis) and name[:-2] + other in vals:
                pair = out.setdefault(name[:-2], [None, None])
                pair[at] = _float(v)
                break
        else:
            out[name] = _float(v)
    return out


def belief_spread(beliefs: Mapping[str, Mapping[str, Any]], tolerance: float = 0.05
                  ) -> dict[str, Any]:
    """How far the robots' final estimates are apart, per estimate that several robots made:
    ``min``, ``max`` (a pair: per axis) and ``agree`` (every robot within ``tolerance`` of the
    largest magnitude, 0.05: 5 %; a pair: 2 cm or 5 % of its size, whichever is larger). The
    robots of a network cut in two estimate apart: ``agree`` says so."""
    out: dict[str, Any] = {}
    keys: dict[str, list[Any]] = {}
    for b in beliefs.values():
        for k, v in b.items():
            keys.setdefault(k, []).append(v)
    for k, vals in keys.items():
        if len(vals) < 2:
            continue
        if all(isinstance(v, list) for v in vals):
            cols = [[v[i] for v in vals if v[i] is not None] for i in range(2)]
            if not all(cols):
                continue
            lo, hi = [min(c) for c in cols], [max(c) for c in cols]
            size = max(math.hypot(*(max(abs(x) for x in c) for c in cols)), 0.0)
            gap = math.hypot(hi[0] - lo[0], hi[1] - lo[1])
            out[k] = {"min": lo, "max": hi, "agree": gap <= max(0.02, tolerance * size)}
        else:
            nums = [float(v) for v in vals if isinstance(v, int | float)]
            if len(nums) < 2:
                continue
            low, high = min(nums), max(nums)
            scale = max(abs(low), abs(high))
            out[k] = {"min": low, "max": high, "agree": high - low <= tolerance * scale}
    return out


class _WallStats:
    """Per wall, the largest penetration and force over every robot's ticks added so far."""

    def __init__(self, names: list[str]) -> None:
        self.names = names
        self.pen = np.zeros(len(names))
        self.force = np.zeros(len(names))
        self.seen = False

    def add(self, track: RobotTrack) -> None:
        n_walls = len(self.names)
        if "wall_pen" in track and track.wall_pen.shape[1:] == (n_walls,):
            if len(track):
                self.pen = np.maximum(self.pen, np.max(track.wall_pen, axis=0))
            self.seen = True
        if "wall_force" in track and track.wall_force.shape[1:] == (2 * n_walls,):
            if len(track):
                per_wall = track.wall_force.reshape(len(track), n_walls, 2)
                self.force = np.maximum(self.force,
                                        np.max(np.sqrt(np.sum(per_wall**2, axis=2)), axis=0))
            self.seen = True

    def result(self) -> dict[str, dict[str, float | None]]:
        return {
            name: {
                "max_penetration": _float(self.pen[i]) if self.seen else None,
                "peak_force": _float(self.force[i]) if self.seen else None,
            }
            for i, name in enumerate(self.names)
        }


class _PassiveStats:
    """A payload's motion with no robot holding it, over the ticks added so far: when it
    stopped sliding and turning, how far it went and turned, and the energy it lost (see
    :meth:`SummaryStats.result`)."""

    def __init__(self) -> None:
        self.first: tuple[float, np.ndarray, np.ndarray] | None = None  # t, pose, vel
        self.last: tuple[float, np.ndarray, np.ndarray] | None = None
        self.distance = ExactSum()
        self.turn_total = ExactSum()
        self.turn = ExactSum()
        self.moving_v: float | None = None  # the last tick it was still sliding (t)
        self.moving_w: float | None = None
        self.after: dict[str, float | None] = {"v": None, "w": None}  # the tick after it
        self._com: np.ndarray | None = None  # the last tick's centre of mass and heading
        self._th = 0.0

    def add(self, track: RobotTrack) -> None:
        if not len(track) or "com" not in track or "vel" not in track or "pose" not in track:
            return
        t, com, th = track.t, track.com, track.pose[:, 2]
        vel = track.vel
        if self.first is None:
            self.first = (float(t[0]), track.pose[0], vel[0])
        if self._com is not None:  # the step across the parts' seam
            com = np.vstack([self._com[None, :], com])
            th = np.concatenate([[self._th], th])
        self.distance.add(np.hypot(*np.diff(com, axis=0).T))
        d_th = np.diff(th)
        self.turn.add(d_th)
        self.turn_total.add(np.abs(d_th))
        for key, moving in (("v", (vel[:, 0] != 0.0) | (vel[:, 1] != 0.0)),
                            ("w", vel[:, 2] != 0.0)):
            idx = np.nonzero(moving)[0]
            if len(idx):
                k = int(idx[-1])
                setattr(self, f"moving_{key}", float(t[k]))
                self.after[key] = float(t[k + 1]) if k + 1 < len(t) else None
            elif getattr(self, f"moving_{key}") is not None and self.after[key] is None:
                self.after[key] = float(t[0])  # it stopped at the seam
        self.last = (float(t[-1]), track.pose[-1], vel[-1])
        self._com, self._th = track.com[-1], float(track.pose[-1, 2])

    def result(self, mass: float | None, inertia: float | None) -> dict[str, Any]:
        def stop(key: str) -> float | None:
            if getattr(self, f"moving_{key}") is None:
                return self.first[0] if self.first is not None else None  # never moved
            return self.after[key]  # None: still moving at the end

        energy = None
        if mass is not None and inertia is not None and self.first is not None \
                and self.last is not None:
            def kinetic(v: np.ndarray) -> float:
                return 0.5 * mass * float(v[0] ** 2 + v[1] ** 2) + 0.5 * inertia * float(v[2] ** 2)

            energy = _float(kinetic(self.first[2]) - kinetic(self.last[2]))
        return {"stop_time_translation": stop("v"), "stop_time_rotation": stop("w"),
                "distance": _float(self.distance.value()), "turn": _float(self.turn.value()),
                "turn_total": _float(self.turn_total.value()), "energy_dissipated": energy}


class SummaryStats:
    """The metrics of :func:`compute_summary` accumulated over parts of a recording (the
    :class:`Recording` windows of :class:`fleet.recording.reader.RecordingStream`, each a time
    range of every stream): :meth:`add` each part, :meth:`result` the summary, the same bits
    as :func:`compute_summary` of the whole recording however it was split (sums exactly
    rounded, :mod:`payload.running`). ``settle_time`` in s."""

    def __init__(self, settle_time: float) -> None:
        self.settle_time = float(settle_time)
        self.robots: dict[str, _RobotStats] = {}
        self.walls: _WallStats | None = None
        self.transport: Any = None  # payload.metrics.TransportStats, with a payload
        self.last_t = 0.0
        self.tick_counts: dict[str, int] = {}
        self.passive: _PassiveStats | None = None  # a payload with no robot
        self.view: dict[str, Any] | None = None

    def add(self, rec: Recording) -> None:
        with batched():  # every robot's exact sums of the part at once
            self._add(rec)

    def _add(self, rec: Recording) -> None:
        if self.walls is None:
            self.walls = _WallStats(list(rec.wall_names))
        names = list(rec.robots)
        for name in names:
            self.robots.setdefault(name, _RobotStats())
        tracks = [rec.robots[n] for n in names]
        if len(tracks) >= ALIKE_FROM and _alike(tracks):
            _add_alike([self.robots[n] for n in names], tracks, self.settle_time)
            for name, track in zip(names, tracks):
                self.walls.add(track)
                self.tick_counts[f"robot:{name}"] = (self.tick_counts.get(f"robot:{name}", 0)
                                                     + len(track))
            self.last_t = max(self.last_t, float(np.max(tracks[0].t)))
        else:
            for name, track in zip(names, tracks):
                self.robots[name].add(track, self.settle_time)
                if len(track):
                    self.walls.add(track)
                self._count(f"robot:{name}", track)
        for name, track in rec.tracks.items():
            self._count(f"track:{name}", track)
        if "payload" in rec.tracks and len(rec.tracks["payload"]):
            from payload.metrics import TransportStats, transport_metrics

            if self.transport is None:
                self.transport = TransportStats(self.settle_time)
            self.transport.add(transport_metrics(rec))
            if not rec.robot_names:
                if self.passive is None:
                    self.passive = _PassiveStats()
                self.passive.add(rec.tracks["payload"])
        if self.view is None:
            self.view = getattr(rec, "view", None)

    def _count(self, key: str, track: RobotTrack) -> None:
        self.tick_counts[key] = self.tick_counts.get(key, 0) + len(track)
        if len(track):
            self.last_t = max(self.last_t, float(np.max(track.t)))

    def result(self, events: list[dict[str, Any]], complete: bool,
               wall_names: list[str] | None = None) -> dict[str, Any]:
        """The summary, with the recording's ``events`` (all of them, in time order) and
        whether it is ``complete``."""
        robots = {name: st.result() for name, st in self.robots.items()}
        view = self.view or {}
        estimates = view.get("estimates") or {}
        beliefs = {}
        order = list(self.robots)
        for name, st in self.robots.items():
            names = estimates.get(name)
            if names and st.belief is not None and len(st.belief) == len(names):
                robots[name]["belief_final"] = beliefs[name] = belief_dict(names, st.belief)
        links = _links(order, self.robots)
        for name in order:
            mine = [ln for ln in links if ln["from"] == name]
            if name in self.robots and self.robots[name].links:
                robots[name]["messages"] = {k: sum(ln[k] for ln in mine)
                                            for k in ("sent", "delivered", "lost")}
        faults = fault_reports(events)
        for f in faults:  # a robot's metrics say where its controller stopped, and why
            r = robots.get(str(f.get("robot")))
            if r is not None and f.get("policy") is not None and "fault" not in r:
                r["fault"] = {"t": f["t"], "kind": f["kind"]}
        walls = self.walls or _WallStats(list(wall_names or []))
        last_times = [self.last_t] + [float(e["t"]) for e in events if "t" in e]
        transport: dict[str, Any] = {}
        if self.transport is not None:
            transport = self.transport.result()
            for name, more in transport.pop("robots").items():
                robots[name].update(more)
            transport["collisions"] = [dict(e) for e in events if e.get("kind") == "collision"]
            if self.passive is not None:  # no robot, no plan to track: how it moved instead
                pay = (self.view or {}).get("payload") or {}
                transport["payload"] = self.passive.result(pay.get("mass"), pay.get("inertia"))
        extra: dict[str, Any] = {}
        if links:
            extra["comms"] = {"links": links}
        # a robot whose controller was taken away estimates no more: the others' agreement
        own = view.get("own_estimates") or {}
        running = {n: {k: v for k, v in b.items()
                       if not any(o == k or o in (f"{k}_x", f"{k}_y") for o in own.get(n, ()))}
                   for n, b in beliefs.items() if "fault" not in robots[n]}
        if beliefs:
            extra["beliefs"] = belief_spread(running)
        return {
            "duration_s": max(last_times),
            "ticks": max(self.tick_counts.values(), default=0),
            "complete": bool(complete),
            "settle_time_s": self.settle_time,
            "robots": robots,
            "walls": walls.result(),
            "events": [dict(e) for e in events],
            "faults": faults,
            **transport,
            **extra,
        }


def fault_reports(events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every fault of a run, from its events, in time order: each with its ``robot``, its
    ``kind`` (``reason`` too: the same), its time ``t`` (s) and ``tick``, the fault ``policy``
    that drove the robot from then on (None for an injected fault that leaves the controller
    running: a motor failure, a frozen controller, a stuck or dropped-out sensor) and its
    ``source``: ``detected`` (the controller died, missed its deadline, reported an error or
    sent a command that was not finite) or ``injected`` (``faults.inject``, with its
    ``duration``, ``motor`` and the time it ``ended``, None if it lasted to the end)."""
    out: list[dict[str, Any]] = []
    ended: dict[tuple[Any, Any], list[Any]] = {}
    for e in events:
        if e.get("kind") == "injected_end":
            ended.setdefault((e.get("robot"), e.get("fault")), []).append(e.get("t"))
    for e in events:
        kind = e.get("kind")
        if kind == "fault":
            reason = str(e.get("reason"))
            injected = reason.startswith("injected_")
            out.append({"robot": e.get("robot"), "kind": reason, "reason": reason,
                        "t": e.get("t"), "tick": e.get("tick"), "policy": e.get("policy"),
                        "source": "injected" if injected else "detected"})
        elif kind == "injected" and e.get("fault") != "crash":  # a crash is its fault event
            ends = ended.get((e.get("robot"), e.get("fault")), [])
            until = next((t for t in ends if t is not None and t >= (e.get("t") or 0.0)), None)
            out.append({"robot": e.get("robot"), "kind": e.get("fault"),
                        "reason": e.get("fault"), "t": e.get("t"), "tick": e.get("tick"),
                        "policy": None, "source": "injected", "duration": e.get("duration"),
                        "motor": e.get("motor"), "ended": until})
    return out


def compute_summary(rec: Recording, settle_time: float) -> dict[str, Any]:
    """Metrics of a recorded run.

    Per robot (``robots: {name: {...}}``): the Euclidean norms of ``ee - ee_des`` and
    ``axle - axle_des`` (m) as ``*_error_rms`` and ``*_error_max`` over the whole run and
    ``*_settled`` over ``t >= settle_time`` (s), both over the ticks with a reference (it is
    NaN where no controller command was applied); ``tau_max``, per motor the largest ``|tau|``
    (N m, ``[tau_R, tau_L, tau_1, tau_2]``); ``ee_force_max``, the largest ``|F_meas|`` (N).
    Per wall (``walls: {name: {...}}``): ``max_penetration`` (m) and ``peak_force`` (N, the
    largest norm of the wall's force on an end-effector), over all robots. Top level:
    ``duration_s`` (the last simulated time), ``ticks`` (of the robot or track with the most),
    ``complete``, ``events`` (every event, in full), ``faults`` (:func:`fault_reports`: every
    fault, detected or injected, with its robot, kind, time and policy); per robot
    ``tracked_until`` (s: the last tick with its controller's reference, where its tracking
    metrics stop) and, for a robot whose controller was faulted, ``fault`` (its time and kind).
    With a payload (:mod:`payload.metrics`): ``payload`` tracking errors, ``internal_force_rms``
    and ``_max`` (N), ``collisions``, and per robot ``wrist_force_rms``/``_max``,
    ``load_share_mean``, ``force_error_rms``; each transport metric also ``_settled``, over
    ``t >= settle_time``, as ``fleet compare`` names them.

    A root mean square is ``sqrt(fsum(x*x) / n)`` (an exactly rounded sum), so that
    :func:`stream_summary`, which reads the recording a window at a time, gives the same bits.
    """
    stats = SummaryStats(settle_time)
    stats.add(rec)
    return stats.result(rec.events, rec.complete)


def stream_summary(out_dir: str | os.PathLike[str], settle_time: float,
                   window: float = DEFAULT_WINDOW) -> tuple[dict[str, Any], RecordingStream]:
    """:func:`compute_summary` of the recording in ``out_dir``, read ``window`` s of simulation
    time at a time (:class:`fleet.recording.reader.RecordingStream`), so that memory does not
    grow with the run's length; the same bits as ``compute_summary(load(out_dir), ...)``.
    Returns the summary and the stream read (its ``events``, ``complete``, ``lost``,
    ``problems``)."""
    stream = RecordingStream(out_dir, window)
    stats = SummaryStats(settle_time)
    for part in stream:
        stats.add(part)
    return stats.result(stream.events, stream.complete, stream.wall_names), stream


def _finite(obj: Any) -> Any:
    """``obj`` with numpy values made plain and non-finite floats made ``None``."""
    if isinstance(obj, Mapping):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_summary(
    out_dir: str | os.PathLike[str],
    summary: Mapping[str, Any],
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``summary`` with the keys of ``extra`` merged in (e.g. ``wall_time_s``,
    ``real_time_factor``, ``mode``; they win over same-named keys) to ``out_dir/summary.json``,
    atomically (a write error leaves no partial file). Returns the path."""
    merged = {**summary, **(extra or {})}
    path = Path(out_dir) / SUMMARY_FILE
    text = json.dumps(_finite(merged), indent=2, allow_nan=False) + "\n"
    # whole or not at all: a temporary file renamed over it (a full disk leaves the old one,
    # or none, never a cut one)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    return path
