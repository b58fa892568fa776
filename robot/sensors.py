"""Sensor noise models: what a robot's sensors make of the true state.

Each kind is a frozen dataclass registered in :data:`SENSOR_NOISE` (its fields are its scenario
keys, see :mod:`robot.spec`), listed per robot under ``robots[i].sensors``. A model changes one
part of the reading (:attr:`Noise.part`: the wrist force ``F``, the joint state ``q``/``zd``) as
a function of the true value, the time and a random generator that the world owns and seeds
from the scenario's ``seed``, so that a run is the same bits in every time mode. With no model
(the default) a robot reads the truth.

The kinds: ``wrist_noise`` (the wrist force sensor: bias, white noise, a first-order bandwidth),
``joint_encoders`` (the wheel and arm joint angles: resolution, white noise) and
``base_pose_noise`` (the base pose ``x_c, y_c, phi``: white noise, as from a localisation).

A model with state (the wrist sensor's filter) says so with :meth:`Noise.start` (its state at
the first reading) and maps ``(value, state)`` to ``(value, state)`` in :meth:`Noise.step`; the
state is kept by whoever owns the generator (:class:`fleet.sim.sensors.SensorModel`, in its
snapshot), so the model itself stays a frozen value.

A new noise model is one class here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from robot.registry import Registry
from robot.spec import param

__all__ = ["SENSOR_NOISE", "BasePoseNoise", "JointEncoders", "Noise", "PayloadNoise", "WristNoise",
           "lowpass_gain"]

SENSOR_NOISE: Registry[type[Noise]] = Registry("sensor noise kind")

Values = tuple[float, ...]


class Noise:
    """Base of a sensor noise model: :meth:`apply` maps the true value of :attr:`part` to the
    measured one. Models with state of their own return its start from :meth:`start` (None:
    no state) and implement :meth:`step` instead."""

    kind: str  # set by the registry
    part: ClassVar[str] = "F"

    def start(self) -> Any:
        """The model's state before its first reading; None for a model without state."""
        return None

    def apply(self, value: Values, t: float, rng: np.random.Generator) -> Values:
        raise NotImplementedError

    def step(self, value: Values, t: float, rng: np.random.Generator, state: Any
             ) -> tuple[Values, Any]:
        """The measured value and the model's next state (stateful models)."""
        return self.apply(value, t, rng), state


def lowpass_gain(bandwidth: float, dt: float) -> float:
    """The gain ``a`` of the exact discretisation (zero-order hold, step ``dt``, s) of the
    first-order low-pass ``tau y' = x - y`` with ``tau = 1 / (2 pi bandwidth)`` (Hz):
    ``y_k = y_{k-1} + a (x_k - y_{k-1})``."""
    return -math.expm1(-2.0 * math.pi * bandwidth * dt)


@SENSOR_NOISE.register("wrist_noise")
@dataclass(frozen=True)
class WristNoise(Noise):
    """The wrist force sensor's error (N, world frame): the true force through a first-order
    low-pass of cut-off ``bandwidth`` (Hz; 0: none), plus a constant ``bias`` and white Gaussian
    noise of standard deviation ``std`` on each axis, drawn once per control tick. The filter
    starts at the first true force (no start-up transient)."""

    std: tuple[float, float] = param((0.0, 0.0), ge=0, doc="Standard deviation [sx, sy] (N).")
    bias: tuple[float, float] = param((0.0, 0.0), doc="Constant bias [bx, by] (N).")
    bandwidth: float = param(0.0, ge=0, doc="Cut-off frequency (Hz) of the sensor's first-"
                             "order low-pass (-3 dB); 0: unlimited.")

    part: ClassVar[str] = "F"

    def start(self) -> Any:
        # (time of the last reading (s), filtered force) once the first reading is in
        return () if self.bandwidth > 0 else None

    def apply(self, value: Values, t: float, rng: np.random.Generator) -> Values:
        nx, ny = rng.standard_normal(2)
        return (value[0] + self.bias[0] + self.std[0] * float(nx),
                value[1] + self.bias[1] + self.std[1] * float(ny))

    def step(self, value: Values, t: float, rng: np.random.Generator, state: Any
             ) -> tuple[Values, Any]:
        if state:
            t0, (fx, fy) = state
            a = lowpass_gain(self.bandwidth, t - t0)
            fx += a * (value[0] - fx)
            fy += a * (value[1] - fy)
        else:
            fx, fy = value[0], value[1]
        return self.apply((fx, fy), t, rng), (t, (fx, fy))


@SENSOR_NOISE.register("joint_encoders")
@dataclass(frozen=True)
class JointEncoders(Noise):
    """The joint encoders after the base pose (rad): a WMM's drive wheels and arm
    (``theta_R, theta_L, theta_1, theta_2``), an omni robot's arm (``theta_1, theta_2``; its
    wheels' angles are not coordinates): white Gaussian noise of standard deviation ``std`` on
    each (one draw a joint), then the
    encoder's ``resolution`` (the angle is rounded to the nearest multiple; 0: continuous). The
    base pose and the joint rates are left as they are."""

    std: float = param(0.0, ge=0, doc="Standard deviation of each joint angle's noise (rad).")
    resolution: float = param(0.0, ge=0, doc="Angle of one encoder count (rad); 0: continuous.")

    part: ClassVar[str] = "q"

    def apply(self, value: Values, t: float, rng: np.random.Generator) -> Values:
        joints = value[3:7]  # the arm's (and a WMM's wheels') angles after the base pose
        if self.std > 0:
            n = rng.standard_normal(len(joints))
            joints = tuple(v + self.std * float(e) for v, e in zip(joints, n))
        res = self.resolution
        if res > 0:
            joints = tuple(round(v / res) * res for v in joints)
        return tuple(value[:3]) + tuple(joints)


@SENSOR_NOISE.register("base_pose_noise")
@dataclass(frozen=True)
class BasePoseNoise(Noise):
    """The base pose the robot measures (``x_c, y_c, phi``: m, m, rad, world frame): the truth
    plus white Gaussian noise of standard deviation ``std``, drawn once per control tick (a
    localisation's error); the joint angles are left as they are."""

    std: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), ge=0, doc="Standard deviation [sx (m), sy (m), sphi (rad)].")

    part: ClassVar[str] = "q"

    def apply(self, value: Values, t: float, rng: np.random.Generator) -> Values:
        n = rng.standard_normal(3)
        return (value[0] + self.std[0] * float(n[0]), value[1] + self.std[1] * float(n[1]),
                value[2] + self.std[2] * float(n[2])) + tuple(value[3:])


@SENSOR_NOISE.register("payload_noise")
@dataclass(frozen=True)
class PayloadNoise(Noise):
    """The common payload measurement's error (``payload.sensors``): white Gaussian noise of
    standard deviation ``pose_std`` on the centre of mass's position and the heading and
    ``twist_std`` on its velocity and the angular velocity, drawn once per control tick (a
    motion-capture system's or an IMU's error). Only for ``payload.sensors.noise``."""

    pose_std: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), ge=0, doc="Standard deviation [sx (m), sy (m), stheta (rad)].")
    twist_std: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), ge=0, doc="Standard deviation [svx (m/s), svy (m/s), somega (rad/s)].")

    part: ClassVar[str] = "payload"

    def apply(self, value: Values, t: float, rng: np.random.Generator) -> Values:
        n = rng.standard_normal(6)
        std = self.pose_std + self.twist_std
        return tuple(v + s * float(e) for v, s, e in zip(value, std, n))
