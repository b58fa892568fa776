"""The force-sharing strategies, one file each; importing this package registers every kind in
:data:`robot.sharing.STRATEGIES`. A new strategy is one file here (a registered dataclass of its
parameters, subclassing :class:`robot.sharing.Strategy`) and its line below."""

from __future__ import annotations

from robot.sharing import STRATEGIES, SharingContext, Strategy
from robot.strategies.equal_share import EqualShare
from robot.strategies.leader_follower import LeaderFollower
from robot.strategies.motion import Motion
from robot.strategies.squeeze import Squeeze, squeeze_setpoint

__all__ = ["STRATEGIES", "EqualShare", "LeaderFollower", "Motion", "Squeeze", "make_strategy",
           "squeeze_setpoint"]


def make_strategy(kind: str, ctx: SharingContext, **params: object) -> Strategy:
    """A strategy of a registered kind with ``params``, bound to the robot of ``ctx``."""
    return STRATEGIES[kind](**params).bind(ctx)
