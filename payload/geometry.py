"""Planar overlap tests for footprints and obstacles (convex polygons and thick segments).

Plain Python on vertex lists (m, world frame); cheap enough for a few robots every few ticks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["convex_overlap", "segment_polygon_distance", "shape_overlap"]

Vec = tuple[float, float]


def _axes(P: Sequence[Vec]):
    n = len(P)
    for i in range(n):
        x0, y0 = P[i]
        x1, y1 = P[(i + 1) % n]
        yield (y0 - y1, x1 - x0)


def _project(P: Sequence[Vec], ax: Vec) -> tuple[float, float]:
    d = [p[0] * ax[0] + p[1] * ax[1] for p in P]
    return min(d), max(d)


def convex_overlap(P: Sequence[Vec], Q: Sequence[Vec]) -> bool:
    """Whether two convex polygons overlap with positive area (separating-axis test)."""
    for ax in (*_axes(P), *_axes(Q)):
        a0, a1 = _project(P, ax)
        b0, b1 = _project(Q, ax)
        if a1 <= b0 or b1 <= a0:
            return False
    return True


def _point_segment(p: Vec, a: Vec, b: Vec) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    L2 = dx * dx + dy * dy
    t = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / L2))
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)


def _segments_cross(a: Vec, b: Vec, c: Vec, d: Vec) -> bool:
    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    return (orient(a, b, c) * orient(a, b, d) < 0) and (orient(c, d, a) * orient(c, d, b) < 0)


def _inside(p: Vec, P: Sequence[Vec]) -> bool:
    n = len(P)
    sign = 0.0
    for i in range(n):
        c = ((P[(i + 1) % n][0] - P[i][0]) * (p[1] - P[i][1])
             - (P[(i + 1) % n][1] - P[i][1]) * (p[0] - P[i][0]))
        if c == 0:
            continue
        if sign == 0:
            sign = c
        elif (c > 0) != (sign > 0):
            return False
    return True


def segment_polygon_distance(a: Vec, b: Vec, P: Sequence[Vec]) -> float:
    """Distance (m) between segment ``ab`` and convex polygon ``P`` (0 if they touch)."""
    if _inside(a, P) or _inside(b, P):
        return 0.0
    n = len(P)
    best = math.inf
    for i in range(n):
        c, d = P[i], P[(i + 1) % n]
        if _segments_cross(a, b, c, d):
            return 0.0
        best = min(best, _point_segment(a, c, d), _point_segment(b, c, d),
                   _point_segment(c, a, b), _point_segment(d, a, b))
    return best


def shape_overlap(P: Sequence[Vec], vertices: Sequence[Vec], radius: float = 0.0,
                  segment: bool = False) -> bool:
    """Whether convex polygon ``P`` overlaps an obstacle: a polygon, or (``segment``) the
    segment ``vertices[0]-vertices[1]`` thickened by ``radius``."""
    if segment:
        return segment_polygon_distance(vertices[0], vertices[1], P) < radius or (
            radius == 0.0 and segment_polygon_distance(vertices[0], vertices[1], P) == 0.0)
    return convex_overlap(P, vertices)
