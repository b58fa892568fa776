"""Static obstacles of the payload world: the payload collides with them (in pymunk) and the
robots' bases must not touch them (checked at the start and recorded as events while running).

Each kind is a frozen dataclass registered in :data:`OBSTACLES` (its fields are its scenario
keys, see :mod:`robot.spec`), in the world frame (m). Every kind answers the same questions:
its convex polygon (or segment) for the overlap tests, its outline for drawing, and its pymunk
shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk

from payload.geometry import shape_overlap
from payload.shape import convex_ccw
from robot.registry import Registry
from robot.spec import SpecError, param

__all__ = ["OBSTACLES", "Obstacle", "BoxObstacle", "PolygonObstacle", "SegmentObstacle"]

Vec = tuple[float, float]

OBSTACLES: Registry[type[Obstacle]] = Registry("obstacle kind")



def _name() -> str:
    return param(required=True, pattern=r"^[A-Za-z0-9_-]+$",
                 doc="Unique obstacle name.")


class Obstacle:
    """A static obstacle: a convex polygon (``vertices()``, m, world frame) or, when
    ``segment``, the segment ``vertices()[0]``-``vertices()[1]`` thickened by ``radius``."""

    kind: str  # set by the registry
    name: str
    radius: float = 0.0
    segment: bool = False

    @property
    def vertices(self) -> tuple[Vec, ...]:
        """The polygon's vertices (m, world frame), or a segment's two ends."""
        raise NotImplementedError

    def overlaps(self, polygon: tuple[Vec, ...] | list[Vec]) -> bool:
        """Whether the convex ``polygon`` (world frame, m) overlaps this obstacle."""
        return shape_overlap(polygon, self.vertices, self.radius, self.segment)

    def outline(self) -> tuple[Vec, ...]:
        """A polygon to draw (m, world frame): the polygon, or a segment's thickness as a
        rectangle (at least 1 cm wide, so that a thin wall shows)."""
        return self.vertices

    def bounding_box(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` (m), grown by the radius."""
        v = self.vertices
        r = self.radius
        return (min(p[0] for p in v) - r, min(p[1] for p in v) - r,
                max(p[0] for p in v) + r, max(p[1] for p in v) + r)

    def pymunk_shape(self, body: pymunk.Body) -> pymunk.Shape:
        return pymunk.Poly(body, self.vertices, radius=self.radius)


@OBSTACLES.register("box")
@dataclass(frozen=True)
class BoxObstacle(Obstacle):
    """A static rectangle: ``size`` [length, width] (m) at ``center``, turned by ``angle``."""

    name: str = _name()
    center: Vec = param(doc="Centre [x, y] (m).")
    size: tuple[float, float] = param(gt=0, doc="[length, width] (m).")
    angle: float = param(0.0, doc="Rotation (rad).")

    @property
    def vertices(self) -> tuple[Vec, ...]:
        a, b = self.size[0] / 2, self.size[1] / 2
        c, s = math.cos(self.angle), math.sin(self.angle)
        return tuple((self.center[0] + c * x - s * y, self.center[1] + s * x + c * y)
                     for x, y in ((-a, -b), (a, -b), (a, b), (-a, b)))


@OBSTACLES.register("polygon")
@dataclass(frozen=True)
class PolygonObstacle(Obstacle):
    """A static convex polygon, ``vertices`` in the world frame (m), counter-clockwise."""

    name: str = _name()
    points: tuple[Vec, ...] = param(min_length=3, key="vertices", doc="Vertices [x, y] (m).")

    def __post_init__(self) -> None:
        if not convex_ccw(self.points):
            raise SpecError("vertices", "must be a convex polygon listed counter-clockwise")

    @property
    def vertices(self) -> tuple[Vec, ...]:
        return tuple(self.points)


@OBSTACLES.register("segment")
@dataclass(frozen=True)
class SegmentObstacle(Obstacle):
    """A static segment from ``a`` to ``b`` (m) of half-thickness ``radius`` (m): a thin wall."""

    name: str = _name()
    a: Vec = param(doc="One end [x, y] (m).")
    b: Vec = param(doc="The other end [x, y] (m).")
    radius: float = param(0.05, ge=0, doc="Half-thickness (m).")

    segment = True

    @property
    def vertices(self) -> tuple[Vec, ...]:
        return (tuple(self.a), tuple(self.b))  # type: ignore[return-value]

    def outline(self) -> tuple[Vec, ...]:
        (ax, ay), (bx, by) = self.a, self.b
        length = max(math.hypot(bx - ax, by - ay), 1e-12)
        ux, uy = (bx - ax) / length, (by - ay) / length
        h = max(self.radius, 0.01)
        nx, ny = -uy * h, ux * h
        return ((ax - nx, ay - ny), (bx - nx, by - ny), (bx + nx, by + ny), (ax + nx, ay + ny))

    def pymunk_shape(self, body: pymunk.Body) -> pymunk.Shape:
        return pymunk.Segment(body, self.a, self.b, self.radius)
