"""Automatic placement: the slot of a robot whose scenario says ``slot: auto``.

A robot's slot is its axle-midpoint pose in the payload frame. Given its anchor, the slot is
fixed up to one free angle once three things are stated (the robot's ``placement`` block):
the *reach*, the distance from the arm mount P_a to the anchor; the *heading* of the base (in
the payload frame; by default the direction the plan first moves the payload in); and so the
mount lies on the circle of radius ``reach`` about the anchor, at some *bearing* (the direction
from the anchor to the mount). The elbow sense (``initial.elbow``) changes only the arm's
angles, not the base.

:func:`place` searches the bearing: it keeps the base's footprint at least ``margin`` from the
payload's outline, from every base already placed and from every obstacle, and among the
bearings that do, takes the one whose smallest clearance is largest (the base as far from
everything as the reach allows). The search is a fixed grid refined twice around its best
point, so the same scenario gives the same slot bit for bit; the setup writes that slot into
the resolved scenario, which then reloads to the same setup without searching again.

Distances are between outlines (m, world frame at the plan's start pose): polygons that need
not be convex, or a segment obstacle thickened by its radius.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from payload.obstacles import Obstacle
from robot.footprint import Footprint
from robot.model import WMMParams
from robot.pose_path import PosePath
from robot.spec import param

__all__ = ["Placement", "PlacementError", "place", "plan_heading", "outline_distance"]

Vec = tuple[float, float]
Pose = tuple[float, float, float]

GRID = 180  # bearings of the first search (2 degrees apart)
REFINE = 24  # bearings of each refinement, across two cells of the grid before it
ROUNDS = 2  # refinements


@dataclass(frozen=True)
class Placement:
    """How ``slot: auto`` places a robot's base (used only when the slot is ``auto``)."""

    reach: float | None = param(None, gt=0, doc="Distance (m) from the arm mount P_a to the "
                                "anchor; null: the middle of the arm's reach annulus, "
                                "(|L1 - L2| + L1 + L2) / 2.")
    heading: float | None = param(None, doc="Base heading (rad) in the payload frame; null: "
                                  "the direction the plan first moves the payload in (its "
                                  "heading if it does not move).")
    margin: float = param(0.05, ge=0, doc="Least clearance (m) of the base's footprint from "
                          "the payload's outline, the other bases and the obstacles.")


class PlacementError(ValueError):
    """No slot meets the placement's constraints; ``key`` is the placement key to change
    (``"reach"``, or None for the slot itself)."""

    def __init__(self, message: str, key: str | None = None) -> None:
        self.key = key
        super().__init__(message)


# ------------------------------------------------------------------------------------- geometry
def _edges(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end points of the edges of closed polygons ``P`` (..., n, 2); a two-point
    "polygon" is a segment."""
    if P.shape[-2] == 2:
        return P[..., :1, :], P[..., 1:, :]
    return P, np.roll(P, -1, axis=-2)


def _point_segments(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (m) of points ``p`` (B, n, 2) to segments ``a``-``b`` (B, m, 2): (B, n, m)."""
    d = b - a
    # products added in one order (not einsum's, which its CPU's SIMD may change)
    L2 = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])[:, None, :]
    rel = p[:, :, None, :] - a[:, None, :, :]
    t = (rel[..., 0] * d[:, None, :, 0] + rel[..., 1] * d[:, None, :, 1]) / np.where(
        L2 > 0, L2, 1.0)
    t = np.clip(np.where(L2 > 0, t, 0.0), 0.0, 1.0)
    diff = rel - t[..., None] * d[:, None, :, :]
    return np.hypot(diff[..., 0], diff[..., 1])


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return ((a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1])
            - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0]))


def _crossing(a1: np.ndarray, b1: np.ndarray, a2: np.ndarray, b2: np.ndarray) -> np.ndarray:
    """Whether any segment ``a1``-``b1`` (B, n, 2) meets any ``a2``-``b2`` (B, m, 2): (B,)."""
    A1, B1 = a1[:, :, None, :], b1[:, :, None, :]
    A2, B2 = a2[:, None, :, :], b2[:, None, :, :]
    d1, d2 = _cross(A1, B1, A2), _cross(A1, B1, B2)
    d3, d4 = _cross(A2, B2, A1), _cross(A2, B2, B1)
    hit = (d1 * d2 <= 0) & (d3 * d4 <= 0) & ~((d1 == 0) & (d2 == 0) & (d3 == 0) & (d4 == 0))
    return np.asarray(hit.any(axis=(1, 2)))


def _inside(p: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Whether each point ``p`` (B, 2) is inside its polygon ``P`` (B, n, 2) (even-odd rule,
    any simple polygon): (B,)."""
    x, y = p[:, None, 0], p[:, None, 1]
    xi, yi = P[..., 0], P[..., 1]
    xj, yj = np.roll(xi, 1, axis=-1), np.roll(yi, 1, axis=-1)
    crosses = ((yi > y) != (yj > y)) & (
        x < (xj - xi) * (y - yi) / np.where(yj != yi, yj - yi, 1.0) + xi)
    return np.asarray(np.count_nonzero(crosses, axis=-1) % 2 == 1)


def _distances(P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """:func:`outline_distance` of each ``P[b]`` (B, n, 2) to ``Q`` (m, 2): (B,)."""
    Qb = np.broadcast_to(Q, (len(P), *Q.shape))
    a1, b1 = _edges(P)
    a2, b2 = _edges(Qb)
    near = np.minimum(_point_segments(P, a2, b2).min(axis=(1, 2)),
                      _point_segments(Qb, a1, b1).min(axis=(1, 2)))
    touch = _crossing(a1, b1, a2, b2)
    if Q.shape[0] > 2:
        touch |= _inside(P[:, 0], Qb)
    if P.shape[1] > 2:
        touch |= _inside(Qb[:, 0], P)
    return np.where(touch, 0.0, near)


def outline_distance(P: Sequence[Vec], Q: Sequence[Vec]) -> float:
    """Distance (m) between two outlines, each a simple polygon (any winding, convex or not)
    or, with two points, a segment; 0 where they touch or one holds the other."""
    return float(_distances(np.asarray([P], dtype=float), np.asarray(Q, dtype=float))[0])


def _nm(x: float) -> float:
    return round(x, 9) + 0.0  # + 0.0: no -0.0


def _on_body(pose: Pose, p: Sequence[float]) -> Vec:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return (pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1])


# ------------------------------------------------------------------------------------ heading
def plan_heading(plan: PosePath) -> float:
    """The direction (rad, payload frame) in which ``plan`` first moves the payload frame's
    origin; 0 (the payload's own heading) if it does not move. Read from the plan's velocity
    just after the start (every moving plan starts from rest)."""
    pose0 = plan.initial_pose()
    for t in (1e-6, 1e-4, 1e-2, 1.0):
        vx, vy, _ = plan.sample(t)[1]
        if math.hypot(vx, vy) > 1e-12:
            return math.atan2(vy, vx) - pose0[2]
    return 0.0


# ---------------------------------------------------------------------------------- placement
def place(placement: Placement, params: WMMParams, footprint: Footprint, anchor: Vec,
          heading: float, pose0: Pose, outline: Sequence[Vec],
          bases: Sequence[tuple[str, Sequence[Vec]]], obstacles: Sequence[Obstacle],
          world_heading: float | None = None) -> Pose:
    """The slot ``(x, y, heading)`` (m, m, rad; payload frame) of a base whose arm holds
    ``anchor`` (payload frame) at ``placement.reach`` with the base along ``heading``
    (payload frame), clear of the payload ``outline`` (payload frame), the named ``bases``'
    footprints and the ``obstacles`` (world frame, the payload at ``pose0``) by
    ``placement.margin``. ``world_heading``: the base's actual start heading, when the scenario
    fixes it (``initial.phi``), else ``pose0``'s heading plus ``heading``. Raises
    :class:`PlacementError` saying which constraint fails."""
    lo, hi = params.reach
    reach = placement.reach if placement.reach is not None else 0.5 * (lo + hi)
    if not lo < reach < hi:
        raise PlacementError(f"must be strictly inside the arm's reach annulus (|L1 - L2|, "
                             f"L1 + L2) = ({lo:.6g}, {hi:.6g}) m, got {reach!r}", key="reach")
    phi = pose0[2] + heading if world_heading is None else world_heading
    k = params.d + params.L_a
    outline_w = np.array([_on_body(pose0, v) for v in outline])
    others = [np.asarray(f, dtype=float) for _, f in bases]
    anchor_w = _on_body(pose0, anchor)
    c, s = math.cos(pose0[2]), math.sin(pose0[2])
    cp, sp = math.cos(phi), math.sin(phi)
    corners = np.array(footprint.vertices((0.0, 0.0, phi)))  # about the base's centre C
    back = k - params.d  # from the mount back to C

    def search(bearings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each bearing's footprint clearances (B, 1 + bases + obstacles), m, and axle
        midpoint (B, 2), world frame."""
        # libm's cos and sin (math): numpy's may be vector code of its own on some CPUs
        cos_b = np.array([math.cos(b) for b in bearings.tolist()])
        sin_b = np.array([math.sin(b) for b in bearings.tolist()])
        mount = np.stack([anchor_w[0] + reach * cos_b, anchor_w[1] + reach * sin_b], axis=1)
        centre = mount - back * np.array([cp, sp])
        feet = centre[:, None, :] + corners[None, :, :]
        gaps = [_distances(feet, outline_w), *[_distances(feet, f) for f in others],
                *[_distances(feet, np.asarray(ob.vertices, dtype=float)) - ob.radius
                  for ob in obstacles]]
        return np.stack(gaps, axis=1), mount - k * np.array([cp, sp])

    step = 2.0 * math.pi / GRID
    bearings = step * np.arange(GRID)
    gaps, axles = search(bearings)
    j = int(np.argmax(gaps.min(axis=1)))
    best = (float(bearings[j]), gaps[j], axles[j])
    for _ in range(ROUNDS):
        lo_b = best[0] - step
        step = 2.0 * step / REFINE
        bearings = lo_b + step * np.arange(REFINE + 1)
        gaps, axles = search(bearings)
        j = int(np.argmax(gaps.min(axis=1)))
        if gaps[j].min() > best[1].min():
            best = (float(bearings[j]), gaps[j], axles[j])
    bearing, clearances, axle = best
    score = float(clearances.min())
    if score >= placement.margin and score > 0.0:  # 0: touching or overlapping
        rx, ry = float(axle[0]) - pose0[0], float(axle[1]) - pose0[1]
        # to the nanometre, so that the resolved scenario reads [-1.43, 0.0, 0.0], not 6e-17
        return (_nm(c * rx + s * ry), _nm(-s * rx + c * ry), heading)
    names = ["the payload's outline", *[f"robot {n!r}'s base" for n, _ in bases],
             *[f"obstacle {ob.name!r}" for ob in obstacles]]
    short = [f"{names[i]} ({g:.3g} m)" for i, g in enumerate(clearances)
             if g < placement.margin or g <= 0.0]
    raise PlacementError(
        f"auto placement failed: with the arm mount {reach:.6g} m from the anchor "
        f"({anchor[0]:.6g}, {anchor[1]:.6g}) and the base heading {heading:.6g} rad, no base "
        f"pose is {placement.margin:g} m clear of everything; the best one (bearing "
        f"{bearing:.4g} rad from the anchor) is too close to {', '.join(short)}; change "
        "placement.reach, placement.heading or placement.margin, move the anchor, or give "
        "the slot")
