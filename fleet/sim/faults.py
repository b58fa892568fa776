"""Fault policies: the motor torques the world applies to a robot whose controller failed.

A controller fails when its process dies (its liveliness token goes away), when it misses its
deadline, or when it reports an error. From then on the world drives that robot's motors
itself, by the scenario's ``faults.policy``, for the rest of the run.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from robot.model import WMMParams
from robot.registry import Registry

__all__ = ["POLICIES", "FaultPolicy", "motor_rates", "policy_torques"]

Tau = tuple[float, ...]  # one torque a motor (N m), as many as the robot's kind has
FaultPolicy = Callable[[Tau, Sequence[float], WMMParams, float], Tau]
"""``policy(last_tau, zd, params, gain) -> tau_m``: the last command received (N m), the
robot's velocities ``zd`` (rad/s), its plant parameters and the brake gain (N m s/rad)."""

POLICIES: Registry[FaultPolicy] = Registry("fault policy")


def motor_rates(zd: Sequence[float], params: WMMParams) -> Tau:
    """Rates (rad/s) of the motors ``[R, L, 1, 2]``: the wheels, link 1 relative to the base,
    link 2 relative to link 1 (``E^T S zdot``; motor torques times these rates is the power
    the motors deliver)."""
    phid = params.r / (2.0 * params.b) * (zd[0] - zd[1])
    return (zd[0], zd[1], zd[2] - phid, zd[3] - zd[2])


@POLICIES.register("zero_torque")
def _zero_torque(last: Tau, zd: Sequence[float], params: WMMParams, gain: float) -> Tau:
    return (0.0, 0.0, 0.0, 0.0)


@POLICIES.register("brake")
def _brake(last: Tau, zd: Sequence[float], params: WMMParams, gain: float) -> Tau:
    # viscous braking of every motor (shorted windings): always dissipative
    r = motor_rates(zd, params)
    return (-gain * r[0], -gain * r[1], -gain * r[2], -gain * r[3])


@POLICIES.register("hold_last")
def _hold_last(last: Tau, zd: Sequence[float], params: WMMParams, gain: float) -> Tau:
    return last


def policy_torques(name: str, last: Tau, zd: Sequence[float], params: WMMParams,
                   gain: float) -> Tau:
    """The torques of policy ``name`` (an unknown name raises with the known ones)."""
    return POLICIES[name](last, zd, params, gain)
