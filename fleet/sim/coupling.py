"""The coupling of the robot bank with what it holds: the payload's pins, or nothing.

A coupling advances the robots (:class:`fleet.sim.bank.RobotBank`) and whatever they are
coupled to by one control period, and says what the coupling adds to the robots' wrist
forces, to their records and to the tracks of the recording. The world composes one coupling
and never asks whether there is a payload.

- :class:`PinCoupling`: a payload held by compliant pins (:mod:`payload.world`, whose module
  docstring is the reference for the scheme): per physics step ``h``, kick ``h/2`` of the pin
  impulses on every robot (``zd += h/2 H^-1 J^T F``) and on the payload, floor friction, the
  drift (the bank's RK4 without pin force, the payload's ``space.step``), the pin forces at the
  new positions, kick ``h/2`` again. The pin forces and kick rates of the end of one step are
  those of the start of the next (the positions are the same), so they are kept. The pin,
  friction and contact wrenches on the payload are averaged over the control period for the
  recording.
- :class:`NoCoupling`: the robots alone, each its own RK4.

Forces in N, world frame; a pin force acts on its robot's end-effector, its opposite on the
payload.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from fleet.sim.bank import RobotBank
from payload.world import PayloadState, PayloadWorld
from robot.plant import EEForces

__all__ = ["NoCoupling", "PinCoupling", "PinState"]

Vec = tuple[float, float]
Tau = Sequence[float]


class NoCoupling:
    """The robots alone: no payload, no track, nothing added to the wrist forces."""

    payload = None
    tracks: tuple[str, ...] = ()

    def __init__(self, bank: RobotBank) -> None:
        self.bank = bank
        self._none: list[dict[str, Any]] = [{} for _ in range(len(bank))]

    def advance(self, t0: float, taus: Sequence[Tau], h: float, steps: int) -> None:
        """``steps`` RK4 steps of ``h`` (s) from ``t0`` (s), motor torques held."""
        self.bank.advance(t0, taus, h, steps)

    def wrist_forces(self, env: list[EEForces]) -> list[EEForces]:
        return env

    def robot_fields(self) -> list[dict[str, Any]]:
        return self._none

    def track_fields(self, t: float) -> dict[str, dict[str, Any]]:
        return {}

    def telemetry(self, names: Sequence[str]) -> dict[str, tuple[float, ...]]:
        return {}

    def snapshot(self) -> None:
        return None

    def restore(self, state: None) -> None:
        pass


@dataclass(frozen=True)
class PinState:
    """A copy of a :class:`PinCoupling`'s state: the payload's, and the kept pin forces (N),
    pin wrench on the payload, kick rates and per-tick averages. ``exact``: whether a restore
    gives the same bits as going on (see :mod:`payload.world`)."""

    payload: PayloadState
    pins: tuple[Vec, ...]
    wrench: tuple[float, float, float]
    rates: tuple[tuple[float, ...], ...]
    averages: tuple[float, ...]

    @property
    def exact(self) -> bool:
        return self.payload.exact


class PinCoupling:
    """The bank's robots holding ``payload`` through its pins (pin ``i`` at robot ``i``);
    ``plan(t)`` is the payload's desired pose, recorded as ``pose_des``."""

    tracks = ("payload",)

    def __init__(self, bank: RobotBank, payload: PayloadWorld, plan: Any) -> None:
        if len(payload.pins) != len(bank):
            raise ValueError(f"{len(payload.pins)} pins for {len(bank)} robots")
        self.bank = bank
        self.payload = payload
        self.plan = plan
        self._reset()

    def _reset(self) -> None:
        """The kept pin forces, wrench and kick rates from the current positions."""
        ees, vels = self.bank.ee_states()
        self._pin, self._wrench = self.payload.pin_forces_wrench(ees, vels)
        self._rates = self.bank.kick_rates(self._pin)
        self._average = [0.0] * 9  # pins, friction, contact: (Fx, Fy, Mz) averaged per tick

    @property
    def pins(self) -> list[Vec]:
        """Every robot's pin force now (N, on the robot)."""
        return self._pin

    def advance(self, t0: float, taus: Sequence[Tau], h: float, steps: int) -> None:
        """``steps`` kick-drift-kick steps of ``h`` (s) from ``t0`` (s), motor torques held;
        the wrenches on the payload averaged over them."""
        bank, pw = self.bank, self.payload
        F, wr, rates = self._pin, self._wrench, self._rates
        a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = a8 = 0.0
        half = 0.5 * h
        for k in range(steps):
            bank.kick(rates, half)
            pw.kick_and_friction(F, half, h)
            bank.step(t0 + k * h, taus, h)
            pw.drift(h)
            ees, vels = bank.ee_states()
            F, wr2 = pw.pin_forces_wrench(ees, vels)
            rates = bank.kick_rates(F)
            bank.kick(rates, half)
            pw.kick_kept(F, half)  # pymunk told in the next kick_and_friction (or drift)
            fr, ct = pw.last_friction, pw.last_contact
            a0 += 0.5 * (wr[0] + wr2[0])
            a1 += 0.5 * (wr[1] + wr2[1])
            a2 += 0.5 * (wr[2] + wr2[2])
            a3 += fr[0]
            a4 += fr[1]
            a5 += fr[2]
            a6 += ct[0]
            a7 += ct[1]
            a8 += ct[2]
            wr = wr2
        self._pin, self._wrench, self._rates = F, wr, rates
        n = steps
        self._average = [a0 / n, a1 / n, a2 / n, a3 / n, a4 / n, a5 / n, a6 / n, a7 / n, a8 / n]

    def wrist_forces(self, env: list[EEForces]) -> list[EEForces]:
        """``env`` with every robot's pin force added to what its wrist sensor measures."""
        return [EEForces((f.measured[0] + px, f.measured[1] + py), f.unmeasured, f.walls,
                         f.penetration)
                for f, (px, py) in zip(env, self._pin)]

    def robot_fields(self) -> list[dict[str, Any]]:
        """Per robot, the recorded ``F_pin`` (N, on the robot)."""
        return [{"F_pin": f} for f in self._pin]

    def track_fields(self, t: float) -> dict[str, dict[str, Any]]:
        """The ``payload`` track at time ``t`` (s): pose ``[x, y, theta]`` and desired pose,
        centre of mass, its velocity and the angular velocity, anchors (world frame), and the
        pin, friction and contact wrenches ``[Fx, Fy, Mz]`` on the payload averaged over the
        last control period (N, N m about the centre of mass)."""
        pw = self.payload
        (cx, cy), (vx, vy), w = pw.com_state()
        anchors = [a for a, _ in pw.anchors()]
        avg = self._average
        return {"payload": {
            "pose": np.array(pw.pose()),
            "pose_des": np.array(self.plan.sample(t)[0]),
            "com": np.array((cx, cy)),
            "vel": np.array((vx, vy, w)),
            "anchors": np.array(anchors).reshape(-1),
            "pin_wrench": np.array(avg[0:3]),
            "friction": np.array(avg[3:6]),
            "contact": np.array(avg[6:9]),
        }}

    def telemetry(self, names: Sequence[str]) -> dict[str, tuple[float, ...]]:
        """``payload.pose`` ``[x, y, theta]`` and the pin force of robot ``names[i]`` as
        ``pin.<name>`` (N), for the live view."""
        out: dict[str, tuple[float, ...]] = {"payload.pose": tuple(self.payload.pose())}
        for name, f in zip(names, self._pin):
            out[f"pin.{name}"] = tuple(f)
        return out

    def snapshot(self) -> PinState:
        """A copy of the coupling's state (the bank's is the bank's own)."""
        w = self._wrench
        return PinState(self.payload.save(), tuple(self._pin), (w[0], w[1], w[2]),
                        tuple(tuple(r) for r in self._rates), tuple(self._average))

    def restore(self, state: PinState) -> None:
        self.payload.restore(state.payload)
        self._pin = list(state.pins)
        self._wrench = state.wrench
        self._rates = [list(r) for r in state.rates]
        self._average = list(state.averages)
