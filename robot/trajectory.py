"""Desired paths of a point in the floor plane (end-effector or base axle midpoint).

Each kind is analytic: ``sample(t)`` returns the position, velocity and acceleration (m, m/s,
m/s^2, world frame) as tuples, cheap enough to call every control tick. ``unicycle(t)`` turns a
path into the reference of a virtual unicycle (pose, forward speed, yaw rate), the input of the
base tracking law (Eqs. 20-22 of the paper).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from robot.registry import Registry
from robot.spec import SpecError, param

__all__ = ["TRAJECTORIES", "Path", "Hold", "Line", "Sine", "Circle", "make_path", "Unicycle"]

Vec = tuple[float, float]
Sample = tuple[Vec, Vec, Vec]

TRAJECTORIES: Registry[type[Path]] = Registry("trajectory kind")


@dataclass(frozen=True)
class Unicycle:
    """Reference of a virtual unicycle: pose ``(x, y, phi)``, speed ``v`` (m/s), yaw rate ``w``
    (rad/s)."""

    x: float
    y: float
    phi: float
    v: float
    w: float


class Path:
    """A planar path ``p(t)`` with two analytic derivatives."""

    heading0: float = 0.0  # rad, reference heading while the path does not move

    def sample(self, t: float) -> Sample:
        raise NotImplementedError

    def unicycle(self, t: float) -> Unicycle:
        return Unicycle(*self.unicycle_values(t))

    def unicycle_values(self, t: float) -> tuple[float, float, float, float, float]:
        """:meth:`unicycle`'s ``x, y, phi, v, w`` as a tuple (what a batch packs, without
        making the frozen :class:`Unicycle`)."""
        (x, y), (vx, vy), (ax, ay) = self.sample(t)
        v2 = vx * vx + vy * vy
        if v2 < 1e-18:
            return (x, y, self.heading0, 0.0, 0.0)
        return (x, y, math.atan2(vy, vx), math.sqrt(v2), (vx * ay - vy * ax) / v2)


@TRAJECTORIES.register("hold")
@dataclass(frozen=True)
class Hold(Path):
    """Stand still at ``point`` (m) with reference ``heading`` (rad)."""

    point: Vec = param(doc="Position [x, y] (m).")
    heading: float = param(0.0, doc="Reference heading (rad) while holding.")

    @property
    def heading0(self) -> float:  # type: ignore[override]
        return self.heading

    def sample(self, t: float) -> Sample:
        return (self.point[0], self.point[1]), (0.0, 0.0), (0.0, 0.0)


@TRAJECTORIES.register("line")
@dataclass(frozen=True)
class Line(Path):
    """Constant velocity from ``start`` (m): ``p = start + velocity t``."""

    start: Vec = param(doc="Position [x, y] (m) at t = 0.")
    velocity: Vec = param(doc="Velocity [vx, vy] (m/s).")

    @property
    def heading0(self) -> float:  # type: ignore[override]
        vx, vy = self.velocity
        return math.atan2(vy, vx) if (vx or vy) else 0.0

    def sample(self, t: float) -> Sample:
        vx, vy = self.velocity
        return (self.start[0] + vx * t, self.start[1] + vy * t), (vx, vy), (0.0, 0.0)


@TRAJECTORIES.register("sine")
@dataclass(frozen=True)
class Sine(Path):
    """``x = x0 + speed t``, ``y = y0 + amplitude sin(wavenumber (x - x0) + phase)``."""

    start: Vec = param(doc="[x0, y0] (m): x at t = 0 and the wave's mid-line y.")
    speed: float = param(1.0, doc="Speed along x (m/s).")
    amplitude: float = param(0.25, doc="Amplitude in y (m).")
    wavenumber: float = param(1.0, doc="Spatial frequency along x (rad/m).")
    phase: float = param(0.0, doc="Phase at x = x0 (rad).")

    def sample(self, t: float) -> Sample:
        s, A, k = self.speed, self.amplitude, self.wavenumber
        arg = k * s * t + self.phase
        sn, cs = math.sin(arg), math.cos(arg)
        return (
            (self.start[0] + s * t, self.start[1] + A * sn),
            (s, A * k * s * cs),
            (0.0, -A * (k * s) ** 2 * sn),
        )


@TRAJECTORIES.register("circle")
@dataclass(frozen=True)
class Circle(Path):
    """``p = center + radius (cos(w t + phase), sin(w t + phase))`` with ``w`` the angular
    velocity (rad/s)."""

    center: Vec = param(doc="Centre [x, y] (m).")
    radius: float = param(gt=0, doc="Radius (m).")
    angular_velocity: float = param(doc="Angular velocity w (rad/s), nonzero; > 0 is "
                                    "counter-clockwise.")
    phase: float = param(0.0, doc="Angle (rad) at t = 0.")

    def __post_init__(self) -> None:
        if self.angular_velocity == 0:
            raise SpecError("angular_velocity", "must be nonzero (use kind: hold for a point at "
                            "rest)")

    def sample(self, t: float) -> Sample:
        R, w = self.radius, self.angular_velocity
        a = w * t + self.phase
        c, s = math.cos(a), math.sin(a)
        return (
            (self.center[0] + R * c, self.center[1] + R * s),
            (-R * w * s, R * w * c),
            (-R * w * w * c, -R * w * w * s),
        )


def make_path(kind: str, **params: object) -> Path:
    """Build a path of a registered kind; tuples are accepted as lists."""
    cls = TRAJECTORIES[kind]
    conv = {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}
    return cls(**conv)
