"""Floor friction of a rigid body, integrated over its support: the law shared by the payload
world (the truth) and the robots' payload beliefs (the feedforward of the force sharing).

The support is a set of points ``r_k`` of the body (its frame, relative to the centre of mass,
m) with their shares ``p_k`` of the weight (sum 1): the cells of a quadrature of a uniform
pressure over the shape, or given feet. At the twist ``X = (v_x, v_y, w)`` of the centre of mass
every point slides with its own velocity ``u_k = v + w x r_k``, so sliding and spinning are
coupled. Dry (Coulomb) friction: each point feels ``-mu p_k m g u_k / |u_k|``; the body's
friction wrench is their sum (force, and moment about the centre of mass), which is minus the
gradient of the dissipation ``D(X) = mu m g sum p_k |u_k|``. Viscous friction: each point feels
``-c p_k u_k``, a linear law ``-c A X`` with ``A = sum p_k B_k^T B_k`` (``u_k = B_k X``).

The static limit, the set of wrenches the floor can resist, is ``L = {sum p_k B_k^T f_k:
|f_k| <= mu m g}``: a convex set whose support function is ``D``. :class:`FloorSupport` keeps
an inner polyhedron of it (the convex hull of the friction wrenches of many twists, all on
its boundary), which decides at once that a body at rest under a small wrench sticks.

Pure numpy (and scipy's convex hull, once per support); the law that runs every physics step
also in C (the compiled robot kernel), with the same bits. Units SI; every vector here is in the
body frame (a wrench and a twist are rotated by whoever holds the body's angle).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import cast

import numpy as np

from robot import kernel

__all__ = ["FloorSupport", "SupportError", "contact_shares", "solve_spd3"]

Vec = tuple[float, float]
TINY = 1e-300  # added to the points' speeds: a point at rest feels no definite force


class SupportError(ValueError):
    """A centre of mass that the support cannot carry (outside its contact points' hull)."""


def contact_shares(points: Sequence[Vec], weights: Sequence[float], com: Vec,
                   tol: float = 1e-12) -> tuple[float, ...]:
    """The shares of the weight carried by the support ``points`` (body frame, m) of a rigid
    body resting on a rigid floor with its centre of mass at ``com``: the pressure is linear
    over the contact, ``p(x) = max(0, a + b . x)`` (a plane, clipped where the body would lift
    off), and its resultant passes through the centre of mass. ``weights`` are the points'
    areas (a quadrature of the footprint) or equal (feet); the shares are ``w_k p(x_k)``
    with ``sum = 1`` and ``sum x_k = com``.

    With the centre of mass at the weights' centroid (within ``tol`` m) the pressure is uniform
    and the shares are the weights exactly. Else the plane through the centre of mass, if it
    is positive at every point; else (the centre of mass outside the section's core: part of
    the footprint lifts off) the clipped plane, found by Newton's method on the convex
    ``1/2 sum w_k max(0, theta . phi_k)^2 - theta . (1, com - c)`` (``phi_k = (1, x_k - c)``,
    its gradient the two conditions), with a backtracking line search. Python floats in a fixed
    order: the same bits anywhere. :class:`SupportError` if ``com`` is not strictly inside the
    points' convex hull (no contact can carry it)."""
    pts = [(float(x), float(y)) for x, y in points]
    w0 = [float(v) for v in weights]
    total = math.fsum(w0)
    w = [v / total for v in w0]
    cx = math.fsum(a * x for a, (x, _) in zip(w, pts))
    cy = math.fsum(a * y for a, (_, y) in zip(w, pts))
    dx, dy = float(com[0]) - cx, float(com[1]) - cy
    if math.hypot(dx, dy) <= tol:
        return tuple(w0)  # uniform: the weights as given (FloorSupport normalises them)
    rel = [(x - cx, y - cy) for x, y in pts]
    sxx = math.fsum(a * x * x for a, (x, _) in zip(w, rel))
    sxy = math.fsum(a * x * y for a, (x, y) in zip(w, rel))
    syy = math.fsum(a * y * y for a, (_, y) in zip(w, rel))
    det = sxx * syy - sxy * sxy
    if not det > 0.0:
        raise SupportError("the support's points are on a line: it cannot carry a centre of "
                           "mass off its centroid")
    bx = (syy * dx - sxy * dy) / det
    by = (sxx * dy - sxy * dx) / det
    theta = [1.0, bx, by]

    def plane(th: Sequence[float]) -> list[float]:
        return [th[0] + th[1] * x + th[2] * y for x, y in rel]

    p = plane(theta)
    if min(p) >= 0.0:  # the plane carries it: no lift-off
        return tuple(a * v for a, v in zip(w, p))
    g = (1.0, dx, dy)
    outside = SupportError(f"the centre of mass ({com[0]:.6g}, {com[1]:.6g}) is outside the "
                           "support: no contact can carry it")

    def objective(th: Sequence[float]) -> float:
        return 0.5 * math.fsum(a * v * v for a, v in zip(w, plane(th)) if v > 0.0) - (
            th[0] * g[0] + th[1] * g[1] + th[2] * g[2])

    for _ in range(200):
        p = plane(theta)
        act = [(a, v, x, y) for a, v, (x, y) in zip(w, p, rel) if v > 0.0]
        F = (math.fsum(a * v for a, v, _, _ in act) - g[0],
             math.fsum(a * v * x for a, v, x, _ in act) - g[1],
             math.fsum(a * v * y for a, v, _, y in act) - g[2])
        if max(abs(F[0]), abs(F[1]), abs(F[2])) <= 1e-15:
            break
        H = (math.fsum(a for a, _, _, _ in act), math.fsum(a * x for a, _, x, _ in act),
             math.fsum(a * y for a, _, _, y in act), math.fsum(a * x * x for a, _, x, _ in act),
             math.fsum(a * x * y for a, _, x, y in act), math.fsum(a * y * y for a, _, _, y in act))
        if len(act) < 3 or not (H[0] * H[3] - H[1] * H[1]) > 0.0:
            raise outside
        try:
            step = solve_spd3(H, (-F[0], -F[1], -F[2]))
        except ZeroDivisionError:
            raise outside from None
        f0, s = objective(theta), 1.0
        while s > 1e-12:
            trial = [theta[i] + s * step[i] for i in range(3)]
            if objective(trial) <= f0 + 1e-4 * s * (F[0] * step[0] + F[1] * step[1]
                                                     + F[2] * step[2]):
                break
            s *= 0.5
        theta = trial
    else:
        raise outside
    if max(abs(F[0]), abs(F[1]), abs(F[2])) > 1e-9:
        raise outside
    return tuple(a * max(0.0, v) for a, v in zip(w, plane(theta)))


def solve_spd3(h: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """``x`` with ``H x = b`` for a symmetric positive definite ``H`` given by its upper
    triangle ``h = (h00, h01, h02, h11, h12, h22)``: ``H = L D L^T`` without pivoting, in
    Python floats in a fixed order (``fk_solve_spd3`` in C does the same operations)."""
    a00, a01, a02, a11, a12, a22 = h
    l10 = a01 / a00
    l20 = a02 / a00
    d1 = a11 - l10 * a01
    e21 = a12 - l20 * a01
    l21 = e21 / d1
    d2 = (a22 - l20 * a02) - l21 * e21
    y0 = b[0]
    y1 = b[1] - l10 * y0
    y2 = (b[2] - l20 * y0) - l21 * y1
    x2 = y2 / d2
    x1 = y1 / d1 - l21 * x2
    x0 = (y0 / a00 - l10 * x1) - l20 * x2
    return x0, x1, x2


class FloorSupport:
    """The support of a body on the floor: ``points`` (K, 2) in its frame (m) with their
    ``shares`` (K,) of the weight (normalised to sum 1), seen from the centre of mass ``com``
    (m, body frame). ``compiled``: :meth:`coulomb` in C (the compiled robot kernel,
    ``robot/csrc/fk_payload.c``) or in numpy (the reference; same bits); None: as
    :func:`robot.kernel.mode` says."""

    def __init__(self, points: np.ndarray | Sequence[Vec], shares: np.ndarray | Sequence[float],
                 com: Vec = (0.0, 0.0), compiled: bool | None = None) -> None:
        pts = np.asarray(points, float).reshape(-1, 2)
        w = np.asarray(shares, float).reshape(-1)
        if len(pts) == 0 or len(w) != len(pts) or not (w >= 0).all() or w.sum() <= 0:
            raise ValueError("a support needs points with non-negative shares, not all zero")
        self.points = pts
        self.shares = w / w.sum()
        self._neg_shares = -self.shares
        self.com = (float(com[0]), float(com[1]))
        rel = pts - np.array(self.com)
        self.rel = rel
        # w x r = w * P; the moment r x f of a point force f is P . f
        self._P = np.ascontiguousarray(np.stack([-rel[:, 1], rel[:, 0]]))  # (2, K)
        self._rx = np.ascontiguousarray(rel[:, 0])
        self._ry = np.ascontiguousarray(rel[:, 1])
        self._neg_shares = np.ascontiguousarray(self._neg_shares)
        self._terms = np.empty((3, len(pts)))  # the law's per-point terms, summed in order
        self._hterms = np.empty((6, len(pts)))  # the Hessian's
        self._rxrx, self._rxry, self._ryry = self._rx * self._rx, self._rx * self._ry, \
            self._ry * self._ry
        use_c = kernel.mode() == "c" if compiled is None else compiled
        self._kernel = _SupportKernel(self) if use_c else None
        # the law of every physics step, C or numpy (see _coulomb_python)
        self.coulomb: Callable[[float, float, float], list[float]] = (
            self._kernel.coulomb if self._kernel else self._coulomb_python)
        # sums in Python (math.fsum: correctly rounded), not BLAS's dot, whose order of adding
        # is its CPU kernel's: these numbers go into every step and must be the same anywhere
        p = self.shares.tolist()
        rxs, rys = rel[:, 0].tolist(), rel[:, 1].tolist()
        cx = math.fsum(a * x for a, x in zip(p, rxs))
        cy = math.fsum(a * y for a, y in zip(p, rys))
        r2 = math.fsum(a * (x * x + y * y) for a, x, y in zip(p, rxs, rys))
        self.centroid = (cx, cy)  # of the pressure, from the centre of mass (m)
        # viscous: wrench -c A X per unit c (N s/m)
        self.A = np.array([[1.0, 0.0, -cy], [0.0, 1.0, cx], [-cy, cx, r2]])
        self.reach = max(math.hypot(x, y) for x, y in zip(rxs, rys))
        self._hull: tuple[np.ndarray, np.ndarray] | None = None

    # ------------------------------------------------------------------ the law
    def _coulomb_python(self, vx: float, vy: float, w: float) -> list[float]:
        """Coulomb friction at the twist ``(vx, vy, w)`` (m/s, rad/s) per unit ``mu m g``:
        ``[f_x, f_y, m_z]``, the force (1) and its moment about the centre of mass (m).

        :meth:`coulomb` is this, or its compiled twin (``fk_support_coulomb``), which does
        the same IEEE operations: elementwise, then every sum in index order (a cumulative
        sum; numpy's ``sum`` and ``@`` add in an order of their own)."""
        rx, ry = self._rx, self._ry
        ux = vx - w * ry  # u_k = v + w x r_k
        uy = vy + w * rx
        n = np.sqrt(ux * ux + uy * uy)
        n += TINY
        q = self._neg_shares / n
        t = self._terms
        np.multiply(ux, q, out=t[0])
        np.multiply(uy, q, out=t[1])
        np.subtract(rx * t[1], ry * t[0], out=t[2])  # the moment r_k x f_k
        return np.cumsum(t, axis=1)[:, -1].tolist()

    def dissipation(self, vx: float, vy: float, w: float) -> float:
        """``sum p_k |u_k|`` (m/s) at the twist: the Coulomb friction's power is minus that,
        times ``mu m g``. Elementwise, then summed in index order (as ``fk_support_dissipation``
        in C: the same bits)."""
        rx, ry = self._rx, self._ry
        ux = vx - w * ry
        uy = vy + w * rx
        t = self.shares * np.sqrt(ux * ux + uy * uy)
        return float(np.cumsum(t)[-1])

    def coulomb_hessian(self, vx: float, vy: float, w: float) -> tuple[float, ...]:
        """The Hessian of the dissipation ``sum p_k |u_k|`` at the twist ``(vx, vy, w)``: how
        the Coulomb wrench (per unit ``mu m g``) changes with the twist, sign reversed. Its
        upper triangle ``(h00, h01, h02, h11, h12, h22)`` (1/(m/s), 1, m): per point
        ``p_k / |u_k| B_k^T (I - a a^T) B_k`` (``a = u_k / |u_k|``, ``B_k = [[1, 0, -y_k],
        [0, 1, x_k]]``), elementwise, then summed in index order (as ``fk_support_hessian``)."""
        rx, ry = self._rx, self._ry
        ux = vx - w * ry
        uy = vy + w * rx
        n = np.sqrt(ux * ux + uy * uy)
        n += TINY
        q = self.shares / n
        ax, ay = ux / n, uy / n
        t = self._hterms
        pxx, pxy, pyy = t[0], t[1], t[3]
        np.multiply(q, 1.0 - ax * ax, out=pxx)
        np.multiply(-q * ax, ay, out=pxy)
        np.multiply(q, 1.0 - ay * ay, out=pyy)
        np.subtract(pxy * rx, pxx * ry, out=t[2])
        np.subtract(pyy * rx, pxy * ry, out=t[4])
        np.add(pxx * self._ryry - (2.0 * pxy) * self._rxry, pyy * self._rxrx, out=t[5])
        h00, h01, h02, h11, h12, h22 = np.cumsum(t, axis=1)[:, -1].tolist()
        return h00, h01, h02, h11, h12, h22

    def spin_arm(self) -> float:
        """The moment (m, per unit ``mu m g``) of a pure spin about the centre of mass:
        ``sum p_k |r_k|``."""
        return math.fsum(a * math.hypot(x, y) for a, x, y in
                         zip(self.shares.tolist(), self.rel[:, 0].tolist(),
                             self.rel[:, 1].tolist()))

    # ------------------------------------------------------------------ the static limit
    def build_static_limit(self) -> None:
        """Build the inner polyhedron of the static limit now (a few tens of ms, else on the
        first :meth:`sticks`): a world that will step builds it with itself, not in a tick."""
        if self._hull is None:
            self._hull = self._inner_hull()
            if self._kernel is not None:
                self._kernel.set_hull(self._hull, self._scale)

    def sticks(self, fx: float, fy: float, tz: float) -> bool:
        """Whether the wrench ``(fx, fy, tz)`` per unit ``mu m g`` (1, 1, m) lies inside the
        inner polyhedron of the static limit (so certainly inside the limit; a wrench near its
        boundary may be inside the limit but not this polyhedron). Every facet's
        ``(n0 fx + n1 fy) + n2 tz / R`` against its offset, as ``fk_support_sticks``."""
        if self._hull is None:
            self.build_static_limit()
        assert self._hull is not None
        normals, offsets = self._hull
        t = tz / self._scale
        s = normals[:, 0] * fx + normals[:, 1] * fy + normals[:, 2] * t
        return bool((s <= offsets).all())

    def _inner_hull(self) -> tuple[np.ndarray, np.ndarray]:
        """Facets ``normals @ x <= offsets`` of the convex hull of the Coulomb wrenches of
        pure translations and of rotations about centres spread over and around the support
        (torque scaled by the support's reach, so the hull is not flat), shrunk by 1e-9."""
        from scipy.spatial import ConvexHull

        R = max(self.reach, 1e-9)
        self._scale = R
        twists = []
        for a in np.linspace(0, 2 * np.pi, 32, endpoint=False):
            twists.append((math.cos(a), math.sin(a), 0.0))
        cx, cy = self.centroid
        for rho in (0.0, 0.1, 0.25, 0.4, 0.55, 0.7, 0.85, 1.0, 1.25, 1.6, 2.2, 3.5, 6.0, 15.0):
            for a in np.linspace(0, 2 * np.pi, 24 if rho > 0 else 1, endpoint=False):
                c = (cx + rho * R * math.cos(a), cy + rho * R * math.sin(a))
                for w in (1.0, -1.0):  # rotation about c: v = w x (0 - c)
                    twists.append((w * c[1] / R, -w * c[0] / R, w / R))
        pts = np.array([self.coulomb(*t) for t in twists])
        pts[:, 2] /= R
        hull = ConvexHull(pts)
        normals, offsets = hull.equations[:, :3], -hull.equations[:, 3]
        return np.ascontiguousarray(normals), np.ascontiguousarray(offsets - 1e-9)


class _SupportKernel:
    """:meth:`FloorSupport.coulomb` in C: the support's arrays as a ``fk_support``."""

    def __init__(self, support: FloorSupport) -> None:
        ffi, lib = kernel._lib()
        self._ffi, self._lib = ffi, lib
        self._keep: tuple[np.ndarray, ...] = (support._rx, support._ry, support._neg_shares,
                                              support.shares)
        self.ptr = ffi.new("fk_support *")
        self.ptr.k = len(support._rx)
        self.ptr.rx, self.ptr.ry, self.ptr.negp, self.ptr.p = (
            ffi.cast("double *", a.ctypes.data) for a in self._keep)
        self.ptr.nf = 0  # the polyhedron: built on the first stop check (set_hull)
        self._out = ffi.new("double[3]")
        values = cast("Callable[[], list[float]]",
                      memoryview(ffi.buffer(self._out)).cast("d").tolist)
        ptr, out, law = self.ptr, self._out, lib.fk_support_coulomb

        def coulomb(vx: float, vy: float, w: float) -> list[float]:
            law(ptr, vx, vy, w, out)
            return values()

        coulomb.__doc__ = FloorSupport._coulomb_python.__doc__
        self.coulomb = coulomb

    def set_hull(self, hull: tuple[np.ndarray, np.ndarray], scale: float) -> None:
        """Hand the support's inner polyhedron (:meth:`FloorSupport.sticks`) to the C."""
        normals, offsets = hull
        self._hull = (np.ascontiguousarray(normals, float), np.ascontiguousarray(offsets, float))
        self.ptr.normals, self.ptr.offsets = (self._ffi.cast("double *", a.ctypes.data)
                                              for a in self._hull)
        self.ptr.scale = scale
        self.ptr.nf = len(offsets)

    def dissipation(self, vx: float, vy: float, w: float) -> float:
        """:meth:`FloorSupport.dissipation` in C (``fk_support_dissipation``)."""
        return float(self._lib.fk_support_dissipation(self.ptr, vx, vy, w))

    def coulomb_hessian(self, vx: float, vy: float, w: float) -> tuple[float, ...]:
        """:meth:`FloorSupport.coulomb_hessian` in C (``fk_support_hessian``)."""
        out = self._ffi.new("double[6]")
        self._lib.fk_support_hessian(self.ptr, vx, vy, w, out)
        return tuple(out)

    def sticks(self, fx: float, fy: float, tz: float) -> bool:
        """:meth:`FloorSupport.sticks` in C (``fk_support_sticks``), once the polyhedron is
        built."""
        if self.ptr.nf == 0:
            raise RuntimeError("the support's polyhedron is not built yet")
        return bool(self._lib.fk_support_sticks(self.ptr, fx, fy, tz))


def solve_spd3_c(h: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """:func:`solve_spd3` in C (``fk_solve_spd3``; the compiled kernel must be available)."""
    ffi, lib = kernel._lib()
    x = ffi.new("double[3]")
    lib.fk_solve_spd3(ffi.new("double[6]", list(h)), ffi.new("double[3]", list(b)), x)
    return x[0], x[1], x[2]
