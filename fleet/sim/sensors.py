"""The sensor model: what each robot measures, from the true state and a seeded generator.

Every control tick the world hands the sensor model the true state of the tick
(:class:`TrueState`: every robot's joint state and end-effector forces) and gets back each
robot's :class:`Reading` (its joint state ``q``, ``zd`` and its wrist force ``F``). The model
owns a ``numpy.random.Generator`` seeded with the scenario's ``seed``, so a run with noise
records the same bits in every mode; the generator's state is part of :meth:`SensorModel.snapshot`.

Noiseless by default: the readings are the true values, bit for bit. A noise kind is a class
registered in :data:`NOISES` with ``apply(rng, values) -> values`` on one channel's tuple of
floats (``q``, ``zd`` or ``F``); :meth:`SensorModel.from_scenario` builds the channels' noise
from the scenario, so adding a kind is a change of this file and of the scenario schema.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from robot.plant import EEForces
from robot.registry import Registry

__all__ = ["CHANNELS", "NOISES", "Noise", "Reading", "SensorModel", "TrueState"]

CHANNELS = ("q", "zd", "F")  # what a robot senses: joint state and wrist force


@dataclass(frozen=True)
class Reading:
    """What robot ``name`` senses at control tick ``tick`` (time ``t``, s): its joint state
    ``q`` (7) and ``zd`` (4) and its wrist force ``F`` (N, acting on the robot)."""

    tick: int
    t: float
    q: tuple[float, ...]
    zd: tuple[float, ...]
    F: tuple[float, float]


@dataclass(frozen=True)
class TrueState:
    """The true state of control tick ``tick`` (time ``t``, s), robot order: ``q`` (7) and
    ``zd`` (4) of every robot, and every force on its end-effector (``forces[i].measured`` is
    what its wrist sensor would read without noise: measured walls and its pin)."""

    tick: int
    t: float
    q: Sequence[Sequence[float]]
    zd: Sequence[Sequence[float]]
    forces: Sequence[EEForces]


class Noise(Protocol):
    """Noise on one channel: the measured values from the true ones, drawing from ``rng``."""

    def apply(self, rng: np.random.Generator, values: tuple[float, ...]) -> tuple[float, ...]:
        ...


NOISES: Registry[type] = Registry("sensor noise kind")  # none yet


class SensorModel:
    """Readings of robots ``names`` (robot order) with ``noise`` on some channels (a mapping
    from a name in :data:`CHANNELS` to a :class:`Noise`; empty: noiseless), drawing from a
    generator seeded with ``seed``. Each :meth:`measure` draws anew."""

    def __init__(self, names: Sequence[str], seed: int = 0,
                 noise: Mapping[str, Noise] | None = None) -> None:
        noise = dict(noise or {})
        unknown = sorted(set(noise) - set(CHANNELS))
        if unknown:
            raise ValueError(f"unknown sensor channel(s) {unknown} (known: {list(CHANNELS)})")
        self.names = list(names)
        self.seed = seed
        self.noise = noise
        self.rng = np.random.default_rng(seed)

    @classmethod
    def from_scenario(cls, scenario: Any) -> SensorModel:
        """The scenario's sensor model: its ``seed``; noiseless (no noise kind exists yet)."""
        return cls([r.name for r in scenario.robots], scenario.seed)

    def measure(self, truth: TrueState) -> dict[str, Reading]:
        """Every robot's reading of ``truth``."""
        tick, t = truth.tick, truth.t
        if not self.noise:  # the true values as they are
            return {name: Reading(tick, t, tuple(q), tuple(zd), f.measured)
                    for name, q, zd, f in zip(self.names, truth.q, truth.zd, truth.forces)}
        rng = self.rng
        ident = _Identity()
        nq, nzd, nF = (self.noise.get(c, ident) for c in CHANNELS)
        # robot by robot, channel by channel: the order of the draws is part of the bits
        return {name: Reading(tick, t, nq.apply(rng, tuple(q)), nzd.apply(rng, tuple(zd)),
                              nF.apply(rng, f.measured))  # type: ignore[arg-type]
                for name, q, zd, f in zip(self.names, truth.q, truth.zd, truth.forces)}

    def snapshot(self) -> dict[str, Any]:
        """The generator's state, for :meth:`restore`."""
        return self.rng.bit_generator.state

    def restore(self, state: Mapping[str, Any]) -> None:
        self.rng.bit_generator.state = dict(state)


class _Identity:
    """No noise on a channel: no draw."""

    def apply(self, rng: np.random.Generator, values: tuple[float, ...]) -> tuple[float, ...]:
        return values
