"""Payload shapes: one type that the payload world, the assembly checks, the view and the report
all ask for vertices, mass properties and outlines.

Each kind is a frozen dataclass registered in :data:`SHAPES` (its fields are its scenario keys,
see :mod:`robot.spec`). Coordinates are in the payload's own frame (m); the payload frame's
origin is the pose a plan moves, the centre of mass may be elsewhere.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import pymunk

from robot.registry import Registry
from robot.spec import SpecError, param

__all__ = ["SHAPES", "Shape", "Box", "Polygon", "Circle", "Compound", "OUTLINE_POINTS",
           "QUADRATURE_POINTS", "convex_ccw", "convex_hull", "polygon_area", "polygon_centroid",
           "triangle_cells"]

Vec = tuple[float, float]

SHAPES: Registry[type[Shape]] = Registry("payload shape")

OUTLINE_POINTS = 48
"""Vertices of the polygon that stands for a round outline (in the view, the report and the
start-up overlap checks)."""


QUADRATURE_POINTS = 128
"""About how many cells the quadrature of a uniform pressure over a shape has (the floor
friction's; :meth:`Shape.quadrature`)."""


def polygon_area(verts: Sequence[Vec]) -> float:
    """Signed area (m^2) of a simple polygon (positive counter-clockwise)."""
    n = len(verts)
    return 0.5 * sum(verts[i][0] * verts[(i + 1) % n][1] - verts[(i + 1) % n][0] * verts[i][1]
                     for i in range(n))


def convex_hull(points: Sequence[Vec]) -> tuple[Vec, ...]:
    """The convex hull of ``points``, counter-clockwise (monotone chain)."""
    pts = sorted(set((float(x), float(y)) for x, y in points))
    if len(pts) < 3:
        return tuple(pts)

    def half(seq: Sequence[Vec]) -> list[Vec]:
        out: list[Vec] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return tuple(lower[:-1] + upper[:-1])


def triangle_cells(a: Vec, b: Vec, c: Vec, n: int) -> tuple[list[Vec], float]:
    """The centroids of the ``n^2`` equal triangles that split triangle ``abc`` (each side in
    ``n``), and their common area (m^2)."""
    ax, ay = a
    ux, uy = (b[0] - ax) / n, (b[1] - ay) / n
    vx, vy = (c[0] - ax) / n, (c[1] - ay) / n
    pts: list[Vec] = []
    for i in range(n):
        for j in range(n - i):
            # the upward cell (i, j) and, but on the edge, the downward one beside it
            s, t = i + 1.0 / 3.0, j + 1.0 / 3.0
            pts.append((ax + s * ux + t * vx, ay + s * uy + t * vy))
            if i + j < n - 1:
                s, t = i + 2.0 / 3.0, j + 2.0 / 3.0
                pts.append((ax + s * ux + t * vx, ay + s * uy + t * vy))
    area = abs((b[0] - ax) * (c[1] - ay) - (b[1] - ay) * (c[0] - ax)) / 2 / (n * n)
    return pts, area


def polygon_centroid(verts: Sequence[Vec]) -> Vec:
    """Area centroid of a simple polygon (m); its frame origin if the area is zero."""
    a = cx = cy = 0.0
    n = len(verts)
    for i in range(n):
        x0, y0 = verts[i]
        x1, y1 = verts[(i + 1) % n]
        cr = x0 * y1 - x1 * y0
        a += cr
        cx += (x0 + x1) * cr
        cy += (y0 + y1) * cr
    a *= 0.5
    if a == 0:
        return (0.0, 0.0)
    return (cx / (6 * a), cy / (6 * a))


def convex_ccw(v: Sequence[Vec]) -> bool:
    """Whether ``v`` is a convex polygon listed counter-clockwise (every turn strictly left)."""
    n = len(v)
    return all((v[(i + 1) % n][0] - v[i][0]) * (v[(i + 2) % n][1] - v[(i + 1) % n][1])
               - (v[(i + 1) % n][1] - v[i][1]) * (v[(i + 2) % n][0] - v[(i + 1) % n][0]) > 0
               for i in range(n))


class Shape:
    """A payload outline in its own frame (m)."""

    kind: str  # set by the registry

    def vertices(self) -> tuple[Vec, ...]:
        """The polygon's vertices, counter-clockwise; empty for a round shape."""
        return ()

    def outline(self) -> tuple[Vec, ...]:
        """A polygon of the outline: the vertices, or :data:`OUTLINE_POINTS` points on a round
        one."""
        return self.vertices()

    def pieces(self) -> tuple[tuple[Vec, ...], ...]:
        """The convex pieces of the shape (their outlines, counter-clockwise): one but for a
        compound."""
        return (self.outline(),)

    def outlines(self) -> tuple[tuple[Vec, ...], ...]:
        """What a view or a report draws: the outline of every piece (their union is the
        shape)."""
        return self.pieces()

    def area(self) -> float:
        """Area (m^2)."""
        return sum(polygon_area(p) for p in self.pieces())

    def centroid(self) -> Vec:
        """Area centroid (m): where a uniform body has its centre of mass."""
        cx = cy = a = 0.0
        for p in self.pieces():
            pa = polygon_area(p)
            px, py = polygon_centroid(p)
            cx, cy, a = cx + pa * px, cy + pa * py, a + pa
        return (cx / a, cy / a)

    def quadrature(self, n: int = QUADRATURE_POINTS) -> tuple[tuple[Vec, ...], tuple[float, ...]]:
        """Points and weights (m, m^2) of a midpoint rule of about ``n`` equal cells over the
        shape: each convex piece fanned into triangles, each triangle split into equal
        triangles of about ``area / n``; the points are the cells' centroids."""
        cell = self.area() / n
        pts: list[Vec] = []
        wts: list[float] = []
        for piece in self.pieces():
            a = piece[0]
            for b, c in zip(piece[1:-1], piece[2:]):
                tri = abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])) / 2
                k = max(1, round(math.sqrt(tri / cell)))
                cells, ca = triangle_cells(a, b, c, k)
                pts += cells
                wts += [ca] * len(cells)
        return tuple(pts), tuple(wts)

    def moment(self, mass: float) -> float:
        """Moment of inertia (kg m^2) of a uniform body of ``mass`` (kg) about its centroid."""
        raise NotImplementedError

    def mean_radius(self) -> float:
        """Mean distance (m) of the outline's vertices from the frame origin (a disc: its
        radius), the size a formation around a round shape goes by."""
        v = self.outline()
        return sum(math.hypot(*p) for p in v) / len(v)

    @property
    def round(self) -> bool:
        """Whether the outline is round (so that its turning shows only through a mark)."""
        return False

    def pymunk_shapes(self, body: pymunk.Body) -> list[pymunk.Shape]:
        """The collision shapes of this outline on ``body``."""
        return [pymunk.Poly(body, self.vertices())]


class _PolygonBase(Shape):
    def moment(self, mass: float) -> float:
        v = self.vertices()
        # moment_for_poly is about the frame origin; offset it so that it is about the centroid
        cx, cy = polygon_centroid(v)
        return pymunk.moment_for_poly(mass, v, offset=(-cx, -cy))


@SHAPES.register("box")
@dataclass(frozen=True)
class Box(_PolygonBase):
    """A rectangle ``size`` = [length, width] (m) centred on the payload frame's origin."""

    size: tuple[float, float] = param(gt=0, doc="[length, width] (m).")

    def vertices(self) -> tuple[Vec, ...]:
        a, b = self.size[0] / 2, self.size[1] / 2
        return ((-a, -b), (a, -b), (a, b), (-a, b))


@SHAPES.register("polygon")
@dataclass(frozen=True)
class Polygon(_PolygonBase):
    """A convex polygon, ``vertices`` in the payload frame (m), counter-clockwise."""

    points: tuple[Vec, ...] = param(min_length=3, key="vertices", doc="Vertices [x, y] (m).")

    def __post_init__(self) -> None:
        if not convex_ccw(self.points):
            if convex_ccw(tuple(reversed(self.points))):
                raise SpecError("vertices", "must be listed counter-clockwise: these are "
                                "clockwise (reverse them)")
            raise SpecError("vertices", "must be a convex polygon listed counter-clockwise; "
                            "for a non-convex outline (an L, a U) use kind: compound, its "
                            "convex pieces under pieces: [[[x, y], ...], ...]")

    def vertices(self) -> tuple[Vec, ...]:
        return tuple(self.points)


@SHAPES.register("circle")
@dataclass(frozen=True)
class Circle(Shape):
    """A disc of ``radius`` (m) centred on the payload frame's origin."""

    radius: float = param(gt=0, doc="Radius (m).")

    def outline(self) -> tuple[Vec, ...]:
        r, n = self.radius, OUTLINE_POINTS
        return tuple((r * math.cos(2 * math.pi * k / n), r * math.sin(2 * math.pi * k / n))
                     for k in range(n))

    def moment(self, mass: float) -> float:
        return pymunk.moment_for_circle(mass, 0.0, self.radius)

    def area(self) -> float:
        return math.pi * self.radius**2

    def centroid(self) -> Vec:
        return (0.0, 0.0)

    def quadrature(self, n: int = QUADRATURE_POINTS) -> tuple[tuple[Vec, ...], tuple[float, ...]]:
        """Equal-area polar cells: ``k`` rings of equal width, ring ``j`` cut into
        ``6 (2 j + 1)`` sectors (``6 k^2`` cells, about ``n``), each point at its cell's
        centroid; neighbouring rings staggered."""
        k = max(1, round(math.sqrt(n / 6)))
        R = self.radius
        pts: list[Vec] = []
        for j in range(k):
            r0, r1 = R * j / k, R * (j + 1) / k
            rc = 2.0 / 3.0 * (r1**3 - r0**3) / (r1**2 - r0**2)
            m = 6 * (2 * j + 1)
            half = math.sin(math.pi / m) / (math.pi / m)  # a sector's centroid is nearer in
            for i in range(m):
                a = 2 * math.pi * (i + 0.5 * (j % 2)) / m
                pts.append((rc * half * math.cos(a), rc * half * math.sin(a)))
        cell = self.area() / len(pts)
        return tuple(pts), (cell,) * len(pts)

    def mean_radius(self) -> float:
        return self.radius

    @property
    def round(self) -> bool:
        return True

    def pymunk_shapes(self, body: pymunk.Body) -> list[pymunk.Shape]:
        return [pymunk.Circle(body, self.radius)]


@SHAPES.register("compound")
@dataclass(frozen=True)
class Compound(Shape):
    """Several convex polygons on one body (a non-convex outline: an L, a U, a table top with
    legs): ``pieces`` in the payload frame (m), each counter-clockwise; they should not
    overlap (their areas add up in the mass properties and the floor pressure)."""

    parts: tuple[tuple[Vec, ...], ...] = param(min_length=1, key="pieces",
                                               doc="Convex pieces, each a list of vertices "
                                               "[x, y] (m), counter-clockwise.")

    def __post_init__(self) -> None:
        for i, p in enumerate(self.parts):
            if len(p) < 3 or not convex_ccw(p):
                raise SpecError(("pieces", i), "must be a convex polygon (3 or more vertices) "
                                "listed counter-clockwise")

    def pieces(self) -> tuple[tuple[Vec, ...], ...]:
        return tuple(tuple(p) for p in self.parts)

    def vertices(self) -> tuple[Vec, ...]:
        """The convex hull of the pieces (what a convex-only reader draws)."""
        return convex_hull([v for p in self.parts for v in p])

    def moment(self, mass: float) -> float:
        """By composition: each piece uniform, its share of ``mass`` by area, about the whole
        shape's centroid (parallel axes)."""
        total = self.area()
        cx, cy = self.centroid()
        out = 0.0
        for p in self.parts:
            mp = mass * polygon_area(p) / total
            px, py = polygon_centroid(p)
            out += (pymunk.moment_for_poly(mp, p, offset=(-px, -py))
                    + mp * ((px - cx) ** 2 + (py - cy) ** 2))
        return out

    def pymunk_shapes(self, body: pymunk.Body) -> list[pymunk.Shape]:
        return [pymunk.Poly(body, p) for p in self.parts]
