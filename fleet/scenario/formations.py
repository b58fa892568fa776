"""Formations: where a group of robots written once in a scenario holds the payload.

A formation kind is a frozen dataclass registered in :data:`FORMATIONS` (its fields are its
scenario keys, see :mod:`robot.spec`) whose :meth:`Formation.anchors` gives one anchor per
member, in the payload frame (m), from the payload's shape. The loader expands a formation
into plain robots, each with its anchor and ``slot: auto`` (unless the group gives slots), so a
resolved scenario has no formation in it.

- ``ring``: ``count`` anchors at evenly spaced polar angles about ``center``, on a circle of
  ``radius``, or (no radius) ``offset`` inward from the payload's outline along each ray.
- ``along``: ``count`` anchors along a segment (``from``-``to``, or the payload's chord along
  ``axis`` through ``center``, ``offset`` inward from the outline at each end), evenly from end
  to end or at the fractions ``at``.
- ``corners``: one anchor per vertex of the payload's polygon, moved inward along the corner's
  bisector until it is ``offset`` from both edges.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from payload.shape import Shape
from robot.registry import Registry
from robot.spec import SpecError, param

__all__ = ["FORMATIONS", "Formation", "Ring", "Along", "Corners"]

Vec = tuple[float, float]

FORMATIONS: Registry[type[Formation]] = Registry("formation")


class Formation:
    """Anchors of a group of robots on a payload."""

    kind: str  # set by the registry

    def anchors(self, shape: Shape) -> list[Vec]:
        """One anchor [x, y] (m, payload frame) per member, in member order."""
        raise NotImplementedError


def _ray_exit(outline: Sequence[Vec], origin: Vec, u: Vec) -> float | None:
    """The largest ``s >= 0`` at which ``origin + s u`` crosses the polygon ``outline``
    (None if the ray misses it)."""
    best: float | None = None
    n = len(outline)
    for i in range(n):
        (ax, ay), (bx, by) = outline[i], outline[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        den = u[0] * ey - u[1] * ex
        if den == 0.0:
            continue
        wx, wy = ax - origin[0], ay - origin[1]
        s = (wx * ey - wy * ex) / den
        t = (wx * u[1] - wy * u[0]) / den
        if s >= 0.0 and -1e-12 <= t <= 1.0 + 1e-12 and (best is None or s > best):
            best = s
    return best


def _on_outline(shape: Shape, origin: Vec, angle: float) -> float:
    """Distance (m) from ``origin`` to the payload's outline along the ray at ``angle``."""
    if shape.round:  # a round outline: exact, not its polygon
        ox, oy = origin
        r = shape.mean_radius()
        c, s = math.cos(angle), math.sin(angle)
        b = ox * c + oy * s
        disc = b * b - (ox * ox + oy * oy - r * r)
        if disc < 0:
            raise SpecError("center", "lies outside the payload's outline")
        return -b + math.sqrt(disc)
    s_exit = _ray_exit(shape.outline(), origin, (math.cos(angle), math.sin(angle)))
    if s_exit is None:
        raise SpecError("center", "lies outside the payload's outline")
    return s_exit


@FORMATIONS.register("ring")
@dataclass(frozen=True)
class Ring(Formation):
    """``count`` anchors at evenly spaced polar angles about ``center``: on a circle of
    ``radius``, or ``offset`` inward from the outline."""

    count: int = param(required=True, ge=1, doc="Number of robots.")
    radius: float | None = param(None, gt=0, doc="Circle of the anchors (m); null: on the "
                                 "payload's outline, offset inward.")
    offset: float = param(0.05, ge=0, doc="Without radius: distance (m) of each anchor inside "
                          "the outline, along its ray from the centre.")
    center: Vec = param((0.0, 0.0), doc="Centre [x, y] (m, payload frame).")
    start: float = param(0.0, doc="Polar angle (rad, payload frame) of the first anchor; the "
                         "others follow counter-clockwise.")

    def anchors(self, shape: Shape) -> list[Vec]:
        out = []
        cx, cy = self.center
        for k in range(self.count):
            a = self.start + 2.0 * math.pi * k / self.count
            if self.radius is not None:
                r = self.radius
            else:
                r = _on_outline(shape, self.center, a) - self.offset
                if r <= 0:
                    raise SpecError("offset", f"{self.offset:g} m inward from the outline "
                                    "is past the centre")
            out.append((cx + r * math.cos(a), cy + r * math.sin(a)))
        return out


@FORMATIONS.register("along")
@dataclass(frozen=True)
class Along(Formation):
    """``count`` anchors along a segment, evenly from end to end (one: at its middle) or at
    the fractions ``at``."""

    count: int | None = param(None, ge=1, doc="Number of robots (null: one per fraction of "
                              "at).")
    start: Vec | None = param(None, key="from", doc="One end [x, y] (m, payload frame); "
                              "null: the chord of the outline along axis.")
    end: Vec | None = param(None, key="to", doc="The other end [x, y] (m, payload frame).")
    axis: float = param(0.0, doc="Without from/to: direction (rad, payload frame) of the "
                        "chord through center.")
    center: Vec = param((0.0, 0.0), doc="Without from/to: a point (m) of the chord.")
    offset: float = param(0.05, ge=0, doc="Without from/to: distance (m) of the chord's ends "
                          "inside the outline.")
    at: tuple[float, ...] | None = param(None, ge=0, le=1,
                                         doc="Fractions (0 at from, 1 at to) of the anchors; "
                                         "null: evenly spaced.")

    def __post_init__(self) -> None:
        if (self.start is None) != (self.end is None):
            raise SpecError("to" if self.end is None else "from",
                            "give both from and to, or neither (the chord along axis)")
        if self.at is not None and not self.at:
            raise SpecError("at", "give at least one fraction")
        if self.at is None and self.count is None:
            raise SpecError("count", "required without at")
        if self.at is not None and self.count is not None and self.count != len(self.at):
            raise SpecError("count", f"{self.count} robots but {len(self.at)} fractions in at")

    def segment(self, shape: Shape) -> tuple[Vec, Vec]:
        """The segment's ends (m, payload frame)."""
        if self.start is not None and self.end is not None:
            return tuple(self.start), tuple(self.end)  # type: ignore[return-value]
        c, s = math.cos(self.axis), math.sin(self.axis)
        fwd = _on_outline(shape, self.center, self.axis) - self.offset
        back = _on_outline(shape, self.center, self.axis + math.pi) - self.offset
        if fwd + back <= 0:
            raise SpecError("offset", f"{self.offset:g} m from each end leaves no chord")
        cx, cy = self.center
        return (cx - back * c, cy - back * s), (cx + fwd * c, cy + fwd * s)

    def anchors(self, shape: Shape) -> list[Vec]:
        (ax, ay), (bx, by) = self.segment(shape)
        if self.at is not None:
            fractions = list(self.at)
        else:
            n = self.count or 1
            fractions = [0.5] if n == 1 else [k / (n - 1) for k in range(n)]
        return [(ax + f * (bx - ax), ay + f * (by - ay)) for f in fractions]


@FORMATIONS.register("corners")
@dataclass(frozen=True)
class Corners(Formation):
    """One anchor per vertex of the payload's polygon, in its order, ``offset`` from both
    edges of the corner."""

    offset: float = param(0.05, ge=0, doc="Distance (m) of each anchor from both edges of "
                          "its corner.")

    def anchors(self, shape: Shape) -> list[Vec]:
        v = shape.vertices()
        if not v:
            raise SpecError((), f"a {shape.kind} payload has no corners; use a ring")
        n = len(v)
        area2 = sum(v[i][0] * v[(i + 1) % n][1] - v[(i + 1) % n][0] * v[i][1] for i in range(n))
        sense = 1.0 if area2 > 0 else -1.0  # inward normals are to the left of a CCW edge
        out = []
        for i in range(n):
            p, q, r = v[i - 1], v[i], v[(i + 1) % n]
            n1 = _unit_left(p, q, sense)
            n2 = _unit_left(q, r, sense)
            k = self.offset / (1.0 + n1[0] * n2[0] + n1[1] * n2[1])
            out.append((q[0] + k * (n1[0] + n2[0]), q[1] + k * (n1[1] + n2[1])))
        return out


def _unit_left(a: Vec, b: Vec, sense: float) -> Vec:
    dx, dy = b[0] - a[0], b[1] - a[1]
    L = math.hypot(dx, dy)
    return (-sense * dy / L, sense * dx / L)
