"""Collisions of the robots' base footprints with each other and with the static obstacles.

Checked every ``every`` control ticks (footprints move little in between, and the exact
polygon tests cost far more than a tick of physics); a new contact is a ``collision`` event,
its end a ``collision_end``, each with the names ``a`` and ``b`` of the pair. Bounding boxes
screen the pairs: the exact tests run only where the boxes come within 1 nm.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from payload.geometry import convex_overlap, shape_overlap
from payload.world import Obstacle

__all__ = ["Collisions", "NoCollisions"]

Vec = tuple[float, float]
Box = tuple[float, float, float, float]


def _bounding_box(points, pad: float = 0.0) -> Box:
    """``(x_min, y_min, x_max, y_max)`` of ``points`` (m), grown by ``pad``."""
    xs = [p[0] for p in points]
    ys = [p[1] for p in points]
    return (min(xs) - pad, min(ys) - pad, max(xs) + pad, max(ys) + pad)


def _boxes_meet(a: Box, b: Box, margin: float = 1e-9) -> bool:
    """Whether two bounding boxes come within ``margin`` (m) of each other: if not, the shapes
    in them cannot touch, whatever the rounding of the exact test."""
    return not (a[2] < b[0] - margin or b[2] < a[0] - margin
                or a[3] < b[1] - margin or b[3] < a[1] - margin)


class NoCollisions:
    """No collision checks (robots on their own tasks)."""

    def update(self, tick: int, qs: Sequence[Sequence[float]]) -> None:
        pass

    def pop_events(self) -> list[tuple[str, dict[str, Any]]]:
        return []

    def snapshot(self) -> None:
        return None

    def restore(self, state: None) -> None:
        pass


class Collisions:
    """Robots ``names`` with footprints ``footprints[i](q) -> vertices`` (convex, m, world
    frame) among ``obstacles``, checked at every tick that is a multiple of ``every``."""

    def __init__(self, names: Sequence[str], footprints: Sequence[Callable[[Any], list[Vec]]],
                 obstacles: Sequence[Obstacle], every: int = 10) -> None:
        self.names = list(names)
        self.footprints = list(footprints)
        self.obstacles = list(obstacles)
        self.every = every
        self._obstacle_boxes = [_bounding_box(ob.vertices, ob.radius) for ob in self.obstacles]
        self._now: frozenset[tuple[str, str]] = frozenset()
        self._events: list[tuple[str, dict[str, Any]]] = []

    def update(self, tick: int, qs: Sequence[Sequence[float]]) -> None:
        """At a checked ``tick``, the contacts of the robots at ``qs`` (robot order)."""
        if tick % self.every == 0:
            self.check(qs)

    def check(self, qs: Sequence[Sequence[float]]) -> None:
        """The contacts now; their changes become events (:meth:`pop_events`)."""
        feet = [fp(q) for fp, q in zip(self.footprints, qs)]
        boxes = [_bounding_box(f) for f in feet]
        now: set[tuple[str, str]] = set()
        names = self.names
        for i, a in enumerate(names):
            box = boxes[i]
            for j in range(i + 1, len(names)):
                if _boxes_meet(box, boxes[j]) and convex_overlap(feet[i], feet[j]):
                    now.add((a, names[j]))
            for ob, ob_box in zip(self.obstacles, self._obstacle_boxes):
                if _boxes_meet(box, ob_box) and shape_overlap(feet[i], ob.vertices, ob.radius,
                                                              ob.segment):
                    now.add((a, ob.name))
        # a new check replaces the events not yet popped, as the world has always done
        self._events = ([("collision", {"a": a, "b": b}) for a, b in sorted(now - self._now)]
                        + [("collision_end", {"a": a, "b": b})
                           for a, b in sorted(self._now - now)])
        self._now = frozenset(now)

    def pop_events(self) -> list[tuple[str, dict[str, Any]]]:
        """The collision events since the last call."""
        out, self._events = self._events, []
        return out

    def snapshot(self) -> tuple[frozenset[tuple[str, str]], tuple]:
        return self._now, tuple(self._events)

    def restore(self, state: tuple[frozenset[tuple[str, str]], tuple]) -> None:
        self._now, events = state
        self._events = list(events)
