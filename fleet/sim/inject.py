"""Faults injected from the scenario (``faults.inject``), applied by the world loop.

Each entry hits one robot from time ``t`` (for ``duration`` s, or to the end). The loop asks
this module at every tick, between the sensor readings and the link and between the commands
and the physics, so an injection acts the same way, at the same tick, in every time mode (the
controllers never know; in ``lockstep`` the recording still equals ``inprocess``'s):

- ``crash``: the robot is faulted (reason ``injected_crash``) and driven by ``faults.policy``
  from then on, as if its controller had died;
- ``freeze``: the controller is not sent its readings and its last command stays applied (its
  ``cmd_age`` grows, no reference is recorded);
- ``sensor_stuck``: every reading of the robot (``q``, ``zd``, ``F``) stays at its value at the
  start (its time stamp goes on);
- ``sensor_dropout``: the wrist force sensor reads zero;
- ``motor_failure``: the motor (``R``, ``L``, ``1``, ``2``: the kind's motor ``tau_<name>``;
  every motor of the robot if none is named) delivers no torque, whatever is commanded; the
  recorded ``tau`` is what acts.

Each injection is an ``injected`` event in the recording when it starts (robot, ``fault``: its
kind, tick, duration, motor) and an ``injected_end`` event when it ends.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, cast

__all__ = ["Injection", "Injector"]

Tau = tuple[float, ...]  # one torque a motor (N m), as many as the robot's kind has


@dataclass(frozen=True)
class Injection:
    """One entry of ``faults.inject``, in ticks: active for ``start <= k < end``."""

    robot: str
    kind: str
    start: int
    end: int
    motor: int | None  # where the failed motor's torque is (None: every motor)
    duration: float | None
    motor_name: str | None = None  # as the scenario names it


class Injector:
    """The injections of a run, for a loop of control period ``period`` (s) and ``n_ticks``."""

    def __init__(self, entries: Sequence[Any], period: float, n_ticks: int,
                 kinds: Mapping[str, Any] | None = None) -> None:
        """``kinds``: each robot's :class:`robot.kind.RobotKind` (default the WMM), whose
        motors a ``motor_failure`` names."""
        from robot.kinds.wmm import WMMKind

        out = []
        for e in entries:
            start = math.ceil(e.t / period - 1e-9)
            end = n_ticks if e.duration is None or e.kind == "crash" else \
                start + max(1, round(e.duration / period))
            kind = (kinds or {}).get(e.robot, WMMKind)
            out.append(Injection(e.robot, e.kind, start, end,
                                 None if e.motor is None else kind.motor_index(e.motor),
                                 e.duration, e.motor))
        self.items = out
        self._stuck: dict[str, Any] = {}
        self._now: list[Injection] = []

    def __bool__(self) -> bool:
        return bool(self.items)

    def begin(self, k: int, loop: Any) -> None:
        """Tick ``k`` starts: announce the injections that start or end, fault the crashes."""
        for inj in self.items:
            if inj.start == k:
                motor = inj.motor_name
                loop.event(k, "injected", robot=inj.robot, fault=inj.kind, tick=k,
                           duration=inj.duration, motor=motor)
                if inj.kind == "crash":
                    loop.fault(k, inj.robot, "injected_crash")
                else:  # said as it happens, as a detected fault is
                    what = inj.kind + (f", motor {motor}" if motor else "") + (
                        f", for {inj.duration:g} s" if inj.duration is not None else "")
                    print(f"fault: robot {inj.robot} ({what}) injected at tick {k} "
                          f"(t = {k * loop.period:.3f} s); its controller runs on",
                          file=sys.stderr)
            elif inj.end == k:
                loop.event(k, "injected_end", robot=inj.robot, fault=inj.kind, tick=k)
                if inj.kind != "crash":
                    print(f"fault: robot {inj.robot} ({inj.kind}) ends at tick {k} "
                          f"(t = {k * loop.period:.3f} s)", file=sys.stderr)
                if inj.kind == "sensor_stuck":
                    self._stuck.pop(inj.robot, None)
        self._now = [i for i in self.items if i.start <= k < i.end and i.kind != "crash"]

    def readings(self, readings: Mapping[str, Any], active: list[str]
                 ) -> tuple[dict[str, Any], list[str]]:
        """The readings handed to the controllers and the robots to ask, under the
        injections of this tick."""
        out = dict(readings)
        frozen = set()
        for inj in self._now:
            name = inj.robot
            r = out[name]
            if inj.kind == "sensor_stuck":
                held = self._stuck.setdefault(name, r)
                out[name] = replace(held, tick=r.tick, t=r.t)
            elif inj.kind == "sensor_dropout":
                out[name] = replace(r, F=(0.0, 0.0))
            elif inj.kind == "freeze":
                frozen.add(name)
        return out, ([n for n in active if n not in frozen] if frozen else active)

    def answers(self, answers: dict[str, Any], last: Mapping[str, Any]) -> dict[str, Any]:
        """``answers`` with every frozen robot's last command held."""
        for inj in self._now:
            if inj.kind == "freeze" and inj.robot in last:
                answers = {**answers, inj.robot: last[inj.robot]}
        return answers

    def torques(self, taus: dict[str, Tau]) -> dict[str, Tau]:
        """The torques that act under the motor failures of this tick."""
        for inj in self._now:
            if inj.kind == "motor_failure":
                tau = list(taus[inj.robot])
                for m in (range(len(tau)) if inj.motor is None else (inj.motor,)):
                    tau[m] = 0.0
                taus = {**taus, inj.robot: cast(Tau, tuple(tau))}
        return taus
