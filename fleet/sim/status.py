"""How a controller produced its command: the status every command carries, in process and
on the wire alike."""

from __future__ import annotations

import enum

__all__ = ["CommandStatus"]


class CommandStatus(enum.IntEnum):
    """How a controller produced its command."""

    OK = 0
    SATURATED = 1  # a motor torque limit clipped the command
    ERROR = 2  # the controller failed; the torques are not to be used
