"""How a transport shared its load: grasp-matrix decomposition of the pin forces, load shares,
force-tracking and payload-tracking errors, vectorized over a whole recording.

For N pins the forces on the payload ``f`` (2N, at the anchors) give the net wrench
``w = G f``; ``G+ G f`` is the manipulating part (fixed by ``w`` alone, whatever the strategy)
and ``(I - G+ G) f`` the internal part (squeeze), which is where strategies differ. The
internal part does not depend on the point moments are taken about.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from payload.running import Mean, RmsMax
from robot.sharing import grasp_matrix

__all__ = ["TransportMetrics", "TransportStats", "pin_metrics", "transport_metrics",
           "transport_summary"]


@dataclass(frozen=True)
class TransportMetrics:
    """Per-tick metrics (arrays over ticks ``t``; N robots in ``names`` order). Forces in N on
    the payload, world frame."""

    t: np.ndarray  # (n,)
    names: list[str]
    forces: np.ndarray  # (n, N, 2) pin forces on the payload
    net_wrench: np.ndarray  # (n, 3) of the pins, about the centre of mass
    manipulating: np.ndarray  # (n, N, 2)
    internal: np.ndarray  # (n, N, 2)
    internal_norm: np.ndarray  # (n,)
    load_share: np.ndarray  # (n, N), sums to 1; NaN at ticks where no pin carries force
    force_error: np.ndarray  # (n, N) |f_i - F_d,i|; NaN where no F_d (no controller command)
    position_error: np.ndarray  # (n,) m, payload frame origin against the plan
    heading_error: np.ndarray  # (n,) rad, wrapped


def pin_metrics(forces: np.ndarray, rel: np.ndarray) -> tuple[float, np.ndarray]:
    """At one instant: the norm of the internal part of the pin forces on the payload
    ``forces`` (N, 2) (N) at anchors ``rel`` (N, 2) relative to the centre of mass (m), and each
    pin's load share (N,) (NaN when no pin carries force); as :func:`transport_metrics`."""
    if len(forces) == 0:  # a passive payload
        return 0.0, np.empty(0)
    # G+ = G^T (G G^T)^-1 while the anchors span the plane: the 3 x 3 system written out
    # (G G^T = [[N, 0, -sy], [0, N, sx], [-sy, sx, s2]]) and solved by elimination, in Python
    # floats: the scene calls this at every sample, where numpy's calls on arrays of a few
    # values cost several times more.
    r, f = rel.tolist(), forces.tolist()
    n = float(len(f))
    sx = sy = s2 = bx = by = bm = 0.0
    for (x, y), (fx, fy) in zip(r, f, strict=True):
        sx += x
        sy += y
        s2 += x * x + y * y
        bx += fx
        by += fy
        bm += x * fy - y * fx
    det = s2 - (sx * sx + sy * sy) / n  # n times the anchors' second moment about their mean
    if det > 1e-12 * max(s2, 1e-300):
        lam = (bm + (sy * bx - sx * by) / n) / det
        lx, ly = (bx + sy * lam) / n, (by - sx * lam) / n
        sq = 0.0
        for (x, y), (fx, fy) in zip(r, f, strict=True):
            ix, iy = fx - (lx - y * lam), fy - (ly + x * lam)
            sq += ix * ix + iy * iy
        internal_norm = math.sqrt(sq)
    else:  # anchors all at one point: no moment about it is available to the pins
        G = grasp_matrix(rel)
        fv = forces.reshape(-1)
        internal_norm = float(np.linalg.norm(fv - np.linalg.pinv(G) @ (G @ fv)))
    mag = np.hypot(forces[:, 0], forces[:, 1])
    tot = mag.sum()
    share = mag / tot if tot > 0 else np.full(len(mag), np.nan)
    return internal_norm, share


def _common_ticks(times: list[np.ndarray]) -> list[np.ndarray] | None:
    """Per stream, the indices of the ticks (times, s, increasing) that every stream has, or
    None when they all have the same ticks: robot and payload tracks are written at the same
    ticks, but a cut-short file may end one stream a tick early and a damaged chunk may take
    out a tick of some streams only."""
    if all(len(t) == len(times[0]) for t in times) and all(
            np.array_equal(t, times[0]) for t in times[1:]):
        return None
    common = times[0]
    for t in times[1:]:
        common = np.intersect1d(common, t, assume_unique=True)
    return [np.searchsorted(t, common) for t in times]


def transport_metrics(rec) -> TransportMetrics:
    """Metrics of a recorded transport run (:func:`fleet.recording.load`), at the ticks that
    the payload and every robot have."""
    pay = rec.tracks["payload"]
    names = list(rec.robot_names)
    N = len(names)
    tracks = [pay] + [rec.robots[k] for k in names]
    picks = _common_ticks([tr.t for tr in tracks])

    def col(i: int, key: str) -> np.ndarray:  # stream i's field at the common ticks
        a = getattr(tracks[i], key)  # a RobotTrack, or any record with the fields as attributes
        return a if picks is None else a[picks[i]]

    m = len(pay.t) if picks is None else len(picks[0])
    robots = range(1, N + 1)
    F = np.stack([-col(i, "F_pin") for i in robots] or [np.zeros((m, 2))],
                 axis=1)[:, :N]  # on the payload; (m, 0, 2) for a passive payload
    Fd = np.stack([col(i, "F_des") for i in robots] or [np.zeros((m, 2))], axis=1)[:, :N]
    pose, pose_des = col(0, "pose"), col(0, "pose_des")
    anchors = col(0, "anchors").reshape(m, N, 2)
    rel = anchors - col(0, "com")[:, None, :]
    G = grasp_matrix(rel)
    f = F.reshape(m, 2 * N)
    w = np.einsum("nij,nj->ni", G, f)
    Gp = np.linalg.pinv(G)
    manip = np.einsum("nij,nj->ni", Gp, w).reshape(m, N, 2)
    internal = F - manip
    mag = np.linalg.norm(F, axis=2)
    tot = mag.sum(axis=1, keepdims=True)
    share = np.divide(mag, tot, out=np.full_like(mag, np.nan), where=tot > 0)
    pos_err = np.linalg.norm(pose[:, :2] - pose_des[:, :2], axis=1)
    dth = pose[:, 2] - pose_des[:, 2]
    head_err = np.abs((dth + np.pi) % (2 * np.pi) - np.pi)
    return TransportMetrics(
        t=col(0, "t"), names=names, forces=F, net_wrench=w, manipulating=manip,
        internal=internal, internal_norm=np.linalg.norm(internal.reshape(m, -1), axis=1),
        load_share=share, force_error=np.linalg.norm(F - Fd, axis=2),
        position_error=pos_err, heading_error=head_err,
    )


class TransportStats:
    """The transport part of ``summary.json`` accumulated over batches of ticks (a recording
    read a time window at a time): :meth:`add` each batch's :class:`TransportMetrics`,
    :meth:`result` gives what :func:`transport_summary` gives for all the ticks at once, bit for
    bit, however they were split (:mod:`payload.running`). ``settle_time`` in s."""

    def __init__(self, settle_time: float = 0.0) -> None:
        self.settle_time = float(settle_time)
        self.names: list[str] = []
        self._stats: dict[tuple[str, str, bool], Any] = {}

    def _stat(self, where: str, name: str, late: bool, kind: type) -> Any:
        key = (where, name, late)
        st = self._stats.get(key)
        if st is None:
            st = self._stats[key] = kind()
        return st

    def add(self, tm: TransportMetrics) -> TransportStats:
        late = tm.t >= self.settle_time
        for name in tm.names:
            if name not in self.names:
                self.names.append(name)
        mag = np.linalg.norm(tm.forces, axis=2)
        fe = tm.force_error
        for settled in (False, True):
            pick = late if settled else slice(None)
            for key, x in (("position_error", tm.position_error),
                           ("heading_error", tm.heading_error)):
                self._stat("payload", key, settled, RmsMax).add(x[pick])
            self._stat("", "internal_force", settled, RmsMax).add(tm.internal_norm[pick])
            for i, name in enumerate(tm.names):
                self._stat(name, "wrist_force", settled, RmsMax).add(mag[pick, i])
                self._stat(name, "load_share_mean", settled, Mean).add(tm.load_share[pick, i])
                # over the ticks where it is defined (a robot without a command has no F_d)
                has = np.isfinite(fe[:, i]) & (late if settled else True)
                self._stat(name, "force_error", settled, RmsMax).add(fe[has, i])
        return self

    def _both(self, out: dict[str, Any], where: str, name: str, what: str) -> None:
        for settled, suffix in ((False, ""), (True, "_settled")):
            st = self._stat(where, name, settled, Mean if what == "mean" else RmsMax)
            value = st.value() if what == "mean" else (st.rms() if what == "rms" else st.max())
            out[f"{name}_{what}{suffix}" if what != "mean" else f"{name}{suffix}"] = value

    def result(self) -> dict[str, Any]:
        payload: dict[str, Any] = {}
        for key in ("position_error", "heading_error"):
            self._both(payload, "payload", key, "rms")
            self._both(payload, "payload", key, "max")
        out: dict[str, Any] = {"payload": payload}
        self._both(out, "", "internal_force", "rms")
        self._both(out, "", "internal_force", "max")
        robots: dict[str, dict[str, float | None]] = {}
        for name in self.names:
            r: dict[str, Any] = {}
            self._both(r, name, "wrist_force", "rms")
            self._both(r, name, "wrist_force", "max")
            self._both(r, name, "load_share_mean", "mean")
            self._both(r, name, "force_error", "rms")
            robots[name] = r
        out["robots"] = robots
        return out


def transport_summary(tm: TransportMetrics, settle_time: float = 0.0) -> dict[str, Any]:
    """The transport part of ``summary.json``: every metric over the whole run as ``<name>``
    and over ``t >= settle_time`` (s) as ``<name>_settled``, the same names that
    ``fleet compare`` tabulates (:data:`fleet.output.compare.COLUMNS`). Root mean squares are
    ``sqrt(fsum(x*x) / n)`` and means ``fsum(x) / n`` (exactly rounded sums), so that
    :class:`TransportStats` over any split of the ticks gives the same bits."""
    return TransportStats(settle_time).add(tm).result()
