"""Every robot's reference of one tick in array form: the built-in plans and strategies of a
fleet computed for all robots at once, into the packed reference array the law batch reads
(:class:`robot.kernel.ControllerArrays`, rows of :data:`robot.kernel.REFERENCE`).

:class:`ReferenceBatch` takes, robot by robot, what computes the reference: a
:class:`robot.plan.TaskPlan` (a robot tracking its own plan) or a bound
:class:`robot.sharing.Strategy` (a robot of a cooperative transport). The robots whose plan or
strategy has an array form here are computed together, the others by the per-robot function
handed in for each robot (a plugin's plan kind or strategy, a strategy that keeps state from
tick to tick): :attr:`ReferenceBatch.generic` lists them.

The array forms are the per-robot arithmetic as written, each operation elementwise over the
robots in the same order (numpy's elementwise ``+ - * /`` and ``sqrt`` round as Python's float
operations do), the products that do not depend on time folded once into per-robot constants
by the same Python expressions, and the transcendental functions called from :mod:`math`, one
robot after the other (numpy's ``sin``, ``cos``, ``arctan2`` may differ from the C library's in
the last bit); a payload plan is sampled once per tick and plan, its wrench once per belief.
So every row is the per-robot reference bit for bit (``tests/test_ref_batch.py`` compares them).

Array forms: the end-effector and base paths ``hold``, ``line``, ``sine``, ``circle``
(:mod:`robot.trajectory`) of a task plan; the strategies ``motion``, ``equal_share`` and
``squeeze`` (without ``redistribute``) and the leader of ``leader_follower``, over any payload
plan (the plan's own :meth:`~robot.pose_path.PosePath.sample`, once a tick).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from robot.plan import TaskPlan
from robot.sharing import Strategy
from robot.trajectory import Circle, Hold, Line, Path, Sine

__all__ = ["ReferenceBatch", "batchable"]

_sin, _cos, _atan2, _sqrt, _pi = math.sin, math.cos, math.atan2, math.sqrt, math.pi
_PATHS = (Hold, Line, Sine, Circle)
ARRAYS_FROM = 16  # robots of a group from which its arithmetic runs over arrays, not lists
PLANS_FROM = 8  # task plans of one kind from which they are sampled together


def _strategy_kinds() -> tuple[type, ...]:
    from robot.strategies.equal_share import EqualShare
    from robot.strategies.leader_follower import LeaderFollower
    from robot.strategies.motion import Motion
    from robot.strategies.squeeze import Squeeze
    return Motion, EqualShare, Squeeze, LeaderFollower


def _own(obj: Any, names: Sequence[str]) -> bool:
    """Whether none of the methods ``names`` is patched on the instance ``obj``."""
    d = getattr(obj, "__dict__", {})
    return not any(n in d for n in names)


def batchable(source: Any) -> bool:
    """Whether ``source`` (a task plan or a bound strategy) has an array form here."""
    if type(source) is TaskPlan:
        return (type(source.ee) in _PATHS and type(source.base) in _PATHS
                and _own(source.ee, ("sample",))
                and _own(source.base, ("sample", "unicycle", "unicycle_values")))
    if isinstance(source, Strategy):
        motion, equal, squeeze, leader = _strategy_kinds()
        kind = type(source)
        if not _own(source, ("reference", "desired_force", "setpoint")):
            return False
        if kind is motion:
            return True
        if kind in (equal, squeeze):
            return not source.redistribute  # type: ignore[attr-defined]
        if kind is leader:
            return source.role == "leader"  # type: ignore[attr-defined]
    return False


def _where(idx: list[int], n: int) -> slice | np.ndarray:
    """Rows ``idx`` of an array of ``n`` rows: a slice when they are all of them, in order."""
    if idx == list(range(n)):
        return slice(None)
    return np.array(idx, dtype=np.intp)


def _col(values: Sequence[float]) -> np.ndarray:
    return np.array([float(v) for v in values], dtype=float)


class _Paths:
    """The paths of one kind (robots ``rows`` of the group): :meth:`sample` gives the six
    columns ``x, y, vx, vy, ax, ay`` of :meth:`Path.sample` at ``t``, arrays or floats."""

    def __init__(self, paths: Sequence[Path]) -> None:
        self.kind = kind = type(paths[0])
        m = len(paths)
        zero = np.zeros(m)
        self.zero = zero
        if kind is Hold:
            self.x = _col([p.point[0] for p in paths])  # type: ignore[attr-defined]
            self.y = _col([p.point[1] for p in paths])  # type: ignore[attr-defined]
        elif kind is Line:
            self.sx = _col([p.start[0] for p in paths])  # type: ignore[attr-defined]
            self.sy = _col([p.start[1] for p in paths])  # type: ignore[attr-defined]
            self.vx = _col([p.velocity[0] for p in paths])  # type: ignore[attr-defined]
            self.vy = _col([p.velocity[1] for p in paths])  # type: ignore[attr-defined]
        elif kind is Sine:
            # x = x0 + s t; y = y0 + A sin(k s t + phase); vy = A k s cos(.); ay = -A (k s)^2 sin
            self.sx = _col([p.start[0] for p in paths])  # type: ignore[attr-defined]
            self.sy = _col([p.start[1] for p in paths])  # type: ignore[attr-defined]
            self.s = _col([p.speed for p in paths])  # type: ignore[attr-defined]
            self.A = _col([p.amplitude for p in paths])  # type: ignore[attr-defined]
            self.ks = _col([p.wavenumber * p.speed for p in paths])  # type: ignore[attr-defined]
            self.ph = _col([p.phase for p in paths])  # type: ignore[attr-defined]
            self.aks = _col([p.amplitude * p.wavenumber * p.speed  # type: ignore[attr-defined]
                             for p in paths])
            self.cay = _col([-p.amplitude * (p.wavenumber * p.speed) ** 2  # type: ignore[attr-defined]
                             for p in paths])
        else:  # Circle
            # p = c + R (cos a, sin a), a = w t + phase
            self.cx = _col([p.center[0] for p in paths])  # type: ignore[attr-defined]
            self.cy = _col([p.center[1] for p in paths])  # type: ignore[attr-defined]
            self.R = _col([p.radius for p in paths])  # type: ignore[attr-defined]
            self.w = _col([p.angular_velocity for p in paths])  # type: ignore[attr-defined]
            self.ph = _col([p.phase for p in paths])  # type: ignore[attr-defined]
            self.nrw = _col([-p.radius * p.angular_velocity for p in paths])  # type: ignore[attr-defined]
            self.rw = _col([p.radius * p.angular_velocity for p in paths])  # type: ignore[attr-defined]
            self.nrww = _col([-p.radius * p.angular_velocity * p.angular_velocity  # type: ignore[attr-defined]
                              for p in paths])

    def sample(self, t: float) -> tuple[Any, Any, Any, Any, Any, Any]:
        kind, zero = self.kind, self.zero
        if kind is Hold:
            return self.x, self.y, zero, zero, zero, zero
        if kind is Line:
            return self.sx + self.vx * t, self.sy + self.vy * t, self.vx, self.vy, zero, zero
        if kind is Sine:
            arg = (self.ks * t + self.ph).tolist()
            m = len(arg)
            sn = np.fromiter(map(_sin, arg), float, m)
            cs = np.fromiter(map(_cos, arg), float, m)
            return (self.sx + self.s * t, self.sy + self.A * sn, self.s, self.aks * cs, zero,
                    self.cay * sn)
        a = (self.w * t + self.ph).tolist()
        c = np.fromiter(map(_cos, a), float, len(a))
        s = np.fromiter(map(_sin, a), float, len(a))
        return (self.cx + self.R * c, self.cy + self.R * s, self.nrw * s, self.rw * c,
                self.nrww * c, self.nrww * s)


class _PlanGroup:
    """Task plans whose end-effector paths are of one kind and base paths of one kind."""

    def __init__(self, rows: slice | np.ndarray, plans: Sequence[TaskPlan]) -> None:
        self.rows = rows
        self.ee = _Paths([p.ee for p in plans])
        self.base = _Paths([p.base for p in plans])
        self.fx = _col([p.force[0] for p in plans])
        self.fy = _col([p.force[1] for p in plans])
        bk = self.base.kind
        # a base path at rest or at constant velocity: its unicycle's phi, v, w do not change
        self.fixed = None
        if bk in (Hold, Line):
            vals = [p.base.unicycle_values(0.0) for p in plans]
            self.fixed = (_col([v[2] for v in vals]), _col([v[3] for v in vals]),
                          _col([v[4] for v in vals]))
        else:
            self.heading0 = _col([p.base.heading0 for p in plans])

    def fill(self, t: float, ref: np.ndarray) -> None:
        r = self.rows
        x, y, vx, vy, ax, ay = self.ee.sample(t)
        ref[r, 0] = x
        ref[r, 1] = y
        ref[r, 2] = vx
        ref[r, 3] = vy
        ref[r, 4] = ax
        ref[r, 5] = ay
        ref[r, 6] = self.fx
        ref[r, 7] = self.fy
        bx, by, bvx, bvy, bax, bay = self.base.sample(t)
        ref[r, 8] = bx
        ref[r, 9] = by
        if self.fixed is not None:
            phi, v, w = self.fixed
        else:
            phi, v, w = _unicycle(bvx, bvy, bax, bay, self.heading0)
        ref[r, 10] = phi
        ref[r, 11] = v
        ref[r, 12] = w


def _unicycle(vx: np.ndarray, vy: np.ndarray, ax: np.ndarray, ay: np.ndarray,
              heading0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`Path.unicycle_values`'s ``phi, v, w`` elementwise."""
    v2 = vx * vx + vy * vy
    still = v2 < 1e-18
    safe = np.where(still, 1.0, v2)
    phi = np.fromiter(map(_atan2, vy.tolist(), vx.tolist()), float, len(vx))
    phi = np.where(still, heading0, phi)
    v = np.where(still, 0.0, np.sqrt(safe))
    w = np.where(still, 0.0, (vx * ay - vy * ax) / safe)
    return phi, v, w


class _StrategyGroup:
    """Strategies over one payload plan (the same object): the anchor's point of the plan,
    the base on its slot, the force of :meth:`Strategy.desired_force`."""

    def __init__(self, rows: slice | np.ndarray, strategies: Sequence[Any],
                 arrays_from: int = ARRAYS_FROM) -> None:
        _, equal, squeeze, _ = _strategy_kinds()
        self.rows = rows
        self.plan = strategies[0].ctx.plan
        ctxs = [s.ctx for s in strategies]
        self.px = _col([c.anchor[0] for c in ctxs])
        self.py = _col([c.anchor[1] for c in ctxs])
        self.sx = _col([c.slot[0] for c in ctxs])
        self.sy = _col([c.slot[1] for c in ctxs])
        self.sth = _col([c.slot[2] for c in ctxs])
        m = len(strategies)
        self.m = m
        self.zero = np.zeros(m)
        # the robots that feed forward a share of the wrench, and those that squeeze too
        shared = [i for i, s in enumerate(strategies) if type(s) in (equal, squeeze)]
        self.shared = _where(shared, m) if shared else None
        # the beliefs, each distinct one once: beliefs of the same fields to the bit (their
        # reprs; == would take -0.0 for 0.0) give the same wrench bits
        beliefs: list[Any] = []
        self.bidx: list[int] = []
        for i in shared:
            b = strategies[i].ctx.belief
            k = next((j for j, u in enumerate(beliefs)
                      if u is b or (type(u) is type(b) and repr(u) == repr(b))), -1)
            if k < 0:
                k = len(beliefs)
                beliefs.append(b)
            self.bidx.append(k)
        self.beliefs = beliefs
        S = [strategies[i]._share for i in shared]
        self.S = [_col([s[a, b] for s in S]) for a in (0, 1) for b in (0, 1, 2)]
        sq = [i for i in shared if type(strategies[i]) is squeeze]
        self.squeezers = [strategies[i] for i in sq]
        # their places among the robots that share
        self.sq = _where([shared.index(i) for i in sq], len(shared)) if sq else None
        self.dx = _col([s._dir[0] for s in self.squeezers])
        self.dy = _col([s._dir[1] for s in self.squeezers])
        # robot by robot over lists (fewer robots than ARRAYS_FROM): per robot its anchor,
        # slot, belief (-1: no share), share rows and squeeze (None: none)
        self.lists = m < arrays_from
        self.items: list[tuple[Any, ...]] = []
        for j, st in enumerate(strategies):
            ctx = st.ctx
            k = shared.index(j) if j in shared else -1
            srow = tuple(float(x) for x in np.asarray(st._share).ravel().tolist()) \
                if k >= 0 else ()
            self.items.append((float(ctx.anchor[0]), float(ctx.anchor[1]), float(ctx.slot[0]),
                               float(ctx.slot[1]), float(ctx.slot[2]),
                               self.bidx[k] if k >= 0 else -1, srow,
                               st if type(st) is squeeze else None))

    def fill(self, t: float, ref: np.ndarray) -> None:
        if self.lists:
            return self._fill_lists(t, ref)
        plan = self.plan
        sample = plan.sample(t)
        (X, Y, th), (VX, VY, w), (AX, AY, al) = sample
        c, s = _cos(th), _sin(th)
        ww = w * w
        r = self.rows
        # point_on_body(sample, anchor)
        px, py = self.px, self.py
        rx, ry = c * px - s * py, s * px + c * py
        ref[r, 0] = X + rx
        ref[r, 1] = Y + ry
        ref[r, 2] = VX - w * ry
        ref[r, 3] = VY + w * rx
        ref[r, 4] = AX - al * ry - ww * rx
        ref[r, 5] = AY + al * rx - ww * ry
        self._forces(t, sample, c, s, ref)
        # slot_reference(plan, slot, t)
        px, py = self.sx, self.sy
        rx, ry = c * px - s * py, s * px + c * py
        x, y = X + rx, Y + ry
        vx, vy = VX - w * ry, VY + w * rx
        ax, ay = AX - al * ry - ww * rx, AY + al * rx - ww * ry
        heading = th + self.sth
        v2 = vx * vx + vy * vy
        ref[r, 8] = x
        ref[r, 9] = y
        still = v2 < 1e-10
        if still.all():
            ref[r, 10] = heading
            ref[r, 11] = 0.0
            ref[r, 12] = w
            return
        phis, vs, hs = [], [], heading.tolist()
        for a, b, v, h in zip(vx.tolist(), vy.tolist(), np.sqrt(v2).tolist(), hs):
            phi = _atan2(b, a)
            if _cos(phi - h) < 0.0:
                phi += _pi
                v = -v
            phis.append(phi)
            vs.append(v)
        safe = np.where(still, 1.0, v2)
        ref[r, 10] = np.where(still, heading, phis)
        ref[r, 11] = np.where(still, 0.0, vs)
        ref[r, 12] = np.where(still, w, (vx * ay - vy * ax) / safe)

    def _fill_lists(self, t: float, ref: np.ndarray) -> None:
        """:meth:`fill` robot by robot in Python floats (the plan sampled once, the wrench
        once per belief), cheaper than arrays for a few robots; the same operations."""
        plan = self.plan
        (X, Y, th), (VX, VY, w), (AX, AY, al) = plan.sample(t)
        c, s = _cos(th), _sin(th)
        shares = []
        for b in self.beliefs:
            wx, wy, wz = b.wrench(plan, t)
            shares.append((c * wx + s * wy, -s * wx + c * wy, wz))
        out = []
        for px, py, qx, qy, qth, bi, S, sq in self.items:
            rx, ry = c * px - s * py, s * px + c * py
            if bi < 0:
                fx = fy = 0.0
            else:
                bx, by, tz = shares[bi]
                f0 = S[0] * bx + S[1] * by + S[2] * tz
                f1 = S[3] * bx + S[4] * by + S[5] * tz
                fx, fy = c * f0 - s * f1, s * f0 + c * f1
                if sq is not None:
                    k = sq.setpoint(t)
                    dx, dy = sq._dir
                    fx, fy = fx + k * (c * dx - s * dy), fy + k * (s * dx + c * dy)
            row = [X + rx, Y + ry, VX - w * ry, VY + w * rx, AX - al * ry - w * w * rx,
                   AY + al * rx - w * w * ry, fx, fy]
            # slot_reference
            rx, ry = c * qx - s * qy, s * qx + c * qy
            vx, vy = VX - w * ry, VY + w * rx
            heading = th + qth
            v2 = vx * vx + vy * vy
            if v2 < 1e-10:
                row += (X + rx, Y + ry, heading, 0.0, w)
            else:
                ax, ay = AX - al * ry - w * w * rx, AY + al * rx - w * w * ry
                phi = _atan2(vy, vx)
                v = _sqrt(v2)
                if _cos(phi - heading) < 0.0:
                    phi += _pi
                    v = -v
                row += (X + rx, Y + ry, phi, v, (vx * ay - vy * ax) / v2)
            out.append(row)
        ref[self.rows] = out

    def _forces(self, t: float, sample: Any, c: float, s: float, ref: np.ndarray) -> None:
        """``F_d`` (columns 6, 7): zero, or :meth:`EqualShare.desired_force` (and
        :meth:`Squeeze.desired_force`'s squeeze on top)."""
        fx = fy = self.zero
        if self.shared is not None:
            plan = self.plan
            bxs, bys, tzs = [], [], []
            for b in self.beliefs:
                wx, wy, wz = b.wrench(plan, t)
                bxs.append(c * wx + s * wy)
                bys.append(-s * wx + c * wy)
                tzs.append(wz)
            bi = self.bidx
            bx, by, tz = np.array(bxs)[bi], np.array(bys)[bi], np.array(tzs)[bi]
            S00, S01, S02, S10, S11, S12 = self.S
            f0 = S00 * bx + S01 * by + S02 * tz
            f1 = S10 * bx + S11 * by + S12 * tz
            fsx, fsy = c * f0 - s * f1, s * f0 + c * f1
            if self.sq is not None:
                sp = np.array([q.setpoint(t) for q in self.squeezers])
                k = self.sq
                dx, dy = self.dx, self.dy
                fsx[k] = fsx[k] + sp * (c * dx - s * dy)
                fsy[k] = fsy[k] + sp * (s * dx + c * dy)
            if isinstance(self.shared, slice):
                fx, fy = fsx, fsy
            else:
                fx, fy = self.zero.copy(), self.zero.copy()
                fx[self.shared] = fsx
                fy[self.shared] = fsy
        r = self.rows
        ref[r, 6] = fx
        ref[r, 7] = fy


class ReferenceBatch:
    """The references of robots ``0 .. n-1``: ``sources[i]`` a :class:`TaskPlan` or a bound
    :class:`Strategy` (or anything else). The robots without an array form, or with a plan
    kind fewer than ``plans_from`` robots share (their own calls are cheaper), are
    :attr:`generic`: :meth:`fill` leaves their rows to the caller. A group of strategies over
    one plan runs over arrays from ``arrays_from`` robots on, over lists below (None: the
    module's :data:`PLANS_FROM`, :data:`ARRAYS_FROM`)."""

    def __init__(self, sources: Sequence[Any], *, plans_from: int | None = None,
                 arrays_from: int | None = None) -> None:
        plans_from = PLANS_FROM if plans_from is None else plans_from
        arrays_from = ARRAYS_FROM if arrays_from is None else arrays_from
        n = len(sources)
        self.n = n
        ok = [batchable(s) for s in sources]
        groups: dict[tuple[Any, ...], list[int]] = {}
        for i, src in enumerate(sources):
            if not ok[i]:
                continue
            if type(src) is TaskPlan:
                key: tuple[Any, ...] = ("plan", type(src.ee), type(src.base))
            else:
                key = ("strategy", id(src.ctx.plan))
            groups.setdefault(key, []).append(i)
        self.groups: list[_PlanGroup | _StrategyGroup] = []
        for key, idx in groups.items():
            rows = _where(idx, n)
            if key[0] == "plan":
                if len(idx) < plans_from:  # a few: each robot's own call is cheaper
                    for i in idx:
                        ok[i] = False
                    continue
                self.groups.append(_PlanGroup(rows, [sources[i] for i in idx]))
            else:
                self.groups.append(_StrategyGroup(rows, [sources[i] for i in idx],
                                                  arrays_from))
        self.generic = [i for i in range(n) if not ok[i]]

    @property
    def batched(self) -> int:
        """How many robots' references are computed in array form."""
        return self.n - len(self.generic)

    def fill(self, t: float, ref: np.ndarray) -> None:
        """Every batched robot's packed reference at ``t`` (s) into its row of ``ref`` (n,
        REF_SIZE)."""
        for g in self.groups:
            g.fill(t, ref)
