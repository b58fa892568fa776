"""Floor friction of the payload: Coulomb (and viscous) friction integrated over its support,
applied once per physics step as a bounded impulse (see :mod:`payload.world` for its place in
the coupling scheme).

The law is :class:`robot.floor.FloorSupport`'s: every patch of the support slides with its own
velocity ``v + w x r``, so sliding and spinning are coupled. The support is a uniform pressure
over the shape (a midpoint rule of :data:`payload.shape.QUADRATURE_POINTS` cells,
:meth:`payload.shape.Shape.quadrature`) or given feet with their shares of the weight.

One step ``h`` of the dry friction is the implicit (backward Euler) step of the twist ``V`` of
the centre of mass: the new twist ``X`` minimises ``1/2 |X - V|_M^2 + h D(X)`` (``M = diag(m, m,
I)``, ``D`` the dissipation). Its impulse is the momentum ``M V`` projected on ``h L`` (``L`` the
static limit) in the kinetic-energy metric, so it can stop the payload (``X = 0`` exactly when
``M V / h`` lies in ``L``: a payload at rest sticks until the wrench on it leaves ``L``), never
reverse it and never add energy. It is computed three ways, the cheapest that applies:

- while the friction changes the twist by less than :data:`EXPLICIT` of itself in the step
  (the payload slides: the usual case), the wrench at ``V`` (one evaluation of the law; it
  differs from the implicit step by ``O(h^2)``, and in pure sliding not at all);
- else, if ``M V / h`` lies in the inner polyhedron of ``L`` (:meth:`FloorSupport.sticks`), it
  stops;
- else Newton's method on the convex objective, from the explicit step, with a backtracking
  line search (a result below ``1e-9`` of ``V`` is a stop).

The viscous part ``-c A X`` is linear and integrated implicitly first (``(M + h c A) X = M V``).

All three run in C where the support's law is compiled (``fk_floor_step``); the Python here is
the reference, in Python floats and in a fixed order (every sum over the support in index
order, the 3 x 3 solve :func:`robot.floor.solve_spd3`), which the C repeats operation by
operation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from payload.shape import Shape
from robot import kernel
from robot.floor import FloorSupport, SupportError, contact_shares, solve_spd3
from robot.spec import SpecError, param

__all__ = ["EXPLICIT", "Friction", "FloorFriction"]

Vec = tuple[float, float]
EXPLICIT = 0.05
"""Largest relative change of the twist (kinetic-energy norm) in a step for which the friction
is taken at the step's start (else the implicit step is solved)."""


@dataclass(frozen=True)
class Friction:
    """Floor friction on the payload: Coulomb coefficient ``mu``, viscous coefficient
    ``viscous`` (N s/m), over its footprint or over the given ``supports`` (feet) ``[x, y]`` or
    ``[x, y, share]`` (payload frame, m; shares of the weight, normalised to sum 1). The
    pressure is the rigid floor's: linear over the contact and with its resultant through the
    centre of mass (:func:`robot.floor.contact_shares`; uniform when the centre of mass is the
    centroid); feet without shares get theirs from the same law, and given shares must put the
    resultant at the centre of mass."""

    mu: float = param(0.0, ge=0, doc="Coulomb coefficient (1).")
    viscous: float = param(0.0, ge=0, doc="Viscous coefficient (N s/m), per unit of weight "
                           "share at each point of the support.")
    supports: tuple[tuple[float, ...], ...] = param(
        (), doc="Support points (feet) [x, y] or [x, y, share] (m, m, 1) in the payload frame: "
        "without shares they carry the weight as a rigid floor does (linear pressure through "
        "the centre of mass), with shares those (normalised to sum 1; their resultant must be "
        "the centre of mass); []: the whole footprint, the same law.")
    g: float = param(9.81, gt=0, doc="Gravity (m/s^2) pressing it on the floor.")

    def __post_init__(self) -> None:
        sizes = {len(s) for s in self.supports}
        if sizes - {2, 3}:
            raise SpecError("supports", "each support is [x, y] or [x, y, share]")
        if len(sizes) > 1:
            raise SpecError("supports", "give a share for every support or for none")
        shares = [s[2] for s in self.supports if len(s) == 3]
        if any(s < 0 for s in shares):
            raise SpecError("supports", "every share must be >= 0")
        if shares and sum(shares) <= 0:
            raise SpecError("supports", "the shares must not all be zero")

    @property
    def active(self) -> bool:
        return self.mu > 0.0 or self.viscous > 0.0

    def support(self, shape: Shape, com: Vec, compiled: bool | None = None) -> FloorSupport:
        """The support on the floor of a payload of ``shape`` with its centre of mass at
        ``com`` (payload frame, m); ``compiled`` as :class:`FloorSupport`'s.
        :class:`robot.floor.SupportError` for a centre of mass the support cannot carry, or
        given shares whose resultant is elsewhere."""
        pts, shares = self.shares(shape, com)
        return FloorSupport(pts, shares, com, compiled)

    def shares(self, shape: Shape, com: Vec) -> tuple[tuple[Vec, ...], tuple[float, ...]]:
        """The support's points (payload frame, m) and their shares of the weight for the
        centre of mass ``com`` (see the class)."""
        if self.supports and len(self.supports[0]) == 3:
            pts = tuple((float(s[0]), float(s[1])) for s in self.supports)
            given = tuple(float(s[2]) for s in self.supports)
            total = math.fsum(given)
            rx = math.fsum(p * x for p, (x, _) in zip(given, pts)) / total
            ry = math.fsum(p * y for p, (_, y) in zip(given, pts)) / total
            if math.hypot(rx - com[0], ry - com[1]) > 1e-6:
                raise SupportError(
                    f"the supports' shares put the weight at ({rx:.6g}, {ry:.6g}) m, but the "
                    f"centre of mass is at ({com[0]:.6g}, {com[1]:.6g}) m: a body resting on "
                    "its feet has its weight's resultant through its centre of mass; give "
                    "shares that put it there, or none ([x, y]) to have them follow from it")
            return pts, given
        if self.supports:
            pts = tuple((float(s[0]), float(s[1])) for s in self.supports)
            weights: tuple[float, ...] = (1.0,) * len(pts)
        else:
            pts, weights = shape.quadrature()
        return pts, contact_shares(pts, weights, com)


class FloorFriction:
    """The floor friction of one payload of ``mass`` (kg) and ``moment`` (kg m^2 about its
    centre of mass) on ``support``, stepped by :meth:`step` (or :meth:`apply`). Where the
    support's law is compiled (:class:`robot.floor.FloorSupport`), so is the whole step
    (``fk_floor_step``: explicit, stop check, Newton's method); the steps it declines (the
    first of a viscous step ``h`` or the first stop check, which build their matrices in
    Python, and results with a floating-point exception or not finite) are the Python's."""

    def __init__(self, friction: Friction, support: FloorSupport, mass: float,
                 moment: float) -> None:
        self.friction = friction
        self.support = support
        self.M = np.array((mass, mass, moment))
        self._m, self._I = float(mass), float(moment)
        self.weight = friction.mu * mass * friction.g  # mu m g (N)
        self._viscous: dict[float, tuple[float, ...]] = {}  # h -> (M + h c A)^-1 M, row-major
        self._kernel = _FloorKernel(self) if support._kernel is not None else None
        self.apply = self._kernel.apply if self._kernel is not None else self._apply_python

    def _apply_python(self, vx: float, vy: float, w: float, c: float, s: float, h: float
                      ) -> tuple[float, float, float, float, float, float]:
        """:meth:`step`, and the friction's force and torque over the step (N, N m): the
        momentum it took, ``M (X - V) / h``."""
        nx, ny, nw = self.step(vx, vy, w, c, s, h)
        m, I = self._m, self._I
        return nx, ny, nw, m * (nx - vx) / h, m * (ny - vy) / h, I * (nw - w) / h

    def viscous_step(self, h: float) -> tuple[float, ...]:
        """``(M + h c A)^-1 M`` (row-major, 9): the implicit step ``h`` of the viscous part."""
        K = self._viscous.get(h)
        if K is None:
            # column by column in Python floats (solve_spd3): LAPACK's solve adds in an order
            # of its CPU's kernels, and these numbers go into every step
            m = [float(x) for x in self.M]
            hc = h * self.friction.viscous
            A = self.support.A
            H = tuple(m[i] * (i == j) + hc * float(A[i][j])
                      for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)))
            cols = [solve_spd3(H, tuple(m[i] * (i == j) for i in range(3))) for j in range(3)]
            K = self._viscous[h] = tuple(cols[j][i] for i in range(3) for j in range(3))
        return K

    def step(self, vx: float, vy: float, w: float, c: float, s: float, h: float
             ) -> tuple[float, float, float]:
        """The twist of the centre of mass ``(vx, vy, w)`` (m/s world frame, rad/s) after
        ``h`` (s) of friction, the body at angle ``theta`` (``c, s = cos, sin theta``)."""
        bx, by = c * vx + s * vy, -s * vx + c * vy  # to the body frame
        fr = self.friction
        if fr.viscous > 0.0:  # K X, each row summed left to right (as fk_floor_step)
            K = self.viscous_step(h)
            bx, by, w = (K[0] * bx + K[1] * by + K[2] * w, K[3] * bx + K[4] * by + K[5] * w,
                         K[6] * bx + K[7] * by + K[8] * w)
        if fr.mu > 0.0 and (bx != 0.0 or by != 0.0 or w != 0.0):
            bx, by, w = self._coulomb(bx, by, w, h)
        return c * bx - s * by, s * bx + c * by, w

    def _coulomb(self, vx: float, vy: float, w: float, h: float) -> tuple[float, float, float]:
        m, I = self._m, self._I
        sup, k = self.support, h * self.weight
        fx, fy, tz = sup.coulomb(vx, vy, w)
        dx, dy, dw = k * fx / m, k * fy / m, k * tz / I
        e = m * (vx * vx + vy * vy) + I * w * w
        if m * (dx * dx + dy * dy) + I * dw * dw <= EXPLICIT * EXPLICIT * e:
            return vx + dx, vy + dy, w + dw
        if sup.sticks(m * vx / k, m * vy / k, I * w / k):
            return 0.0, 0.0, 0.0
        return self._implicit((vx, vy, w), (vx + dx, vy + dy, w + dw), k)

    def _norm2(self, a: float, b: float, c: float) -> float:
        """``|(a, b, c)|_M^2``, summed left to right."""
        m = self._m
        return (m * (a * a) + m * (b * b)) + self._I * (c * c)

    def _implicit(self, V: tuple[float, float, float], X: tuple[float, float, float],
                  k: float) -> tuple[float, float, float]:
        """Newton on ``f(X) = 1/2 |X - V|_M^2 + k sum p_i |u_i(X)|`` (convex), from ``X``, in
        Python floats in a fixed order (``fk_floor_implicit`` in C does the same
        operations; the support's sums are in index order, the 3 x 3 solve is
        :func:`robot.floor.solve_spd3`)."""
        m, I, sup, norm2 = self._m, self._I, self.support, self._norm2
        v0, v1, v2 = V
        x0, x1, x2 = X
        scale = math.sqrt(norm2(v0, v1, v2))

        def f(a: float, b: float, c: float) -> float:
            return 0.5 * norm2(a - v0, b - v1, c - v2) + k * sup.dissipation(a, b, c)

        if (m * (x0 * v0) + m * (x1 * v1)) + I * (x2 * v2) <= 0.0:
            x0, x1, x2 = 0.5 * v0, 0.5 * v1, 0.5 * v2  # the explicit step reversed it
        fX = f(x0, x1, x2)
        for _ in range(60):
            c0, c1, c2 = sup.coulomb(x0, x1, x2)
            g = (m * (x0 - v0) - k * c0, m * (x1 - v1) - k * c1, I * (x2 - v2) - k * c2)
            h00, h01, h02, h11, h12, h22 = sup.coulomb_hessian(x0, x1, x2)
            s0, s1, s2 = solve_spd3((m + k * h00, k * h01, k * h02, m + k * h11, k * h12,
                                     I + k * h22), g)
            s0, s1, s2 = -s0, -s1, -s2
            slope = (g[0] * s0 + g[1] * s1) + g[2] * s2
            t = 1.0
            while True:
                y0, y1, y2 = x0 + t * s0, x1 + t * s1, x2 + t * s2
                fY = f(y0, y1, y2)
                if fY <= fX + 1e-4 * t * slope or t < 1e-12:
                    break
                t *= 0.5
            moved = math.sqrt(norm2(y0 - x0, y1 - x1, y2 - x2))
            x0, x1, x2, fX = y0, y1, y2, fY
            if math.sqrt(norm2(x0, x1, x2)) <= 1e-9 * scale:
                return 0.0, 0.0, 0.0
            if moved <= 1e-14 * scale:
                break
        if fX >= 0.5 * scale * scale:  # no better than stopping (f(0) = |V|^2 / 2)
            return 0.0, 0.0, 0.0
        return x0, x1, x2


class _FloorKernel:
    """:meth:`FloorFriction.apply` in C (``fk_floor_step``), the Python's where the C
    declines the step."""

    def __init__(self, floor: FloorFriction) -> None:
        ffi, lib = kernel._lib()
        self.floor = floor
        p = self.ptr = ffi.new("fk_floor *")
        p.support = floor.support._kernel.ptr  # type: ignore[union-attr]
        self._support = floor.support  # keeps the support's struct and arrays alive
        p.m, p.I, p.weight = floor._m, floor._I, floor.weight
        p.has_viscous = int(floor.friction.viscous > 0.0)
        p.h_K = float("nan")  # no step yet: the first one sets K (in Python)
        p.explicit2 = EXPLICIT * EXPLICIT
        self._out = ffi.new("double[6]")
        self._values = memoryview(ffi.buffer(self._out)).cast("d").tolist
        self._step = lib.fk_floor_step

    def apply(self, vx: float, vy: float, w: float, c: float, s: float, h: float
              ) -> tuple[float, float, float, float, float, float]:
        if self._step(self.ptr, vx, vy, w, c, s, h, self._out):
            floor = self.floor
            if floor.friction.viscous > 0.0 and h != self.ptr.h_K:
                self.ptr.K = list(floor.viscous_step(h))
                self.ptr.h_K = h
            return floor._apply_python(vx, vy, w, c, s, h)
        nx, ny, nw, fx, fy, tz = self._values()
        return nx, ny, nw, fx, fy, tz
