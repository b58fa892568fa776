"""Where the camera looks, and how long a force arrow is: chosen from what is on the floor.

A :class:`Camera` is a pinhole (position, look-at point, up vector, vertical field of view) as
three.js uses it, so a test or the renderer knows which pixel shows a world point. The start
camera frames every robot and the payload of the first frame with a margin (:func:`fit`); the
presets (:data:`PRESETS`) look at the same box from above, at the whole plan, or follow the
payload or a robot. The force-arrow scale makes the run's typical force about
:data:`ARROW_LENGTH` long.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["ARROW_LENGTH", "ASPECT", "Camera", "PRESETS", "arrow_scale", "fit", "top",
           "parse_camera"]

ARROW_LENGTH = 0.4  # m: the drawn length of a typical force
ASPECT = 1.3  # width / height assumed for a page not seen yet (a canvas beside the panel)
FOV = 0.9  # rad, vertical
ELEVATION = math.radians(58.0)  # of the oblique cameras, above the floor
PRESETS = ("frame robots", "top", "whole plan")


@dataclass(frozen=True)
class Camera:
    """A pinhole camera at ``position`` looking at ``look_at`` (m, world frame), image up
    along ``up`` projected, vertical field of view ``fov`` (rad)."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov: float = FOV

    def _basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p, a = np.asarray(self.position, float), np.asarray(self.look_at, float)
        fwd = (a - p) / np.linalg.norm(a - p)
        right = np.cross(fwd, np.asarray(self.up, float))
        right /= np.linalg.norm(right)
        return fwd, right, np.cross(right, fwd)

    def project(self, pts: np.ndarray, width: int, height: int) -> np.ndarray:
        """Pixel (column, row) of world points ``pts`` (M, 3) in a ``width`` x ``height``
        image; NaN for a point behind the camera."""
        fwd, right, up = self._basis()
        d = np.asarray(pts, float).reshape(-1, 3) - np.asarray(self.position, float)
        z = d @ fwd
        f = (height / 2) / math.tan(self.fov / 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            col = width / 2 + f * (d @ right) / z
            row = height / 2 - f * (d @ up) / z
        out = np.column_stack([col, row])
        out[z <= 0] = np.nan
        return out

    def query(self) -> str:
        """The URL query that puts a fresh viser page at this camera."""
        def v(x: Sequence[float]) -> str:
            return ",".join(f"{c:.4f}" for c in x)
        return (f"?initialCameraPosition={v(self.position)}&initialCameraLookAt="
                f"{v(self.look_at)}&initialCameraUp={v(self.up)}&initialCameraFov={self.fov:.4f}")

    def moved(self, goal_xy: Sequence[float]) -> Camera:
        """The same view, translated so that it looks at floor point ``goal_xy``."""
        a = np.asarray(self.look_at, float)
        d = np.array([goal_xy[0] - a[0], goal_xy[1] - a[1], 0.0])
        return Camera(tuple(np.asarray(self.position) + d), tuple(a + d), self.up, self.fov)


def _box(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(pts, float).reshape(-1, 2)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) == 0:
        p = np.zeros((1, 2))
    return p.min(axis=0), p.max(axis=0)


def _corners(lo: np.ndarray, hi: np.ndarray, z: tuple[float, float]) -> np.ndarray:
    return np.array([[x, y, h] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for h in z])


def fit(pts: np.ndarray, aspect: float = ASPECT, margin: float = 0.12,
        elevation: float = ELEVATION, azimuth: float = -math.pi / 2, fov: float = FOV,
        z: tuple[float, float] = (0.0, 0.3), keep_out: tuple[float, float] | None = None
        ) -> Camera:
    """The oblique camera (from ``azimuth``, rad, about the box centre; -pi/2: from -y,
    looking +y) that shows floor points ``pts`` (M, 2), at heights ``z`` (m), inside the
    image with ``margin`` (fraction of the half-size) on every side.

    ``keep_out`` (fractions of the image's width and height) is a bottom-right corner the
    box must stay clear of (a plot drawn over it): the look-at point then moves from the
    box's centre, within half the box, to where the box is seen largest."""
    lo, hi = _box(pts)
    lo, hi = lo - 0.15, hi + 0.15  # the robots' bodies around their points
    c = (lo + hi) / 2
    d = np.array([math.cos(azimuth) * math.cos(elevation),
                  math.sin(azimuth) * math.cos(elevation), math.sin(elevation)])
    corners = _corners(lo, hi, z)
    w, h = 1000.0 * aspect, 1000.0
    limit = 1.0 - margin
    # image right and image down, on the floor (the camera looks along -d)
    right = np.array([-math.sin(azimuth), math.cos(azimuth), 0.0])
    down = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])

    def fits(look: np.ndarray, dist: float) -> bool:
        cam = Camera(tuple(look + dist * d), tuple(look), (0.0, 0.0, 1.0), fov)
        px = cam.project(corners, int(w), int(h))
        if not np.isfinite(px).all():
            return False
        u = np.abs(px[:, 0] - w / 2) / (w / 2)
        v = np.abs(px[:, 1] - h / 2) / (h / 2)
        if max(u.max(), v.max()) > limit:
            return False
        if keep_out is None:
            return True
        # the box's image (its bounding rectangle) clear of the corner, with the margin
        gap = margin * min(w, h) / 2
        col0, row0 = w * (1 - keep_out[0]) - gap, h * (1 - keep_out[1]) - gap
        return bool(px[:, 0].max() <= col0 or px[:, 1].max() <= row0)

    def nearest(look: np.ndarray) -> float:
        near, far = 0.5, 2.0
        while not fits(look, far) and far < 1e4:
            far *= 2
        for _ in range(40):
            mid = 0.5 * (near + far)
            near, far = (near, mid) if fits(look, mid) else (mid, far)
        return far

    centre = np.array([c[0], c[1], 0.5 * (z[0] + z[1])])
    size = float(np.max(hi - lo))
    shifts = [(0.0, 0.0)] if keep_out is None else [
        (a, b) for a in np.linspace(0, 0.5, 6) for b in np.linspace(0, 0.5, 6)]
    best: tuple[float, np.ndarray] | None = None
    for a, b in shifts:  # look right of and below the centre: the box moves up and left
        look = centre + size * (a * right + b * down)
        dist = nearest(look)
        if best is None or dist < best[0] - 1e-9:
            best = (dist, look)
    assert best is not None
    dist, look = best
    return Camera(tuple(look + dist * d), tuple(look), (0.0, 0.0, 1.0), fov)


def top(pts: np.ndarray, aspect: float = ASPECT, margin: float = 0.12, fov: float = FOV
        ) -> Camera:
    """Straight down over floor points ``pts`` (M, 2), image up = world +y, with ``margin``."""
    lo, hi = _box(pts)
    lo, hi = lo - 0.15, hi + 0.15
    c = (lo + hi) / 2
    half_h = max((hi[1] - lo[1]) / 2, (hi[0] - lo[0]) / 2 / aspect) / (1.0 - margin)
    height = 0.3 + half_h / math.tan(fov / 2)
    return Camera((float(c[0]), float(c[1]), height), (float(c[0]), float(c[1]), 0.0),
                  (0.0, 1.0, 0.0), fov)


def parse_camera(text: str) -> Camera | str:
    """A camera from ``px,py,pz,lx,ly,lz`` (position, look-at; m), or ``text`` itself if it
    names a preset; ValueError otherwise."""
    if text in PRESETS:
        return text
    try:
        v = [float(s) for s in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 6:
        raise ValueError(f"--camera: {text!r} is neither a preset ({', '.join(PRESETS)}) nor "
                         "six numbers px,py,pz,lx,ly,lz")
    pos, look = v[:3], v[3:]
    up = (0.0, 1.0, 0.0) if abs(pos[0] - look[0]) + abs(pos[1] - look[1]) < 1e-9 else (
        0.0, 0.0, 1.0)
    return Camera((pos[0], pos[1], pos[2]), (look[0], look[1], look[2]), up)


def arrow_scale(forces: np.ndarray | float | None, default: float = 0.02) -> float:
    """m of arrow per N so that a typical force of the run (the 90th percentile of the
    finite, non-zero magnitudes ``forces``, N) is :data:`ARROW_LENGTH` long; ``default``
    without any."""
    f = np.asarray(forces if forces is not None else [], float).ravel()
    f = f[np.isfinite(f) & (f > 1e-9)]
    if len(f) == 0:
        return default
    typical = float(np.percentile(f, 90))
    return ARROW_LENGTH / typical
