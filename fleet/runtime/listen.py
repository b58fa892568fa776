"""What a process that only listens to a run (the live view :mod:`web.live`, the Foxglove
bridge :mod:`fleet.runtime.foxglove_bridge`) reads from it: the world's telemetry and events,
decoded, and the robots of a telemetry sample in scenario order.

A message that does not decode is dropped: only the world publishes on these keys, and a
listener draws what it can rather than stop the run's picture for one bad sample.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from fleet.runtime.messages import Event, MessageError, Telemetry

__all__ = ["RUN_OVER", "robot_rows", "subscribe"]

RUN_OVER = ("finished", "interrupted", "stopped")  # the event kinds that end a run


def subscribe(bus: Any, keys: Any, on_telemetry: Callable[[Telemetry], None],
              on_event: Callable[[Event], None]) -> list[Any]:
    """Subscribe to run ``keys``' telemetry and events on ``bus``: ``on_telemetry`` and
    ``on_event`` get each decoded message (on a bus thread); the subscriptions (undeclare
    them to stop)."""

    def telemetry(key: str, payload: bytes) -> None:
        try:
            msg = Telemetry.decode(payload)
        except MessageError:
            return
        on_telemetry(msg)

    def event(key: str, payload: bytes) -> None:
        try:
            ev = Event.decode(payload)
        except MessageError:
            return
        on_event(ev)

    return [bus.subscribe_callback(keys.telemetry, telemetry),
            bus.subscribe_callback(keys.events, event)]


def robot_rows(msg: Telemetry, index: Mapping[str, int]
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The joint states ``q`` (n, 7), end-effectors ``ee`` (n, 2; m, world frame) and whether
    each controller is faulted (n,) of telemetry ``msg``, robot ``index[name]`` in row
    ``index[name]`` (n = ``len(index)``); None unless every robot of ``index`` is in it (another
    scenario on the key, or a partial sample). A robot not in ``index`` is passed over."""
    n = len(index)
    q, ee = np.zeros((n, 7)), np.zeros((n, 2))
    seen, faulted = np.zeros(n, bool), np.zeros(n, bool)
    for r in msg.robots:
        i = index.get(r.name)
        if i is None:
            continue
        q[i], ee[i], seen[i] = r.q, r.ee, True
        if r.faulted:
            faulted[i] = True
    if not seen.all():
        return None
    return q, ee, faulted
