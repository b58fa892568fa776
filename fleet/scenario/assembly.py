"""Assembly checks of a transport: can the robots hold the payload as the scenario places them?

Before anything runs: every anchor within its arm's reach (the setup's inverse kinematics),
bases clear of each other and of obstacles, the payload clear of obstacles, and controller
gains and pins that the physics step allows.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from fleet.scenario.setup import AssemblyError, Setup, on_body
from payload.geometry import convex_overlap
from robot.controller import Gains
from robot.kinds.wmm import WMMKind
from robot.model import WMMParams

if TYPE_CHECKING:
    from fleet.scenario.schema import Scenario

__all__ = ["AssemblyError", "check_assembly", "effective_mass", "stability_margin"]


def effective_mass(params: WMMParams, q: np.ndarray) -> float:
    """The lightest end-effector effective mass (kg): the smallest eigenvalue of
    ``W = (J H^-1 J^T)^-1`` at ``q``."""
    return WMMKind.effective_mass(params, q)


def stability_margin(gains: Gains, m: float, damping: float, period: float) -> float:
    """``(k_v + (k_f + 1/m) D) T_c``: the force-feedback loop through a pin of damping ``D`` is
    stable only while this stays below 2 (the loop closes through the pin's damping force,
    measured once per control period ``T_c``)."""
    return (gains.kv + (gains.kf + 1.0 / m) * damping) * period


def check_assembly(sc: Scenario, setup: Setup) -> None:
    """Raise :class:`AssemblyError` if the transport ``setup`` of ``sc`` cannot work as
    assembled."""
    robots = setup.robots
    feet = [r.footprint.vertices(r.q0) for r in robots]
    for j in range(len(feet)):
        for i in range(j):
            if convex_overlap(feet[i], feet[j]):
                raise AssemblyError(
                    ("robots", j, "slot"),
                    f"robot {robots[j].name!r}'s base overlaps robot {robots[i].name!r}'s "
                    "at the start; move the slots apart")
    for i, foot in enumerate(feet):
        for ob in setup.obstacles:
            if ob.overlaps(foot):
                raise AssemblyError(("robots", i, "slot"),
                                    f"robot {robots[i].name!r}'s base starts inside obstacle "
                                    f"{ob.name!r}")
    pose = setup.pose0
    assert pose is not None
    outline = [on_body(pose, v) for v in setup.payload_outline()]
    for ob in setup.obstacles:
        if ob.overlaps(outline):
            raise AssemblyError(("plan",), f"the payload starts inside obstacle {ob.name!r}")
    ctrl = sc.time.control_period
    h = sc.time.physics_dt
    for i, r in enumerate(robots):
        m = r.robot_kind.effective_mass(r.params, np.array(r.q0))
        g = r.gains
        pin = r.pin
        assert pin is not None
        margin = stability_margin(g, m, pin.damping, ctrl)
        if margin >= 2.0 and (pin.damping == 0.0 or g.kv * ctrl >= 2.0):
            raise AssemblyError(
                ("robots", i, "controller", "gains", "kv"),
                f"unstable: k_v T_c = {g.kv:g} {ctrl:g} = {g.kv * ctrl:.3g} >= 2 (T_c: control "
                f"period, s), whatever the pin; use k_v < {2.0 / ctrl:.3g} or a shorter "
                "control period")
        if margin >= 2.0:
            kf_max = (2.0 / ctrl - g.kv) / pin.damping - 1.0 / m
            raise AssemblyError(
                ("robots", i, "controller", "gains", "kf"),
                f"unstable with this pin: (k_v + (k_f + 1/m) D) T_c = ({g.kv:g} + ({g.kf:g} + "
                f"1/{m:.3g}) {pin.damping:g}) {ctrl:g} = {margin:.3g} >= 2 (m: the lightest "
                f"effective mass at the pin, kg; D: pin damping, N s/m; T_c: control period, "
                f"s); use k_f < {max(kf_max, 0.0):.3g}, less pin damping or a shorter control "
                "period")
        w = math.sqrt(pin.stiffness / m)
        if w * h >= 1.0:
            raise AssemblyError(
                ("robots", i, "pin", "stiffness"),
                f"too stiff for the physics step: sqrt(k/m) dt = sqrt({pin.stiffness:g}/"
                f"{m:.3g}) {h:g} = {w * h:.3g} >= 1; use stiffness < {(1.0 / h) ** 2 * m:.3g} "
                "N/m or a smaller time.physics_dt")
