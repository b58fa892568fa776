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

from robot.sharing import grasp_matrix

__all__ = ["TransportMetrics", "pin_metrics", "transport_metrics", "transport_summary"]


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


def transport_metrics(rec) -> TransportMetrics:
    """Metrics of a recorded transport run (:func:`fleet.recording.load`)."""
    pay = rec.tracks["payload"]
    names = list(rec.robot_names)
    n = len(pay.t)
    N = len(names)
    # robot and payload tracks are written at the same ticks; a cut-short file may end early
    m = min([n] + [len(rec.robots[k].t) for k in names])
    F = np.stack([-rec.robots[k].F_pin[:m] for k in names] or [np.zeros((m, 2))],
                 axis=1)[:, :N]  # on the payload; (m, 0, 2) for a passive payload
    Fd = np.stack([rec.robots[k].F_des[:m] for k in names] or [np.zeros((m, 2))],
                  axis=1)[:, :N]
    anchors = pay.anchors[:m].reshape(m, N, 2)
    rel = anchors - pay.com[:m, None, :]
    G = grasp_matrix(rel)
    f = F.reshape(m, 2 * N)
    w = np.einsum("nij,nj->ni", G, f)
    Gp = np.linalg.pinv(G)
    manip = np.einsum("nij,nj->ni", Gp, w).reshape(m, N, 2)
    internal = F - manip
    mag = np.linalg.norm(F, axis=2)
    tot = mag.sum(axis=1, keepdims=True)
    share = np.divide(mag, tot, out=np.full_like(mag, np.nan), where=tot > 0)
    pos_err = np.linalg.norm(pay.pose[:m, :2] - pay.pose_des[:m, :2], axis=1)
    dth = pay.pose[:m, 2] - pay.pose_des[:m, 2]
    head_err = np.abs((dth + np.pi) % (2 * np.pi) - np.pi)
    return TransportMetrics(
        t=pay.t[:m], names=names, forces=F, net_wrench=w, manipulating=manip,
        internal=internal, internal_norm=np.linalg.norm(internal.reshape(m, -1), axis=1),
        load_share=share, force_error=np.linalg.norm(F - Fd, axis=2),
        position_error=pos_err, heading_error=head_err,
    )


def _rms(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else None


def _max(x: np.ndarray) -> float | None:
    return float(np.max(x)) if x.size else None


def _mean(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else None


def transport_summary(tm: TransportMetrics, settle_time: float = 0.0) -> dict[str, Any]:
    """The transport part of ``summary.json``: every metric over the whole run as ``<name>``
    and over ``t >= settle_time`` (s) as ``<name>_settled``, the same names that
    ``fleet compare`` tabulates (:data:`fleet.output.compare.COLUMNS`)."""
    late = tm.t >= settle_time
    mag = np.linalg.norm(tm.forces, axis=2)
    fe = tm.force_error

    def both(out: dict[str, Any], name: str, how: Any, x: np.ndarray) -> None:
        out[name] = how(x)
        out[f"{name}_settled"] = how(x[late[: len(x)]])

    payload: dict[str, Any] = {}
    both(payload, "position_error_rms", _rms, tm.position_error)
    both(payload, "position_error_max", _max, tm.position_error)
    both(payload, "heading_error_rms", _rms, tm.heading_error)
    both(payload, "heading_error_max", _max, tm.heading_error)
    out: dict[str, Any] = {"payload": payload}
    both(out, "internal_force_rms", _rms, tm.internal_norm)
    both(out, "internal_force_max", _max, tm.internal_norm)
    robots: dict[str, dict[str, float | None]] = {}
    for i, name in enumerate(tm.names):
        r: dict[str, Any] = {}
        both(r, "wrist_force_rms", _rms, mag[:, i])
        both(r, "wrist_force_max", _max, mag[:, i])
        both(r, "load_share_mean", _mean, tm.load_share[:, i])
        # over the ticks where it is defined (a robot without a command has no F_d)
        has = np.isfinite(fe[:, i])
        r["force_error_rms"] = _rms(fe[has, i])
        r["force_error_rms_settled"] = _rms(fe[has & late, i])
        robots[name] = r
    out["robots"] = robots
    return out
