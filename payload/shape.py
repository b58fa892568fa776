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

__all__ = ["SHAPES", "Shape", "Box", "Polygon", "Circle", "OUTLINE_POINTS", "convex_ccw",
           "polygon_centroid"]

Vec = tuple[float, float]

SHAPES: Registry[type[Shape]] = Registry("payload shape")

OUTLINE_POINTS = 48
"""Vertices of the polygon that stands for a round outline (in the view, the report and the
start-up overlap checks)."""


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

    def moment(self, mass: float) -> float:
        """Moment of inertia (kg m^2) of a uniform body of ``mass`` (kg) about its centroid."""
        raise NotImplementedError

    def mean_radius(self) -> float:
        """Mean distance (m) of the outline from the frame origin."""
        v = self.vertices()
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
            raise SpecError("vertices", "must be a convex polygon listed counter-clockwise")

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

    def mean_radius(self) -> float:
        return self.radius

    @property
    def round(self) -> bool:
        return True

    def pymunk_shapes(self, body: pymunk.Body) -> list[pymunk.Shape]:
        return [pymunk.Circle(body, self.radius)]
