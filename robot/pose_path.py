"""Desired trajectories of a rigid body's pose ``(x, y, theta)`` in the floor plane: the shared
plan of a cooperative transport.

Each kind is analytic in time: :meth:`PosePath.sample` gives the pose, its rate and its second
rate (m, rad; m/s, rad/s; m/s^2, rad/s^2; world frame). Moving kinds start from rest and reach
their speed over ``ramp`` seconds along a smoothstep profile (continuous acceleration), so the
robots, which start at rest, are not asked for an impossible jump.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from robot.registry import Registry
from robot.spec import param

__all__ = ["POSE_PATHS", "PosePath", "HoldPose", "LinePose", "ArcPose", "WaypointsPose",
           "make_pose_path", "point_on_body"]

Pose = tuple[float, float, float]
PoseSample = tuple[Pose, Pose, Pose]

POSE_PATHS: Registry[type[PosePath]] = Registry("payload trajectory kind")


def _ramp(t: float, T: float) -> tuple[float, float, float]:
    """Path fraction of a unit-speed motion that ramps up over ``T`` s: ``(s, sdot, sddot)``
    with ``sdot`` rising from 0 to 1 along the smoothstep ``3u^2 - 2u^3``."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if T <= 0.0:
        return t, 1.0, 0.0
    if t >= T:
        return t - 0.5 * T, 1.0, 0.0
    u = t / T
    return T * (u**3 - 0.5 * u**4), 3 * u * u - 2 * u**3, (6 * u - 6 * u * u) / T


class PosePath:
    """A trajectory of a body pose with two analytic derivatives."""

    def sample(self, t: float) -> PoseSample:
        raise NotImplementedError

    def initial_pose(self) -> Pose:
        """The pose ``(x, y, theta)`` at t = 0."""
        raise NotImplementedError


@POSE_PATHS.register("hold")
@dataclass(frozen=True)
class HoldPose(PosePath):
    """The payload stays at ``pose``."""

    pose: Pose = param(doc="Pose [x, y, theta] (m, m, rad).")

    def initial_pose(self) -> Pose:
        return tuple(map(float, self.pose))  # type: ignore[return-value]

    def sample(self, t: float) -> PoseSample:
        return tuple(self.pose), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)  # type: ignore[return-value]


@POSE_PATHS.register("line")
@dataclass(frozen=True)
class LinePose(PosePath):
    """The payload moves from ``start`` at ``velocity`` (and ``angular_velocity``), reached
    from rest along a smoothstep over ``ramp`` s."""

    start: Pose = param(doc="Pose [x, y, theta] (m, m, rad) at t = 0.")
    velocity: tuple[float, float] = param(doc="Velocity [vx, vy] (m/s) after the ramp.")
    angular_velocity: float = param(0.0, doc="Turn rate (rad/s) after the ramp.")
    ramp: float = param(1.0, ge=0, doc="Time (s) to reach the velocity from rest.")

    def initial_pose(self) -> Pose:
        return tuple(map(float, self.start))  # type: ignore[return-value]

    def sample(self, t: float) -> PoseSample:
        s, sd, sdd = _ramp(t, self.ramp)
        vx, vy = self.velocity
        w = self.angular_velocity
        x0, y0, th0 = self.start
        return ((x0 + vx * s, y0 + vy * s, th0 + w * s),
                (vx * sd, vy * sd, w * sd),
                (vx * sdd, vy * sdd, w * sdd))


@POSE_PATHS.register("arc")
@dataclass(frozen=True)
class ArcPose(PosePath):
    """Around ``center`` at ``radius``: the body's reference point starts at polar angle
    ``start_angle`` and turns at ``angular_speed`` (rad/s, sign = direction) after a ``ramp``;
    with ``rotate`` the body turns with the arc (its heading keeps its angle to the tangent),
    otherwise it keeps ``heading``."""

    center: tuple[float, float] = param(doc="Centre [x, y] (m).")
    radius: float = param(gt=0, doc="Radius (m).")
    start_angle: float = param(doc="Polar angle (rad) of the start point about the centre.")
    angular_speed: float = param(doc="Angular speed (rad/s) after the ramp; > 0 is "
                                 "counter-clockwise.")
    heading: float = param(0.0, doc="Payload heading (rad) at t = 0.")
    rotate: bool = param(True, doc="Turn the payload with the arc.")
    ramp: float = param(1.0, ge=0, doc="Time (s) to reach the speed from rest.")

    def initial_pose(self) -> Pose:
        c = self.center
        return (c[0] + self.radius * math.cos(self.start_angle),
                c[1] + self.radius * math.sin(self.start_angle), float(self.heading))

    def sample(self, t: float) -> PoseSample:
        s, sd, sdd = _ramp(t, self.ramp)
        w = self.angular_speed
        a = self.start_angle + w * s
        ad, add = w * sd, w * sdd
        R = self.radius
        c, sn = math.cos(a), math.sin(a)
        x = (self.center[0] + R * c, self.center[1] + R * sn)
        v = (-R * sn * ad, R * c * ad)
        acc = (-R * c * ad * ad - R * sn * add, -R * sn * ad * ad + R * c * add)
        if self.rotate:
            th, thd, thdd = self.heading + w * s, ad, add
        else:
            th, thd, thdd = self.heading, 0.0, 0.0
        return (x[0], x[1], th), (v[0], v[1], thd), (acc[0], acc[1], thdd)


def _real_roots(c: Sequence[float]) -> list[float]:
    """The real roots of the polynomial ``c`` (highest power first, degree at most 3), in
    Python floats: a cubic's one sure real root by bisection on a bracket of every root, the
    quadratic left after dividing it out in closed form, each root polished by Newton's method
    and kept only if the polynomial is zero there to rounding. (``np.roots`` goes through
    LAPACK's eigenvalues, whose bits depend on the CPU's kernels; the cubic's own closed form
    loses every digit when its roots are far apart in size.)"""
    c = [float(x) for x in c]
    while c and c[0] == 0.0:
        c = c[1:]
    n = len(c) - 1
    if n < 1:
        return []
    if n == 1:
        return [-c[1] / c[0]]
    if n == 2:
        return _quadratic(*c)
    a, b, cc, d = c

    def f(x: float) -> float:
        return ((a * x + b) * x + cc) * x + d

    # every root lies within Cauchy's bound; f changes sign over [-R, R]
    R = 1.0 + max(abs(b), abs(cc), abs(d)) / abs(a)
    lo, hi = -R, R
    flo = f(lo)
    for _ in range(2200):  # halving to the last bit of any double
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        fm = f(mid)
        if fm == 0.0:
            lo = hi = mid
            break
        if (fm < 0.0) == (flo < 0.0):
            lo, flo = mid, fm
        else:
            hi = mid
    x1 = 0.5 * (lo + hi)
    # a x^3 + b x^2 + cc x + d = (x - x1) (a x^2 + e x + g)
    e = b + a * x1
    g = cc + e * x1
    out = [x1]
    for x in _quadratic(a, e, g):
        for _ in range(4):  # Newton, on the cubic itself
            fx = f(x)
            df = (3.0 * a * x + 2.0 * b) * x + cc
            if df == 0.0 or not math.isfinite(fx):
                break
            x -= fx / df
        scale = ((abs(a) * abs(x) + abs(b)) * abs(x) + abs(cc)) * abs(x) + abs(d)
        # zero to rounding (a floor for roots at the bottom of the doubles, scale subnormal)
        if abs(f(x)) <= 1e-12 * scale + 1e-290 * max(abs(a), abs(b), abs(cc), abs(d)):
            out.append(x)
    return out


def _quadratic(a: float, b: float, d: float) -> list[float]:
    """The real roots of ``a x^2 + b x + d`` (``a`` nonzero), the stable way (no difference
    of nearly equal numbers)."""
    disc = b * b - 4.0 * a * d
    if disc < 0.0:
        return []
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    return [q / a] + ([d / q] if q != 0.0 else [])


class _Spline:
    """A piecewise cubic in scipy's ``PPoly`` layout (``c`` (4, n - 1, dims), highest power
    first, in each segment's local time; knots ``x``), evaluated the way ``PPoly`` evaluates it,
    in Python floats, to the same bits (``tests/test_pose_path.py`` compares them): the segment
    by bisection (``x[i] <= t < x[i + 1]``, the last one closed; extrapolated beyond the ends),
    then the powers of the local time summed from the constant term up, each term
    ``c * s^k * k!/(k - nu)!``. Without SciPy, whose ``interpolate`` costs half a second to
    import in every process that builds a waypoint plan."""

    __slots__ = ("c", "x", "_c", "_x")

    def __init__(self, c: np.ndarray, x: np.ndarray) -> None:
        self.c, self.x = c, x
        self._x = [float(v) for v in x]
        # per segment and dimension, the coefficients from the constant term up
        self._c = [[[float(c[3 - k, i, d]) for k in range(4)] for d in range(c.shape[2])]
                   for i in range(c.shape[1])]

    def _at(self, t: float, nu: int) -> list[float]:
        x = self._x
        i = min(max(bisect.bisect_right(x, t) - 1, 0), len(x) - 2)
        s = t - x[i]
        out = []
        for coef in self._c[i]:
            res, z = 0.0, 1.0
            for k in range(4):
                if k < nu:
                    continue
                pre = 1.0
                for j in range(k, k - nu, -1):
                    pre *= j
                res = res + coef[k] * z * pre
                if k < 3:
                    z *= s
            out.append(res)
        return out

    def pva(self, t: float) -> tuple[list[float], list[float], list[float]]:
        """``_at(t, 0)``, ``_at(t, 1)``, ``_at(t, 2)`` in one pass, the same operations: the
        terms of each sum in the same order from the same ``0.0``, the local time's powers
        as :meth:`_at` makes them (``s``, ``s * s``, ``s * s * s``), the factors ``k!/(k -
        nu)!`` of the derivatives (products by 1.0 are exact and left out)."""
        x = self._x
        i = min(max(bisect.bisect_right(x, t) - 1, 0), len(x) - 2)
        s = t - x[i]
        s2 = s * s
        s3 = s2 * s
        p, v, a = [], [], []
        for c0, c1, c2, c3 in self._c[i]:
            p.append(0.0 + c0 + c1 * s + c2 * s2 + c3 * s3)
            v.append(0.0 + c1 + c2 * s * 2.0 + c3 * s2 * 3.0)
            a.append(0.0 + c2 * 2.0 + c3 * s * 6.0)
        return p, v, a

    def __call__(self, t: float | np.ndarray, nu: int = 0) -> np.ndarray:
        """The value (``nu`` 0) or the ``nu``-th derivative at ``t`` (s; an array of times:
        one row each)."""
        if np.ndim(t) == 0:
            return np.array(self._at(float(t), nu))
        return np.array([self._at(float(v), nu) for v in np.asarray(t).ravel()])


def _clamped_spline(t: Sequence[float] | np.ndarray, P: np.ndarray) -> _Spline:
    """The clamped cubic spline through ``P`` (n, 3) at times ``t`` (n), at rest at both ends:
    the coefficients solved here, in Python floats (the tridiagonal system of the knot slopes,
    by elimination in index order), the same spline as ``CubicSpline(t, P,
    bc_type="clamped")`` without LAPACK's banded solve."""
    t = [float(x) for x in t]
    n = len(t)
    h = [t[i + 1] - t[i] for i in range(n - 1)]
    coef = np.empty((4, n - 1, P.shape[1]))
    for k in range(P.shape[1]):
        y = [float(v) for v in P[:, k]]
        delta = [(y[i + 1] - y[i]) / h[i] for i in range(n - 1)]
        m = [0.0] * n  # slopes; clamped: m_0 = m_{n-1} = 0
        if n > 2:  # h_i m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_{i-1} m_{i+1} = 3 (h_i d_{i-1} + ...)
            sub = [h[i] for i in range(1, n - 1)]
            diag = [2.0 * (h[i - 1] + h[i]) for i in range(1, n - 1)]
            sup = [h[i - 1] for i in range(1, n - 1)]
            rhs = [3.0 * (h[i] * delta[i - 1] + h[i - 1] * delta[i]) for i in range(1, n - 1)]
            for j in range(1, n - 2):
                w = sub[j] / diag[j - 1]
                diag[j] -= w * sup[j - 1]
                rhs[j] -= w * rhs[j - 1]
            x = [0.0] * (n - 2)
            x[-1] = rhs[-1] / diag[-1]
            for j in range(n - 4, -1, -1):
                x[j] = (rhs[j] - sup[j] * x[j + 1]) / diag[j]
            m[1:n - 1] = x
        for i in range(n - 1):
            coef[0, i, k] = (m[i] + m[i + 1] - 2.0 * delta[i]) / (h[i] * h[i])
            coef[1, i, k] = (3.0 * delta[i] - 2.0 * m[i] - m[i + 1]) / h[i]
            coef[2, i, k] = m[i]
            coef[3, i, k] = y[i]
    return _Spline(coef, np.array(t))


def _peak_rates(sp) -> tuple[float, float]:
    """Exact peak speed (m/s) and turn rate (rad/s) of a cubic spline of poses: at a knot, or
    inside a segment where the speed (``v . a = 0``) or the turn rate (``alpha = 0``) is
    stationary. (A sampled maximum misses the peaks between the samples.)"""
    best_v = best_w = 0.0
    for i in range(len(sp.x) - 1):
        h = sp.x[i + 1] - sp.x[i]
        vel = [np.polyder(sp.c[:, i, k]) for k in range(3)]  # in the segment's local time
        acc = [np.polyder(v) for v in vel]
        stationary = (_real_roots(np.polyadd(np.polymul(vel[0], acc[0]),
                                             np.polymul(vel[1], acc[1])))
                      + _real_roots(acc[2]))
        inside = [tau for tau in stationary if 0.0 < tau < h]
        for tau in (0.0, h, *inside):
            vx, vy, w = (float(np.polyval(v, tau)) for v in vel)
            best_v = max(best_v, math.hypot(vx, vy))
            best_w = max(best_w, abs(w))
    return best_v, best_w


@POSE_PATHS.register("waypoints")
@dataclass(frozen=True)
class WaypointsPose(PosePath):
    """A smooth path through ``poses`` (``[x, y, theta]`` each): a clamped cubic spline in
    time (at rest at both ends) whose segment durations are scaled until the speed never
    exceeds ``max_speed`` (m/s) nor the turn rate ``max_turn_rate`` (rad/s)."""

    poses: tuple[Pose, ...] = param(min_length=2, doc="Poses [x, y, theta] (m, m, rad) to pass "
                                    "through, the first at t = 0.")
    max_speed: float = param(0.5, gt=0, doc="Speed limit (m/s).")
    max_turn_rate: float = param(0.5, gt=0, doc="Turn-rate limit (rad/s).")
    _spline: object = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        P = np.array(self.poses, float)
        if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2:
            raise ValueError("waypoints needs at least two poses [x, y, theta]")
        P[:, 2] = np.unwrap(P[:, 2])
        seg = np.array([math.hypot(dx, dy) for dx, dy in np.diff(P[:, :2], axis=0).tolist()])
        turn = np.abs(np.diff(P[:, 2]))
        if np.any((seg == 0) & (turn == 0)):
            raise ValueError("waypoints: two consecutive poses are equal")
        # a clamped cubic from rest to rest peaks at 1.5x the mean speed of its segment
        dt = np.maximum(1.5 * seg / self.max_speed, 1.5 * turn / self.max_turn_rate)
        for _ in range(50):
            t = np.concatenate([[0.0], np.cumsum(dt)])
            sp = _clamped_spline(t, P)
            speed, turn_rate = _peak_rates(sp)
            over = max(speed / self.max_speed, turn_rate / self.max_turn_rate)
            if over <= 1.0 + 1e-9:
                break
            dt = dt * over
        object.__setattr__(self, "_spline", sp)
        object.__setattr__(self, "_t_end", float(t[-1]))
        object.__setattr__(self, "_last", tuple(float(x) for x in P[-1]))
        object.__setattr__(self, "_memo", None)  # (t, sample) of the last call

    def initial_pose(self) -> Pose:
        return tuple(map(float, self.poses[0]))  # type: ignore[return-value]

    @property
    def duration(self) -> float:
        """Time (s) at which the path reaches its last pose."""
        return self._t_end  # type: ignore[attr-defined]

    def sample(self, t: float) -> PoseSample:
        # The spline's three scipy calls cost ~30 us, and one tick asks for the same time many
        # times (every robot's strategy, its base slot, the recorded pose_des). The sample is
        # a pure function of t, so the last one is kept and handed out again for the same t:
        # the same bits as evaluating anew, in every process alike. (t == -0.0 is not 0.0
        # here: both give the first pose, but only the same float is taken from the memo.)
        memo = self._memo  # type: ignore[attr-defined]
        if memo is not None and memo[0] == t and (t != 0.0 or str(t) == str(memo[0])):
            return memo[1]
        out = self._evaluate(t)
        object.__setattr__(self, "_memo", (t, out))
        return out

    def _evaluate(self, t: float) -> PoseSample:
        if t >= self._t_end:  # type: ignore[attr-defined]
            return self._last, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)  # type: ignore[attr-defined]
        sp = self._spline
        if t < 0.0:  # at rest on the first pose until the plan starts
            return tuple(map(float, sp(0.0))), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)  # type: ignore[operator, return-value]
        p, v, a = sp.pva(t)  # type: ignore[attr-defined]
        return tuple(p), tuple(v), tuple(a)


def make_pose_path(kind: str, **params: object) -> PosePath:
    """Build a payload trajectory of a registered kind (lists accepted for tuples)."""
    cls = POSE_PATHS[kind]
    conv: dict[str, object] = {}
    for k, v in params.items():
        if isinstance(v, list):
            v = tuple(tuple(x) if isinstance(x, list) else x for x in v)
        conv[k] = v
    return cls(**conv)


def point_on_body(sample: PoseSample, p: Sequence[float]
                  ) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """Position, velocity and acceleration of the body-frame point ``p`` (m) for a pose
    sample."""
    (x, y, th), (vx, vy, w), (ax, ay, al) = sample
    c, s = math.cos(th), math.sin(th)
    rx, ry = c * p[0] - s * p[1], s * p[0] + c * p[1]
    return ((x + rx, y + ry),
            (vx - w * ry, vy + w * rx),
            (ax - al * ry - w * w * rx, ay + al * rx - w * w * ry))
