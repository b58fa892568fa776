"""The divergence guard: the world's state, torques and forces checked at every step boundary.

An unstable gain, a tiny mass or a stiff contact makes the physics blow up within a few
milliseconds; without a check the recording fills with NaN, the metrics come out null and the
run says it finished. The guard looks, once per control tick, at the torques about to be
applied and then at the new state (every robot's ``q``, ``zd``; the pin forces and the
payload's pose with a payload) and raises :class:`DivergenceError` at the first value that is not
finite or beyond :data:`RUNAWAY` (SI units: m, rad, m/s, rad/s, N, N m): nothing physical is
that large, and the step after it would overflow. The loop then ends the run with a
``diverged`` event (robot, quantity, tick); the recording keeps every tick up to the last
finite one.

Cost: a comparison per value and tick (a few hundred nanoseconds per robot; one array
comparison for all robots of a batched bank), nothing beside the physics of a period.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from itertools import chain
from typing import Any

import numpy as np

__all__ = ["RUNAWAY", "DivergenceError", "Guard"]

RUNAWAY = 1e8  # beyond this (SI) a state, torque or force is taken as blown up


class DivergenceError(Exception):
    """The run diverged: ``quantity`` (``q``, ``zd``, ``tau``, ``F_pin``, ``payload.pose``) of
    ``robot`` (``payload`` for the payload's own) is ``value`` at control tick ``tick``."""

    def __init__(self, robot: str, quantity: str, tick: int, value: float) -> None:
        super().__init__(f"robot {robot}: {quantity} = {value!r} at tick {tick}")
        self.robot, self.quantity, self.tick, self.value = robot, quantity, tick, value

    def data(self) -> dict[str, Any]:
        """The event's fields (JSON: a non-finite value as its text)."""
        return {"robot": self.robot, "quantity": self.quantity, "tick": self.tick,
                "value": repr(self.value)}


def _bad(values: Iterable[float]) -> float | None:
    """The first value that is NaN, infinite or beyond the runaway bound, else None."""
    lim = RUNAWAY
    for x in values:
        if not -lim <= x <= lim:  # False for NaN too
            return x
    return None


class Guard:
    """Checks for the robots ``names`` (robot order)."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = list(names)

    def torques(self, tick: int, taus: Sequence[Sequence[float]]) -> None:
        """The motor torques (N m) about to be applied in period ``tick``."""
        for name, tau in zip(self.names, taus):
            x = _bad(tau)
            if x is not None:
                raise DivergenceError(name, "tau", tick, x)

    def torques_array(self, tick: int, taus: np.ndarray) -> None:
        """:meth:`torques` of an array (n, 4): one check for all robots, and the robot by
        robot one (which names the first culprit) only when it fails."""
        if not (np.abs(taus) <= RUNAWAY).all():  # False for NaN too
            self.torques(tick, taus.tolist())

    def state(self, tick: int, bank: Any, coupling: Any) -> None:
        """The state reached at the start of tick ``tick``: every robot's ``q`` and ``zd``,
        the coupling's pin forces (N) and the payload's pose."""
        arrays = getattr(bank, "arrays", None)
        pins = getattr(coupling, "pins", None)
        # a few robots: their lists (made for the next reading anyway) and the payload's values
        # in one pass; many: the arrays. The checks one by one, which name the culprit, run
        # only when that finds something.
        if arrays is None or len(self.names) < 16:
            values = chain(*bank.q, *bank.zd, *pins, coupling.payload.pose()) \
                if pins is not None else chain(*bank.q, *bank.zd)
            if _bad(values) is None:
                return
            self._robots(tick, bank)
        elif not (np.abs(arrays.q).max() <= RUNAWAY and np.abs(arrays.z).max() <= RUNAWAY):
            self._robots(tick, bank)
        if pins is not None:
            for name, f in zip(self.names, pins):
                x = _bad(f)
                if x is not None:
                    raise DivergenceError(name, "F_pin", tick, x)
            x = _bad(coupling.payload.pose())
            if x is not None:
                raise DivergenceError("payload", "payload.pose", tick, x)

    def _robots(self, tick: int, bank: Any) -> None:
        for name, q, zd in zip(self.names, bank.q, bank.zd):
            x = _bad(q)
            if x is not None:
                raise DivergenceError(name, "q", tick, x)
            x = _bad(zd)
            if x is not None:
                raise DivergenceError(name, "zd", tick, x)
