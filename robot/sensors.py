"""Sensor noise models: what a robot's sensors make of the true state.

Each kind is a frozen dataclass registered in :data:`SENSOR_NOISE` (its fields are its scenario
keys, see :mod:`robot.spec`), listed per robot under ``robots[i].sensors``. A model changes one
part of the reading (:attr:`Noise.part`: the wrist force ``F``, the joint state ``q``/``zd``) as
a function of the true value, the time and a random generator that the world owns and seeds
from the scenario's ``seed``, so that a run is the same bits in every time mode. With no model
(the default) a robot reads the truth.

A new noise model is one class here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from robot.registry import Registry
from robot.spec import param

__all__ = ["SENSOR_NOISE", "Noise", "WristNoise"]

SENSOR_NOISE: Registry[type[Noise]] = Registry("sensor noise kind")


class Noise:
    """Base of a sensor noise model: :meth:`apply` maps the true value of :attr:`part` to the
    measured one. Models with state of their own keep it in :meth:`state` so that a world can
    be snapshotted and restored."""

    kind: str  # set by the registry
    part: ClassVar[str] = "F"

    def apply(self, value: tuple[float, ...], t: float, rng: np.random.Generator
              ) -> tuple[float, ...]:
        raise NotImplementedError


@SENSOR_NOISE.register("wrist_noise")
@dataclass(frozen=True)
class WristNoise(Noise):
    """The wrist force sensor's error: a constant ``bias`` plus white Gaussian noise of
    standard deviation ``std`` on each axis (N, world frame), drawn once per control tick."""

    std: tuple[float, float] = param((0.0, 0.0), ge=0, doc="Standard deviation [sx, sy] (N).")
    bias: tuple[float, float] = param((0.0, 0.0), doc="Constant bias [bx, by] (N).")

    part: ClassVar[str] = "F"

    def apply(self, value: tuple[float, ...], t: float, rng: np.random.Generator
              ) -> tuple[float, ...]:
        nx, ny = rng.standard_normal(2)
        return (value[0] + self.bias[0] + self.std[0] * float(nx),
                value[1] + self.bias[1] + self.std[1] * float(ny))
