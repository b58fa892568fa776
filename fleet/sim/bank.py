"""The robot bank: every robot's true state and plant, stepped together.

The bank holds, for robots ``0 .. n-1`` in scenario order, the extended coordinates ``q`` (7)
and the independent velocities ``zd`` (4) as plain lists of Python floats (the plants' hot
loops run several times faster on floats than on numpy scalars), and one
:class:`robot.plant.Plant` each. Everything the world asks of the robots goes through one
bank call for all of them (a step, the end-effector states, the pin kick rates
``H^-1 J^T F``, the axle midpoints, the wall and disturbance forces), so a batched or compiled
kernel that steps all robots at once can replace this class behind the same methods.

Two ways to hold the state, the same bits either way:

- batched (``batch=True``): the state lives in arrays (``q_array`` (n, 7), ``zd_array``
  (n, 4), those of a :class:`robot.kernel.PlantArrays`), stepped in place by one C call for
  all robots and all physics steps of a control period when nothing is coupled (one per
  physics step otherwise); the lists ``q`` and ``zd`` are made from the arrays when asked (once
  per state: cached until the next step or kick). The batched in-process path of the world
  loop reads and writes the arrays themselves (:meth:`advance_array`), so a tick converts
  nothing per robot.
- robot by robot (``batch=False``): lists, each plant's own
  :meth:`~robot.plant.Plant.step_lists`, the reference the batched path is tested against.

By default (``batch=None``) a bank of :data:`BATCH_FROM` robots or more is batched.

The state lists are never changed in place: every step or kick makes new lists, so a list
handed out (a reading, a :class:`BankState`) keeps its values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robot.kernel import PlantArrays
from robot.kinds.wmm import WMMKind
from robot.plant import EEForces, PlantState

__all__ = ["BATCH_FROM", "BankState", "RobotBank"]

BATCH_FROM = 16  # robots from which a bank is batched by default
# WMMs of a mixed bank from which a batched bank steps them in one kernel call (RobotBank.group:
# their rows copied in and out every advance; the WMM's own step is compiled already, so two
# cost more as a group, and 16 beside an omni robot about the same)
GROUP_FROM = BATCH_FROM

Vec = tuple[float, float]
Tau = Sequence[float]

_NO_FORCES = EEForces((0.0, 0.0), (0.0, 0.0), (), ())
_REST = (0.0,) * WMMKind.n_z  # the rates at rest


@dataclass(frozen=True)
class BankState:
    """A copy of every robot's ``q`` (7) and ``zd`` (4), robot order."""

    q: tuple[tuple[float, ...], ...]
    zd: tuple[tuple[float, ...], ...]


def _kicked(zds: Sequence[Sequence[float]], rates: Sequence[Sequence[float]], h: float
            ) -> list[list[float]]:
    """Every robot's ``zd + h * rate`` (new lists; the WMM's four rates unrolled)."""
    return [[z[0] + h * d[0], z[1] + h * d[1], z[2] + h * d[2], z[3] + h * d[3]]
            if len(z) == 4 else [a + h * b for a, b in zip(z, d)]
            for z, d in zip(zds, rates)]


class RobotBank:
    """The plants of all robots and their states ``q``, ``zd`` (robot order).

    ``q0``: every robot's initial extended coordinates; ``zd0``: its initial independent
    velocities (default: at rest); ``batch``: the state in arrays, all robots stepped in one
    kernel call, or in lists, robot by robot through :meth:`Plant.step_lists` (same bits);
    None: batched from :data:`BATCH_FROM` robots on. ``kinds``: every robot's kind
    (:data:`robot.kind.KINDS`; default: all the WMM). The compiled batch is the WMM's: a bank
    with a robot of another kind keeps its state in lists, each plant its own kind's (the
    same methods); batched, its WMMs, :data:`GROUP_FROM` or more, are stepped together in
    one kernel call (:attr:`group`, a :class:`robot.kernel.PlantArrays` of the WMMs' plants,
    the same bits as their ``step_lists``), the other kinds' robots robot by robot.
    """

    def __init__(self, plants: Sequence[Any], q0: Sequence[Sequence[float]],
                 zd0: Sequence[Sequence[float]] | None = None, *,
                 batch: bool | None = None, kinds: Sequence[Any] | None = None) -> None:
        if len(q0) != len(plants) or (zd0 is not None and len(zd0) != len(plants)):
            raise ValueError(f"{len(plants)} plants need as many initial states, got "
                             f"{len(q0)} q and {len(zd0) if zd0 is not None else '-'} zd")
        self.plants = list(plants)
        self.kinds = list(kinds) if kinds is not None else [WMMKind] * len(self.plants)
        if len(self.kinds) != len(self.plants):
            raise ValueError(f"{len(self.plants)} plants need as many kinds, got "
                             f"{len(self.kinds)}")
        self.mixed = any(k is not WMMKind for k in self.kinds)
        # every robot's rates at rest and zero torques, sized by its kind
        self._rest = [_REST if k is WMMKind else (0.0,) * k.n_z for k in self.kinds]
        self.zero_taus = [(0.0,) * k.n_u for k in self.kinds]
        q = [[float(x) for x in q] for q in q0]
        zd = ([[float(x) for x in z] for z in zd0] if zd0 is not None
              else [list(r) for r in self._rest])
        self._env = [bool(p.walls or p.disturbances) for p in self.plants]
        self.any_env = any(self._env)
        # bound methods of the hot loops, looked up once (step_lists is looked up at every
        # call: bench/payload.py wraps it on the plants to capture the bank's calls)
        self._ee_state = [p.ee_state for p in self.plants]
        self._kick = [p.kick for p in self.plants]
        if batch is None:
            batch = len(self.plants) >= BATCH_FROM
        self.batched = bool(batch and self.plants and not self.mixed)
        self._q: list[list[float]] | None = q
        self._zd: list[list[float]] | None = zd
        self._ee: list[list[float]] | None = None  # a batched bank's ee_rows of this state
        self.arrays: PlantArrays | None = None
        if self.batched:
            self.arrays = PlantArrays(self.plants)
            self.arrays.q[:] = q
            self.arrays.z[:] = zd
        # a mixed bank, batched: its WMMs in one kernel call (their rows ``_wmm``), the others
        # (``_others``) robot by robot; its state stays in lists
        self._wmm = [i for i, k in enumerate(self.kinds) if k is WMMKind]
        self._others = [i for i, k in enumerate(self.kinds) if k is not WMMKind]
        self.group: PlantArrays | None = None
        if batch and self.mixed and len(self._wmm) >= GROUP_FROM:
            self.group = PlantArrays([self.plants[i] for i in self._wmm])

    def __len__(self) -> int:
        return len(self.plants)

    # ---------------------------------------------------------------- the state
    @property
    def q(self) -> list[list[float]]:
        """Every robot's extended coordinates ``q`` (7), lists of floats, robot order."""
        q = self._q
        if q is None:
            assert self.arrays is not None
            q = self._q = self.arrays.q.tolist()
        return q

    @property
    def zd(self) -> list[list[float]]:
        """Every robot's independent velocities ``zd`` (4), lists of floats, robot order."""
        zd = self._zd
        if zd is None:
            assert self.arrays is not None
            zd = self._zd = self.arrays.z.tolist()
        return zd

    @property
    def q_array(self) -> np.ndarray:
        """The state ``q`` (n, 7) of a batched bank, itself (not a copy: read it before the
        next step, change it only through the bank)."""
        assert self.arrays is not None, "a bank robot by robot has no state arrays"
        return self.arrays.q

    @property
    def zd_array(self) -> np.ndarray:
        """The state ``zd`` (n, 4) of a batched bank, itself (as :attr:`q_array`)."""
        assert self.arrays is not None, "a bank robot by robot has no state arrays"
        return self.arrays.z

    def _set(self, q: list[list[float]] | None, zd: list[list[float]] | None) -> None:
        """New state lists (None: unchanged), into the arrays when batched."""
        a = self.arrays
        if a is None:
            if q is not None:
                self._q = q
            if zd is not None:
                self._zd = zd
            return
        if q is not None:
            a.q[:] = q
            self._q = None
        if zd is not None:
            a.z[:] = zd
            self._zd = None
        self._ee = None

    # ---------------------------------------------------------------- stepping
    def step(self, t0: float, taus: Sequence[Tau], h: float) -> None:
        """Every robot one RK4 step of ``h`` (s) from time ``t0`` (s), robot ``i``'s motor
        torques ``taus[i]`` (N m) held, no pin force (:meth:`Plant.step_lists`)."""
        self.advance(t0, taus, h, 1)

    def advance(self, t0: float, taus: Sequence[Tau] | np.ndarray, h: float, steps: int
                ) -> None:
        """``steps`` RK4 steps of ``h`` (s) from ``t0`` (s) (the k-th at ``t0 + k h``), motor
        torques held, no pin force: in one kernel call when batched."""
        a = self.arrays
        if a is not None:
            if taus is not a.tau:
                a.tau[:] = taus
            a.step(t0, h, steps)
            self._q = self._zd = self._ee = None
            return
        q, zd = list(self.q), list(self.zd)
        g = self.group
        if g is not None:  # a mixed bank: its WMMs in one kernel call, the others one by one
            wmm, others, plants = self._wmm, self._others, self.plants
            g.q[:] = [q[i] for i in wmm]
            g.z[:] = [zd[i] for i in wmm]
            g.tau[:] = [taus[i] for i in wmm]
            g.step(t0, h, steps)
            for i, qi, zi in zip(wmm, g.q.tolist(), g.z.tolist(), strict=True):
                q[i], zd[i] = qi, zi
            for k in range(steps):
                t = t0 + k * h
                for i in others:
                    q[i], zd[i] = plants[i].step_lists(t, q[i], zd[i], taus[i], h)
            self._q, self._zd = q, zd
            return
        for k in range(steps):
            t = t0 + k * h
            for i, (plant, tau) in enumerate(zip(self.plants, taus)):
                q[i], zd[i] = plant.step_lists(t, q[i], zd[i], tau, h)
        self._q, self._zd = q, zd

    def advance_array(self, t0: float, taus: np.ndarray, h: float, steps: int) -> None:
        """:meth:`advance` of a batched bank with the torques as an array (n, 4, N m), which
        may be the bank's own :attr:`robot.kernel.PlantArrays.tau`."""
        a = self.arrays
        assert a is not None
        if taus is not a.tau:
            a.tau[:] = taus
        a.step(t0, h, steps)
        self._q = self._zd = self._ee = None

    def changed(self) -> None:
        """Tell a batched bank that its arrays were changed in place (by a fused step of the
        coupling): the lists are made anew when next asked."""
        self._q = self._zd = self._ee = None

    def kick_rates(self, forces: Sequence[Vec]) -> list[list[float]]:
        """Every robot's ``H^-1 J^T F`` (rate of ``zd``) under the end-effector force
        ``forces[i]`` (N) at its configuration: :meth:`Plant.kick` from rest over 1 s, exactly
        the rate it would add, so :meth:`kick` by ``h`` is :meth:`Plant.kick`'s by ``h``."""
        return [kick(q, rest, f, 1.0)
                for kick, q, f, rest in zip(self._kick, self.q, forces, self._rest)]

    def kick(self, rates: Sequence[Sequence[float]], h: float) -> None:
        """``zd += h * rate`` for every robot (the configuration held)."""
        self._set(None, _kicked(self.zd, rates, h))

    # ---------------------------------------------------------------- state
    def ee_states(self, rates: Sequence[Sequence[float]] | None = None, h: float = 0.0
                  ) -> tuple[list[Vec], list[Vec]]:
        """Every robot's end-effector position (m) and velocity (m/s), world frame; with
        ``rates``, the velocity as :meth:`kick` by ``rates`` over ``h`` (s) would leave it (the
        state itself unchanged)."""
        zds = self.zd
        if rates is None:
            rows = self._ee_rows()
            if rows is not None:
                return [(r[0], r[1]) for r in rows], [(r[2], r[3]) for r in rows]
        else:
            zds = _kicked(zds, rates, h)
        ees, vels = [], []
        for ee_state, q, zd in zip(self._ee_state, self.q, zds):
            e, v = ee_state(q, zd)
            ees.append(e)
            vels.append(v)
        return ees, vels

    def axle_midpoints(self) -> list[Vec]:
        """Every robot's axle midpoint (m, world frame)."""
        rows = self._ee_rows()
        if rows is not None:
            return [(r[4], r[5]) for r in rows]
        return [p.axle_midpoint(q) for p, q in zip(self.plants, self.q)]

    def ee_rows(self) -> list[list[float]] | None:
        """A batched bank's end-effector states and axle midpoints, rows ``[x, y, vx, vy,
        axle_x, axle_y]`` (m, m/s; the values of :meth:`ee_states` and
        :meth:`axle_midpoints`); None robot by robot."""
        return self._ee_rows()

    def _ee_rows(self) -> list[list[float]] | None:
        """A batched bank's end-effector states and axle midpoints of the current state, in one
        kernel call (:meth:`robot.kernel.PlantArrays.ee_rows`, the same bits as the plants'
        own calls), kept until the state changes; None robot by robot."""
        rows = self._ee
        if rows is None and self.arrays is not None:
            rows = self._ee = self.arrays.ee_rows()
        return rows

    def env_forces(self, t: float) -> list[EEForces]:
        """Every robot's wall and disturbance forces on its end-effector at time ``t`` (s)
        (:meth:`Plant.ee_forces`; no pin force)."""
        out = []
        for i, plant in enumerate(self.plants):
            if self._env[i]:
                state = PlantState(t, np.array(self.q[i]), np.array(self.zd[i]))
                out.append(plant.ee_forces(state))
            else:  # nothing acts: skip the dynamics terms
                out.append(_NO_FORCES)
        return out

    def snapshot(self) -> BankState:
        """A copy of every robot's state, for :meth:`restore`."""
        return BankState(tuple(tuple(q) for q in self.q), tuple(tuple(z) for z in self.zd))

    def restore(self, state: BankState) -> None:
        """Put back the states of :meth:`snapshot` (new lists: a snapshot stays reusable)."""
        if len(state.q) != len(self.plants):
            raise ValueError(f"a snapshot of {len(state.q)} robots, this bank has "
                             f"{len(self.plants)}")
        self._set([list(q) for q in state.q], [list(z) for z in state.zd])
